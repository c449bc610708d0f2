"""``tcpest convert``: between canonical CSV, tcpest JSON MCAP and ROS 2 MCAP."""
from __future__ import annotations

HELP = "convert a log between canonical CSV, tcpest JSON MCAP and ROS 2 MCAP"
DESCRIPTION = (
    "Convert IN to OUT. Input: canonical CSV, tcpest JSON MCAP, ROS 2 MCAP (sensor_msgs/msg/Imu, "
    "topics and axes from --boom), a rosbag2 folder, or a CAN (BLF, ASC, candump, TRC) or MDF4 "
    "recording (signals and CAN database from --boom; --to ros2 then writes the default topics "
    "/boom/seg{i}/imu). Output by extension or --to: .csv canonical "
    "CSV, .mcap tcpest JSON MCAP (one sample per message; --batch SECONDS for the bulk variant) "
    "or, with --to ros2, ROS 2 MCAP with one sensor_msgs/msg/Imu topic per [[imu]] entry of "
    "--boom (truth and extra columns only with --with-truth, as JSON channels). --start/--end cut "
    "a time window. Never overwrites without --force; the input is never modified.")


def add_arguments(p):
    from tcpest_cli.options import add_log_options
    p.add_argument("input", metavar="IN", help="CSV or MCAP log, a rosbag2 folder, or a CAN or "
                                               "MDF4 recording")
    p.add_argument("output", metavar="OUT", help="output file: .csv or .mcap")
    p.add_argument("--to", choices=["csv", "json", "ros2"], default=None,
                   help="output format (default: from OUT's extension: .csv -> csv, .mcap -> json)")
    p.add_argument("--batch", type=float, metavar="SECONDS", default=None,
                   help="JSON MCAP: one message per block of SECONDS with arrays (bulk variant)")
    p.add_argument("--with-truth", action="store_true",
                   help="ROS 2 output: also write truth and extra columns as JSON channels "
                        "/tcpest/truth, /tcpest/extra (read by tcpest and Foxglove; ROS tools "
                        "skip or refuse them)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but warnings and errors")
    add_log_options(p, boom_help="boom file (TOML) with the ROS 2 topic/axis mapping, for a ROS 2 "
                                 "input and for --to ros2; default: the shipped synthetic boom")


def run(args) -> int:
    import sys
    from pathlib import Path

    from tcpest.boom import load_boom
    from tcpest.errors import UsageError
    from tcpest.io import write_log
    from tcpest.io.atomic import check_output
    from tcpest.io.reader import output_format
    from tcpest_cli.options import read_log_args

    out = Path(args.output)
    to = output_format(out, args.to)  # before any work
    if args.batch is not None and (to != "json" or not args.batch > 0):
        raise UsageError("--batch needs a positive number of seconds and a JSON MCAP output")
    if args.with_truth and to != "ros2":
        raise UsageError("--with-truth is for --to ros2 (CSV and JSON MCAP always keep truth)")
    src = Path(args.input)
    check_output(out, [src, args.boom], force=args.force, flag="OUT")
    boom = load_boom(args.boom) if args.boom else None
    if boom is not None:  # a conversion keeps the data as recorded (no mounting correction)
        boom = boom.without_mounting()
    log = read_log_args(args, src, boom)
    write_log(log, out, force=args.force, batch_seconds=args.batch, to=to,
              boom=boom.with_default_topics() if boom is not None else None,
              with_truth=args.with_truth)
    if args.quiet:
        return 0
    win = log.meta.window
    cut = f", window {win['t_first']:.6g} .. {win['t_last']:.6g} s" if win else ""
    print(f"wrote {out} ({to}, {log.n_samples} samples, {log.n_segments} segment IMUs, "
          f"{len(log.meta.gaps)} gaps{cut}) from {src} ({log.meta.format})", file=sys.stderr)
    return 0
