"""``tcpest compare RUN_A RUN_B [...]``: metrics of runs side by side."""
from __future__ import annotations

HELP = "compare the metrics of two or more run folders (text, JSON, HTML)"
DESCRIPTION = ("Compare runs: first a short summary per pipeline and run (rmse, dyn_rmse, max_abs "
               "of the TCP height error in cm, the best per pipeline among the runs of the same "
               "log and reference marked *; runs of different logs are not ranked), then with --all "
               "every metric side by side with differences and ratios against the first run. "
               "Runs without ground truth are compared on signal statistics of the estimated "
               "height (signal_mean, signal_std, signal_p2p, rms_diff_ref), never paired with error "
               "statistics. A folder with metrics.json but no estimates.csv (e.g. a committed "
               "example report) is compared on its metrics only, without a box plot.")


def add_arguments(p):
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders written by `tcpest run`")
    p.add_argument("--all", action="store_true",
                   help="also print every metric with differences and ratios")
    p.add_argument("--pipelines", metavar="LIST", help="only these pipelines (comma-separated)")
    p.add_argument("--metrics", metavar="GLOBS",
                   help="only metrics matching these globs on the flat key, comma-separated "
                        "(e.g. '*.y_tcp.rmse,*.dyn_*')")
    p.add_argument("--json", action="store_true", help="print JSON instead of the text table")
    p.add_argument("--html", metavar="FILE", help="also write a self-contained HTML page")
    p.add_argument("--out", metavar="DIR",
                   help="write comparison.txt, comparison.json, comparison.html and, when a run "
                        "has errors (against truth or a reference), errors_box.png into DIR "
                        "(stdout then shows only the summary)")
    p.add_argument("--force", action="store_true",
                   help="overwrite output files written earlier by tcpest")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print only the comparison as JSON (as --json), nothing with --out; "
                        "warnings and errors still go to stderr")


def _split(spec):
    return [s.strip() for s in spec.split(",") if s.strip()] if spec else None


def run(args) -> int:
    from pathlib import Path

    from tcpest.errors import UsageError
    from tcpest.evaluate import compare as C
    from tcpest.io.atomic import check_output, write_bytes_atomic, write_text_atomic
    from tcpest.report.compare_page import boxplot_png, compare_html
    from tcpest.runfolder import load_run_folder

    if len(args.runs) < 2:
        raise UsageError("compare needs at least two run folders")
    # checked before anything is written: a folder cut short is "damaged" (exit 2); a folder
    # with metrics.json but no estimates.csv (an example report) is compared metrics-only
    loaded = [load_run_folder(d, need_estimates=False) for d in args.runs]
    out = Path(args.out) if args.out is not None else None
    # before any output is printed or written: never into an input run folder, never a folder
    # where a file is expected
    if args.html is not None:
        check_output(args.html, args.runs, force=args.force, flag="--html")
    if out is not None:
        check_output(out, args.runs, kind="into", flag="--out")
        for n in ("comparison.txt", "comparison.json", "comparison.html", "errors_box.png"):
            check_output(out / n, args.runs, force=args.force, flag="--out")
            if args.html is not None and Path(args.html).resolve() == (out / n).resolve():
                raise UsageError(f"{args.html}: --html is also written by --out {out}; "
                                 "choose another file")
    cmp = C.compare_runs(args.runs, loaded)
    pipes, globs = _split(args.pipelines), _split(args.metrics)
    if pipes or globs:
        cmp = C.select(cmp, pipes, globs)
        if not cmp["metrics"]:
            raise UsageError(f"no metric matches --pipelines {args.pipelines or '(all)'} "
                             f"--metrics {args.metrics or '(all)'}; see the full list with --all")
    png = None
    if args.html is not None or out is not None:  # before printing: its notes are the run's too
        png = boxplot_png(C.error_groups(cmp["runs"], loaded, cmp["notes"]))
    full_text, js = C.to_text(cmp, full=True), C.to_json(cmp)
    if (args.json or args.quiet) and out is None:
        print(js, end="")
    elif not args.quiet:
        print(C.to_text(cmp, full=args.all and out is None), end="")
    if args.html is not None or out is not None:
        html = compare_html(cmp, png)
        if args.html is not None:
            write_text_atomic(args.html, html, args.force)
        if out is not None:
            write_text_atomic(out / "comparison.txt", full_text, args.force)
            write_text_atomic(out / "comparison.json", js, args.force)
            write_text_atomic(out / "comparison.html", html, args.force)
            if png:
                write_bytes_atomic(out / "errors_box.png", png, args.force)
            if not args.quiet:
                print(f"wrote {out}/comparison.txt, comparison.json, comparison.html"
                      + (", errors_box.png" if png else ""))
    return 0
