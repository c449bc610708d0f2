"""``tcpest paper-figures``: redraw the paper's simulator figures from fresh simulations."""
from __future__ import annotations

import sys

HELP = "redraw the paper's simulator figures (Fig. 4, 15, 17, hydraulic Fig. 15) with a README"
DESCRIPTION = (
    "Simulate the default synthetic boom as in the paper's Fig. 4 (paper-pose1: no control, "
    "damping, damping+PD with the true TCP height), Fig. 15 and 17 (the fig15 timeline in "
    "paper-pose1 / paper-pose2 with realistic sensors and the cf estimator in the loop) and "
    "Fig. 15 with hydraulic actuators, and write one PNG per figure plus README.md with the "
    "measured peak-to-peak TCP amplitudes into --out (default out/paper-figures). About a minute "
    "of CPU; existing files are kept unless --force. See "
    "docs/simulator.md#the-papers-simulator-figures-reportspaper.")


def add_arguments(p):
    p.add_argument("--out", metavar="DIR", default="out/paper-figures",
                   help="folder to write the PNGs and README.md into (default out/paper-figures; "
                        "the committed set: reports/paper)")
    p.add_argument("--duration", type=float, default=60.0, metavar="S",
                   help="seconds per timeline run (default 60, switching at 1/3 and 2/3; Fig. 4 "
                        "runs twice as long)")
    p.add_argument("--estimator", default="cf", metavar="P",
                   help="causal estimator in the loop of Fig. 15/17 (accel_lp, observer, cf, cf3; "
                        "default cf)")
    p.add_argument("--no-hydraulic", action="store_true", help="skip the hydraulic Fig. 15")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")


def run(args) -> int:
    import math
    from pathlib import Path

    from tcpest.errors import UsageError
    from tcpest.estimate.stream import LoopEstimator
    from tcpest.io.atomic import check_output, check_writable, write_bytes_atomic, write_text_atomic
    from tcpest.report.paper_plots import figure_png, paper_readme
    from tcpest.sim.paper import SETTLE, paper_figure_set

    if not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration {args.duration:g} is not usable: give a positive number of "
                         "seconds, e.g. --duration 60")
    out = check_output(args.out, force=args.force, kind="into", flag="--out")
    runs = paper_figure_set(LoopEstimator(args.estimator), duration=args.duration,
                            hydraulic=not args.no_hydraulic)
    for r in runs:  # fail before minutes of simulation
        check_writable(out / f"{r.stem}.png", args.force)
    check_writable(out / "README.md", args.force)
    figs = []
    for r in runs:
        if not args.quiet:
            print(f"paper figure {r.stem} ...", file=sys.stderr)
        fig = r.run()
        path = write_bytes_atomic(out / f"{fig.name}.png", figure_png(fig), force=args.force)
        figs.append(fig)
        if not args.quiet:
            print(f"{path}: " + ", ".join(f"{k} {v:.3f} m" for k, v in fig.amplitudes.items()))
    write_text_atomic(out / "README.md", paper_readme(figs, settle=SETTLE), force=args.force)
    if not args.quiet:
        print(f"wrote {Path(out) / 'README.md'}")
    return 0
