"""``tcpest run [LOG]``: run the estimator pipelines over a log and write a run folder."""
from __future__ import annotations

HELP = "run estimator pipelines over a log; write estimates, metrics and run info to a folder"
DESCRIPTION = (
    "Run the paper's estimation chain and the Kalman filters (by default {defaults}, those the "
    "log can feed) over a recorded log and write, atomically, into --out: "
    "estimates.csv, metrics.json (only when the log has ground truth or --reference is "
    "given), estimates.mcap and run.json. Prints a table of rmse, dyn_rmse (error after the "
    "high-pass of eq. 21), max_abs and run time per pipeline, then the best causal pipeline "
    "(usable by a controller) and the best offline one by rmse. With --reference FILE the errors "
    "are taken against a separate instrument at its own sample times, its clock aligned "
    "automatically (--time-offset auto) or by a given offset. Without LOG it runs on the "
    "bundled sample log (sample_logs/pose1.csv, shipped with the package).")

#: the bundled sample log, as shipped inside the package
DEFAULT_LOG = "sample_logs/pose1.csv"



def add_arguments(p):
    from tcpest_cli.options import (add_log_options, add_reference_options, add_slew_option,
                                    help_from_registry)
    p.add_argument("log", metavar="LOG", nargs="?",
                   help=f"CSV or MCAP log (default: the bundled {DEFAULT_LOG})")
    add_log_options(p)
    add_reference_options(p)
    add_slew_option(p)
    pipelines = p.add_argument("--pipelines", metavar="LIST",
                               help="comma-separated pipelines, 'all' or 'default'")

    def fill(registry):
        defaults = [n for n, x in registry.items() if x.default]
        others = [n for n in registry if n not in defaults]
        p.description = DESCRIPTION.format(defaults=", ".join(defaults))
        pipelines.help = (f"comma-separated pipelines, 'all' or 'default' (default: "
                          f"{','.join(defaults)}; 'all' adds {', '.join(others)})")
    help_from_registry(p, fill)
    p.add_argument("--params", metavar="FILE",
                   help="TOML file with one table of parameters per pipeline (docs/estimators.md#params-file)")
    p.add_argument("--warmup", metavar="S", type=float, default=20.0,
                   help="seconds at the start left out of the statistics (default 20)")
    p.add_argument("--out", metavar="DIR", help="run folder to write (default out/run-<log stem>)")
    p.add_argument("--outputs", metavar="LIST",
                   help="estimate files to write, comma-separated: csv, mcap, parquet "
                        "(default csv,mcap)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing run folder (files tcpest did not write are kept)")
    p.add_argument("--kinematics", choices=["rigid", "elastic"],
                   help="inclinations to TCP: rigid chain (eq. 22) or elastic beams (default: "
                        "elastic when the boom file gives EI and mass_per_length, else rigid)")
    p.add_argument("--report", action="store_true",
                   help="also write report.html / report.md into the run folder")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but warnings and errors")


def default_log_path():
    """The bundled sample log: shipped inside the package (tcpest/data/pose1.csv)."""
    from importlib import resources
    return resources.files("tcpest.data").joinpath("pose1.csv")


def format_table(run) -> str:
    """The stdout summary: one line per pipeline (errors in m, run time in s) and the headline
    (the best causal and the best offline pipeline by TCP height rmse); without truth the mean
    and std of the estimated height over the same window as every other statistic."""
    from tcpest.evaluate.headline import best_pipelines, headline_text
    fmt = lambda v: f"{v:.4f}" if v is not None else "-"
    lines = []
    if run.alignment is not None:
        lines.append(alignment_line(run))
    if run.metrics is not None:
        lines.append(f"{'pipeline':12s} {'rmse_m':>9s} {'dyn_rmse_m':>11s} {'max_abs_m':>10s} {'runtime_s':>10s}")
        for name, res in run.results.items():
            y = run.metrics["pipelines"][name]["y_tcp"]
            lines.append(f"{name:12s} {fmt(y['rmse']):>9s} {fmt(y['dyn_rmse']):>11s} "
                         f"{fmt(y['max_abs']):>10s} {res.runtime_s:10.3f}")
        settle = run.metrics.get("evaluation", {}).get("dyn_settle_s")
        if any(run.metrics["pipelines"][n]["y_tcp"].get("dyn_rmse") is None for n in run.results):
            lines.append(f"(dyn_rmse '-': no stretch of the log after the warm-up is longer than "
                         f"the {settle:g} s start-up of the eq. (21) high-pass)")
        rmse = {n: run.metrics["pipelines"][n]["y_tcp"].get("rmse") for n in run.results}
        against = " against the reference" if run.alignment is not None else ""
        lines.append(headline_text(best_pipelines(rmse),
                                   window=f"after the {run.warmup:g} s warm-up{against}"))
    else:
        sig = run.signal or {}
        lines.append(f"{'pipeline':12s} {'mean_y_m':>9s} {'std_y_m':>9s} {'runtime_s':>10s}")
        for name, res in run.results.items():
            lines.append(f"{name:12s} {fmt(sig.get(f'{name}.y_tcp.signal_mean')):>9s} "
                         f"{fmt(sig.get(f'{name}.y_tcp.signal_std')):>9s} {res.runtime_s:10.3f}")
        lines.append(f"no truth and no reference, so no errors and no best pipeline: the table "
                     f"shows the mean and std of each pipeline's estimated TCP height after the "
                     f"{run.warmup:g} s warm-up")
    return "\n".join(lines)


