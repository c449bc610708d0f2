"""Sensor-check margins: the per-IMU check of every simulator scenario, correct and miswired.

Simulates the scenarios (the paper's poses with every control mode, hydraulic actuators, IMUs
off mid-segment, slow joint moves, steep/down/up poses, no pumping, other sample rates) plus the
bundled sample logs, applies each wiring mistake the check is for, runs the ingest checks
(``tcpest.io.checks.plausibility``) and prints: what each mistake gives (error / warning /
silent) and the measured gains of correct and wrong configurations against the thresholds of
``tcpest.io.sensor_check``. Then the same for slewing logs (``tcpest.sim.slewing.slewing_pair``:
3-axis, their planar projection, and the same runs without slewing): the slew named, the
slewing warning of the planar logs and its false alarms on every log that does not slew. Writes
its tables into docs/sensor-check.md.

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

MISTAKES = {  # name: (IMUs it applies to (segment numbers, "tcp") or None for all, rewiring, units)
    "correct": (None, {}, None),
    "gyros in deg/s": (None, {"gyro": DEG}, None),
    "rad/s given as deg/s": (None, {}, "deg/s"),  # rad/s data, the user states deg/s
    "seg1 gyro sign": ([1], {"gyro": -1.0}, None),
    "seg1 xi/zeta swapped": ([1], {"swap": True}, None),
    "seg1 xi flipped": ([1], {"xi": True}, None),
    "seg1 zeta flipped": ([1], {"zeta": True}, None),
    "seg3 gyro sign": ([3], {"gyro": -1.0}, None),
    "seg4 gyro sign": ([4], {"gyro": -1.0}, None),
    "tcp gyro sign": (["tcp"], {"gyro": -1.0}, None),
    "seg3 xi flipped": ([3], {"xi": True}, None),
    "seg3 zeta flipped": ([3], {"zeta": True}, None),
    "seg3 xi/zeta swapped": ([3], {"swap": True}, None),
    "seg3 upside down": ([3], {"xi": True, "zeta": True}, None),
    "seg3/seg4 gyros mixed up": ([3, 4], {"mix": True}, None),
    "seg2/seg4 gyros mixed up": ([2, 4], {"mix": True}, None),
}
#: correct logs read with a boom file whose segment lengths are off by these factors
GEOMETRY_ERRORS = (0.7, 1.4)
#: slewing pairs (tcpest.sim.slewing.slewing_pair with its FIELD_SLEWS, 0.10, -0.15 and 0.20
#: rad/s, over SLEW_DURATION s, 3-axis IMUs; "slew_rate": the same slews at this rate, signs
#: kept): name: (pose deg, sensor/boom tweaks as SCENARIOS)
SLEWING = {
    "pose1": ((10, -10, -10, -10), {}),
    "pose2": ((60, -60, -45, 45), {}),
    "steep 70,-20,-20,-20": ((70, -20, -20, -20), {}),
    "down 20,-40,-30,-30": ((20, -40, -30, -30), {}),
    "up 45,10,10,10": ((45, 10, 10, 10), {}),
    "pose1 no pumping": ((10, -10, -10, -10), {"no_pumping": True}),
    "pose1 slow joint moves": ((10, -10, -10, -10), {"offset": (15, -10, 8, 12)}),
    "pose1, slews of 0.05 rad/s": ((10, -10, -10, -10), {"slew_rate": 0.05}),
    "pose2, slews of 0.05 rad/s": ((60, -60, -45, 45), {"slew_rate": 0.05}),
    "slow joint moves, slews of 0.05 rad/s": ((10, -10, -10, -10), {"offset": (15, -10, 8, 12),
                                                                   "slew_rate": 0.05}),
}
SLEW_DURATION = 120.0
#: the mistakes also made on the planar projection of the slewing logs
PLANAR_SLEW_MISTAKES = ("correct", "seg1 gyro sign", "seg3 gyro sign", "seg3 xi flipped",
                        "seg2/seg4 gyros mixed up")
FIT_MIN = 0.5  # (tcpest.io.kinematic_check.FIT_MIN, checked in main)
UNIT_ROWS = ("correct", "gyros in deg/s", "rad/s given as deg/s")
DECIDED_BY = {"joint moves": "the joint moves", "kinematics": "the whole-boom kinematics",
              "vibration": "segment 1's sign rule"}


def scenario_boom(name: str):
    """The boom a scenario was simulated with (the bundled sample logs: the default boom)."""
    from tcpest.boom import load_boom
    boom = load_boom(None)
    tw = SCENARIOS[name][2] if name in SCENARIOS else {}
    return replace(boom, imu_positions=tw["imu_positions"]) if "imu_positions" in tw else boom


def simulate(name: str, duration: float):
    """The scenario's log (cached as CSV)."""
    from tcpest.io import read_log, write_log
    from tcpest.sim.simulate import run_simulation
    path = CACHE / f"{name.replace(' ', '_').replace(',', '_').replace('/', '_')}_{duration:g}.csv"
    if path.exists():
        return read_log(path, gyro_units="rad/s", accel_units="m/s^2", sensor_check="warn")
    pose, kw, tw = SCENARIOS[name]
    boom = scenario_boom(name)
    params, q0 = sim_setup(boom, pose, tw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = run_simulation(boom, np.radians(pose), duration, seed=len(name), params=params,
                             q0=q0, actuators=kw.get("actuators", "compliant"),
                             control=kw["control"])
    CACHE.mkdir(parents=True, exist_ok=True)
    write_log(out.log, path, force=True)
    return read_log(path, gyro_units="rad/s", accel_units="m/s^2", sensor_check="warn")


def sim_setup(boom, pose, tw):
    """(simulation parameters, initial state or None) of a scenario's sensor/boom tweaks."""
    from tcpest.sim.mechanics import BoomModel
    from tcpest.sim.params import REALISTIC_SENSORS, sim_params_for_boom
    params = sim_params_for_boom(boom)
    sens = replace(REALISTIC_SENSORS, fs=tw.get("fs", 100.0), accel_lowpass=tw.get("accel_lowpass"))
    params = replace(params, sensors=sens)
    if tw.get("no_pumping"):
        params = replace(params, disturbance=replace(params.disturbance, amplitude=0.0))
    q0 = None
    if "offset" in tw:
        q0 = BoomModel(boom, params).static_state(np.radians(np.add(pose, tw["offset"])))
    return params, q0


def simulate_pair(name: str):
    """The slewing pair of SLEWING[name]: (slewing log, the same run without slewing), 3-axis
    IMUs (cached as CSV)."""
    from tcpest.boom import load_boom
    from tcpest.io import read_log, write_log
    from tcpest.sim.scenarios import SlewProfile
    from tcpest.sim.slewing import FIELD_SLEWS, slewing_pair
    stem = CACHE / f"slewing_{name.replace(' ', '_').replace(',', '_')}_{SLEW_DURATION:g}"
    paths = [Path(f"{stem}_{k}.csv") for k in ("on", "off")]
    if not all(p.exists() for p in paths):
        pose, tw = SLEWING[name]
        boom = load_boom(None)
        params, q0 = sim_setup(boom, pose, tw)
        slews = FIELD_SLEWS
        if "slew_rate" in tw:
            slews = SlewProfile(tuple(replace(s, rate=math.copysign(tw["slew_rate"], s.rate))
                                      for s in FIELD_SLEWS.slews))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pair = slewing_pair(boom, np.radians(pose), SLEW_DURATION, slews, params=params,
                                q0=q0, seed=len(name), actuators="compliant", control="damping")
        CACHE.mkdir(parents=True, exist_ok=True)
        for log, p in zip(pair, paths):
            write_log(log, p, force=True)
    return tuple(read_log(p, gyro_units="rad/s", accel_units="m/s^2", sensor_check="warn")
                 for p in paths)


def planar(log):
    """The log without its 3-axis channels (what planar IMUs would have recorded)."""
    from tcpest.log import AXES3, SensorLog
    cols = {k: v for k, v in log.columns().items()
            if not any(k.endswith(f"_{a}") for a in AXES3)}
    return SensorLog.from_columns(cols, log.meta)


def rewire(log, imus, how):
    from tcpest.log import LogMeta, SensorLog
    cols = {k: v.copy() for k, v in log.columns().items()}
    pre = [f"imu{i}" for i in range(1, log.n_segments + 1)] + (["tcp"] if "tcp_omega" in cols else [])
    idx = pre if imus is None else [i if i == "tcp" else f"imu{i}" for i in imus]
    if how.get("mix"):
        a, b = idx
        cols[f"{a}_omega"], cols[f"{b}_omega"] = cols[f"{b}_omega"], cols[f"{a}_omega"]
    else:
        for i in idx:
            fx, fz = cols[f"{i}_f_xi"], cols[f"{i}_f_zeta"]
            if how.get("swap"):
                fx, fz = fz, fx
            cols[f"{i}_f_xi"] = -fx if how.get("xi") else fx
            cols[f"{i}_f_zeta"] = -fz if how.get("zeta") else fz
            cols[f"{i}_omega"] = cols[f"{i}_omega"] * how.get("gyro", 1.0)
    meta = LogMeta(source="log", format="csv", dt=log.dt, gaps=list(log.meta.gaps))
    return SensorLog.from_columns(cols, meta)


def outcome(log, units, boom) -> tuple[str, list]:
    """("error" | "warning" | "silent", per-IMU checks) of the ingest checks of ``log``, read
    with ``boom`` as its boom file."""
    from tcpest.errors import InputError
    from tcpest.io.checks import plausibility
    if units == "deg/s":
        log.omega = log.omega * (math.pi / 180)
        if log.tcp_omega is not None:
            log.tcp_omega = log.tcp_omega * (math.pi / 180)
    try:
        warns = plausibility(log, None, units, boom=boom)
    except InputError:
        return "error", log.meta.sensor_check, log.meta.attrs["slew_check"]
    slew = log.meta.attrs["slew_check"]
    own = {f["message"] for f in slew["findings"]}  # the slewing part, counted on its own
    check = [w for w in warns if w not in own and (
        "gyro" in w or "IMU" in w and ("sign" in w or "gain" in w or "coheren" in w
                                       or "kinematics" in w))]
    return ("warning" if check else "silent"), log.meta.sensor_check, slew


def slewing_warned(slew: dict) -> bool:
    """Whether the check warned of the centripetal signature of a planar log."""
    return any(f["level"] == "warning" and "probably slews" in f["message"]
               for f in slew["findings"])


def slew_named(slew: dict) -> bool:
    """Whether the check named a slew (the in-plane gyro axes agreeing on it)."""
    return any(f["level"] == "note" for f in slew["findings"])


def touched(c: dict, imus) -> bool:
    """Whether the per-IMU check ``c`` is of an IMU the mistake touches (all for None)."""
    role = c["imu"]
    return imus is None or (role if role == "tcp" else int(role[3:])) in imus


def collect(logs) -> dict:
    """Every mistake on every log (and the correct logs with wrong boom lengths): outcomes and
    the per-IMU numbers of the checks."""
    res = {"counts": {m: {"error": 0, "warning": 0, "silent": 0, "wrong ok": 0} for m in MISTAKES},
           "gains": {}, "h1": {}, "margins": {}, "fits": [], "decided": {}, "vib3": None,
           "geometry": {}, "unjudged": 0, "vib_all": {},
           "signature": {"logs": 0, "warned": 0, "correct": []}}
    vib3 = {"error": 0, "warning": 0, "silent": 0, "wrong ok": 0}
    for lname, log in logs.items():
        boom = scenario_boom(lname)
        seg3_moves = None
        for mname, (imus, how, units) in MISTAKES.items():
            out, checks, slew = outcome(rewire(log, imus, how), units, boom)
            res["signature"]["logs"] += 1
            res["signature"]["warned"] += slewing_warned(slew)
            if mname == "correct" and slew.get("signature"):
                res["signature"]["correct"].append(slew["signature"])
            cnt = res["counts"][mname]
            cnt[out] += 1
            wrong = mname != "correct" and any(c["verdict"] == "ok" and touched(c, imus) for c in checks)
            cnt["wrong ok"] += wrong
            if mname == "correct":
                seg3_moves = next(c for c in checks if c["imu"] == "seg3")["band_name"] == "joint moves"
            if mname == "seg3 gyro sign" and not seg3_moves:
                vib3[out] += 1
                vib3["wrong ok"] += wrong
            _numbers(res, mname, imus, checks)
        for factor in GEOMETRY_ERRORS:
            _wrong_geometry(res, log, replace(boom, segment_lengths=tuple(
                factor * np.array(boom.segment_lengths))), factor)
    res["vib3"] = vib3
    return res


def collect_slewing(pairs) -> dict:
    """Each slewing pair: the slewing log (3-axis, with every mistake; its planar projection with
    PLANAR_SLEW_MISTAKES) and the run without slewing (3-axis with every mistake, planar
    correct): outcomes, slews named, slewing warnings, and the numbers behind them."""
    from tcpest.boom import load_boom
    boom = load_boom(None)
    res = {"rows": {}, "agreement": [], "sig_slewing": [], "sig_still": [], "sig_compensated": [],
           "still_logs": 0, "still_warned": 0}

    def count(key, log, mname):
        imus, how, units = MISTAKES[mname]
        out, checks, slew = outcome(rewire(log, imus, how), units, boom)
        r = res["rows"].setdefault(key, {"error": 0, "warning": 0, "silent": 0, "wrong ok": 0,
                                         "named": 0, "slewing warning": 0})
        r[out] += 1
        r["wrong ok"] += mname != "correct" and any(c["verdict"] == "ok" and touched(c, imus)
                                                    for c in checks)
        r["named"] += slew_named(slew)
        r["slewing warning"] += slewing_warned(slew)
        return slew

    for on, off in pairs.values():
        for mname in MISTAKES:
            slew = count(("slewing", "3-axis", mname), on, mname)
            if mname == "correct":
                res["agreement"] += [a["rel"] for a in slew["agreement"].values()]
                res["sig_compensated"].append(slew["signature"])
            slew = count(("not slewing", "3-axis", mname), off, mname)
            res["still_logs"] += 1
            res["still_warned"] += slewing_warned(slew)
            if mname == "correct":
                res["sig_still"].append(slew["signature"])
        for mname in PLANAR_SLEW_MISTAKES:
            slew = count(("slewing", "planar", mname), planar(on), mname)
            if mname == "correct":
                res["sig_slewing"].append(slew["signature"])
        slew = count(("not slewing", "planar", "correct"), planar(off), "correct")
        res["still_logs"] += 1
        res["still_warned"] += slewing_warned(slew)
        res["sig_still"].append(slew["signature"])
    return res


def _wrong_geometry(res, log, boom, factor) -> None:
    """The correct log and its wiring mistakes read with a boom file of wrong lengths."""
    g = res["geometry"].setdefault(factor, {"error": 0, "warning": 0, "silent": 0, "ok": 0,
                                            "IMUs": 0, "wrong ok": 0, "mistakes": 0})
    out, checks, _ = outcome(rewire(log, None, {}), None, boom)
    g[out] += 1
    g["ok"] += sum(c["verdict"] == "ok" for c in checks)
    g["IMUs"] += len(checks)
    for mname, (imus, how, units) in MISTAKES.items():
        if mname == "correct" or units or how.get("gyro", 1.0) not in (1.0, -1.0):
            continue  # the wiring mistakes only (the units do not depend on the geometry)
        _, checks, _ = outcome(rewire(log, imus, how), units, boom)
        g["mistakes"] += 1
        g["wrong ok"] += any(c["verdict"] == "ok" and touched(c, imus) for c in checks)


def _numbers(res, mname, imus, checks) -> None:
    """Gains, segment 1's H and the kinematic margins of the IMUs a mistake touches."""
    for c in checks:
        if not touched(c, imus):
            continue
        if c["gain"] is not None and c["band_name"]:
            k = c["gain"] if c["band_name"] != "vibration" else abs(c["gain"])
            res["gains"].setdefault((mname, c["band_name"]), []).append(k)
        if c["vibration"].get("gain") is not None and mname in UNIT_ROWS:
            res["vib_all"].setdefault(mname, []).append(c["vibration"]["gain"])
        if c["imu"] == "seg1" and c["vibration"].get("h_low") is not None:
            res["h1"].setdefault(mname, []).append(c["vibration"]["h_low"])
        kn = c.get("kinematics") or {}
        if mname == "correct":
            how = (DECIDED_BY.get(c["band_name"], c["band_name"]) if c["verdict"] == "ok"
                   else c["verdict"])
            res["decided"][how] = res["decided"].get(how, 0) + 1
            if kn and kn["fit"] >= FIT_MIN:
                res["margins"].setdefault(mname, []).append(kn["margin"])
            elif kn:
                res["unjudged"] += 1
            if c["band_name"] == "kinematics":
                res["fits"].append(kn["fit"])
        elif kn:
            found = [f["margin"] for f in kn["found"]]
            res["margins"].setdefault(mname, []).append(max(found) if found else -math.inf)


def cost(repeat: int = 15) -> dict:
    """Best-of-``repeat`` ms of the per-IMU check of the 1 h benchmark log (benchmarks/hour_log.py)
    without and with the boom's geometry (the whole-boom kinematics), and of the 1 h slewing
    3-axis log of benchmarks/slew_cost.py (its slews recognised and compensated), the runs
    interleaved (the machine's load hits all alike); and the logs' samples."""
    import time

    from hour_log import hour_sensor_log
    from slew_cost import slewing_hour_log
    from tcpest.io.sensor_check import check_imus
    log, boom = hour_sensor_log()
    slewing, _ = slewing_hour_log()
    runs = {"plain": (log, None), "full": (log, boom), "slewing": (slewing, boom)}
    times = {k: [] for k in runs}
    for _ in range(repeat):
        for k, (lg, bm) in runs.items():
            t0 = time.perf_counter()
            check_imus(lg, boom=bm)
            times[k].append(time.perf_counter() - t0)
    return {**{k: 1000 * min(v) for k, v in times.items()}, "samples": log.n_samples,
            "slewing_samples": slewing.n_samples,
            "slewing_fraction": float(np.mean(slewing.truth["true_slew_rate"] != 0))}


def main(argv=None):
    from doctable import DocTable
    from tcpest.io import kinematic_check
    from tcpest.io import read_log
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=90.0)
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args(argv)
    logs = {n: simulate(n, args.duration) for n in SCENARIOS}
    for name in ("pose1", "pose2"):
        logs[f"sample_logs/{name}.csv"] = read_log(HERE.parent / "sample_logs" / f"{name}.csv",
                                                   sensor_check="warn")
    assert kinematic_check.FIT_MIN == FIT_MIN
    res = collect(logs)
    out = DocTable(__file__, doc=DOC)
    report(out, res, len(logs), args.duration)
    reading(out, res)
    pairs = {n: simulate_pair(n) for n in SLEWING}
    report_slewing(out, collect_slewing(pairs), res, len(logs))
    c = cost()
    out.print(f"\nCost: the per-IMU check of the 1 h, 100 Hz benchmark log ({c['samples']} "
              f"samples, 5 IMUs, benchmarks/hour_log.py) takes {c['plain']:.0f} ms without the "
              f"boom's geometry and {c['full']:.0f} ms with the whole-boom kinematics; of the 1 h "
              f"slewing 3-axis log of benchmarks/slew_cost.py ({c['slewing_samples']} samples, "
              f"{100 * c['slewing_fraction']:.0f} % of the time slewing) {c['slewing']:.0f} ms "
              "with the slews recognised and "
              "compensated (best of 15, interleaved).")
    out.publish(["--no-docs"] if args.no_docs else [])


