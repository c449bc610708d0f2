"""A 1-hour, 100 Hz log of 4 segment IMUs + 1 TCP IMU (1.8 M IMU messages) in three formats.

``make_hour_log(cache_dir) -> {"csv": path, "ros2": path, "json": path}``; files are generated
once and cached (delete the cache folder to regenerate). Signals: a rigid boom
(tcpest.sim.rigid) slewing through slow random-phase sinusoids of a few degrees per segment with
gyro bias and sensor noise; ground truth included in CSV and JSON MCAP.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
VERSION = "v1"
FS = 100.0  # Hz
DURATION = 3600.0  # s


def hour_sensor_log(duration: float = DURATION, fs: float = FS, seed: int = 7):
    """The synthetic SensorLog behind the benchmark files."""
    from tcpest.boom import load_boom
    from tcpest.sim.rigid import rigid_boom_log
    boom = load_boom(None)
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    t = np.arange(n) / fs
    base = np.array([0.6, 0.2, -0.1, -0.4])  # rad, a working pose
    theta = np.tile(base, (n, 1))
    thd = np.zeros((n, 4))
    thdd = np.zeros((n, 4))
    for i in range(4):
        for _ in range(3):
            a = rng.uniform(0.01, 0.06)  # rad
            w = 2 * np.pi * rng.uniform(0.005, 0.05)  # rad/s
            ph = rng.uniform(0, 2 * np.pi)
            theta[:, i] += a * np.sin(w * t + ph)
            thd[:, i] += a * w * np.cos(w * t + ph)
            thdd[:, i] -= a * w * w * np.sin(w * t + ph)
    log = rigid_boom_log(boom, t, theta, thd, thdd, gyro_bias=np.array([0.002, -0.001, 0.0015, 0.0]),
                         noise_f=0.05, noise_omega=0.002, seed=seed, tcp=True, tcp_omega=True)
    log.meta.source = f"benchmarks/hour_log.py {VERSION}"
    log.meta.dt = 1.0 / fs
    return log, boom


def make_hour_log(cache_dir="benchmarks/.cache", duration: float = DURATION) -> dict:
    """Paths of the cached hour log as canonical CSV, ROS 2 Imu MCAP and tcpest JSON MCAP."""
    from tcpest.io.csvlog import write_csv
    from tcpest.io.mcap_json import write_json_log
    from tcpest.io.mcap_ros2 import write_ros2_imu
    cache = Path(cache_dir)
    if not cache.is_absolute():
        cache = REPO / cache
    tag = f"hour_{VERSION}" if duration == DURATION else f"log{duration:g}s_{VERSION}"
    paths = {"csv": cache / f"{tag}.csv", "ros2": cache / f"{tag}_ros2.mcap",
             "json": cache / f"{tag}_json.mcap"}
    if all(p.exists() for p in paths.values()):
        return {k: str(v) for k, v in paths.items()}
    cache.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log, boom = hour_sensor_log(duration)
    writers = {"csv": lambda p: write_csv(log, p, force=True),
               "ros2": lambda p: write_ros2_imu(p, log, boom, force=True, compression="none"),
               "json": lambda p: write_json_log(log, p, force=True)}
    for k, p in paths.items():
        if not p.exists():
            writers[k](p)
            print(f"hour_log: wrote {p} ({p.stat().st_size / 1e6:.0f} MB, "
                  f"{time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return {k: str(v) for k, v in paths.items()}


if __name__ == "__main__":
    print(make_hour_log())
