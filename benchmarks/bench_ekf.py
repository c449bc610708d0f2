"""EKF benchmark on the 1-hour, 100 Hz, 4 + 1 IMU log: ekf_attitude, ekf, ekf_rts.

Usage: python benchmarks/bench_ekf.py [--duration S] [--ref-seconds S] [--from-file]

Runs the three pipelines with the default fast implementation (tcpest.estimate.ekf_fast) on the
whole log (the SensorLog of benchmarks/hour_log.py built in memory, or read from its cached CSV
with --from-file), and the filterpy reference implementation on the first --ref-seconds only,
extrapolated linearly to the whole log (both are O(n); the table says so). On that slice it also
reports the largest difference fast vs filterpy. Times are the best of --repeat runs in process
CPU time (the machine is shared); peak resident memory of the process at the end. Prints a
markdown table.
"""
from __future__ import annotations

import argparse
import resource
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from timing import best_cpu  # noqa: E402

NAMES = ("ekf_attitude", "ekf", "ekf_rts")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="log length in s (default 1 h)")
    ap.add_argument("--ref-seconds", type=float, default=30.0,
                    help="length of the slice run through the filterpy reference (s)")
    ap.add_argument("--repeat", type=int, default=2, help="best of this many runs of the fast one")
    ap.add_argument("--from-file", action="store_true",
                    help="read the cached CSV of hour_log.make_hour_log instead of building in memory")
    args = ap.parse_args(argv)

    from hour_log import hour_sensor_log, make_hour_log

    from tcpest.estimate.pipelines import get_pipeline

    if args.from_file:
        from tcpest.boom import load_boom
        from tcpest.io import read_log
        log, boom = read_log(make_hour_log(duration=args.duration)["csv"]), load_boom()
    else:
        log, boom = hour_sensor_log(duration=args.duration)
    n = log.n_samples
    n_ref = min(n, int(round(args.ref_seconds * log.fs)))
    ref_log = log.slice(slice(0, n_ref))
    rows = []
    total_fast = total_ref = 0.0
    for name in NAMES:
        fn = get_pipeline(name)
        t_fast, res = best_cpu(lambda: fn(log, boom, {"implementation": "fast"}), args.repeat)
        t_ref_slice, ref = best_cpu(lambda: fn(ref_log, boom, {"implementation": "filterpy"}))
        fast_slice = fn(ref_log, boom, {"implementation": "fast"})
        t_ref = t_ref_slice * n / n_ref
        diff = max(float(np.max(np.abs(fast_slice.y_tcp - ref.y_tcp))),
                   float(np.max(np.abs(fast_slice.theta - ref.theta))))
        err = ""
        if log.has_truth:
            w = log.t > log.t[0] + 20.0
            err = f"{np.sqrt(np.mean((res.y_tcp[w] - log.truth['true_y_tcp'][w]) ** 2)) * 1000:.1f}"
        rows.append((name, t_fast, t_ref, t_ref / t_fast, diff, err, t_fast / n * 1e6))
        total_fast += t_fast
        total_ref += t_ref
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"EKF pipelines on {log.duration / 3600:.2f} h at {log.fs:.0f} Hz ({n} samples, "
          f"{log.n_segments} + 1 IMUs); filterpy reference timed on the first {n_ref / log.fs:.0f} s "
          f"and extrapolated x{n / n_ref:.0f}; best of {args.repeat} in process CPU time; "
          f"peak RSS {peak_mb:.0f} MB\n")
    print("| pipeline | fast (s) | per sample (us) | filterpy reference (s, extrapolated) | speed-up "
          "| max abs diff fast vs filterpy | y_T rms error (mm) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, tf, tr, sp, diff, err, us in rows:
        print(f"| {name} | {tf:.1f} | {us:.1f} | {tr:.0f} | {sp:.1f}x | {diff:.1e} | {err} |")
    print(f"| **all three** | **{total_fast:.1f}** | | **{total_ref:.0f}** | "
          f"{total_ref / total_fast:.1f}x | | |")
    print(f"\ntarget: all three under 30 s -> {'met' if total_fast < 30 else 'MISSED'} "
          f"({total_fast:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