def report_slewing(out, sl, res, n_logs) -> None:
    """The slewing tables of docs/sensor-check.md#thresholds-and-margins."""
    from tcpest.io import slew_check as sc
    fast = [k for k, v in SLEWING.items() if "slew_rate" not in v[1]]
    out.print(f"\nSlewing: {len(SLEWING)} pairs of simulated logs of {SLEW_DURATION:g} s "
              "(tcpest.sim.slewing.slewing_pair: the same run with and without slews, 3-axis "
              f"IMUs; {len(fast)} with slews of 0.10, -0.15 and 0.20 rad/s, "
              f"{len(SLEWING) - len(fast)} with slews of 0.05 rad/s, 18 s each), each read with "
              "every wiring mistake, the slewing logs also without their 3-axis channels "
              "(planar) with some; *slew named*: the check named the slew; *slewing warning*: "
              "the centripetal signature of a planar log:\n")
    out.print("| log | configuration | error (exit 2) | warning | silent | wrong ok | slew named "
              "| slewing warning |")
    out.print("|---|---|---:|---:|---:|---:|---:|---:|")
    for (kind, axes, m), r in sorted(sl["rows"].items(), key=lambda kv: (
            kv[0][0] != "slewing", kv[0][1], list(MISTAKES).index(kv[0][2]))):
        wrong = "-" if m == "correct" else r["wrong ok"]
        out.print(f"| {kind}, {axes} | {m} | {r['error']} | {r['warning']} | {r['silent']} | "
                  f"{wrong} | {r['named']} | {r['slewing warning']} |")
    ag = sl["agreement"]
    out.print(f"\nThe in-plane gyro axes of the IMUs of the correct slewing logs ({len(ag)} IMUs) "
              f"follow the common rotation about the vertical within {max(ag):.1%} of the slew "
              f"rate ({sc.AGREE:.0%} allowed).")
    rows = [("slewing, planar (correct)", sl["sig_slewing"]),
            ("slewing, 3-axis, after the compensation (correct)", sl["sig_compensated"]),
            ("not slewing: the pairs' other halves, 3-axis and planar (correct)", sl["sig_still"]),
            (f"not slewing: the {n_logs} logs above (correct)", res["signature"]["correct"])]
    out.print("\nThe centripetal signature: fit (the fraction of the IMUs' low-band inclination "
              "residual that one common -atan(Omega^2 r / g) predicts, leave-one-out), its "
              "signal-to-noise ratio, the tilt it implies at the outermost IMU, of all IMUs, and "
              "the score (the "
              f"smallest of fit / {sc.SIG_FIT:g}, snr / {sc.SIG_SNR:g} and tilt / "
              f"{sc.SIG_TILT_DEG:g} deg, the largest over the IMU subsets that leave out up to "
              f"{sc.SIG_LEAVE_OUT}; a warning from 1):\n")
    out.print("| logs | n | fit min | fit max | snr min | snr max | tilt min / deg | "
              "tilt max / deg | score min | score max |")
    out.print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, sig in rows:
        col = [[x[k] for x in sig] for k in ("fit_all", "snr_all", "tilt_all_deg", "score")]
        out.print(f"| {name} | {len(sig)} | " + " | ".join(
            f"{min(v):.3g} | {max(v):.3g}" for v in col) + " |")
    out.print("\nFalse alarms: the slewing warning on logs that do not slew, with every wiring "
              f"mistake: {res['signature']['warned']} of {res['signature']['logs']} (the "
              f"{n_logs} logs above) and {sl['still_warned']} of {sl['still_logs']} (the pairs' "
              "halves without slewing).")


