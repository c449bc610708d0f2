"""``tcpest calibrate LOG... --reference REF... --boom BOOM --out OUT``: fit the IMU mounting
calibration and write a calibrated boom file."""
from __future__ import annotations

HELP = ("fit the IMU mounting offsets (roll and yaw of 3-axis IMUs) and base height from still "
        "poses against a reference")
DESCRIPTION = (
    "Find the still stretches of the logs (gyro rates and accelerometer variance at the noise "
    "measured on the log, for at least --min-still s), average each IMU's accelerometer "
    "inclination and the reference (put on the log's clock with --time-offset) over each, and "
    "fit by nonlinear least squares the mounting offset of every segment IMU and the base "
    "height (and base_x, the reference's x of joint 1, when the references have x_tcp; "
    "--fit adds tcp_offset, base_tilt, accel_bias). Logs with 3-axis IMUs also give each IMU's "
    "roll and yaw out of the boom plane, from gravity on the normal axis in the still poses and "
    "the gyros while slewing. Prints each parameter with its standard "
    "error, the residual RMS before and after and the residual of every pose, and "
    "writes --out: the boom file with the fitted [boom].base_height and a [calibration] table, "
    "which every command reading that boom file applies (docs/calibration.md). Refused "
    "(exit 2, nothing written): no still stretch, poses that cannot separate the parameters "
    "(says how many distinct poses are needed), a residual RMS after the fit above "
    "max(5 x the reference's noise on the still poses, 10 mm) (a wrong clock offset, a pose "
    "that moved, a wrong boom file), --out equal to an input. A given --time-offset is "
    "checked by the correlation as in run.")


def add_arguments(p):
    from tcpest_cli.options import add_log_options, add_slew_option
    p.add_argument("logs", metavar="LOG", nargs="+", help="logs with the boom held still in "
                                                          "several poses (CSV, MCAP, rosbag2)")
    p.add_argument("--reference", metavar="REF", nargs="+", required=True,
                   help="reference file (t, y_tcp[, x_tcp] on its own clock) per LOG, same order")
    p.add_argument("--out", metavar="FILE", required=True,
                   help="calibrated boom file to write (never the input boom file)")
    p.add_argument("--fit", metavar="LIST",
                   help="parameters: offsets, base_height (default both, base_x when the "
                        "references have x_tcp, roll and yaw when the logs have 3-axis IMUs), "
                        "tcp_offset, base_tilt, accel_bias, roll, yaw, or single names such as "
                        "offset2, yaw3")
    p.add_argument("--time-offset", metavar="auto|S", default="auto",
                   help="reference clock: t_log = t_ref + S seconds, auto (estimated), or one "
                        "value per reference (comma-separated); default auto")
    p.add_argument("--max-offset", metavar="S", type=float, default=30.0,
                   help="largest clock offset the automatic alignment searches (default 30 s)")
    p.add_argument("--min-still", metavar="S", type=float, default=3.0,
                   help="shortest still stretch used as a pose, in s (default 3)")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but the result file (no progress, no summary)")
    add_log_options(p, boom_help="boom file (TOML) to calibrate", boom_required=True)
    add_slew_option(p)


def format_result(run) -> str:
    """The stdout summary: alignments, parameters with standard errors, RMS, per-pose residuals."""
    import math

    import numpy as np
    f = run.fit
    lines = [f"poses: {len(run.poses)} still stretches, {run.n_distinct} distinct, "
             f"{f.n_equations} equations; kinematics {run.boom_in.kinematics}"]
    for a, s in zip(run.alignments, run.still):
        lines.append(f"log {s['log']}: {s['stretches']} still stretch(es); reference "
                     f"{a['reference']}: time offset {a['time_offset_s']:+.3f} s ({a['method']})")
    lines.append(f"{'parameter':18s} {'value':>11s} {'std. error':>11s}")
    for n in f.names:
        se = f.se[n]
        extra = f"  (input {run.base_height_in:g})" if n == "base_height" else ""
        lines.append(f"{n + ' / ' + f.units[n]:18s} {f.values[n]:11.5f} "
                     f"{se:11.5f}{extra}" if math.isfinite(se) else
                     f"{n + ' / ' + f.units[n]:18s} {f.values[n]:11.5f} {'-':>11s}{extra}")
    if f.tilt:
        lines.append("roll/yaw equations (still poses + slews; residual RMS deg): " + "; ".join(
            f"{'tcp' if k == 'tcp' else 'seg' + k} {i['poses']} + {i['slews']} "
            f"({_deg(i['pose_rms_deg'])} / {_deg(i['slew_rms_deg'])})" for k, i in f.tilt.items()))
    noise = (f"{run.reference_noise_m * 1e3:.1f} mm" if math.isfinite(run.reference_noise_m)
             else "unknown")
    lines.append(f"residual RMS: before {f.rms_before * 1e3:.1f} mm, after "
                 f"{f.rms_after * 1e3:.2f} mm (condition {f.condition:.3g}); reference noise "
                 f"on the still poses {noise}, refused above {run.residual_limit_m * 1e3:.1f} mm")
    lines.append(f"{'pose':>4s} {'t / s':>17s} {'y_ref / m':>10s} {'res. y / mm':>12s} "
                 f"{'res. x / mm':>12s}  log")
    for k, p in enumerate(run.poses):
        r = f.residuals[k]
        rx = f"{r[1] * 1e3:12.2f}" if np.isfinite(r[1]) else f"{'-':>12s}"
        lines.append(f"{k + 1:4d} {p.t_start:8.2f}-{p.t_end:8.2f} {p.y_ref:10.3f} "
                     f"{r[0] * 1e3:12.2f} {rx}  {p.log}")
    return "\n".join(lines)


def _deg(v) -> str:
    return "-" if v is None else f"{v:.4f}"


def run(args) -> int:
    import math

    from tcpest.errors import UsageError
    from tcpest.estimate.calibration import StillRules
    from tcpest.workflows.calibrate import calibrate
    from tcpest.evaluate.reference import check_max_offset
    from tcpest_cli.options import read_options, slew_option
    from tcpest_cli.progress import Progress

    if not (math.isfinite(args.min_still) and args.min_still > 0):
        raise UsageError(f"--min-still {args.min_still:g} is not usable: give a positive "
                         "duration in s, e.g. --min-still 3")
    check_max_offset(args.max_offset)
    steps = 3 * len(args.logs) + 2  # per log: reading, aligning, still poses; fit, write
    with Progress(steps, "calibrate", quiet=args.quiet, unit="step") as bar:
        done = iter(range(steps))
        res = calibrate(args.logs, args.reference, args.boom, args.out, fit=args.fit,
                        time_offset=args.time_offset, max_offset=args.max_offset,
                        rules=StillRules(min_duration_s=args.min_still), force=args.force,
                        read_options=read_options(args), **slew_option(args),
                        progress=lambda what: bar.stage(what, next(done, steps)))
    if not args.quiet:
        print(format_result(res))
        for note in res.notes:
            print(f"note: {note}")
    print(f"wrote {res.out}")
    return 0
