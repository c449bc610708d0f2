"""How the estimators start: candidate start rules measured on the sample logs.

Usage: python benchmarks/start_rules.py [--no-docs]

The sample logs (sample_logs/pose1.csv, pose2.csv: 120 s, pumping from t = 0, realistic
sensors) with 0, 1, 37 or 250 leading rows dropped (a log cut in motion) and with every
accelerometer of the first row spiked by +3 m/s^2 on both axes. For each case and start rule:
the largest |y_T error| over the whole log and the RMSE after the default 20 s warm-up (m).

Rules of the linear filters (accel_lp low-pass; cf / cf3 paths on y_kin and a_y):
  first   the steady state of the first sample (the rule of the first release, and the
          causal streaming estimator's);
  median  the steady state of the median of the first 8 slowest time constants;
  trimmed the same with the 20 % trimmed mean;
  mirror  the filter run over the mirror image of those samples first (tcpest's "robust").
Rules of the observer (eq. 27) theta_hat_0 (b_hat_0 = 0 in all but "fit"):
  first   theta_a,0;
  median  the median of theta_a over the observer's fast time constant (2.08 s);
  carried the median of theta_a,k - T sum_{j<k} omega_j over that window (tcpest's "robust");
  mirror  the observer run over the mirror image of its first 8 slow time constants (theta_a
          mirrored, omega mirrored and negated);
  fit     b_hat_0 the gyro bias fitted over the first 30 s (eq. 26 integrated, least squares),
          theta_hat_0 "carried" with the corrected gyro (tcpest's "fit", the default).
cf and cf3 run on the observer's inclinations with the chosen observer start in every column,
so their columns compare the filter rules alone. A last table cuts pieces of 2 to 40 s out of
each sample log at 30 random points (a gap-free piece after a gap starts like this) and gives
the worst max |error| of the pipelines with start = "fit", "robust" and "first". Writes its
tables into docs/estimators.md (block start_rules.py).
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

from tcpest.boom import load_boom  # noqa: E402
from tcpest.conventions import vertical_acceleration  # noqa: E402
from tcpest.estimate.complementary import cf3_filters, cf_filters  # noqa: E402
from tcpest.estimate.filters import mirror_samples, run_cascade  # noqa: E402
from tcpest.estimate.inclination import accel_inclination, lowpass_path  # noqa: E402
from tcpest.estimate.kinematics import boom_tcp, tip_inclination  # noqa: E402
from tcpest.estimate.observer import (ObserverSystem, error_dynamics,  # noqa: E402
                                      fast_time_constant)
from tcpest.estimate.pipelines import get_pipeline  # noqa: E402
from tcpest.io import read_log  # noqa: E402

CASES = ("0", "1", "37", "250", "spike")
WARMUP = 20.0
OBSERVER_RULES = ("first", "median", "carried", "mirror", "fit")
PIECE_STARTS = ("fit", "robust", "first")


def case_log(log, case):
    lg = log.slice(slice(0 if case == "spike" else int(case), None))
    if case == "spike":
        for name in ("f_xi", "f_zeta", "tcp_f_xi", "tcp_f_zeta"):
            a = getattr(lg, name).copy()
            a[0] += 3.0
            setattr(lg, name, a)
    return lg


def trimmed_mean(x, frac=0.2):
    x = np.sort(x, axis=0)
    k = int(frac * x.shape[0])
    return x[k:x.shape[0] - k].mean(axis=0)


def run_filter(path, u, fs, rule, tau):
    """One filter path under a filter start rule (tau: the window's time constant)."""
    m = mirror_samples(tau, fs, u.shape[0])
    if rule == "first":
        return path.run(u)
    if rule == "mirror":
        return path.run(u, m)
    level = np.median(u[1:m + 1], axis=0) if rule == "median" else trimmed_mean(u[1:m + 1])
    y = run_cascade(path.sections, u, level)
    return u - y if path.complement else y


def observer_start(sys_, ta, om, rule):
    """(theta_hat_0, b_hat_0) of an observer start rule."""
    fs = sys_.fs
    if rule in ("first", "carried", "fit"):
        return sys_.start(ta, om, {"carried": "robust"}.get(rule, rule))
    if rule == "median":
        m = int(min(ta.size - 1, round(fast_time_constant(fs, sys_.k_theta, sys_.k_b) * fs)))
        return float(np.median(ta[:m + 1])), 0.0
    tau = float(np.max(-1.0 / error_dynamics(fs, sys_.k_theta, sys_.k_b)[1].real))
    m = mirror_samples(tau, fs, ta.size)  # mirrored past: theta_a(-t) = theta_a(t), omega negated
    ext_ta = np.concatenate([ta[m:0:-1], ta[:1]])
    ext_om = np.concatenate([-om[m - 1::-1], om[:1]]) if m else om[:1]
    return float(sys_.run(ext_ta, ext_om, float(np.median(ta[1:m + 1])) if m else None)[0][m]), 0.0


def observe(log, rule):
    systems = [ObserverSystem.build(log.fs, -5e-3, 1e-4) for _ in range(log.n_segments)]
    ta = accel_inclination(log.f_xi, log.f_zeta)
    cols = [s.run(ta[:, i], log.omega[:, i], *observer_start(s, ta[:, i], log.omega[:, i], rule))[0]
            for i, s in enumerate(systems)]
    return np.column_stack(cols)


def estimates(log, boom):
    """{(pipeline, rule): y_tcp} for one log."""
    out = {}
    for rule in OBSERVER_RULES:
        out[("observer", rule)] = boom_tcp(observe(log, rule), boom)[1]
    lp = lowpass_path(log.fs)
    for rule in ("first", "mirror"):
        fx = run_filter(lp, log.f_xi, log.fs, rule, lp.time_constant(log.fs))
        fz = run_filter(lp, log.f_zeta, log.fs, rule, lp.time_constant(log.fs))
        out[("accel_lp", rule)] = boom_tcp(accel_inclination(fx, fz), boom)[1]
    theta = observe(log, "fit")
    y_kin = boom_tcp(theta, boom)[1]
    a_y = vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, tip_inclination(theta, boom))
    for name, (kin, acc) in (("cf", cf_filters(log.fs)), ("cf3", cf3_filters(log.fs))):
        tau = max(kin.time_constant(log.fs), acc.time_constant(log.fs))
        for rule in ("first", "median", "trimmed", "mirror"):
            out[(name, rule)] = (run_filter(kin, y_kin, log.fs, rule, tau)
                                 + run_filter(acc, a_y, log.fs, rule, tau))
    return out


