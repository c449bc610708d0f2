"""``tcpest tune LOG... --pipelines P --out PARAMS.toml``: fit parameters on logs, validate on others."""
from __future__ import annotations

HELP = ("fit pipeline parameters on logs with truth or a reference file and write a params file "
        "(validate on others)")
DESCRIPTION = (
    "Fit the parameters of the named pipelines (e.g. the cf3 corner, the observer gains, the EKF "
    "noise figures) so that one error statistic of the TCP height, summed (or with --worst the "
    "largest) over the training logs, is as small as possible: a bounded search in log space "
    "(start values, a Sobol sample of the box, then Powell's method), deterministic for a "
    "--seed. Writes a params file for `tcpest run --params` (atomically, never over an input) "
    "whose header records the objective, the logs with their SHA-256 and the values before and "
    "after. --validate logs are only evaluated before and after, never fitted on; when they get "
    "worse while the training logs improve, or the rmse grows while the objective improves, tcpest "
    "says so. With --reference, a log with a <log stem>.ref.csv reference file is tuned against "
    "it at the reference's sample times (its clock aligned once, when the log is read). "
    "Prints a before/after table. "
    "See docs/tuning.md.")


def add_arguments(p):
    from tcpest_cli.options import (add_log_options, add_reference_options, add_slew_option,
                                    help_from_registry)
    p.add_argument("logs", nargs="+", metavar="LOG",
                   help="training logs (CSV or MCAP) with truth or, with --reference, a "
                        "reference file")
    pipelines = p.add_argument("--pipelines", required=True, metavar="LIST",
                               help="comma-separated pipelines to tune")

    def fill(registry):
        pipelines.help = (f"comma-separated pipelines to tune "
                          f"({', '.join(n for n, x in registry.items() if x.tune)})")
    help_from_registry(p, fill)
    p.add_argument("--objective", default="dyn_rmse",
                   choices=["dyn_rmse", "rmse", "p99_abs", "max_abs"],
                   help="error statistic of y_tcp to minimise (default dyn_rmse, the error "
                        "after the high-pass of eq. 21, blind to slow offsets; rmse when the "
                        "absolute height counts)")
    p.add_argument("--worst", action="store_true",
                   help="minimise the largest objective over the training logs, not their sum")
    p.add_argument("--out", required=True, metavar="PARAMS.toml", help="params file to write")
    p.add_argument("--validate", nargs="+", action="extend", default=[], metavar="LOG",
                   help="validation logs: evaluated before and after, never used for fitting")
    p.add_argument("--validate-boom", metavar="FILE",
                   help="boom file of the validation logs (default: --boom)")
    add_log_options(p)
    add_reference_options(p, many=True)
    add_slew_option(p)
    p.add_argument("--params", metavar="FILE",
                   help="start parameters (TOML; default: the paper's defaults); their other "
                        "tables are copied into --out")
    p.add_argument("--parameters", metavar="LIST",
                   help="PIPELINE.KEY names to fit, e.g. observer.k_theta,cf3.w (default: each "
                        "pipeline's tunable set, docs/tuning.md#what-is-tuned)")
    p.add_argument("--per-segment", action="store_true",
                   help="one value per segment for the keys that take one (observer gains, EKF "
                        "noise densities)")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="objective evaluations per pipeline (each runs every training log once; "
                        "default 20 + 30 per tuned number)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the search's Sobol sample (default 0)")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="worker processes holding the logs, also those of --scheduler local "
                        "(default 1)")
    from tcpest_cli.cmd_batch import add_cluster_arguments
    add_cluster_arguments(p, what="one task per log and evaluation")
    p.add_argument("--warmup", type=float, default=20.0, metavar="S",
                   help="seconds at the start of each log left out of the objective (default 20)")
    p.add_argument("--kinematics", choices=["rigid", "elastic"],
                   help="inclinations to TCP: rigid (eq. 22) or elastic (default: the boom file's)")
    p.add_argument("--report", metavar="DIR",
                   help="also write tune.html, tune.md, tune.json and figures/ into DIR")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file or --report folder written by tcpest")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but warnings and errors")


def run(args) -> int:
    import warnings

    from tcpest.io.atomic import check_output
    from tcpest.report.tune_page import MARKER, write_tune_report
    from tcpest.report.tune_text import summary_table
    from tcpest.workflows.tune import plan_tune, run_tune, write_params
    from tcpest.io.reference import reference_path
    from tcpest_cli.cmd_batch import open_executor
    from tcpest_cli.options import read_options, reference_options, slew_option
    from tcpest_cli.progress import Progress

    reference_options(args)  # --time-offset / --max-offset without --reference: exit 2
    refs = ([] if args.reference is None else
            [reference_path(p, args.reference) for p in [*args.logs, *args.validate]])
    inputs = [*args.logs, *args.validate, *refs, args.boom, args.validate_boom, args.params]
    check_output(args.out, inputs, force=args.force, flag="--out")
    if args.report is not None:
        check_output(args.report, [*inputs, args.out], force=args.force, kind="dir",
                     marker=MARKER, flag="--report")
    plan = plan_tune(args.logs, args.pipelines, objective=args.objective, boom=args.boom,
                     params=args.params, validate=args.validate,
                     validate_boom=args.validate_boom, parameters=args.parameters,
                     per_segment=args.per_segment, budget=args.budget, seed=args.seed,
                     jobs=1 if args.jobs is None else args.jobs, warmup=args.warmup,
                     worst=args.worst, read=read_options(args), kinematics=args.kinematics,
                     reference=args.reference, time_offset=args.time_offset,
                     max_offset=args.max_offset, **slew_option(args))  # bad input: exit 2 now
    with open_executor(args, plan.jobs, jobs_given=args.jobs is not None,
                       quiet=args.quiet) as ex, \
            Progress(1, "tune", quiet=args.quiet, unit="eval") as bar:
        result = run_tune(plan, executor=ex, progress=bar.steps)
    write_params(result, args.out, args.force)
    for pt in result.pipelines:
        for message in pt.warnings:
            warnings.warn(f"{pt.pipeline}: {message}", stacklevel=1)
    if not args.quiet:
        print(summary_table(result))
        for note in result.notes:
            if not any(note == f"{pt.pipeline}: {m}" for pt in result.pipelines
                       for m in pt.warnings):
                print(f"note: {note}")
        print(f"wrote {args.out}")
    if args.report is not None:
        paths = write_tune_report(result.to_json(), args.report, force=args.force)
        if not args.quiet:
            print(f"wrote {paths['html']}")
    return 0
