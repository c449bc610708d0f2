"""``tcpest convert``: between canonical CSV, tcpest JSON MCAP and (input only) ROS 2 MCAP."""
from __future__ import annotations

HELP = "convert a log between canonical CSV and JSON MCAP (ROS 2 MCAP as input only)"
DESCRIPTION = (
    "Convert IN to OUT. Input: canonical CSV, tcpest JSON MCAP or ROS 2 MCAP (sensor_msgs/msg/Imu, "
    "topics and axes from --boom). Output by extension: .csv canonical CSV, .mcap tcpest JSON MCAP "
    "(one sample per message; --batch SECONDS for the bulk variant). Never overwrites without "
    "--force; the input is never modified.")


def add_arguments(p):
    p.add_argument("input", metavar="IN", help="CSV or MCAP log")
    p.add_argument("output", metavar="OUT", help="output file: .csv or .mcap (JSON MCAP)")
    p.add_argument("--boom", metavar="FILE", help="boom file (TOML) mapping ROS 2 topics/axes; "
                                                  "default: the shipped synthetic boom")
    p.add_argument("--to", choices=["csv", "json", "ros2"], default=None,
                   help="output format (default: from OUT's extension: .csv -> csv, .mcap -> json)")
    p.add_argument("--batch", type=float, metavar="SECONDS", default=None,
                   help="JSON MCAP: one message per block of SECONDS with arrays (bulk variant)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.add_argument("--accel-units", choices=["m/s^2", "g"], default="m/s^2",
                   help="units of the recorded accelerations (default m/s^2); output is m/s^2")
    p.add_argument("--gyro-units", choices=["rad/s", "deg/s"], default="rad/s",
                   help="units of the recorded angular rates (default rad/s); output is rad/s")


def run(args) -> int:
    import sys
    from pathlib import Path

    from tcpest.boom import load_boom
    from tcpest.errors import UsageError
    from tcpest.io import read_log, write_log
    from tcpest.io.atomic import check_output

    out = Path(args.output)
    suffix = out.suffix.lower()
    to = args.to or {".csv": "csv", ".mcap": "json"}.get(suffix)
    if to == "ros2":
        raise UsageError(f"{out}: writing ROS 2 MCAP is not supported (ROS 2 is an input format "
                         "only); write tcpest JSON MCAP (.mcap) or canonical CSV (.csv) instead")
    if to is None or (to == "csv") != (suffix == ".csv") or (to == "json") != (suffix == ".mcap"):
        raise UsageError(f"{out}: output must end in .csv (canonical CSV) or .mcap (JSON MCAP)"
                         + (f" to match --to {to}" if to else ""))
    if args.batch is not None and (to != "json" or not args.batch > 0):
        raise UsageError("--batch needs a positive number of seconds and a .mcap output")
    src = Path(args.input)
    check_output(out, [src, args.boom], force=args.force, flag="OUT")
    boom = load_boom(args.boom) if args.boom else None
    log = read_log(src, boom, accel_units=args.accel_units, gyro_units=args.gyro_units)
    write_log(log, out, force=args.force, batch_seconds=args.batch)
    print(f"wrote {out} ({to}, {log.n_samples} samples, {log.n_segments} segment IMUs, "
          f"{len(log.meta.gaps)} gaps) from {src} ({log.meta.format})", file=sys.stderr)
    return 0
