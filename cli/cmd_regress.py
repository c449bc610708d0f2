"""``tcpest regress LOG... --baseline FILE``: metrics against a stored baseline (for CI)."""
from __future__ import annotations

from tcpest_cli.cmd_batch import add_cluster_arguments, open_executor

HELP = "re-run the pipelines on logs and check every metric against a baseline"
DESCRIPTION = ("Re-run the pipelines on stored logs and check every metric against a baseline "
               "with per-metric tolerances (absolute and relative). Prints what moved and by "
               "how much. Exit 0: all within tolerance; 3: a regression; 1: a log could not be "
               "processed; 2: usage error. The baseline's settings are the defaults; a given "
               "--boom, --params, --kinematics, --sensor-check or reference clock option that "
               "differs from them is checked against the baseline like a code change, while "
               "--warmup, --pipelines, --start/--end, units and whether a reference is used must "
               "match them "
               "(docs/reports.md#settings-what-a-baseline-was-made-with). --update-baseline "
               "writes a new baseline (atomically) only when asked.")


def add_arguments(p):
    from tcpest.boom import KINEMATICS
    from tcpest_cli.options import add_log_options, add_reference_options, add_slew_option
    p.add_argument("logs", nargs="+", metavar="LOG", help="log files (CSV or MCAP)")
    p.add_argument("--baseline", required=True, metavar="FILE", help="baseline JSON file")
    p.add_argument("--tolerances", metavar="FILE",
                   help="TOML [tolerances] table: metric glob -> {abs, rel} (docs/reports.md#tcpest-regress)")
    p.add_argument("--update-baseline", action="store_true",
                   help="write the current metrics as the new baseline")
    add_log_options(p, check=False,
                    boom_help="boom file (default: the baseline's, else the shipped synthetic "
                              "boom); one that differs from the baseline's is checked against it")
    p.add_argument("--sensor-check", choices=["error", "warn"], default=None,
                   help="clear sensor-configuration findings stop a log (error) or only warn "
                        "(default: the baseline's, else error; docs/sensor-check.md)")
    p.add_argument("--params", metavar="FILE",
                   help="params file (default: the baseline's, else the default parameters); "
                        "one that differs from the baseline's is checked against it")
    p.add_argument("--kinematics", choices=list(KINEMATICS), default=None,
                   help="inclinations to TCP: rigid chain (eq. 22) or elastic beams (default: "
                        "the baseline's, else the boom file's)")
    p.add_argument("--pipelines", metavar="LIST",
                   help="comma-separated pipelines (default: the baseline's, else the defaults)")
    p.add_argument("--warmup", type=float, default=None, metavar="S",
                   help="seconds skipped by the statistics (default: the baseline's, else 20)")
    add_reference_options(p, many=True)
    add_slew_option(p, default=None, help="slewing compensation (auto, on, off; default: the "
                    "baseline's, else auto; docs/slewing.md)")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="logs processed in parallel, or the workers of --scheduler local "
                        "(default 1)")
    add_cluster_arguments(p)
    p.add_argument("--json-out", metavar="FILE", help="write the JSON summary to FILE")
    p.add_argument("--all", action="store_true", help="list every metric, not only those that moved")
    p.add_argument("--force", action="store_true", help="overwrite an existing --json-out file")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but warnings and errors: the exit code (and --json-out) "
                        "has the result")


def run(args) -> int:
    import json
    import sys

    from tcpest.boom import load_boom
    from tcpest.errors import UsageError
    from tcpest.estimate.params import load_params
    from tcpest.estimate.pipelines import parse_pipelines
    from tcpest.evaluate.metrics import check_warmup
    from tcpest.evaluate.regress import format_table
    from tcpest.io.atomic import check_folder_writable, check_output, write_text_atomic
    from tcpest.workflows.regress import regress
    from tcpest.workflows.regress_settings import format_header

    from tcpest_cli.options import read_options
    from tcpest_cli.progress import Progress

    if args.warmup is not None:
        check_warmup(args.warmup)
    jobs = 1 if args.jobs is None else args.jobs
    if jobs < 1:
        raise UsageError("--jobs must be >= 1")
    if args.boom is not None:
        load_boom(args.boom)  # a bad boom or params file: exit 2 before any work
    load_params(args.params)
    pipelines = parse_pipelines(args.pipelines) if args.pipelines is not None else None
    # --time-offset / --max-offset as given (None: the baseline's); they need a reference,
    # given or the baseline's, which regress checks; --slew likewise (None: the baseline's)
    align = {"time_offset": args.time_offset, "max_offset": args.max_offset,
             "slew": args.slew}
    if args.json_out is not None:  # before any work; never over a log, the baseline, ...
        check_output(args.json_out, [*args.logs, args.baseline, args.tolerances, args.boom,
                                     args.params, args.reference], force=args.force,
                     flag="--json-out")
    if args.update_baseline:  # a read-only place: exit 2 before any work
        check_folder_writable(args.baseline, flag="--baseline")
    with open_executor(args, jobs, jobs_given=args.jobs is not None, quiet=args.quiet) as ex, \
            Progress(len(args.logs), f"regress ({ex.describe()})" if ex else "regress",
                     quiet=args.quiet or len(args.logs) < 2) as bar:
        summary = regress(args.logs, args.baseline, boom=args.boom, params=args.params,
                          pipelines=pipelines, warmup=args.warmup, kinematics=args.kinematics,
                          tolerances=args.tolerances, update=args.update_baseline,
                          read=read_options(args), jobs=jobs, progress=bar.update,
                          reference=args.reference, align=align, executor=ex)
    if not args.quiet:
        sys.stdout.write(format_header(summary) + format_table(summary, show_all=args.all))
    if args.json_out is not None:
        write_text_atomic(args.json_out, json.dumps(summary, indent=1) + "\n", args.force)
    return summary["exit_code"]
