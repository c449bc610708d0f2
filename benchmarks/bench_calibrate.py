"""Calibration benchmark: what ``tcpest calibrate`` costs on a 1-hour log, and what it recovers on
the field-like sample (sample_logs/field/).

1. Cost: an exact rigid-boom tour of 1 h at 100 Hz (200 still poses of 12 s joined by 6 s
   minimum-jerk moves, IMUs mounted with known offsets, MEMS noise), written as canonical CSV
   with a 20 Hz reference; timed: the whole ``calibrate()`` workflow (read, still stretches,
   reference means, fit, boom file written) and its steps, in process CPU time (robust on a
   shared machine). Best of ``--repeat`` runs.
2. Accuracy on the field-like sample: the fitted offsets and base height against the true values
   of sample_logs/make_field_samples.sh, and the pipelines' errors against the pumping log's
   reference (at the reference's samples, on the clock offset the generator used) with the
   nominal and with the calibrated boom file: bias (mean error), RMSE, and the RMSE left after
   removing the bias (dynamic part).
3. The same machine pumping for ``--pump-duration`` s (simulated here with the generator's
   machine, 600 s by default; not committed): the observer against the simulated truth after
   its gyro-bias estimate has converged (from 300 s on), nominal and calibrated.

    python benchmarks/bench_calibrate.py [--repeat 3] [--duration 3600] [--pump-duration 600]
                                         [--no-docs]

Writes its tables into docs/benchmarks.md (block bench_calibrate.py).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

from tcpest.boom import load_boom  # noqa: E402
from tcpest.estimate.calibration import (PoseData, distinct_poses, fit_calibration,  # noqa: E402
                                         parse_fit, reference_means, still_stretches)
from tcpest.io import read_log, write_log  # noqa: E402
from tcpest.io.reference import read_reference, write_reference  # noqa: E402
from tcpest.runner import run_pipelines  # noqa: E402
from tcpest.sim.rigid import rigid_boom_log  # noqa: E402
from tcpest.workflows.calibrate import calibrate  # noqa: E402

#: the true machine of sample_logs/make_field_samples.sh
FIELD_OFFSETS, FIELD_BASE, FIELD_CLOCK = (0.35, -0.25, 0.30, -0.20), 4.06, {"still": -12.5,
                                                                            "pump": -8.25}


def hour_tour(boom, duration: float, hold=12.0, move=6.0, fs=100.0, seed=0):
    """(log, offsets in deg) of an exact rigid-boom tour lasting ``duration`` s."""
    rng = np.random.default_rng(seed)
    k = int(duration // (hold + move)) + 1
    theta_p = np.column_stack([rng.uniform(a, b, k) for a, b in
                               ((15, 65), (-10, 40), (-40, 10), (-60, -5))])
    theta_p = np.radians(theta_p)
    t = np.arange(int(round(duration * fs))) / fs
    seg = np.minimum((t // (hold + move)).astype(int), k - 2)
    u = np.clip((t - seg * (hold + move) - hold) / move, 0.0, 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u * u)
    ds = 30 * u * u * (1 - u) ** 2 / move
    dds = (60 * u - 180 * u * u + 120 * u ** 3) / move ** 2
    d = theta_p[seg + 1] - theta_p[seg]
    th = theta_p[seg] + s[:, None] * d
    log = rigid_boom_log(boom, t, th, ds[:, None] * d, dds[:, None] * d, noise_f=0.02,
                         noise_omega=0.002, gyro_bias=np.array([0.004, -0.003, 0.002, 0.001]),
                         seed=seed)
    off = np.radians([0.3, -0.2, 0.25, -0.15])
    c, sn = np.cos(off), np.sin(off)
    log.f_xi, log.f_zeta = c * log.f_xi + sn * log.f_zeta, -sn * log.f_xi + c * log.f_zeta
    return log


def cost(duration: float, repeat: int, out: DocTable) -> None:
    boom = load_boom(None)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        log = hour_tour(boom, duration)
        write_log(log, tmp / "tour.csv")
        tr = log.t[::5]
        write_reference(tmp / "ref.csv", tr, log.truth["true_y_tcp"][::5],
                        log.truth["true_x_tcp"][::5])
        boom_file = tmp / "boom.toml"
        boom_file.write_text((ROOT / "tcpest" / "data" / "default_boom.toml").read_text()
                             .replace("[boom]\n", "[boom]\nkinematics = \"rigid\"\n", 1))
        steps = {k: [] for k in ("read log", "still stretches", "reference means", "fit",
                                 "calibrate() total")}
        for _ in range(repeat):
            t0 = time.process_time()
            lg = read_log(tmp / "tour.csv")
            t1 = time.process_time()
            found, _ = still_stretches(lg)
            t2 = time.process_time()
            ref = read_reference(tmp / "ref.csv")
            y, x, _ = reference_means(ref.t, ref.y_tcp, ref.x_tcp, found)
            t3 = time.process_time()
            data = PoseData.from_stretches(found, y, x)
            b = load_boom(boom_file)
            fit = fit_calibration(data, b, parse_fit(None, 4, True, True),
                                  n_distinct=distinct_poses(np.array([s.theta_a for s in found])))
            t4 = time.process_time()
            run = calibrate([tmp / "tour.csv"], [tmp / "ref.csv"], boom_file, tmp / "cal.toml",
                            time_offset="0", force=True)
            t5 = time.process_time()
            for k, v in zip(steps, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
                steps[k].append(v)
        err = np.max(np.abs(np.array([fit.values[f"offset{i}"] for i in range(1, 5)])
                            - [0.3, -0.2, 0.25, -0.15]))
        out.print(f"Calibration cost on a {duration / 3600:g} h log at 100 Hz "
                  f"({log.n_samples} samples, {len(found)} still poses, "
                  f"{fit.n_equations} equations, {len(fit.names)} parameters; canonical CSV, "
                  f"best of {repeat}):")
        out.print()
        out.print("| step | CPU time / s |")
        out.print("|---|---:|")
        for k, v in steps.items():
            out.print(f"| {k} | {min(v):.2f} |")
        out.print()
        out.print(f"Largest offset error of that fit: {err:.4f} deg; base height error "
                  f"{1e3 * abs(run.fit.values['base_height'] - boom.base_height):.2f} mm.")
        out.print()


PIPES = ("accel_lp", "observer", "cf3")


def _errors(log, boom, t, y, since: float) -> dict:
    """{pipeline: (bias, RMSE, bias-free RMSE)} in m against y at log times t >= since."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_pipelines(log, boom, PIPES, warmup=20.0)
    m = (t >= since) & (t <= log.t[-1])
    out = {}
    for p in PIPES:
        e = np.interp(t[m], log.t, res.results[p].y_tcp) - y[m]
        out[p] = (float(e.mean()), float(np.sqrt(np.mean(e * e))), float(e.std()))
    return out


