"""``tcpest batch DIR_OR_GLOB --out DIR``: many logs on a process pool."""
from __future__ import annotations

HELP = "run the pipelines (and reports) over many logs in parallel"
DESCRIPTION = ("Run the pipelines over every log of a folder (*.csv, *.mcap, recursively) or a glob "
               "pattern on a process pool. Writes one run folder per log under OUT/runs/, an NDJSON "
               "index OUT/index.ndjson and a summary report OUT/summary.html|.md. A failing log is "
               "listed with its error and does not stop the others (exit 1 if any failed).")


def add_arguments(p):
    p.add_argument("spec", metavar="DIR_OR_GLOB", help="folder of logs or a quoted glob pattern")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="worker processes (default: number of CPUs)")
    p.add_argument("--report", action="store_true", help="also write report.html/.md per log")
    p.add_argument("--thresholds", metavar="FILE", help="report thresholds TOML (with --report)")
    p.add_argument("--boom", metavar="FILE", help="boom file (default: the shipped synthetic boom)")
    p.add_argument("--pipelines", metavar="LIST", help="comma-separated pipelines (default: the defaults)")
    p.add_argument("--warmup", type=float, default=20.0, metavar="S",
                   help="seconds skipped by the statistics (default 20)")
    p.add_argument("--force", action="store_true", help="overwrite an existing batch in DIR")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def run(args) -> int:
    import os

    from tcpest.errors import UsageError
    from tcpest.estimate.pipelines import parse_pipelines
    from tcpest.evaluate.batch import find_logs, run_batch
    from tcpest.report.thresholds import load_thresholds
    from tcpest_cli.progress import Progress

    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise UsageError("--jobs must be >= 1")
    if args.warmup < 0:
        raise UsageError("--warmup must be >= 0")
    pipelines = parse_pipelines(args.pipelines)
    if args.thresholds:
        load_thresholds(args.thresholds)  # validate before starting
    n = len(find_logs(args.spec))
    with Progress(n, f"batch ({n} logs, {jobs} jobs)", quiet=args.quiet) as bar:
        recs = run_batch(args.spec, args.out, jobs=jobs, boom=args.boom, pipelines=pipelines,
                         warmup=args.warmup, report=args.report, thresholds=args.thresholds,
                         force=args.force, progress=bar.update)
    bad = [r for r in recs if r["status"] != "ok"]
    for r in recs:
        line = f"{r['status']:5s}  {r['log']}"
        if r["status"] == "ok":
            m = r.get("metrics") or {}
            best = min(((v.get("rmse"), p) for p, v in m.items() if v.get("rmse") is not None), default=None)
            line += f"  -> {r['run_dir']}" + (f"  (best {best[1]}: rmse {100 * best[0]:.2f} cm)" if best else "")
        else:
            line += f"  {r['error']}"
        print(line)
    print(f"batch: {len(recs) - len(bad)}/{len(recs)} logs processed; index {args.out}/index.ndjson, "
          f"summary {args.out}/summary.html")
    return 1 if bad else 0
