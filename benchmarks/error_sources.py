"""Where the sample logs' TCP-height errors come from, measured.

Usage: python benchmarks/error_sources.py [--no-docs]

Logs: sample_logs/pose1.csv and pose2.csv (simulated, 120 s of pumping, realistic sensors,
truth columns) with the shipped boom file (elastic kinematics), and the README walkthrough's
pumping log sample_logs/field/pump against its reference (clock aligned by correlation, errors
at the reference's samples), read with the nominal boom file and with the boom file `tcpest
calibrate` fits on still.mcap. Statistics after the default 20 s warm-up, as `tcpest run`
reports them: bias (mean error), rmse, dyn_rmse (the error through the high-pass of eq. 21).

Tables:
  docs/estimators.md  every pipeline with the defaults; the observer's mean error in windows
                      of the log from b_hat_0 = 0 (start = "robust", the previous default) and
                      from the fitted gyro bias (start = "fit");
  docs/calibration.md the field log with the nominal and the calibrated boom file, both starts;
  docs/kalman.md      the EKFs with the adaptive inflation of R on (adaptive_gain = 1, the
                      previous default) and off; their NIS with the inflation, with isotropic R
                      and with the variance along gravity (the default), its shares along and
                      across gravity, and at four trans_accel_std; their mean inclination
                      errors, the results table of the sample logs and their 3-sigma / NIS
                      consistency figures, and those of the matched-noise rigid log of the
                      tests.
"""
from __future__ import annotations

import sys
import tempfile
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

from tcpest.boom import load_boom  # noqa: E402
from tcpest.conventions import G  # noqa: E402
from tcpest.estimate.pipelines import get_pipeline  # noqa: E402
from tcpest.io import read_log  # noqa: E402
from tcpest.io.reference import read_reference  # noqa: E402
from tcpest.runner import run_pipelines  # noqa: E402
from tcpest.sim.rigid import rigid_boom_log, sine_motion  # noqa: E402
from tcpest.workflows.calibrate import calibrate  # noqa: E402

WARMUP = 20.0
PIPES = ("accel_lp", "observer", "cf", "cf3", "ekf_attitude", "ekf", "ekf_rts")
EKFS = ("ekf_attitude", "ekf", "ekf_rts")
#: the previous release's defaults, for comparison
OLD = {"observer": {"start": "robust"}, "cf": {"start": "robust"}, "cf3": {"start": "robust"},
       **{n: {"start": "first", "adaptive_gain": 1.0, "along_gravity_window": 0.0} for n in EKFS}}
ADAPTIVE = {n: {"adaptive_gain": 1.0, "along_gravity_window": 0.0} for n in EKFS}
WINDOWS = ((10, 20), (20, 30), (50, 60), (110, 120))
TRANS_ACCEL_STDS = (0.05, 0.07, 0.1, 0.15)
FIELD = REPO / "sample_logs" / "field"


def _ref_file(stem: str) -> Path:
    """The walkthrough's reference file (<stem>_ref.csv, or <stem>.ref.csv)."""
    return next(p for p in (FIELD / f"{stem}_ref.csv", FIELD / f"{stem}.ref.csv") if p.exists())


