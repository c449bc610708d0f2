"""Sensor-check margins: the per-IMU check of every simulator scenario, correct and miswired.

Simulates the scenarios (the paper's poses with every control mode, hydraulic actuators, IMUs
off mid-segment, slow joint moves, steep/down/up poses, no pumping, other sample rates) plus the
bundled sample logs, applies each wiring mistake the check is for, runs the ingest checks
(``tcpest.io.checks.plausibility``) and prints: what each mistake gives (error / warning /
silent) and the measured gains of correct and wrong configurations against the thresholds of
``tcpest.io.sensor_check``. Writes its tables into docs/sensor-check.md.

    python benchmarks/sensor_check_margins.py [--duration 90] [--no-docs]
"""
from __future__ import annotations

import argparse
import math
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
CACHE = HERE / ".cache" / "sensor_check"
DOC = HERE.parent / "docs" / "sensor-check.md"
DEG = 180.0 / math.pi

# name: (pose deg, run_simulation keywords, sensor/boom tweaks)
SCENARIOS = {
    "pose1 damping": ((10, -10, -10, -10), {"control": "damping"}, {}),
    "pose1 none": ((10, -10, -10, -10), {"control": "none"}, {}),
    "pose1 damping+pd": ((10, -10, -10, -10), {"control": "damping+pd"}, {}),
    "pose1 fig15": ((10, -10, -10, -10), {"control": "fig15"}, {}),
    "pose1 hydraulic": ((10, -10, -10, -10), {"control": "damping", "actuators": "hydraulic"}, {}),
    "pose1 IMUs off-centre": ((10, -10, -10, -10), {"control": "damping"}, {"imu_positions": (0.15, 0.85, 0.1, 0.9)}),
    "pose1 50 Hz, 5 Hz low pass": ((10, -10, -10, -10), {"control": "damping"}, {"fs": 50.0, "accel_lowpass": 5.0}),
    "pose1 no pumping": ((10, -10, -10, -10), {"control": "damping"}, {"no_pumping": True}),
    "pose1 slow joint moves": ((10, -10, -10, -10), {"control": "damping"}, {"offset": (15, -10, 8, 12)}),
    "pose1 slow moves, no pumping": ((10, -10, -10, -10), {"control": "damping"}, {"offset": (15, -10, 8, 12), "no_pumping": True}),
    "pose2 damping": ((60, -60, -45, 45), {"control": "damping"}, {}),
    "pose2 none": ((60, -60, -45, 45), {"control": "none"}, {}),
    "pose2 damping+pd": ((60, -60, -45, 45), {"control": "damping+pd"}, {}),
    "pose2 IMUs off-centre": ((60, -60, -45, 45), {"control": "damping"}, {"imu_positions": (0.15, 0.85, 0.1, 0.9)}),
    "pose2 slow joint moves": ((60, -60, -45, 45), {"control": "damping"}, {"offset": (-12, 10, 10, -15)}),
    "steep 70,-20,-20,-20": ((70, -20, -20, -20), {"control": "damping"}, {}),
    "down 20,-40,-40,-30": ((20, -40, -40, -30), {"control": "damping"}, {}),
    "up 45,10,10,10": ((45, 10, 10, 10), {"control": "damping"}, {}),
}

MISTAKES = {  # name: (segment IMUs it applies to or None for all, rewiring, read-with units)
    "correct": (None, {}, None),
    "gyros in deg/s": (None, {"gyro": DEG}, None),
    "rad/s given as deg/s": (None, {}, "deg/s"),  # rad/s data, the user states deg/s
    "seg1 gyro sign": ([1], {"gyro": -1.0}, None),
    "seg1 xi/zeta swapped": ([1], {"swap": True}, None),
    "seg1 xi flipped": ([1], {"xi": True}, None),
    "seg1 zeta flipped": ([1], {"zeta": True}, None),
    "seg3 gyro sign": ([3], {"gyro": -1.0}, None),
    "seg3/seg4 gyros mixed up": ([3, 4], {"mix": True}, None),
}