def _error_rows(out: DocTable, label: str, errs: dict) -> None:
    for p, (b, r, s) in errs.items():
        out.print(f"| {label} | {p} | {100 * b:+.2f} | {100 * r:.2f} | {100 * s:.2f} |")


def machine_file(path: Path) -> Path:
    """The true machine of sample_logs/make_field_samples.sh (same edits of the default boom)."""
    text = (ROOT / "tcpest" / "data" / "default_boom.toml").read_text()
    text = text.replace("base_height = 4.0 ", f"base_height = {FIELD_BASE} ", 1)
    text = "\n".join("imu_positions = [0.5, 0.75, 0.5, 0.8]" if ln.startswith("imu_positions")
                     else ln for ln in text.splitlines())
    text += ("\n[sim.sensors]\nnoise_f = 0.02\nnoise_omega = 0.002\ngyro_bias = 0.005\n"
             "accel_bias = 0.002\ntcp_accel_bias = 0.002\nnoise_strain = 2e-6\n"
             f"mounting_offsets_deg = {list(FIELD_OFFSETS)}\ntcp_mounting_offset_deg = 0.15\n")
    path.write_text(text)
    return path


def field(out: DocTable) -> str:
    d = ROOT / "sample_logs" / "field"
    with tempfile.TemporaryDirectory() as tmp:
        cal_file = Path(tmp) / "calibrated.toml"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = calibrate([d / "still.mcap"], [d / "still.ref.csv"], d / "boom.toml", cal_file,
                            time_offset=str(FIELD_CLOCK["still"]))
        f = run.fit
        out.print(f"Field-like sample (sample_logs/field/, {len(run.poses)} still poses, "
                  f"kinematics {run.boom_in.kinematics}): fitted against true values")
        out.print()
        out.print("| parameter | true | fitted | std. error | error |")
        out.print("|---|---:|---:|---:|---:|")
        for i, v in enumerate(FIELD_OFFSETS, 1):
            n = f"offset{i}"
            out.print(f"| {n} / deg | {v:.3f} | {f.values[n]:.4f} | {f.se[n]:.4f} | "
                      f"{f.values[n] - v:+.4f} |")
        bh = f.values["base_height"]
        out.print(f"| base_height / m | {FIELD_BASE:.3f} | {bh:.4f} | {f.se['base_height']:.4f} "
                  f"| {bh - FIELD_BASE:+.4f} |")
        out.print()
        ref = read_reference(d / "pump.ref.csv")
        out.print("The pumping log (sample_logs/field/pump/, 120 s) against its reference, after "
                  "the 20 s warm-up:")
        out.print()
        out.print("| boom file | pipeline | bias / cm | RMSE / cm | RMSE without bias / cm |")
        out.print("|---|---|---:|---:|---:|")
        for label, bf in (("nominal", d / "boom.toml"), ("calibrated", cal_file)):
            boom = load_boom(bf)
            log = read_log(d / "pump", boom)
            _error_rows(out, label, _errors(log, boom, ref.t + FIELD_CLOCK["pump"], ref.y_tcp,
                                            20.0))
        out.print()
        return cal_file.read_text()


