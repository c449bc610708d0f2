"""``tcpest batch DIR_OR_GLOB --out DIR``: many logs on a process pool."""
from __future__ import annotations

HELP = "run the pipelines (and reports) over many logs in parallel"
DESCRIPTION = ("Run the pipelines over every log of a folder (*.csv, *.mcap, recursively) or a glob "
               "pattern on a process pool. Writes one run folder per log under OUT/runs/, an NDJSON "
               "index OUT/index.ndjson and a summary report OUT/summary.html|.md. A failing log is "
               "listed with its error and does not stop the others (exit 1 if any failed).")


def add_arguments(p):
    from tcpest_cli.options import add_log_options
    p.add_argument("spec", metavar="DIR_OR_GLOB", help="folder of logs or a quoted glob pattern")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="worker processes (default: number of CPUs)")
    p.add_argument("--report", action="store_true", help="also write report.html/.md per log")
    p.add_argument("--thresholds", metavar="FILE", help="report thresholds TOML (with --report)")
    add_log_options(p, boom_help="boom file (default: the shipped synthetic boom)")
    p.add_argument("--pipelines", metavar="LIST", help="comma-separated pipelines (default: the defaults)")
    p.add_argument("--params", metavar="FILE", help="params file (TOML) for every log")
    p.add_argument("--outputs", metavar="LIST",
                   help="estimate files per run folder, comma-separated: csv, mcap, parquet "
                        "(default csv,mcap)")
    p.add_argument("--warmup", type=float, default=20.0, metavar="S",
                   help="seconds skipped by the statistics (default 20)")
    p.add_argument("--force", action="store_true", help="overwrite an existing batch in DIR")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress bar (warnings and errors are still printed)")


def check_batch_output(spec: str, logs, out, force: bool, others=()) -> None:
    """Refuse, before any log is processed, an --out that would read or destroy inputs.

    --out may not lie inside the input folder (a later batch would take its outputs for logs),
    contain an input, or be the current folder; an existing non-empty --out must hold an
    earlier batch (index.ndjson or runs/) and needs --force; with --force only run folders
    (run.json) under runs/ are replaced.
    """
    from pathlib import Path

    from tcpest.errors import OutputError, OutputExistsError, UsageError
    from tcpest.io.atomic import check_output, refuse_inputs
    from tcpest.workflows.batch import run_names

    out = Path(out)
    src = Path(spec)
    if src.is_dir():
        real_out, real_src = Path(out).resolve(), src.resolve()
        if real_out == real_src or real_src in real_out.parents:
            raise UsageError(f"{out}: --out lies inside the input folder {spec}; a later batch "
                             "would read its outputs as logs, choose a folder outside it")
    inputs = [*logs, *others]
    refuse_inputs(out, inputs, folder=True, flag="--out")
    check_output(out, inputs, kind="into", flag="--out")
    if out.is_dir() and any(out.iterdir()):
        if (out / "index.ndjson").exists():
            held = "a batch already (index.ndjson)"
        elif (out / "runs").is_dir():
            held = "run folders of an earlier, perhaps interrupted, batch (runs/)"
        else:
            raise OutputError(f"{out}: folder exists and is not a tcpest batch folder (no "
                              "index.ndjson or runs/); choose a new or empty folder (--force "
                              "replaces only earlier batches)")
        if not force:
            raise OutputExistsError(f"{out}: holds {held}; use --force to overwrite it")
    for name in run_names(logs, spec if Path(spec).is_dir() else None):
        check_output(out / "runs" / name, inputs, force=True, kind="dir", marker="run.json",
                     flag="--out")
    check_output(out / "summary_figures", inputs, force=True, kind="dir", flag="--out")
    for name in ("index.ndjson", "summary.html", "summary.md"):
        check_output(out / name, inputs, force=True, flag="--out")


def run(args) -> int:
    import os

    from tcpest.errors import UsageError
    from tcpest.estimate.params import load_params
    from tcpest.estimate.pipelines import parse_pipelines
    from tcpest.report.thresholds import load_thresholds
    from tcpest.runfolder import parse_outputs
    from tcpest.workflows.batch import find_logs, run_batch
    from tcpest_cli.options import read_options
    from tcpest_cli.progress import Progress

    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise UsageError("--jobs must be >= 1")
    if args.warmup < 0:
        raise UsageError("--warmup must be >= 0")
    pipelines = parse_pipelines(args.pipelines)
    outputs = parse_outputs(args.outputs)
    if args.thresholds:
        load_thresholds(args.thresholds)  # validate before starting
    load_params(args.params)
    logs = find_logs(args.spec)
    check_batch_output(args.spec, logs, args.out, args.force, [args.boom, args.thresholds, args.params])
    n = len(logs)
    with Progress(n, f"batch ({n} logs, {jobs} jobs)", quiet=args.quiet) as bar:
        recs = run_batch(args.spec, args.out, jobs=jobs, boom=args.boom, params=args.params,
                         pipelines=pipelines, warmup=args.warmup, report=args.report,
                         thresholds=args.thresholds, force=args.force, outputs=outputs,
                         read=read_options(args), progress=bar.update)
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