def simulate(name: str, duration: float):
    """The scenario's log (cached as CSV)."""
    from tcpest.boom import load_boom
    from tcpest.io import read_log, write_log
    from tcpest.sim.mechanics import BoomModel
    from tcpest.sim.params import REALISTIC_SENSORS, sim_params_for_boom
    from tcpest.sim.simulate import run_simulation
    path = CACHE / f"{name.replace(' ', '_').replace(',', '_').replace('/', '_')}_{duration:g}.csv"
    if path.exists():
        return read_log(path, gyro_units="rad/s", accel_units="m/s^2", sensor_check="warn")
    pose, kw, tw = SCENARIOS[name]
    boom = load_boom(None)
    if "imu_positions" in tw:
        boom = replace(boom, imu_positions=tw["imu_positions"])
    params = sim_params_for_boom(boom)
    sens = replace(REALISTIC_SENSORS, fs=tw.get("fs", 100.0), accel_lowpass=tw.get("accel_lowpass"))
    params = replace(params, sensors=sens)
    if tw.get("no_pumping"):
        params = replace(params, disturbance=replace(params.disturbance, amplitude=0.0))
    q0 = None
    if "offset" in tw:
        q0 = BoomModel(boom, params).static_state(np.radians(np.add(pose, tw["offset"])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = run_simulation(boom, np.radians(pose), duration, seed=len(name), params=params,
                             q0=q0, actuators=kw.get("actuators", "compliant"),
                             control=kw["control"])
    CACHE.mkdir(parents=True, exist_ok=True)
    write_log(out.log, path, force=True)
    return read_log(path, gyro_units="rad/s", accel_units="m/s^2", sensor_check="warn")


def rewire(log, imus, how):
    from tcpest.log import LogMeta, SensorLog
    cols = {k: v.copy() for k, v in log.columns().items()}
    idx = range(1, log.n_segments + 1) if imus is None else imus
    if how.get("mix"):
        a, b = idx
        cols[f"imu{a}_omega"], cols[f"imu{b}_omega"] = cols[f"imu{b}_omega"], cols[f"imu{a}_omega"]
    else:
        for i in idx:
            fx, fz = cols[f"imu{i}_f_xi"], cols[f"imu{i}_f_zeta"]
            if how.get("swap"):
                fx, fz = fz, fx
            cols[f"imu{i}_f_xi"] = -fx if how.get("xi") else fx
            cols[f"imu{i}_f_zeta"] = -fz if how.get("zeta") else fz
            cols[f"imu{i}_omega"] = cols[f"imu{i}_omega"] * how.get("gyro", 1.0)
        if imus is None and "tcp_omega" in cols:
            cols["tcp_omega"] = cols["tcp_omega"] * how.get("gyro", 1.0)
    meta = LogMeta(source="log", format="csv", dt=log.dt, gaps=list(log.meta.gaps))
    return SensorLog.from_columns(cols, meta)


def outcome(log, units) -> tuple[str, list]:
    """("error" | "warning" | "silent", per-IMU checks) of the ingest checks of ``log``."""
    from tcpest.errors import InputError
    from tcpest.io.checks import convert_columns, plausibility
    if units == "deg/s":
        log.omega = log.omega * (math.pi / 180)
        if log.tcp_omega is not None:
            log.tcp_omega = log.tcp_omega * (math.pi / 180)
    try:
        warns = plausibility(log, None, units)
    except InputError:
        return "error", log.meta.sensor_check
    check = [w for w in warns if "gyro" in w or "IMU" in w and ("sign" in w or "gain" in w
                                                                   or "coheren" in w)]
    return ("warning" if check else "silent"), log.meta.sensor_check


def main(argv=None):
    from doctable import DocTable
    from tcpest.io import read_log
    from tcpest.io import sensor_check as sc
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=90.0)
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args(argv)
    logs = {n: simulate(n, args.duration) for n in SCENARIOS}
    for name in ("pose1", "pose2"):
        logs[f"sample_logs/{name}.csv"] = read_log(HERE.parent / "sample_logs" / f"{name}.csv",
                                                   sensor_check="warn")
    counts = {m: {"error": 0, "warning": 0, "silent": 0} for m in MISTAKES}
    gains = {}  # (mistake, band) -> list of |k|; seg1 sign values
    h1 = {}
    for lname, log in logs.items():
        for mname, (imus, how, units) in MISTAKES.items():
            res, checks = outcome(rewire(log, imus, how), units)
            counts[mname][res] += 1
            for c in checks:
                hit = imus is None or int(c["imu"][3:] if c["imu"] != "tcp" else 0) in imus
                if c["gain"] is not None and hit and c["band_name"]:
                    k = c["gain"] if c["band_name"] == "joint moves" else abs(c["gain"])
                    gains.setdefault((mname, c["band_name"]), []).append(k)
                if c["imu"] == "seg1" and c["vibration"].get("h_low") is not None and \
                        (imus is None or 1 in imus):
                    h1.setdefault(mname, []).append(c["vibration"]["h_low"])
    out = DocTable(__file__, doc=DOC)
    n = len(logs)
    out.print(f"{n} logs ({len(SCENARIOS)} simulated scenarios of {args.duration:g} s with "
              "realistic MEMS sensors, and the two bundled sample logs), each correct and with "
              "each wiring mistake; outcome of the ingest checks with the units not stated "
              "(except the row with --gyro-units deg/s):\n")
    out.print("| configuration | error (exit 2) | warning | silent |")
    out.print("|---|---:|---:|---:|")
    for m, c in counts.items():
        out.print(f"| {m} | {c['error']} | {c['warning']} | {c['silent']} |")
    out.print("\nMeasured gain k = omega / (d theta_a / dt) of the IMUs the mistake touches "
              "(all IMUs for 'correct'), by the band that decided (signed in the joint-move band; "
              "the vibration band judges the magnitude only, so a sign mistake of an outer "
              "segment looks like a correct IMU there):\n")
    out.print("| configuration | band | IMUs | k min | k max | thresholds |")
    out.print("|---|---|---:|---:|---:|---|")
    thr = {"vibration": f"ok below {sc.K_DEG_WARN:g}; deg/s from {sc.K_DEG_ERROR:g}; rad/s "
                        f"given as deg/s below 1/{1 / sc.K_RAD_ERROR:g}",
           "joint moves": f"ok {sc.K_MOVES_OK[0]:g} .. {sc.K_MOVES_OK[1]:g}; sign -{sc.K_MOVES_OK[1]:g}"
                          f" .. -{sc.K_MOVES_OK[0]:g}; units {sc.K_MOVES_UNITS[0]:g} .. "
                          f"{sc.K_MOVES_UNITS[1]:g}"}
    for (m, band), ks in sorted(gains.items(), key=lambda kv: (list(MISTAKES).index(kv[0][0]), kv[0][1])):
        out.print(f"| {m} | {band} | {len(ks)} | {min(ks):.3g} | {max(ks):.3g} | {thr[band]} |")
    out.print(f"\nSegment 1, vibration band: H = d theta_a/dt / omega below {sc.F_SIGN1:g} Hz "
              f"(error at or below {sc.SEG1_SIGN_ERROR:g}, warning below {sc.SEG1_LOW:g}):\n")
    out.print("| configuration | logs | H min | H max |")
    out.print("|---|---:|---:|---:|")
    for m, hs in h1.items():
        if m.startswith(("correct", "seg1")):
            out.print(f"| {m} | {len(hs)} | {min(hs):.2f} | {max(hs):.2f} |")
    out.publish(["--no-docs"] if args.no_docs else [])


if __name__ == "__main__":
    main()
