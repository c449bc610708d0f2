"""``tcpest compare RUN_A RUN_B [...]``: metrics of runs side by side."""
from __future__ import annotations

HELP = "compare the metrics of two or more run folders (text, JSON, HTML)"
DESCRIPTION = ("Side-by-side table of the metrics of two or more runs with differences and ratios "
               "against the first, and a box plot of the TCP height errors of all. Runs without "
               "ground truth are compared on field metrics (mean, std, peak-to-peak of y_T, rms "
               "difference to the reference pipeline). A folder with metrics.json but no estimates.csv "
               "(e.g. a committed example report) is compared on its metrics only, without a box plot.")


def add_arguments(p):
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders written by `tcpest run`")
    p.add_argument("--json", action="store_true", help="print JSON instead of the text table")
    p.add_argument("--html", metavar="FILE", help="also write a self-contained HTML page")
    p.add_argument("--out", metavar="DIR",
                   help="write comparison.txt, comparison.json, comparison.html, errors_box.png into DIR")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


def run(args) -> int:
    from pathlib import Path

    from tcpest.errors import UsageError
    from tcpest.evaluate import compare as C
    from tcpest.io.atomic import check_output, write_bytes_atomic, write_text_atomic

    if len(args.runs) < 2:
        raise UsageError("compare needs at least two run folders")
    # checked before anything is written: a folder cut short is "damaged" (exit 2); a folder
    # with metrics.json but no estimates.csv (an example report) is compared metrics-only
    loaded = [C.load_run_folder(d, need_estimates=False) for d in args.runs]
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
    text, js = C.to_text(cmp), C.to_json(cmp)
    print(js if args.json else text, end="")
    if args.html is not None or out is not None:
        png = C.boxplot_png(args.runs, loaded, cmp["runs"])
        html = C.to_html(cmp, png)
        if args.html is not None:
            write_text_atomic(args.html, html, args.force)
        if out is not None:
            write_text_atomic(out / "comparison.txt", text, args.force)
            write_text_atomic(out / "comparison.json", js, args.force)
            write_text_atomic(out / "comparison.html", html, args.force)
            if png:
                write_bytes_atomic(out / "errors_box.png", png, args.force)
    return 0