def report(out, res, n, duration) -> None:
    """The tables of docs/sensor-check.md#thresholds-and-margins."""
    from tcpest.io import kinematic_check as kc
    from tcpest.io import sensor_check as sc
    out.print(f"{n} logs ({len(SCENARIOS)} simulated scenarios of {duration:g} s with "
              "realistic MEMS sensors, and the two bundled sample logs), each correct and with "
              "each wiring mistake, read with the boom file they were recorded with; outcome of "
              "the ingest checks with the units not stated (except the row with --gyro-units "
              "deg/s); *wrong ok*: logs where an IMU the mistake touches got the verdict ok:\n")
    out.print("| configuration | error (exit 2) | warning | silent | wrong ok |")
    out.print("|---|---:|---:|---:|---:|")
    rows = list(res["counts"].items())
    rows.insert(list(MISTAKES).index("seg3 gyro sign") + 1,
                ("seg3 gyro sign, logs where seg3 only vibrates", res["vib3"]))
    for m, c in rows:
        wrong = "-" if m == "correct" else c["wrong ok"]
        out.print(f"| {m} | {c['error']} | {c['warning']} | {c['silent']} | {wrong} |")
    dec = res["decided"]
    out.print(f"\nThe {sum(dec.values())} IMUs of the correct logs: "
              + ", ".join(f"{v} ok by {k}" for k, v in dec.items() if k in DECIDED_BY.values())
              + f", {dec.get('no-verdict', 0)} without a verdict, {dec.get('warning', 0)} "
              f"warnings, {dec.get('error', 0)} errors.")
    out.print("\nMeasured gain k = omega / (d theta_a / dt) of the IMUs the mistake touches "
              "(all IMUs for 'correct'), by the test that decided (signed in the joint-move band "
              "and the kinematic fit; the vibration band judges the magnitude only):\n")
    out.print("| configuration | test | IMUs | k min | k max | thresholds |")
    out.print("|---|---|---:|---:|---:|---|")
    moves = (f"ok {sc.K_MOVES_OK[0]:g} .. {sc.K_MOVES_OK[1]:g}; sign -{sc.K_MOVES_OK[1]:g}"
             f" .. -{sc.K_MOVES_OK[0]:g}; units {sc.K_MOVES_UNITS[0]:g} .. {sc.K_MOVES_UNITS[1]:g}")
    thr = {"vibration": f"units only: deg/s from {sc.K_DEG_ERROR:g} (warning from "
                        f"{sc.K_DEG_WARN:g}); rad/s given as deg/s below 1/{1 / sc.K_RAD_ERROR:g}",
           "joint moves": moves, "kinematics": f"ok {sc.K_MOVES_OK[0]:g} .. {sc.K_MOVES_OK[1]:g}"}
    order = list(MISTAKES)
    for (m, band), ks in sorted(res["gains"].items(), key=lambda kv: (order.index(kv[0][0]), kv[0][1])):
        out.print(f"| {m} | {band} | {len(ks)} | {min(ks):.3g} | {max(ks):.3g} | {thr[band]} |")
    out.print("\nVibration band, every IMU with a coherent frequency: the magnitude k that the units "
              "are judged by (the median over a log's IMUs decides):\n")
    out.print("| configuration | IMUs | k min | k max | thresholds |")
    out.print("|---|---:|---:|---:|---|")
    for m in UNIT_ROWS:
        ks = res["vib_all"][m]
        out.print(f"| {m} | {len(ks)} | {min(ks):.3g} | {max(ks):.3g} | {thr['vibration']} |")
    _report_kinematics(out, res, kc)
    out.print(f"\nSegment 1, vibration band: H = d theta_a/dt / omega below {sc.F_SIGN1:g} Hz "
              f"(error at or below {sc.SEG1_SIGN_ERROR:g}, warning below {sc.SEG1_LOW:g}):\n")
    out.print("| configuration | logs | H min | H max |")
    out.print("|---|---:|---:|---:|")
    for m, hs in res["h1"].items():
        if m.startswith(("correct", "seg1")):
            out.print(f"| {m} | {len(hs)} | {min(hs):.2f} | {max(hs):.2f} |")


