"""``tcpest report RUN_DIR``: HTML + Markdown report of a run folder."""
from __future__ import annotations

HELP = "write report.html and report.md (+ figures/) into a run folder"
DESCRIPTION = ("Write a self-contained report.html (figures embedded), report.md with figures/*.png "
               "beside it, into the run folder made by `tcpest run`. Results first: a summary "
               "(verdict line and summary table, colour bands from --thresholds), key figures, the "
               "paper's figures, data quality (sensor check, time base, gaps), for logs without "
               "ground truth the pipelines against each other, and a folded appendix (log details, "
               "boom, parameters, versions).")


def add_arguments(p):
    p.add_argument("run_dir", metavar="RUN_DIR", help="run folder written by `tcpest run --out`")
    p.add_argument("--thresholds", metavar="FILE",
                   help="TOML file with [thresholds] rmse/dyn_rmse/max_abs/p95_abs/bias = "
                        "[green_max, orange_max] in m (docs/reports.md#report-thresholds)")
    p.add_argument("--force", action="store_true", help="overwrite an existing report")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but warnings and errors (no progress, no file list)")


def run(args) -> int:
    from pathlib import Path

    from tcpest.io.atomic import check_output
    from tcpest.report import build_report
    from tcpest.report.builder import REPORT_FILES
    from tcpest_cli.progress import Progress

    # the report goes into the run folder, but never over (or, for figures/, around) an input
    run_dir, inputs = Path(args.run_dir), [args.thresholds]
    for name in REPORT_FILES if run_dir.is_dir() else ():  # else: build_report says what is wrong
        check_output(run_dir / name, inputs, force=args.force,
                     kind="dir" if name == "figures" else "file")
    with Progress(1, "report", unit="step", quiet=args.quiet) as bar:
        out = build_report(args.run_dir, thresholds=args.thresholds, force=args.force,
                           progress=bar.steps)
    if args.quiet:
        return 0
    print(f"wrote {out['html']}")
    print(f"wrote {out['md']} (+ {len(out['figures'])} figures in {out['html'].parent / 'figures'})")
    return 0
