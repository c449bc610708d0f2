"""``tcpest batch DIR_OR_GLOB --out DIR``: many logs on a process pool or a Dask cluster."""
from __future__ import annotations

HELP = "run the pipelines (and reports) over many logs in parallel"
DESCRIPTION = ("Run the pipelines over every log of a folder (*.csv, *.mcap, recursively) or a glob "
               "pattern on a process pool, or on a Dask cluster with --scheduler. Writes one run "
               "folder per log under OUT/runs/, an NDJSON index OUT/index.ndjson and a summary "
               "report OUT/summary.html|.md. A failing log is listed with its error and does not "
               "stop the others (exit 1 if any failed). Reference files (*.ref.csv, or a CSV "
               "of only t, y_tcp, x_tcp) are never taken for logs: they are listed as skipped.")


def add_arguments(p):
    from tcpest_cli.options import add_log_options, add_reference_options, add_slew_option
    p.add_argument("spec", metavar="DIR_OR_GLOB", help="folder of logs or a quoted glob pattern")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="worker processes of the local pool or of --scheduler local (default: "
                        "number of CPUs)")
    add_cluster_arguments(p)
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
    add_reference_options(p, many=True)
    add_slew_option(p)
    p.add_argument("--force", action="store_true", help="overwrite an existing batch in DIR")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but warnings and errors (a failed log: one line on "
                        "stderr); the index and summary have the results")


def add_cluster_arguments(p, what: str = "one task per log") -> None:
    """--scheduler and --retries (batch, regress, tune; ``what`` the commands' tasks)."""
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help=f"run {what} on the Dask scheduler at ADDRESS (tcp://HOST:8786), "
                        "or 'local' for a Dask cluster of --jobs workers here; needs "
                        "pip install 'tcpest[distributed]' and the logs at the same path on every "
                        "worker (docs/cluster.md)")
    p.add_argument("--retries", type=int, default=None, metavar="N",
                   help="with --scheduler: how often a task runs again after the worker running it "
                        "died (default 3; a scheduler you started applies its own setting, "
                        "docs/cluster.md#retries-and-failed-logs)")


def open_executor(args, jobs: int, *, jobs_given: bool, quiet: bool = False):
    """The Dask cluster of ``--scheduler`` as a context manager (None without it); prints the
    dashboard address on stderr when the scheduler serves one."""
    import contextlib
    import sys

    from tcpest.errors import UsageError

    if args.scheduler is None:
        if args.retries is not None:
            raise UsageError("--retries needs --scheduler (the local process pool does not run a "
                             "log again)")
        return contextlib.nullcontext(None)
    if args.scheduler != "local" and jobs_given:
        raise UsageError(f"--jobs sets the workers of the local pool or of --scheduler local; the "
                         f"scheduler at {args.scheduler} uses the workers it has: drop --jobs")
    from tcpest.workflows.distributed import connect

    ex = connect(args.scheduler, workers=jobs, retries=args.retries)
    link = ex.dashboard_link
    if link and not quiet:
        print(f"tcpest: Dask dashboard: {link}", file=sys.stderr)
    return ex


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
    import sys
    from pathlib import Path

    from tcpest.errors import UsageError
    from tcpest.estimate.params import load_params
    from tcpest.estimate.pipelines import parse_pipelines
    from tcpest.report.thresholds import load_thresholds
    from tcpest.runfolder import parse_outputs
    from tcpest.workflows.batch import discover, find_logs, run_batch
    from tcpest_cli.options import read_options, reference_options, slew_option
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
    align = {**reference_options(args), **slew_option(args)}  # run_pipelines keywords
    if args.reference and not Path(args.reference).is_dir():
        raise UsageError(f"{args.reference}: --reference of a batch names a folder of "
                         "<log stem>.ref.csv files (or, alone, the files beside the logs)")
    found = discover(args.spec)
    logs = find_logs(args.spec, found)
    check_batch_output(args.spec, logs, args.out, args.force,
                       [*found[1], args.boom, args.thresholds, args.params])
    n = len(logs)
    with open_executor(args, jobs, jobs_given=args.jobs is not None, quiet=args.quiet) as ex, \
            Progress(n, f"batch ({n} logs, {ex.describe() if ex else f'{jobs} jobs'})",
                     quiet=args.quiet) as bar:
        recs = run_batch(args.spec, args.out, jobs=jobs, boom=args.boom, params=args.params,
                         pipelines=pipelines, warmup=args.warmup, report=args.report,
                         thresholds=args.thresholds, force=args.force, outputs=outputs,
                         read=read_options(args), progress=bar.update,
                         reference=args.reference, align=align, executor=ex)
    bad = [r for r in recs if r["status"] == "error"]
    if args.quiet:  # only the errors, on stderr
        for r in bad:
            named = r["error"].startswith(r["log"])
            print(f"tcpest: error: {'' if named else r['log'] + ': '}{r['error']}", file=sys.stderr)
        return 1 if bad else 0
    for r in recs:
        print(record_line(r))
    done = [r for r in recs if r["status"] != "skipped"]
    if args.reference is not None:
        n_ref = sum(1 for r in done if r.get("reference"))
        print(f"references: {n_ref} of {len(done)} logs evaluated against a reference file; the "
              "others without one")
    skipped = len(recs) - len(done)
    print(f"batch: {len(done) - len(bad)}/{len(done)} logs processed"
          + (f", {skipped} reference file(s) skipped" if skipped else "")
          + f"; index {args.out}/index.ndjson, summary {args.out}/summary.html")
    return 1 if bad else 0


def record_line(r: dict) -> str:
    """One line of the batch's stdout per index record."""
    line = f"{r['status']:7s}  {r['log']}"
    if r["status"] == "ok":
        m = r.get("metrics") or {}
        best = min(((v.get("rmse"), p) for p, v in m.items() if v.get("rmse") is not None),
                   default=None)
        line += f"  -> {r['run_dir']}" + (f"  (best {best[1]}: rmse {100 * best[0]:.2f} cm)"
                                          if best else "")
    elif r["status"] == "skipped":
        line += f"  ({r['reason']})"
    else:
        line += f"  {r['error']}"
    if r.get("reference_note"):
        line += f"  ({r['reference_note']})"
    if r.get("retried"):
        line += f"  (retried: sent to {r['attempts']} workers)"
    return line