class Case:
    """One log read with one boom file; its truth or its reference."""

    def __init__(self, label: str, log_path: Path, boom_path=None, ref_path=None):
        self.label, self.boom = label, load_boom(boom_path)
        self.log = read_log(log_path, self.boom)
        self.ref = read_reference(ref_path, self.boom) if ref_path else None

    def run(self, params=None, names=PIPES):
        """(metrics per pipeline, error series per pipeline (t, err) at the truth's or the
        reference's samples, the RunResult)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = run_pipelines(self.log, self.boom, names, params, warmup=WARMUP,
                                reference=self.ref)
        stats = {p: run.metrics["pipelines"][p] for p in run.pipelines}
        series = {}
        for p, res in run.results.items():
            if self.ref is None:
                series[p] = (self.log.t, res.y_tcp - self.log.truth["true_y_tcp"])
            else:
                t = run.alignment.to_log_time(self.ref.t)
                ok = (t >= self.log.t[0]) & (t <= self.log.t[-1])
                series[p] = (t[ok], np.interp(t[ok], self.log.t, res.y_tcp) - self.ref.y_tcp[ok])
        return stats, series, run


def cm(v) -> str:
    return "-" if v is None else f"{100 * v:+.2f}"


def window_means(series, t0: float):
    t, e = series
    return [float(np.mean(e[(t - t0 >= a) & (t - t0 < b)])) for a, b in WINDOWS]


def estimators_tables(out: DocTable, cases) -> None:
    out.print("Every pipeline with the defaults, after the 20 s warm-up: bias (mean error) / "
              "rmse / dyn_rmse in cm (pose 1 and 2 against their truth, the field log against "
              "its reference).")
    out.print()
    out.print("| log | " + " | ".join(PIPES) + " |")
    out.print("|---|" + "---:|" * len(PIPES))
    for c in cases:
        stats = c.stats_new
        out.print(f"| {c.label} | " + " | ".join(
            f"{cm(stats[p]['y_tcp']['bias'])} / {100 * stats[p]['y_tcp']['rmse']:.2f} / "
            f"{100 * stats[p]['y_tcp']['dyn_rmse']:.2f}" for p in PIPES) + " |")
    out.print()
    out.print("The observer's mean error (cm) in windows of the log and its rmse after the "
              "warm-up, from b_hat_0 = 0 (start = \"robust\", the previous default) and from "
              "the fitted gyro bias (start = \"fit\", whose b_hat_0 is given), against "
              "accel_lp's:")
    out.print()
    out.print("| log | pipeline | " + " | ".join(f"{a}-{b} s" for a, b in WINDOWS)
              + " | rmse after 20 s | fitted gyro biases (mrad/s) |")
    out.print("|---|---|" + "---:|" * len(WINDOWS) + "---:|---|")
    for c in cases:
        t0 = c.log.t[0]
        for label, series, stats in (
                ("observer, robust", c.series_old["observer"], c.stats_old["observer"]),
                ("observer, fit", c.series_new["observer"], c.stats_new["observer"]),
                ("accel_lp", c.series_new["accel_lp"], c.stats_new["accel_lp"])):
            fit = ""
            if label == "observer, fit":
                b0 = c.run_new.results["observer"].channels
                fit = ", ".join(f"{1e3 * b0[f'bias{i + 1}'][0]:+.1f}"
                                for i in range(c.log.n_segments))
            out.print(f"| {c.label} | {label} | "
                      + " | ".join(cm(v) for v in window_means(series, t0))
                      + f" | {100 * stats['y_tcp']['rmse']:.2f} | {fit} |")


def calibration_table(out: DocTable, nominal, calibrated) -> None:
    out.print("The pumping log against its reference, after the 20 s warm-up, with the nominal "
              "and the calibrated boom file: bias / rmse in cm; the previous release's starts "
              "(observers from b_hat_0 = 0, EKFs with the adaptive inflation) and the current "
              "defaults.")
    out.print()
    out.print("| pipeline | nominal, previous | nominal | calibrated, previous | calibrated |")
    out.print("|---|---:|---:|---:|---:|")
    for p in PIPES:
        cells = []
        for c in (nominal, calibrated):
            for stats in (c.stats_old, c.stats_new):
                s = stats[p]["y_tcp"]
                cells.append(f"{cm(s['bias'])} / {100 * s['rmse']:.2f}")
        out.print(f"| {p} | " + " | ".join(cells) + " |")


def _nis_ratios(run) -> str:
    """NIS mean / rows of the three EKFs, "a / b / c"."""
    nis = [run.results[p].info["nis"] for p in EKFS]
    return " / ".join(f"{n['mean'] / n['expected_mean']:.2f}" for n in nis)


def _shares(run) -> tuple[float, float]:
    """ekf_attitude's NIS share per segment along gravity, and per row across it."""
    info = run.results["ekf_attitude"].info
    along = info["nis_along_gravity"]
    n_seg = along["expected_mean"]
    return along["mean"] / n_seg, (info["nis"]["mean"] - along["mean"]) / n_seg


def _same_estimates(a, b) -> bool:
    return all(np.array_equal(a.results[p].y_tcp, b.results[p].y_tcp)
               and np.array_equal(a.results[p].theta, b.results[p].theta) for p in EKFS)