def main(argv=None) -> int:
    # rigid kinematics: the columns compare start rules, not kinematics models
    boom = dataclasses.replace(load_boom(None), kinematics="rigid")
    rows = {}
    for pose in (1, 2):
        log0 = read_log(REPO / "sample_logs" / f"pose{pose}.csv", boom)
        for case in CASES:
            log = case_log(log0, case)
            truth = log.truth["true_y_tcp"]
            late = log.t - log.t[0] >= WARMUP
            for key, y in estimates(log, boom).items():
                e = y - truth
                rows[(pose, case) + key] = (float(np.max(np.abs(e))),
                                            float(np.sqrt(np.mean(e[late] ** 2))))
    out = DocTable(__file__, doc=REPO / "docs" / "estimators.md")
    out.print("Sample logs pose 1/2 with 0, 1, 37 or 250 leading rows dropped or the first row's "
              "accelerometers spiked by +3 m/s^2: max |y_T error| over the whole log / RMSE after "
              "the 20 s warm-up, in m (bold: tcpest's rule).")
    rules = {"observer": OBSERVER_RULES, "accel_lp": ("first", "mirror"),
             "cf": ("first", "median", "trimmed", "mirror"),
             "cf3": ("first", "median", "trimmed", "mirror")}
    chosen = {"observer": "fit", "accel_lp": "mirror", "cf": "mirror", "cf3": "mirror"}
    for name, rs in rules.items():
        out.print()
        out.print(f"| {name} | " + " | ".join(f"**{r}**" if r == chosen[name] else r for r in rs)
                  + " |")
        out.print("|---|" + "---:|" * len(rs))
        for pose in (1, 2):
            for case in CASES:
                label = f"pose {pose}, " + ("first row spiked" if case == "spike"
                                            else f"{case} rows dropped")
                cells = []
                for r in rs:
                    mx, rmse = rows[(pose, case, name, r)]
                    cell = f"{mx:.3f} / {rmse:.3f}"
                    cells.append(f"**{cell}**" if r == chosen[name] else cell)
                out.print(f"| {label} | " + " | ".join(cells) + " |")
    out.print()
    out.print("Pieces of the sample logs cut at 30 random points each: worst max |y_T error| "
              "over the piece (m), start = \"fit\" / \"robust\" / \"first\".")
    out.print()
    lengths = (2, 5, 10, 20, 40)
    out.print("| pipeline | " + " | ".join(f"{L} s" for L in lengths) + " |")
    out.print("|---|" + "---:|" * len(lengths))
    worst = pieces(boom, lengths)
    for name in ("observer", "cf", "cf3"):
        out.print(f"| {name} | " + " | ".join(" / ".join(
            f"{worst[(name, L, s)]:.2f}" for s in PIECE_STARTS) for L in lengths) + " |")
    out.publish(argv)
    return 0


def pieces(boom, lengths, n_cuts=30, seed=1):
    """{(pipeline, length, start): worst max |error|} over random pieces of both sample logs."""
    rng = np.random.default_rng(seed)
    worst = {}
    for pose in (1, 2):
        log = read_log(REPO / "sample_logs" / f"pose{pose}.csv", boom)
        for L in lengths:
            n = int(round(L * log.fs))
            for a in rng.integers(0, log.n_samples - n, n_cuts):
                piece = log.slice(slice(int(a), int(a) + n))
                for name in ("observer", "cf", "cf3"):
                    for start in PIECE_STARTS:
                        y = get_pipeline(name)(piece, boom, {"start": start}).y_tcp
                        e = float(np.max(np.abs(y - piece.truth["true_y_tcp"])))
                        key = (name, L, start)
                        worst[key] = max(worst.get(key, 0.0), e)
    return worst


if __name__ == "__main__":
    raise SystemExit(main())
