"""Small pumping-like logs and run folders for the report/compare/regress/batch tests.

A rigid boom (tests/synth.py) whose segments oscillate at the pumping frequency 0.3 Hz (plus a
1.1 Hz component), with sensor noise and a constant gyro bias; written as a real CSV log and
run through the real runner, so the tests exercise the whole chain.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from synth import rigid_boom_log
from tcpest.boom import load_boom

F_PUMP = 0.3  # Hz


def pumping_log(T=60.0, fs=50.0, truth=True, seed=0, gyro_bias=0.003, boom=None):
    """SensorLog of a rigid boom oscillating at 0.3 Hz and 1.1 Hz; noise and gyro bias, seeded."""
    boom = boom or load_boom(None)
    n_seg = boom.n_segments
    t = np.arange(0.0, T, 1.0 / fs)[:, None]
    theta0 = np.radians(np.linspace(10.0, -20.0, n_seg))
    a1 = np.radians(np.linspace(0.3, 0.8, n_seg))
    a2 = np.radians(np.linspace(0.05, 0.2, n_seg))
    w1, w2 = 2 * np.pi * F_PUMP, 2 * np.pi * 1.1
    th = theta0 + a1 * np.sin(w1 * t) + a2 * np.sin(w2 * t)
    thd = a1 * w1 * np.cos(w1 * t) + a2 * w2 * np.cos(w2 * t)
    thdd = -a1 * w1 ** 2 * np.sin(w1 * t) - a2 * w2 ** 2 * np.sin(w2 * t)
    log = rigid_boom_log(boom, t[:, 0], th, thd, thdd, gyro_bias=gyro_bias, noise_f=0.03,
                         noise_omega=0.002, seed=seed)
    if not truth:
        log.truth = {}
    return log


def write_pumping_log(path, **kw) -> Path:
    from tcpest.io import write_log
    write_log(pumping_log(**kw), path)
    return Path(path)


def make_run(log_path, out_dir, pipelines=("accel", "accel_lp", "observer", "cf", "cf3"),
             boom=None, warmup=20.0) -> Path:
    """Run the real pipelines on a log file into a run folder (as `tcpest run` does)."""
    from tcpest.io import read_log
    from tcpest.runfolder import write_run
    from tcpest.runner import run_pipelines
    boom = boom or load_boom(None)
    log = read_log(log_path, boom)
    run = run_pipelines(log, boom, list(pipelines), warmup=warmup)
    return write_run(run, out_dir)


def shifted_truth_copy(src, dst, dy: float):
    """A copy of the CSV log ``src`` (same file name in another folder) whose true TCP height is
    lower by ``dy`` m: every pipeline's height error grows by exactly +dy (bias), its dynamic
    error is unchanged. The regress tests' way to change the estimates' errors without touching
    any setting."""
    import pandas as pd
    df = pd.read_csv(src)
    df["true_y_tcp"] = df["true_y_tcp"] - dy
    dst.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(dst, index=False, float_format="%.17g")
    return dst