def kalman_tables(out: DocTable, cases) -> None:
    out.print("The EKFs with the adaptive inflation of R on (adaptive_gain = 1, the previous "
              "default) and off (the default), after the 20 s warm-up: bias / rmse / dyn_rmse "
              "in cm; accel_lp's bias for comparison.")
    out.print()
    out.print("| log | accel_lp bias | " + " | ".join(f"{p}, on | {p}, off" for p in EKFS) + " |")
    out.print("|---|---:|" + "---:|" * 2 * len(EKFS))
    for c in cases:
        cells = []
        for p in EKFS:
            for stats in (c.stats_adaptive, c.stats_new):
                s = stats[p]["y_tcp"]
                cells.append(f"{cm(s['bias'])} / {100 * s['rmse']:.2f} / {100 * s['dyn_rmse']:.2f}")
        out.print(f"| {c.label} | {cm(c.stats_new['accel_lp']['y_tcp']['bias'])} | "
                  + " | ".join(cells) + " |")
    out.print()
    out.print("NIS mean divided by the row count of ekf_attitude / ekf / ekf_rts (whole log): "
              "with the inflation on (the release before, isotropic R); "
              "with isotropic R (inflation off, along_gravity_window = 0); and with the variance "
              "along gravity from its running mean square (the default). ekf_attitude's NIS share "
              "per segment along gravity (isotropic / default; its expectation is 1) and per row "
              "across gravity (both; expectation 1); the rms of |f| - g per segment (m/s^2, "
              "after the warm-up). The last column says whether theta and y_T of all three are "
              "bit for bit the same with isotropic R and the default.")
    out.print()
    out.print("| log | inflation on | isotropic R | default | along gravity | across gravity "
              "| rms of \\|f\\| - g | same estimates |")
    out.print("|---|---:|---:|---:|---:|---:|---|---|")
    for c in cases:
        _, _, iso = c.run({n: {"along_gravity_window": 0.0} for n in EKFS}, EKFS)
        (g_iso, _), (g_new, across) = _shares(iso), _shares(c.run_new)
        late = c.log.t - c.log.t[0] >= WARMUP
        dev = np.hypot(c.log.f_xi[late], c.log.f_zeta[late]) - G
        rms = ", ".join(f"{v:.3f}" for v in np.sqrt(np.nanmean(dev ** 2, axis=0)))
        out.print(f"| {c.label} | {_nis_ratios(c.run_adaptive)} | {_nis_ratios(iso)} | "
                  f"{_nis_ratios(c.run_new)} | {g_iso:.2f} / {g_new:.2f} | {across:.2f} | {rms} | "
                  f"{'yes' if _same_estimates(iso, c.run_new) else 'no'} |")
    out.print()
    out.print("NIS mean divided by the row count of ekf_attitude / ekf / ekf_rts with the default "
              "R at other trans_accel_std (m/s^2; 0.1 is the default), and ekf_attitude's / "
              "ekf's dyn_rmse in cm:")
    out.print()
    out.print("| log | " + " | ".join(f"{ts}" for ts in TRANS_ACCEL_STDS) + " |")
    out.print("|---|" + "---:|" * len(TRANS_ACCEL_STDS))
    for c in cases:
        cells = []
        for ts in TRANS_ACCEL_STDS:
            stats, _, run = c.run({n: {"trans_accel_std": ts} for n in EKFS}, EKFS)
            dyn = [100 * stats[p]["y_tcp"]["dyn_rmse"] for p in ("ekf_attitude", "ekf")]
            cells.append(f"{_nis_ratios(run)}; {dyn[0]:.2f} / {dyn[1]:.2f}")
        out.print(f"| {c.label} | " + " | ".join(cells) + " |")
    out.print()
    out.print("Mean inclination error after the warm-up (mrad) of the logs with truth, per segment:")
    out.print()
    out.print("| log | accel_lp | ekf_attitude, on | ekf_attitude, off |")
    out.print("|---|---|---|---|")
    for c in cases:
        if c.ref is not None:
            continue
        late = c.log.t - c.log.t[0] >= WARMUP
        th = c.log.true_theta()[late]
        row = []
        for run, p in ((c.run_new, "accel_lp"), (c.run_adaptive, "ekf_attitude"),
                       (c.run_new, "ekf_attitude")):
            d = np.mean(run.results[p].theta[late] - th, axis=0)
            row.append(", ".join(f"{1e3 * v:+.2f}" for v in d))
        out.print(f"| {c.label} | " + " | ".join(row) + " |")


def results_tables(out: DocTable, cases) -> None:
    out.print("Sample logs with the defaults (`tcpest run LOG --pipelines all`, warm-up 20 s; m):")
    out.print()
    out.print("| log | pipeline | rmse | dyn_rmse | max_abs |")
    out.print("|---|---|---:|---:|---:|")
    for c in cases:
        if c.ref is not None:
            continue
        for group in (("observer", "cf", "cf3"), EKFS):
            s = [c.stats_new[p]["y_tcp"] for p in group]
            out.print(f"| {c.label} | {' / '.join(group)} | "
                      + " | ".join(" / ".join(f"{x[k]:.4f}" for x in s)
                                   for k in ("rmse", "dyn_rmse", "max_abs")) + " |")
    out.print()
    out.print("Consistency on the sample logs (after the warm-up): fraction of y_T and of the "
              "worst theta_i inside 3 sigma, NIS mean / rows, NIS inside its 95 % interval:")
    out.print()
    out.print("| log | pipeline | y_T inside 3 sigma | worst theta_i inside 3 sigma | "
              "NIS mean / rows | NIS inside 95 % |")
    out.print("|---|---|---:|---:|---:|---:|")
    for c in cases:
        if c.ref is not None:
            continue
        late = c.log.t - c.log.t[0] >= WARMUP
        th = c.log.true_theta()[late]
        for p in EKFS:
            r = c.run_new.results[p]
            inside = lambda e, s: float(np.mean(np.abs(e) <= 3 * s))
            y = inside((r.y_tcp - c.log.truth["true_y_tcp"])[late], r.channels["sigma_y_tcp"][late])
            worst = min(inside(r.theta[late, i] - th[:, i],
                               r.channels[f"sigma_theta{i + 1}"][late]) for i in range(th.shape[1]))
            nis = r.info["nis"]
            out.print(f"| {c.label} | {p} | {y:.3f} | {worst:.3f} | "
                      f"{nis['mean']:.1f} / {nis['expected_mean']:.0f} | "
                      f"{nis['fraction_inside_95']:.2f} |")


