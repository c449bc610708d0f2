"""Clock alignment of a reference instrument and errors at its sample times: cost and accuracy.

Usage: python benchmarks/bench_align.py [--duration S] [--seeds K] [--repeat K] [--no-docs]

1. **Which height to correlate**: on a 300 s rigid-boom recording with slow joint moves and
   pumping (tcpest.sim.field), a 20 Hz reference made from the truth on a
   clock 4 s off (3 mm noise, jittered stamps) is aligned against the heights of the causal
   pipelines (accel_lp, observer, cf3), the offline RTS smoother (ekf_rts) and
   tcpest.evaluate.align.zero_phase_height; offset error (ms) over --seeds recordings and the
   CPU time of each height on that log.
2. **Reference rate**: offset error against zero_phase_height at 1, 5, 20 and 50 Hz.
3. **dyn_* at the reference's times**: the dynamic error (eq. 21) against a noise-free
   reference made from the truth at each rate, computed three ways, relative to the dyn_rmse
   against the truth columns at the log's own times (the answer): the rule of
   tcpest.evaluate.reference (errors at the reference times interpolated onto the log's grid,
   high-passed there), the reference treated as uniform at its median rate, and the estimate
   high-passed on its grid minus the high-passed, linearly interpolated reference.
4. **Cost on the hour log** of benchmarks/hour_log.py (1 h at 100 Hz, 4 + 1 IMUs) with a 20 Hz
   reference made from its truth on a clock 7.3 s off, without and with a 20 ppm drift:
   the lag-free height run aligns against (tcpest.evaluate.reference.alignment_height),
   align_reference (coarse FFT correlation, refinement, drift windows) and
   the five default pipelines' statistics at the reference's times, with the offset and drift
   errors. CPU seconds, best of --repeat.

Writes its tables into docs/benchmarks.md (block bench_align.py) unless --no-docs.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402
from timing import best_cpu  # noqa: E402

from tcpest.sim.field import joint_move_log, make_reference  # noqa: E402
from tcpest.estimate.pipelines import DEFAULT_PIPELINES, get_pipeline  # noqa: E402
from tcpest.evaluate.align import (Alignment, align_reference, sample_at,  # noqa: E402
                                   zero_phase_height)
from tcpest.evaluate.metrics import (compute_metrics, dynamic_error, error_stats,  # noqa: E402
                                     finite_stretches, settle_time, stretch_dynamic_error)
from tcpest.evaluate.reference import (alignment_height, log_reference_window,  # noqa: E402
                                       reference_metrics)
from tcpest.io.reference import Reference  # noqa: E402

LAG_SOURCES = ("accel_lp", "observer", "cf3", "ekf_rts")
RATES = (1, 5, 20, 50)
DYN_PIPES = ("accel_lp", "observer", "cf", "cf3")
ZERO = Alignment(offset_s=0.0, method="given")


def lag_table(seeds: int):
    """{source: ([offset error s per seed], CPU s on one log)} for section 1."""
    errs, cpu = {k: [] for k in (*LAG_SOURCES, "zero_phase_height")}, {}
    for seed in range(seeds):
        log, boom = joint_move_log(300.0, seed=10 + seed)
        t, yr, _ = make_reference(log, rate=20, offset=4.0, noise=0.003, seed=seed)
        for name in errs:
            t0 = time.process_time()
            y = (zero_phase_height(log, boom) if name == "zero_phase_height"
                 else get_pipeline(name)(log, boom).y_tcp)
            cpu[name] = min(cpu.get(name, np.inf), time.process_time() - t0)
            errs[name].append(align_reference(log.t, y, t, yr).offset_s - 4.0)
    return errs, cpu


def rate_table(seeds: int):
    """{rate: [offset error s per seed]} for section 2."""
    out = {r: [] for r in RATES}
    for seed in range(seeds):
        log, boom = joint_move_log(300.0, seed=10 + seed)
        y = zero_phase_height(log, boom)
        for r in RATES:
            t, yr, _ = make_reference(log, rate=r, offset=4.0, noise=0.003, seed=seed)
            out[r].append(align_reference(log.t, y, t, yr).offset_s - 4.0)
    return out


def _uniform_dyn(t, err):
    """The reference taken as uniform at its median rate: eq. (21) on the error sequence."""
    dyn = np.full_like(err, np.nan)
    fs = 1.0 / np.median(np.diff(t))
    ok = np.isfinite(err) & (np.diff(t, prepend=t[0]) < 3.0 / fs)
    for lo, hi in finite_stretches(ok):
        keep = t[lo:hi] >= t[lo] + settle_time()
        dyn[lo:hi] = np.where(keep, dynamic_error(err[lo:hi], fs), np.nan)
    return dyn


def _separate_dyn(log, est, t, y):
    """The estimate high-passed on its grid minus the linearly interpolated reference
    high-passed on the same grid, both read at the reference times."""
    hp = lambda v: stretch_dynamic_error(v, log.t, log.pieces(), log.fs)
    return (sample_at(log.t, hp(np.asarray(est, float)), t)
            - sample_at(log.t, hp(sample_at(t, y, log.t)), t))


def dyn_table(seed: int = 2):
    """{rate: {method: worst |dyn_rmse / truth-based - 1| over DYN_PIPES}} for section 3."""
    log, boom = joint_move_log(300.0, seed=seed)
    res = {p: get_pipeline(p)(log, boom) for p in DYN_PIPES}
    truth = compute_metrics(log, res, 20.0)["pipelines"]
    out = {}
    for r in RATES:
        t, _, _ = make_reference(log, rate=r, offset=0.0, noise=0.0, jitter=0.3, seed=5)
        ref = Reference(t=t, y_tcp=sample_at(log.t, log.truth["true_y_tcp"], t), x_tcp=None,
                        source="truth.ref.csv")
        got = reference_metrics(log, res, ref, ZERO, 20.0)["pipelines"]
        used = log_reference_window(log, ref, ZERO, 20.0)["used"]
        worst = {"rule": 0.0, "uniform": 0.0, "separate": 0.0}
        for p in DYN_PIPES:
            b = truth[p]["y_tcp"]["dyn_rmse"]
            err = sample_at(log.t, res[p].y_tcp, t, 1.5 * log.dt) - ref.y_tcp
            cand = {"rule": got[p]["y_tcp"]["dyn_rmse"],
                    "uniform": error_stats(_uniform_dyn(t, err)[used])["rmse"],
                    "separate": error_stats(_separate_dyn(log, res[p].y_tcp, t,
                                                          ref.y_tcp)[used])["rmse"]}
            for k, v in cand.items():
                worst[k] = max(worst[k], abs(v / b - 1.0))
        out[r] = worst
    return out


def hour_table(duration: float, repeat: int):
    """Rows of section 4: (case, height s, align s, metrics s, offset err ms, drift), the
    lag-free height's name."""
    from hour_log import hour_sensor_log

    log, boom = hour_sensor_log(duration)
    t_zero, (y, height) = best_cpu(lambda: alignment_height(log, boom), repeat)
    res = {p: get_pipeline(p)(log, boom) for p in DEFAULT_PIPELINES}
    t_obs, _ = best_cpu(lambda: get_pipeline("observer")(log, boom), repeat)
    rows = []
    for drift in (0.0, 20.0):
        t, yr, xr = make_reference(log, rate=20, offset=7.3, drift_ppm=drift, noise=0.003,
                                   dropouts=[(600.0, 630.0)], nan_every=97, seed=3)
        t_al, al = best_cpu(lambda: align_reference(log.t, y, t, yr), repeat)
        ok = np.isfinite(yr)
        ref = Reference(t=t[ok], y_tcp=yr[ok], x_tcp=xr[ok], source="hour.ref.csv")
        t_m, _ = best_cpu(lambda: reference_metrics(log, res, ref, al, 20.0), repeat)
        # the offset error where it matters: the largest clock error over the reference's span
        pivot = 0.5 * (t[0] + t[-1])
        true_log_t = t + 7.3 + drift * 1e-6 * (t - pivot)
        clock_err = float(np.max(np.abs(al.to_log_time(t) - true_log_t)))
        q = al.quality
        rows.append((f"{drift:g} ppm", t_zero, t_al, t_m, clock_err, al.drift_ppm,
                     q.get("drift_ppm_estimate"), q.get("drift_ppm_std"),
                     sum(bool(w.get("used")) for w in q.get("windows", [])), int(ok.sum())))
    return rows, t_obs, log, height