def long_pump(duration: float, calibrated_text: str, out: DocTable) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sim = tmp / "pump.csv"
        tcpest = str(Path(sys.executable).with_name("tcpest"))
        subprocess.run([tcpest, "simulate", "pose", "--pose", "40,-35,-20,-10", "--duration",
                        str(duration), "--control", "damping", "--seed", "23", "--boom",
                        str(machine_file(tmp / "machine.toml")), "--extra", "none", "--quiet",
                        "--out", str(sim)], check=True)
        (tmp / "cal.toml").write_text(calibrated_text)
        since = min(300.0, duration / 2)
        out.print(f"The same machine pumping for {duration:g} s (simulated, seed 23), against the "
                  f"simulated truth from {since:g} s on (the observer's gyro-bias estimate has a "
                  "48 s time constant):")
        out.print()
        out.print("| boom file | pipeline | bias / cm | RMSE / cm | RMSE without bias / cm |")
        out.print("|---|---|---:|---:|---:|")
        for label, bf in (("nominal", ROOT / "sample_logs" / "field" / "boom.toml"),
                          ("calibrated", tmp / "cal.toml")):
            boom = load_boom(bf)
            log = read_log(sim, boom)
            _error_rows(out, label, _errors(log, boom, log.t, log.truth["true_y_tcp"], since))
        out.print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--pump-duration", type=float, default=600.0)
    ap.add_argument("--no-docs", action="store_true")
    a = ap.parse_args(argv)
    out = DocTable(__file__)
    out.print(f"Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the "
              "start (shared with other work).")
    out.print()
    cost(a.duration, a.repeat, out)
    long_pump(a.pump_duration, field(out), out)
    if not a.no_docs:
        out.publish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
