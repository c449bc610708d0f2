"""Cost of the slewing compensation on a one-hour log, against the default run it precedes.

The log: the benchmark boom (shipped default boom, elastic kinematics) for an hour at 100 Hz,
4 segment IMUs + TCP IMU with all three axes, the slow luffing of benchmarks/hour_log.py and a
slew every 120 s (ramps of 3 s to 0.05 .. 0.2 rad/s, holds of 15 .. 40 s: about 30 % of the
time slewing), gyro biases and sensor noise; made by the slewing rigid-boom oracle of the tests
(tests/slew_synth.py) and cached as uncompressed ROS 2 Imu MCAP like the hour log.

Prints the CPU seconds (best of 3) of reading that file, of ``compensate_slew`` (``--slew
auto``) and of the default run after it (the default pipelines, metrics, the run folder with
estimates.csv and estimates.mcap), and the compensation's share, and writes them into
docs/slewing.md (its block ``slew_cost.py``; ``--no-docs`` only prints). Usage:
``python benchmarks/slew_cost.py [--repeat 3] [--no-docs]``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from doctable import DocTable  # noqa: E402
from timing import best_cpu  # noqa: E402

FS, DURATION, VERSION = 100.0, 3600.0, "v2"


def slewing_hour_log(duration: float = DURATION, seed: int = 7):
    """The SensorLog described in the module docstring, and its boom."""
    from slew_synth import ramp_slews, slewing_rigid_log
    from tcpest.boom import load_boom
    boom = load_boom(None)
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * FS))) / FS
    # three slow sinusoids of random amplitude, frequency and phase per segment (rad, Hz, rad)
    amp, freq, phase = (rng.uniform(lo, hi, (3, 4)) for lo, hi in
                        ((0.01, 0.06), (0.005, 0.05), (0.0, 6.3)))
    base = np.array([0.6, 0.2, -0.1, -0.4])

    def theta(tt):
        arg = 2 * np.pi * freq[None] * np.asarray(tt, float)[:, None, None] + phase[None]
        return base + np.sum(amp[None] * np.sin(arg), axis=1)
    slews = [(t0, rng.choice([-1, 1]) * rng.uniform(0.05, 0.2), rng.uniform(15.0, 40.0), 3.0)
             for t0 in np.arange(30.0, duration - 60.0, 120.0)]
    bias = np.tile([1e-3, -1e-3, 0.002], (5, 1))  # rad/s on the gyro axes xi, zeta, n
    log = slewing_rigid_log(boom, t, theta, ramp_slews(slews), gyro_bias=bias, noise_f=0.05,
                            noise_omega=0.002, seed=seed)
    log.meta.source = f"benchmarks/slew_cost.py {VERSION}"
    return log, boom


def cached_log(cache: Path) -> Path:
    from tcpest.io.mcap_ros2 import write_ros2_imu
    path = cache / f"slew_hour_{VERSION}_ros2.mcap"
    if not path.exists():
        cache.mkdir(parents=True, exist_ok=True)
        log, boom = slewing_hour_log()
        write_ros2_imu(path, log, boom, force=True, compression="none", with_truth=True)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cache", default=str(HERE / ".cache"))
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/slewing.md")
    args = ap.parse_args(argv)
    from tcpest.boom import load_boom
    from tcpest.estimate.pipelines import DEFAULT_PIPELINES
    from tcpest.estimate.slew import compensate_slew
    from tcpest.io import read_log
    from tcpest.runfolder import write_run
    from tcpest.runner import run_pipelines
    path = cached_log(Path(args.cache))
    boom = load_boom(None)
    t_read, log = best_cpu(lambda: read_log(path, boom, sensor_check="warn"), args.repeat)
    t_comp, (clog, comp) = best_cpu(lambda: compensate_slew(log, boom, "auto"), args.repeat)
    with tempfile.TemporaryDirectory() as tmp:
        def default_run():
            run = run_pipelines(clog, boom, DEFAULT_PIPELINES, slew="off")
            write_run(run, Path(tmp) / "run", force=True)
            return run
        t_run, _ = best_cpu(default_run, args.repeat)
    i = comp.info
    total = t_read + t_run
    out = DocTable("slew_cost.py", doc=HERE.parent / "docs" / "slewing.md")
    out.print(f"`benchmarks/slew_cost.py`: {log.duration / 3600:.2f} h at {log.fs:g} Hz "
              f"({log.n_samples} samples; {len(i['intervals'])} slews, "
              f"{100 * i['fraction_slewing']:.0f} % of the time slewing; {i['iterations']} "
              f"iterations, {i['radius_model']} radius), CPU s, best of {args.repeat}, "
              f"{time.strftime('%Y-%m-%d')}")
    out.print()
    out.print("| stage | CPU s |")
    out.print("|---|---:|")
    out.print(f"| read (ROS 2 Imu MCAP, 3-axis) | {t_read:.2f} |")
    out.print(f"| default run after it (pipelines {', '.join(DEFAULT_PIPELINES)}, metrics, run "
              f"folder) | {t_run:.2f} |")
    out.print(f"| compensate_slew (`--slew auto`) | {t_comp:.2f} |")
    out.print()
    out.print(f"compensation / default run (read + run): {100 * t_comp / total:.1f} % "
              "(target < 10 %)")
    out.publish(["--no-docs"] if args.no_docs else [])
    return 0


if __name__ == "__main__":
    sys.exit(main())
