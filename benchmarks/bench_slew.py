"""The slewing targets of docs/slewing.md: every pipeline on simulated slewing logs, compensated,
against the same logs without slewing.

Usage: python benchmarks/bench_slew.py [--only NAME,...] [--no-docs]

Logs: tcpest's flexible-boom simulator (shipped default boom, pumping from t = 0, active damping
and PD control, compliant joints, realistic or calibrated sensors), each with a luffing move
between two poses and three slews of 0.05-0.2 rad/s (one of them during the move), made twice
by :func:`tcpest.sim.slewing.slewing_pair`: with the slews and with the turret at rest (same
seed, same noise). Each case also with every IMU (the TCP IMU too) mounted 1.5-3 deg out of the
boom plane (simulator roll and yaw about xi and zeta, random signs) and those angles given in
the boom file (``[[imu]] roll_deg`` / ``yaw_deg``, applied as the reader applies them); the
calibrate fit of roll and yaw is not used. Every pipeline runs on (a) the slewing log with
``--slew auto``, (b) the log without slewing, (c) the slewing log with ``--slew off``; TCP-height
rmse and max error after the 20 s warm-up.

Targets: rmse(a) <= 1.10 rmse(b) + 3 mm and max(a) <= 1.25 max(b) + 5 mm; with the mounting
given rmse(a) <= 1.20 rmse(b) + 3 mm, max as without mounting. The tables print pass/FAIL per
log and pipeline. Then the planar sample logs (sample_logs/pose{1,2}.{csv,mcap}): every
pipeline's estimates and metrics with ``--slew auto`` equal those with ``--slew off``.

Writes its tables into docs/slewing.md (block bench_slew.py) unless --no-docs. About 3 min
of CPU on one core.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from doctable import DocTable  # noqa: E402

#: the targets: (rmse factor, max factor) and the additive margins (m)
TARGETS = {"plain": (1.10, 1.25), "mounted": (1.20, 1.25)}
RMSE_MARGIN, MAX_MARGIN = 0.003, 0.005
WARMUP = 20.0
#: sensors "calibrated": the field sample's (accelerometer biases of 2 mm/s^2, as after a
#: calibration has absorbed them); "realistic" is the simulator's default (30 mm/s^2)
CALIBRATED = dict(noise_f=0.02, noise_omega=0.002, gyro_bias=0.005, accel_bias=0.002,
                  tcp_accel_bias=0.002, noise_strain=2e-6)


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    poses: tuple  # (start pose, end pose) of the luffing move, deg
    hold_s: float  # each pose held this long; the move in between lasts move_s
    move_s: float
    slews: tuple  # (t0 s, rate rad/s, hold s), 3 s minimum-jerk ramps
    seed: int
    offset: float  # m, [boom].slew_axis_offset
    sensors: str = "realistic"  # or "calibrated"
    fs: float = 100.0
    kinematics: str = "elastic"
    lowpass: float | None = None  # Hz, accelerometer low pass

    @property
    def duration(self) -> float:
        return 2 * self.hold_s + self.move_s


CASES = (
    Case("A", ((30, -20, -15, -10), (45, -35, -20, -5)), 65, 30,
         ((25, 0.10, 15), (75, -0.15, 12), (120, 0.20, 12)), 3, 1.0),
    Case("B", ((20, -10, -10, -10), (35, -25, -15, -10)), 70, 20,
         ((20, -0.20, 10), (72, 0.05, 20), (125, -0.12, 15)), 11, 0.0, "calibrated"),
    Case("C", ((50, -40, -30, -10), (40, -30, -20, 0)), 75, 30,
         ((30, 0.15, 20), (80, -0.10, 15), (130, 0.20, 10)), 23, 1.5, "realistic", 50.0),
    Case("D", ((60, -60, -45, 45), (55, -50, -40, 35)), 60, 30,
         ((25, -0.08, 18), (62, 0.18, 12), (110, -0.20, 10)), 37, 0.8, "calibrated",
         kinematics="rigid"),
    Case("E", ((40, -35, -20, -10), (25, -15, -10, -5)), 70, 25,
         ((22, 0.20, 12), (78, 0.12, 15), (125, -0.15, 20)), 41, 1.2, "realistic",
         lowpass=5.0),
)


def case_setup(case: Case, mounted: bool):
    """(boom the pipelines get, simulator parameters, trajectory, slew profile) of a case."""
    from tcpest.boom import load_boom
    from tcpest.sim.params import sim_params_for_boom, with_sensors
    from tcpest.sim.scenarios import PoseTrajectory, Slew, SlewProfile
    boom = dataclasses.replace(load_boom(None), slew_axis_offset=case.offset,
                               kinematics=case.kinematics)
    params = with_sensors(sim_params_for_boom(boom), "realistic", boom)
    sens = params.sensors
    if case.sensors == "calibrated":
        sens = dataclasses.replace(sens, **CALIBRATED)
    sens = dataclasses.replace(sens, fs=case.fs, accel_lowpass=case.lowpass)
    if mounted:
        roll, yaw = mounting_angles(case.seed, boom.n_segments + 1)
        sens = dataclasses.replace(sens, mounting_roll_deg=tuple(roll[:-1]),
                                   mounting_yaw_deg=tuple(yaw[:-1]),
                                   tcp_mounting_roll_deg=roll[-1], tcp_mounting_yaw_deg=yaw[-1])
        given = {s.role: (roll[-1], yaw[-1]) if s.role == "tcp" else
                 (roll[s.segment - 1], yaw[s.segment - 1]) for s in boom.imus}
        boom = dataclasses.replace(boom, imus=tuple(
            dataclasses.replace(s, roll_deg=given[s.role][0], yaw_deg=given[s.role][1])
            for s in boom.imus))
    params = dataclasses.replace(params, sensors=sens)
    traj = PoseTrajectory(case.poses, case.hold_s, (case.move_s,))
    slews = SlewProfile(tuple(Slew(t0, rate, hold) for t0, rate, hold in case.slews))
    return boom, params, traj, slews


def mounting_angles(seed: int, n: int) -> tuple[list[float], list[float]]:
    """Roll and yaw (deg) of n IMUs: magnitudes uniform in 1.5-3 deg, random signs."""
    rng = np.random.default_rng(1000 + seed)
    return [[float(v) for v in rng.choice([-1, 1], n) * rng.uniform(1.5, 3.0, n)]
            for _ in range(2)]


def simulate_case(case: Case, mounted: bool):
    """(boom, slewing log, the same log without slewing), both as the reader would give them
    with the boom file (mounting applied)."""
    from tcpest.io.reader import apply_calibration, has_mounting
    from tcpest.sim.slewing import slewing_pair
    boom, params, traj, slews = case_setup(case, mounted)
    on, off = slewing_pair(boom, np.radians(case.poses[0]), case.duration, slews,
                           control="damping+pd", actuators="compliant", params=params,
                           seed=case.seed, trajectory=traj)
    if has_mounting(boom):
        on, off = apply_calibration(on, boom), apply_calibration(off, boom)
    return boom, on, off


def measure(boom, on, off, pipelines) -> tuple[dict, dict]:
    """({run: {pipeline: (rmse, max) m}}, the slewing run's slew record) for run = slewing
    (--slew auto), still (the log without slewing) and off (the slewing log with --slew off)."""
    from tcpest.runner import run_pipelines
    out, info = {}, None
    for key, log, mode in (("slewing", on, "auto"), ("still", off, "auto"), ("off", on, "off")):
        run = run_pipelines(log, boom, pipelines, warmup=WARMUP, slew=mode)
        m = run.metrics["pipelines"]
        out[key] = {p: (m[p]["y_tcp"]["rmse"], m[p]["y_tcp"]["max_abs"]) for p in pipelines}
        if key == "slewing":
            info = run.slew.info
    return out, info


def passes(res: dict, p: str, variant: str) -> tuple[bool, bool]:
    """Whether pipeline p meets the rmse and the max target of its variant."""
    kr, km = TARGETS[variant]
    (r, m), (r0, m0) = res["slewing"][p], res["still"][p]
    return r <= kr * r0 + RMSE_MARGIN, m <= km * m0 + MAX_MARGIN


def planar_samples_unchanged(pipelines) -> list[tuple[str, bool, int]]:
    """(sample, identical, samples) per planar sample log: every pipeline's y_tcp, theta and
    metrics with --slew auto equal those with --slew off."""
    from tcpest.boom import load_boom
    from tcpest.io import read_log
    from tcpest.runner import run_pipelines
    boom, rows = load_boom(None), []
    for stem in ("pose1", "pose2"):
        for ext in ("csv", "mcap"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                log = read_log(REPO / "sample_logs" / f"{stem}.{ext}", boom)
            a, b = (run_pipelines(log, boom, pipelines, slew=mode) for mode in ("auto", "off"))
            same = all(np.array_equal(a.results[p].y_tcp, b.results[p].y_tcp)
                       and np.array_equal(a.results[p].theta, b.results[p].theta)
                       for p in pipelines) and a.metrics["pipelines"] == b.metrics["pipelines"]
            rows.append((f"{stem}.{ext}", same and not a.slew.info["applied"], log.n_samples))
    return rows


def describe(out: DocTable, cases, infos) -> None:
    out.print("| log | s | Hz | luffing move (deg) | slews (t0 s: rate rad/s for hold s, 3 s "
              "ramps) | slew_axis_offset m | sensors | kinematics | slewing found |")
    out.print("|---|---:|---:|---|---|---:|---|---|---|")
    for c in cases:
        i = infos[(c.name, "plain")]
        move = (f"{'/'.join(map(str, c.poses[0]))} to {'/'.join(map(str, c.poses[1]))}, "
                f"{c.hold_s:g}-{c.hold_s + c.move_s:g} s")
        slews = ", ".join(f"{t0:g}: {r:+g} for {h:g}" for t0, r, h in c.slews)
        sens = c.sensors + ("" if c.lowpass is None else f", {c.lowpass:g} Hz low pass")
        found = (f"{len(i['intervals'])} intervals, {i['slewing_s']:.0f} s, max "
                 f"{i['max_abs_rate_rad_s']:.3f} rad/s, {i['iterations']} iterations")
        out.print(f"| {c.name} | {c.duration:g} | {c.fs:g} | {move} | {slews} | {c.offset:g} | "
                  f"{sens} | {c.kinematics} | {found} |")


def target_table(out: DocTable, results, pipelines, stat: int) -> int:
    """One table of rmse (stat 0) or max error (stat 1), cm; returns the number of misses."""
    out.print("| log | mounting | " + " | ".join(pipelines) + " |")
    out.print("|---|---|" + "---:|" * len(pipelines))
    misses = 0
    for (name, variant), res in results.items():
        cells = []
        for p in pipelines:
            ok = passes(res, p, variant)[stat]
            misses += not ok
            cells.append(f"{100 * res['slewing'][p][stat]:.2f} / {100 * res['still'][p][stat]:.2f} "
                         f"{'pass' if ok else '**FAIL**'}")
        mount = "in the plane" if variant == "plain" else "1.5-3 deg out, given"
        out.print(f"| {name} | {mount} | " + " | ".join(cells) + " |")
    return misses


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated case names (default all; then --no-docs)")
    ap.add_argument("--no-docs", action="store_true", help="print only, leave docs/ alone")
    args = ap.parse_args(argv)
    from tcpest.estimate.pipelines import PIPELINES
    pipelines = list(PIPELINES)
    cases = [c for c in CASES if args.only is None or c.name in args.only.split(",")]
    t0 = time.process_time()
    results, infos = {}, {}
    for c in cases:
        for variant in ("plain", "mounted"):
            boom, on, off = simulate_case(c, variant == "mounted")
            results[(c.name, variant)], infos[(c.name, variant)] = measure(boom, on, off,
                                                                           pipelines)
            print(f"  {c.name} {variant}: {time.process_time() - t0:.0f} s CPU", file=sys.stderr)
    planar = planar_samples_unchanged(pipelines)

    out = DocTable(__file__, doc=REPO / "docs" / "slewing.md")
    out.print(f"`benchmarks/bench_slew.py`, {time.strftime('%Y-%m-%d')}: {len(cases)} simulated "
              "logs (shipped default boom, pumping, damping + PD control, compliant joints), "
              "each with and without its slews (same seed and noise), every IMU in the boom "
              "plane and every IMU mounted 1.5-3 deg out of it with the angles given in the boom "
              "file. TCP-height errors after the 20 s warm-up.")
    out.print()
    describe(out, cases, infos)
    n = len(results) * len(pipelines)
    out.print()
    out.print("TCP-height rmse, cm: slewing with `--slew auto` / the same log without slewing; "
              "target 1.10 x + 0.3 cm in the plane, 1.20 x + 0.3 cm mounted out of it")
    out.print()
    miss_r = target_table(out, results, pipelines, 0)
    out.print()
    out.print("Max error, cm: slewing with `--slew auto` / the same log without slewing; target "
              "1.25 x + 0.5 cm")
    out.print()
    miss_m = target_table(out, results, pipelines, 1)
    out.print()
    out.print("Without the compensation (`--slew off`), rmse / max error, cm:")
    out.print()
    out.print("| log | mounting | " + " | ".join(pipelines) + " |")
    out.print("|---|---|" + "---:|" * len(pipelines))
    for (name, variant), res in results.items():
        mount = "in the plane" if variant == "plain" else "1.5-3 deg out, given"
        out.print(f"| {name} | {mount} | " + " | ".join(
            f"{100 * res['off'][p][0]:.1f} / {100 * res['off'][p][1]:.1f}" for p in pipelines)
            + " |")
    out.print()
    out.print(f"Targets met: rmse {n - miss_r} of {n}, max error {n - miss_m} of {n} (logs x "
              "mountings x pipelines).")
    same = sum(ok for _, ok, _ in planar)
    out.print(f"Planar sample logs ({', '.join(s for s, _, _ in planar)}): every pipeline's "
              f"estimates and metrics with `--slew auto` equal those with `--slew off` in "
              f"{same} of {len(planar)} (nothing compensated: no slew-rate source).")
    print(f"({time.process_time() - t0:.0f} s CPU)", file=sys.stderr)
    if not args.no_docs and args.only is None:
        out.publish([])
    return 0 if miss_r + miss_m == 0 and same == len(planar) else 1


if __name__ == "__main__":
    raise SystemExit(main())