#: the filters' figures on the matched-noise rigid log of tests/estimate/test_ekf.py
#: (test_consistent_when_the_noise_model_is_right)
MATCHED = {"accel_noise_density": 0.002, "gyro_noise_density": 2e-4, "trans_accel_std": 0.0,
           "adaptive_gain": 0.0, "accel_bias_std": 0.0, "kin_model_std": 0.0}


def matched_log():
    """80 s of a rigid boom moving slowly about pose 1 with white sensor noise of the figures
    ``MATCHED`` gives the filters (0.02 m/s^2, 0.002 rad/s per sample), gyro and TCP biases."""
    boom = replace(load_boom(), kinematics="rigid")
    t = np.arange(0.0, 80.0, 0.01)
    th, thd, thdd = sine_motion(t, np.radians([10.0, -10.0, -10.0, -10.0]), np.full(4, 0.02),
                                np.array([0.005, 0.0075, 0.01, 0.0125]))
    log = rigid_boom_log(boom, t, th, thd, thdd, gyro_bias=np.array([0.004, -0.003, 0.005, 0.002]),
                         tcp_accel_bias=(0.01, 0.02), noise_f=0.02, noise_omega=0.002,
                         seed=7)
    return log, boom


def matched_table(out: DocTable) -> None:
    out.print("| log | pipeline | y_T inside 3 sigma | worst theta_i inside 3 sigma | "
              "NIS mean / rows | NIS inside 95 % | NIS along gravity / segments |")
    out.print("|---|---|---:|---:|---:|---:|---:|")
    log, boom = matched_log()
    late = log.t > 10.0
    th = log.true_theta()[late]
    for p in EKFS:
        r = get_pipeline(p)(log, boom, MATCHED)
        inside = lambda e, s: float(np.mean(np.abs(e) <= 3 * s))
        y = inside((r.y_tcp - log.truth["true_y_tcp"])[late], r.channels["sigma_y_tcp"][late])
        worst = min(inside(r.theta[late, i] - th[:, i], r.channels[f"sigma_theta{i + 1}"][late])
                    for i in range(th.shape[1]))
        nis, along = r.info["nis"], r.info["nis_along_gravity"]
        out.print(f"| rigid, matched noise | {p} | {y:.3f} | {worst:.3f} | {nis['mean']:.2f} / "
                  f"{nis['expected_mean']:.0f} | {nis['fraction_inside_95']:.2f} | "
                  f"{along['mean']:.2f} / {along['expected_mean']:.0f} |")


def main(argv=None) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        cal = Path(tmp) / "field-boom.toml"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            calibrate([FIELD / "still.mcap"], [_ref_file("still")], FIELD / "boom.toml", cal)
        cases = [Case("pose 1", REPO / "sample_logs" / "pose1.csv"),
                 Case("pose 2", REPO / "sample_logs" / "pose2.csv"),
                 Case("field, nominal", FIELD / "pump", FIELD / "boom.toml", _ref_file("pump")),
                 Case("field, calibrated", FIELD / "pump", cal, _ref_file("pump"))]
    for c in cases:
        c.stats_new, c.series_new, c.run_new = c.run()
        c.stats_old, c.series_old, _ = c.run(OLD)
        c.stats_adaptive, _, c.run_adaptive = c.run(ADAPTIVE, ("accel_lp",) + EKFS)
    docs = REPO / "docs"
    est = DocTable(__file__, doc=docs / "estimators.md")
    estimators_tables(est, cases)
    calib = DocTable(__file__, doc=docs / "calibration.md")
    calibration_table(calib, cases[2], cases[3])
    kal = DocTable(__file__, doc=docs / "kalman.md")
    kalman_tables(kal, cases)
    res = DocTable("error_sources.py results", doc=docs / "kalman.md")
    results_tables(res, cases)
    matched = DocTable("error_sources.py matched", doc=docs / "kalman.md")
    matched_table(matched)
    for t in (est, calib, kal, res, matched):
        t.publish(argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