def reading(out, res) -> None:
    """The paragraph that reads the tables (its numbers from the measurements)."""
    from tcpest.io import kinematic_check as kc
    from tcpest.io import sensor_check as sc
    g = res["gains"]
    vib, mv, kin = res["vib_all"]["correct"], g[("correct", "joint moves")], g[("correct", "kinematics")]
    vdeg = res["vib_all"]["gyros in deg/s"]
    deg = [k for (m, b), ks in g.items() if m == "gyros in deg/s" and b == "joint moves" for k in ks]
    h1 = res["h1"]["correct"]
    h1_bad = max(max(v) for m, v in res["h1"].items() if m.startswith("seg1"))
    dc = res["margins"]["correct"]
    found = [d for m, ds in res["margins"].items() if m != "correct" for d in ds if math.isfinite(d)]
    wrong = sum(c["wrong ok"] for m, c in res["counts"].items() if m != "correct") + res["vib3"]["wrong ok"]
    false = sum(res["counts"]["correct"][k] for k in ("error", "warning"))
    geo = ", ".join(f"x{f:g}: {v['error']} errors, {v['warning']} warnings, {v['ok']} of "
                    f"{v['IMUs']} IMUs ok, {v['wrong ok']} of {v['mistakes']} mistaken logs with "
                    "a wrong ok" for f, v in res["geometry"].items())
    geo_false = sum(v["error"] + v["warning"] for v in res["geometry"].values())
    closest = ("never better" if min(dc) > 0 else f"{sum(d <= 0 for d in dc)} of them better")
    out.print(f"""
Reading the tables: the correct logs give {false} errors or warnings and no mistake gets a wrong
ok ({wrong} in all rows). In joint moves correct gains are {min(mv):.3g} .. {max(mv):.3g} (a factor
{min(min(mv) / sc.K_MOVES_OK[0], sc.K_MOVES_OK[1] / max(mv)):.2g} inside the ok range
{sc.K_MOVES_OK[0]:g} .. {sc.K_MOVES_OK[1]:g}) and deg/s gains {min(deg):.3g} .. {max(deg):.3g}
(a factor {min(min(deg) / sc.K_MOVES_UNITS[0], sc.K_MOVES_UNITS[1] / max(deg)):.2g} inside
{sc.K_MOVES_UNITS[0]:g} .. {sc.K_MOVES_UNITS[1]:g}). The whole-boom kinematics gives correct IMUs
gains of {min(kin):.3g} .. {max(kin):.3g}; their closest alternative fits worse by {min(dc):.2g} ..
{max(dc):.3g} ({closest}; a finding needs an alternative better by {kc.D_FIND:g}, an ok
{kc.D_OK:g} over every alternative), and every mistake it found was better by {min(found):.2g} ..
{max(found):.3g}. Segment 1's H is at least {min(h1):.3g} when correct (the warning starts below
{sc.SEG1_LOW:g}, the error at {sc.SEG1_SIGN_ERROR:g}) and at most {h1_bad:.3g} when a sign is
wrong. The vibration band's magnitude, which judges only the units, is {min(vib):.3g} ..
{max(vib):.3g} for correct IMUs (a factor {sc.K_DEG_WARN / max(vib):.2g} below the deg/s warning at
{sc.K_DEG_WARN:g}, {sc.K_DEG_ERROR / max(vib):.2g} below the error at {sc.K_DEG_ERROR:g}) and
{min(vdeg):.3g} .. {max(vdeg):.3g} for gyros in deg/s (the median over a log's IMUs decides). With
wrong segment lengths in the boom file ({geo}) {"nothing false is found" if not geo_false else
f"{geo_false} logs get false findings"} in the correct logs; fewer IMUs are confirmed.""".replace("\n", " ").strip().replace("Reading", "\nReading", 1))


