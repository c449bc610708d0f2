"""A 1-hour, 100 Hz log of 4 segment IMUs + 1 TCP IMU (1.8 M IMU messages) in three formats.

``make_hour_log(cache_dir) -> {"csv": path, "ros2": path, "json": path}``; files are generated
once and cached (delete the cache folder to regenerate). Signals: a rigid boom
(tcpest.sim.rigid) slewing through slow random-phase sinusoids of a few degrees per segment with
gyro bias and sensor noise; ground truth included in CSV and JSON MCAP.
"""
from __future__ import annotations

import subprocess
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


FORMATS = ("csv", "ros2", "json")


def _path(cache: Path, duration: float, fmt: str) -> Path:
    tag = f"hour_{VERSION}" if duration == DURATION else f"log{duration:g}s_{VERSION}"
    return cache / (f"{tag}.csv" if fmt == "csv" else f"{tag}_{fmt}.mcap")


def make_hour_log(cache_dir="benchmarks/.cache", duration: float = DURATION,
                  formats=FORMATS) -> dict:
    """Paths of the cached hour log (or a log of ``duration`` s) in ``formats``: canonical CSV,
    ROS 2 Imu MCAP and tcpest JSON MCAP.

    Missing files are generated in a child process, so that the caller never holds the
    generated log: on Linux a child's peak RSS (``ru_maxrss``) starts from the RSS of the
    process it was forked from, and the benchmarks measure their runs as such children."""
    cache = Path(cache_dir)
    if not cache.is_absolute():
        cache = REPO / cache
    paths = {k: _path(cache, duration, k) for k in formats}
    missing = [k for k, p in paths.items() if not p.exists()]
    if missing:
        subprocess.run([sys.executable, __file__, str(cache), repr(duration), ",".join(missing)],
                       check=True)
    return {k: str(v) for k, v in paths.items()}


def _generate(cache: Path, duration: float, formats: list[str]) -> None:
    """Write the log of ``duration`` s in ``formats`` into ``cache`` (make_hour_log's child)."""
    from tcpest.io.csvlog import write_csv
    from tcpest.io.mcap_json import write_json_log
    from tcpest.io.mcap_ros2 import write_ros2_imu
    cache.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log, boom = hour_sensor_log(duration)
    writers = {"csv": lambda p: write_csv(log, p, force=True),
               "ros2": lambda p: write_ros2_imu(p, log, boom, force=True, compression="none"),
               "json": lambda p: write_json_log(log, p, force=True)}
    for k in formats:
        p = _path(cache, duration, k)
        writers[k](p)
        print(f"hour_log: wrote {p} ({p.stat().st_size / 1e6:.0f} MB, "
              f"{time.perf_counter() - t0:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) == 4:  # make_hour_log's child: CACHE DURATION FORMATS
        _generate(Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3].split(","))
    else:
        print(make_hour_log())
