"""Estimator benchmark on the 1-hour, 100 Hz, 4 + 1 IMU log: vectorised stages vs per-sample loops.

Usage: python benchmarks/bench_estimators.py [--duration S] [--loop-seconds S] [--repeat K]

Times, after ingest, the stages accel (eq. 25), observer (eq. 27), kinematics (eq. 22), cf (eq.
32 + 33 filters) and cf3, each beside per-sample Python loops of the same equations: the
reference loops the tests compare against (imported from tests/estimate: eq. 27 as printed, the
rotation chain of eq. 22-24, eq. 32 as R(theta) f, the first-order difference equations), a
"naive" loop of the reduced formulas indexing the numpy arrays, and a "tight" loop over Python
floats (the fastest plain Python can do). The loops are timed on the first --loop-seconds of
the log and extrapolated linearly to the whole log (they are O(n); the table says so). A last
table times the latency floor of the recursive stages: one scipy recursion per channel and
nothing else. Also: the full pipelines (each including its own
accel/observer/kinematics stages) and the ingest time of the same log from each file format
(read_log), and the ratio of the five stages to each ingest time. Prints a markdown table.
Best of --repeat runs in process CPU time (the machine is shared; ratios measured in the same
process).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
sys.path.insert(0, str(HERE.parent / "tests" / "estimate"))

from test_complementary import hand_tustin_first_order, loop_first_order  # noqa: E402
from test_kinematics import _chain_one_sample, _matvec, _rot  # noqa: E402
from test_observer import loop_27  # noqa: E402
from timing import best_cpu  # noqa: E402

G = 9.81


# ---- the tests' reference loops, composed into the benchmark's stages ----------------------
def ref_observer(theta_a, omega, dt, kt=-5e-3, kb=1e-4):
    return np.array([loop_27(theta_a[:, i], omega[:, i], dt, kt, kb)[0]
                     for i in range(theta_a.shape[1])]).T


def ref_kinematics(theta, L, h0):
    return np.array([_chain_one_sample(list(row), L, h0)[1][-1] for row in theta])


def ref_eq32(fx, fz, theta_T):
    return np.array([_matvec(_rot(theta_T[k]), [fx[k], fz[k]])[1] - G for k in range(len(fx))])


def ref_cf(y_kin, fx, fz, theta_T, T, w_cf=0.5, w_a=0.2):
    a = ref_eq32(fx, fz, theta_T)
    return (loop_first_order(y_kin, hand_tustin_first_order("lp", w_cf, T), 1.0)
            + loop_first_order(loop_first_order(a, hand_tustin_first_order("int", w_a, T), 1 / w_a),
                               hand_tustin_first_order("int", w_cf, T), 1 / w_cf))


def ref_cf3(y_kin, fx, fz, theta_T, T, w=0.2):
    a = ref_eq32(fx, fz, theta_T)
    hp, it = hand_tustin_first_order("hp", w, T), hand_tustin_first_order("int", w, T)
    kin = y_kin - loop_first_order(loop_first_order(loop_first_order(y_kin, hp, 0), hp, 0), hp, 0)
    return kin + loop_first_order(loop_first_order(loop_first_order(a, hp, 0), it, 1 / w), it, 1 / w)


# ---- plain per-sample reference loops (the equations, no numpy) --------------------------
def loop_accel(fx, fz):
    return [[math.atan2(a, b) for a, b in zip(ra, rb)] for ra, rb in zip(fx, fz)]


def loop_observer(theta_a, omega, dt, kt=-5e-3, kb=1e-4):
    n, N = len(theta_a), len(theta_a[0])
    out = []
    for i in range(N):
        th, b = theta_a[0][i], 0.0
        col = []
        for k in range(n):
            col.append(th)
            innov = th - theta_a[k][i]
            th, b = th - dt * b + dt * omega[k][i] + kt * innov, b + kb * innov
        out.append(col)
    return out


def loop_kinematics(theta, L, h0):
    ys, xs = [], []
    for row in theta:
        y, x = h0, 0.0
        for th, li in zip(row, L):
            y += li * math.sin(th)
            x += li * math.cos(th)
        ys.append(y)
        xs.append(x)
    return xs, ys


def loop_cf(y_kin, fx, fz, theta_T, T, w_cf=0.5, w_a=0.2):
    g = 9.81
    c_k, c_1, c_2 = hand_tustin_first_order("lp", w_cf, T), hand_tustin_first_order("int", w_a, T), hand_tustin_first_order("int", w_cf, T)
    out = []
    a0 = fx[0] * math.sin(theta_T[0]) + fz[0] * math.cos(theta_T[0]) - g
    xk, yk = y_kin[0], y_kin[0]
    x1, y1 = a0, a0 / w_a
    x2, y2 = y1, y1 / w_cf
    for k in range(len(y_kin)):
        a = fx[k] * math.sin(theta_T[k]) + fz[k] * math.cos(theta_T[k]) - g
        yk_n = c_k[0] * y_kin[k] + c_k[1] * xk - c_k[2] * yk
        y1_n = c_1[0] * a + c_1[1] * x1 - c_1[2] * y1
        y2_n = c_2[0] * y1_n + c_2[1] * x2 - c_2[2] * y2
        xk, yk, x1, y1, x2, y2 = y_kin[k], yk_n, a, y1_n, y1_n, y2_n
        out.append(yk_n + y2_n)
    return out


def loop_cf3(y_kin, fx, fz, theta_T, T, w=0.2):
    g = 9.81
    hp, it = hand_tustin_first_order("hp", w, T), hand_tustin_first_order("int", w, T)

    def stage(c, dc):
        state = {}

        def f(x):
            if not state:
                state["x"], state["y"] = x, dc * x
            y = c[0] * x + c[1] * state["x"] - c[2] * state["y"]
            state["x"], state["y"] = x, y
            return y
        return f
    k1, k2, k3 = stage(hp, 0), stage(hp, 0), stage(hp, 0)
    a1, a2, a3 = stage(hp, 0), stage(it, 1 / w), stage(it, 1 / w)
    out = []
    for k in range(len(y_kin)):
        a = fx[k] * math.sin(theta_T[k]) + fz[k] * math.cos(theta_T[k]) - g
        out.append(y_kin[k] - k3(k2(k1(y_kin[k]))) + a3(a2(a1(a))))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="log length in s (default 1 h)")
    ap.add_argument("--loop-seconds", type=float, default=60.0, help="slice timed for the loops")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    from hour_log import make_hour_log

    from tcpest.boom import load_boom
    from tcpest.conventions import vertical_acceleration
    from tcpest.estimate.complementary import cf3_filters, cf_filters, combine
    from tcpest.estimate.inclination import accel_inclination
    from tcpest.estimate.kinematics import rigid_body_tcp
    from tcpest.estimate.observer import observe_segments
    from tcpest.estimate.params import ObserverParams
    from tcpest.estimate.pipelines import get_pipeline
    from tcpest.io import read_log

    paths = make_hour_log(duration=args.duration)
    boom = load_boom(None)
    ingest = {}
    log = None
    for fmt in ("ros2", "json", "csv"):
        ingest[fmt], lg = best_cpu(lambda: read_log(paths[fmt], boom), 1)
        log = lg if fmt == "csv" else log
    n, dt, fs = log.n_samples, log.dt, log.fs
    L, h0 = boom.segment_lengths, boom.base_height

    # ---- vectorised stages ----
    stages = {}
    stages["accel"], theta_a = best_cpu(lambda: accel_inclination(log.f_xi, log.f_zeta), args.repeat)
    stages["observer"], (theta_hat, _) = best_cpu(
        lambda: observe_segments(theta_a, log.omega, dt, ObserverParams()), args.repeat)
    stages["kinematics"], (x_kin, y_kin) = best_cpu(lambda: rigid_body_tcp(theta_hat, L, h0), args.repeat)
    theta_T = np.ascontiguousarray(theta_hat[:, -1])  # noqa: F841 (used in the stages below)
    cf_f, cf3_f = cf_filters(fs), cf3_filters(fs)
    stages["cf"], y_cf = best_cpu(lambda: combine(
        y_kin, vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, theta_T), cf_f), args.repeat)
    stages["cf3"], y_cf3 = best_cpu(lambda: combine(
        y_kin, vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, theta_T), cf3_f), args.repeat)

    # ---- per-sample loops on a slice, extrapolated ----
    # "reference": the tests' loops; "naive": the reduced formulas indexing the numpy arrays;
    # "tight": the same loops over Python lists of floats.
    m = min(n, int(round(args.loop_seconds * fs)))
    theta_T = np.ascontiguousarray(theta_hat[:, -1])
    arrays = {"fx": log.f_xi[:m], "fz": log.f_zeta[:m], "om": log.omega[:m],
              "tfx": log.tcp_f_xi[:m], "tfz": log.tcp_f_zeta[:m], "ta": theta_a[:m],
              "th": np.ascontiguousarray(theta_hat[:m]), "yk": y_kin[:m], "tT": theta_T[:m]}
    refs = {"accel": theta_a[:m], "observer": theta_hat[:m], "kinematics": y_kin[:m],
            "cf": y_cf[:m], "cf3": y_cf3[:m]}
    kinds = ("reference", "naive", "tight")
    loops, check = {k: {} for k in kinds}, {}
    for kind in kinds:
        A = {k: v.tolist() for k, v in arrays.items()} if kind == "tight" else arrays
        if kind == "reference":
            cases = {
                "accel": lambda: loop_accel(A["fx"], A["fz"]),
                "observer": lambda: ref_observer(A["ta"], A["om"], dt),
                "kinematics": lambda: ref_kinematics(A["th"], L, h0),
                "cf": lambda: ref_cf(A["yk"], A["tfx"], A["tfz"], A["tT"], dt),
                "cf3": lambda: ref_cf3(A["yk"], A["tfx"], A["tfz"], A["tT"], dt),
            }
        else:
            cases = {
                "accel": lambda: loop_accel(A["fx"], A["fz"]),
                "observer": lambda: np.array(loop_observer(A["ta"], A["om"], dt)).T,
                "kinematics": lambda: loop_kinematics(A["th"], L, h0)[1],
                "cf": lambda: loop_cf(A["yk"], A["tfx"], A["tfz"], A["tT"], dt),
                "cf3": lambda: loop_cf3(A["yk"], A["tfx"], A["tfz"], A["tT"], dt),
            }
        for k, fn in cases.items():
            loops[kind][k], out = best_cpu(fn, 2 if kind == "reference" else 3)
            check[k] = max(check.get(k, 0.0), float(np.max(np.abs(np.asarray(out) - refs[k]))))
    scale = n / m

    # ---- latency floor of the recursive stages: one scipy recursion per channel, nothing else ----
    from scipy import signal
    chans = np.ascontiguousarray(theta_a.T)
    first = ([1.0, 0.0], [1.0, -0.995])
    floor = {
        "lfilter, 1st order, one per segment (observer needs 2)": best_cpu(
            lambda: [signal.lfilter(*first, c) for c in chans], args.repeat)[0],
        "sosfilt, one call per segment": best_cpu(
            lambda: [signal.sosfilt(np.array([[1.0, 0, 0, 1.0, -0.995, 0]] * 2), c) for c in chans],
            args.repeat)[0],
    }

    # ---- whole pipelines: batch vs the per-sample streaming implementation (numpy per sample) ----
    from tcpest.estimate.stream import make_height_estimator
    pipes, streams = {}, {}
    for name in ("accel", "accel_lp", "observer", "cf", "cf3"):
        pipes[name], _ = best_cpu(lambda: get_pipeline(name)(log, boom), args.repeat)
        est = make_height_estimator(name, boom, fs)
        rows = [(log.f_xi[k], log.f_zeta[k], log.omega[k], log.tcp_f_xi[k], log.tcp_f_zeta[k])
                for k in range(m)]
        streams[name], _ = best_cpu(lambda: [est.update(*r) for r in rows], 1)

    total = sum(stages.values())
    print(f"Log: {n} samples ({n * dt / 3600:.3g} h at {fs:g} Hz), {log.n_segments} segment IMUs + "
          f"TCP IMU. Loops timed on the first {m} samples and extrapolated x{scale:.0f}.\n")
    print("| stage | vectorised (s) | tests' reference loop (s) | speed-up | naive loop (s) | speed-up | "
          "tight loop (s) | speed-up | max diff loops vs vectorised |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for k in stages:
        cells = []
        for kind in kinds:
            t_loop = loops[kind][k] * scale
            cells.append(f"{t_loop:.2f} | {t_loop / stages[k]:.0f}x")
        print(f"| {k} | {stages[k]:.4f} | {' | '.join(cells)} | {check[k]:.1e} |")
    cells = []
    for kind in kinds:
        t_loop = sum(loops[kind].values()) * scale
        cells.append(f"{t_loop:.2f} | {t_loop / total:.0f}x")
    print(f"| **all five** | **{total:.4f}** | {' | '.join(cells)} | |")
    print()
    print("| latency floor on the hour (4 segment channels) | s | x the observer's reference loop |")
    print("|---|---:|---:|")
    for k, v in floor.items():
        print(f"| {k} | {v:.4f} | {loops['reference']['observer'] * scale / v:.0f}x |")
    print()
    print("| ingest format | read_log (s) | five stages / ingest |")
    print("|---|---:|---:|")
    for fmt, v in ingest.items():
        print(f"| {fmt} | {v:.2f} | {100 * total / v:.1f} % |")
    print()
    print("| full pipeline (its own accel/observer/kinematics stages included) | batch (s) | "
          "per-sample stream.py (s, extrapolated) | speed-up |")
    print("|---|---:|---:|---:|")
    for k, v in pipes.items():
        st = streams[k] * scale
        print(f"| {k} | {v:.4f} | {st:.1f} | {st / v:.0f}x |")
    print(f"| **five pipelines** | **{sum(pipes.values()):.3f}** | "
          f"{sum(streams.values()) * scale:.1f} | {sum(streams.values()) * scale / sum(pipes.values()):.0f}x |")


if __name__ == "__main__":
    main()