def alignment_line(run) -> str:
    """One line on the reference and its clock alignment."""
    ref, al = run.reference, run.alignment
    q = al.quality
    how = (f"auto: peak r = {q['peak_corr']:.4f}"
           + (f", runner-up residual x{q['margin']:.3g}" if q.get("margin") else "")
           if al.method == "auto" else "given")
    drift = f", drift {al.drift_ppm:+.3g} ppm" if al.drift_ppm else ""
    n = (run.metrics or {}).get("evaluation", {}).get("n_samples")
    return (f"reference: {ref.source} ({ref.n} samples at {ref.rate_hz:.3g} Hz, {n} used); "
            f"time offset {al.offset_s:+.4f} s ({how}){drift}; errors at the reference's times")


def run(args) -> int:
    from pathlib import Path

    from tcpest.errors import InputError
    from tcpest.estimate.pipelines import parse_pipelines
    from tcpest.io.atomic import check_output
    from tcpest.io.reader import sniff_format
    from tcpest.io.reference import reference_path
    from tcpest.runfolder import files_written, parse_outputs
    from tcpest.workflows.run_log import run_log
    from tcpest_cli.options import read_options, reference_options, slew_option
    from tcpest_cli.progress import Progress

    log_path = Path(args.log) if args.log else Path(str(default_log_path()))
    if not log_path.exists():
        what = "log file" if args.log else "bundled sample log"
        raise InputError(f"{log_path}: {what} not found; pass an existing CSV or MCAP log"
                         + ("" if args.log else " (reinstall tcpest: the package ships it)"))
    sniff_format(log_path)  # a folder, an empty or a binary file: the same message as info/convert
    out = Path(args.out) if args.out is not None else Path("out") / f"run-{log_path.stem}"
    # before any work: never over an input, never replace a folder that is not a run folder
    outputs = parse_outputs(args.outputs)
    align = {**reference_options(args), **slew_option(args)}
    check_output(out, [log_path, args.boom, args.params, args.reference], force=args.force,
                 kind="dir", marker="run.json", flag="--out",
                 writes=files_written(outputs, args.report))
    pipelines = parse_pipelines(args.pipelines)
    reference = None if args.reference is None else reference_path(log_path, args.reference)
    steps = 1 + len(pipelines) + 1 + len(outputs) + (reference is not None)
    with Progress(steps, "run", quiet=args.quiet, unit="step") as bar:
        done = iter(range(steps))
        step = lambda what: bar.stage(what, next(done, steps))
        did = run_log(log_path, out, boom=args.boom, kinematics=args.kinematics,
                      pipelines=pipelines, params=args.params, warmup=args.warmup,
                      reference=reference, read=read_options(args), align=align,
                      skip_unavailable=args.pipelines in (None, "default", "all"),
                      outputs=outputs, force=args.force, report=args.report, progress=step,
                      report_progress=lambda n, total, what: bar.stage(f"report: {what}"))
    if not args.quiet:
        run_, log = did.run, did.run.log
        print(f"log:  {log_path} ({log.n_samples} samples, {log.duration:.1f} s at {log.fs:.4g} Hz,"
              f" {log.n_segments} segments)")
        print(f"kinematics: {run_.boom.kinematics}")
        print(format_table(run_))
        for note in run_.notes:
            print(f"note: {note}")
        print(f"wrote {out}/")
    if did.report_error is not None:
        raise did.report_error
    if did.report is not None and not args.quiet:
        print(f"wrote {did.report.get('html')}")
    return 0