def _report_kinematics(out, res, kc) -> None:
    out.print(f"\nWhole-boom kinematics: fit margin D of the IMUs the mistake touches. Correct "
              f"IMUs whose accelerometer the test explains (at least {kc.FIT_MIN:.0%}; "
              f"{res['unjudged']} others, in the logs without pumping, are not judged): the margin "
              f"over the closest alternative of their sign (ok from {kc.D_OK:g}); mistakes: the "
              f"margin by which the fix was found (a finding from {kc.D_FIND:g}; 'not found' "
              "counts the IMUs where it was not):\n")
    out.print("| configuration | IMUs | D min | D max | not found |")
    out.print("|---|---:|---:|---:|---:|")
    for m, ds in res["margins"].items():
        if MISTAKES[m][1].get("gyro", 1.0) != -1.0 and MISTAKES[m][1].get("gyro", 1.0) != 1.0 or \
                MISTAKES[m][2] is not None:
            continue  # units mistakes are no wiring the kinematic test could find
        fin = [d for d in ds if math.isfinite(d)]
        lo, hi = (f"{min(fin):.1f}", f"{max(fin):.1f}") if fin else ("-", "-")
        miss = "-" if m == "correct" else len(ds) - len(fin)
        out.print(f"| {m} | {len(ds)} | {lo} | {hi} | {miss} |")
    fits = res["fits"]
    out.print(f"\nCorrect IMUs confirmed by the kinematics: the wiring explains {min(fits):.0%} "
              f".. {max(fits):.0%} of their accelerometer's power in the vibration band.")
    out.print("\nThe logs read with a boom file whose segment lengths are off (the limit of the "
              "geometry): the correct logs, and the wiring mistakes above (logs with a wrong ok):\n")
    out.print("| lengths in the boom file | correct: error (exit 2) | warning | silent | IMUs ok "
              "| mistakes: wrong ok |")
    out.print("|---|---:|---:|---:|---:|---:|")
    for f, g in res["geometry"].items():
        out.print(f"| x{f:g} | {g['error']} | {g['warning']} | {g['silent']} | {g['ok']} of "
                  f"{g['IMUs']} | {g['wrong ok']} of {g['mistakes']} |")


if __name__ == "__main__":
    main()