def _ms(v):
    return f"{1e3 * v:+.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="hour-log length in s")
    ap.add_argument("--seeds", type=int, default=3, help="recordings per row of tables 1-2")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/ alone")
    args = ap.parse_args(argv)

    out = DocTable(__file__)
    load = os.getloadavg()[0]
    out.print(f"CPU seconds (best of {args.repeat} where timed); load average {load:.1f} on "
              f"{os.cpu_count()} cores when measured.")
    out.print()
    errs, cpu = lag_table(args.seeds)
    out.print(f"**Which height to correlate** (300 s with joint moves and pumping, 20 Hz "
              f"reference 4 s off, 3 mm noise; {args.seeds} recordings):")
    out.print()
    out.print("| height correlated | offset error per recording (ms) | worst (ms) | "
              "CPU s on the 300 s log |")
    out.print("|---|---|---:|---:|")
    for k, v in errs.items():
        out.print(f"| {k} | {', '.join(_ms(e) for e in v)} | {1e3 * max(map(abs, v)):.1f} | "
                  f"{cpu[k]:.3f} |")
    out.print()
    rates = rate_table(args.seeds)
    out.print("**Reference rate** (against zero_phase_height, same recordings):")
    out.print()
    out.print("| reference rate (Hz) | offset error per recording (ms) | worst (ms) |")
    out.print("|---:|---|---:|")
    for r, v in rates.items():
        out.print(f"| {r} | {', '.join(_ms(e) for e in v)} | {1e3 * max(map(abs, v)):.1f} |")
    out.print()
    dyn = dyn_table()
    out.print("**dyn_rmse at the reference's times** (worst relative difference from the "
              f"truth-based dyn_rmse over {', '.join(DYN_PIPES)}; noise-free reference, "
              "jittered stamps):")
    out.print()
    out.print("| reference rate (Hz) | rule used (errors interpolated onto the log's grid) | "
              "uniform at the median rate | estimate and reference high-passed separately |")
    out.print("|---:|---:|---:|---:|")
    for r, w in dyn.items():
        out.print(f"| {r} | {100 * w['rule']:.1f} % | {100 * w['uniform']:.1f} % | "
                  f"{100 * w['separate']:.1f} % |")
    out.print()
    rows, t_obs, log, height = hour_table(args.duration, args.repeat)
    out.print(f"**Cost on the hour log** ({log.n_samples} samples, {log.t[-1] / 3600:.3g} h at "
              f"{log.fs:g} Hz; 20 Hz reference 7.3 s off, 3 mm noise, a 30 s dropout; the "
              f"observer pipeline takes {t_obs:.2f} s on the same log):")
    out.print()
    out.print(f"| clock drift | lag-free height, {height} (s) | align_reference (s) | statistics of 5 "
              "pipelines at the reference times (s) | largest clock error (ms) | drift "
              "applied (ppm) | windows' drift estimate (ppm) | windows used | reference "
              "samples |")
    out.print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for case, tz, ta, tm, ce, dapp, dest, dstd, nw, nref in rows:
        est = "-" if dest is None else f"{dest:.2f} +- {dstd:.2f}"
        out.print(f"| {case} | {tz:.2f} | {ta:.2f} | {tm:.2f} | {1e3 * ce:.2f} | {dapp:.2f} | "
                  f"{est} | {nw} | {nref} |")
    if not args.no_docs:
        out.publish([])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
