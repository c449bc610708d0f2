"""``tcpest simulate SCENARIO``: simulate the flexible boom and write a log with exact truth."""
from __future__ import annotations

import sys

HELP = "simulate the flexible boom (pumping, damping/PD control, IMUs) and write a log with truth"
DESCRIPTION = (
    "Simulate the paper's flexible boom model (Ritz beams, eq. 3-15) held in a pose while the "
    "pump excites the TCP (700 N, 0.3 Hz), with the active damping (eq. 19) and the PD control "
    "of the TCP height (eq. 20-21), and write the simulated IMUs, strain gauges, joint angles and "
    "the exact truth (true_y_tcp, true_x_tcp, true_theta{i}) as .csv or .mcap. Scenarios: "
    "paper-pose1 (10,-10,-10,-10 deg), paper-pose2 (60,-60,-45,45 deg), pose (--pose), "
    "still-poses (a tour of --poses N still poses for tcpest calibrate; its duration is the tour's "
    "unless --duration is given). --mounting-offsets rotates the IMU frames from their segments' "
    "tangents (docs/calibration.md), --mounting-roll/--mounting-yaw out of the boom plane. "
    "--slew T0:RATE:HOLD[:RAMP],... turns the boom plane about the vertical (slew rates in "
    "rad/s, docs/simulator.md#slewing); the log then carries the IMUs' out-of-plane axes and "
    "true_slew_rate, true_slew_angle (--imu-axes). "
    "--modes prints the linearised eigenfrequencies of the pose instead. Without --out the log "
    "goes to out/sim-<scenario>.csv (never over an existing file without --force). Unusable values "
    "(non-positive --fs/--duration/--lowpass, a --duration shorter than 1/fs, a --lowpass at or "
    "above fs/2, negative --seed, --pose angles outside +-180 deg or --pose with a paper-pose "
    "scenario, out-of-range [sim] entries) are errors (exit 2); a non-finite state stops the run (exit 2); a run whose pose leaves the "
    "plausible range (a joint > 30 deg off, the TCP > 5 m away, e.g. --estimator accel, which "
    "the paper's section 4.1 calls impossible) is written with a warning.")


def add_arguments(p):
    from tcpest.sim.channels import EXTRA_CHOICES
    from tcpest.sim.scenarios import SCENARIOS
    p.add_argument("scenario", metavar="SCENARIO", choices=list(SCENARIOS),
                   help="paper-pose1, paper-pose2, pose (with --pose) or still-poses")
    p.add_argument("--pose", metavar="DEG",
                   help="joint angles phi_1..phi_N in deg, each within +-180, e.g. 20,-10,-5,0 "
                        "(scenario pose); still-poses: the poses themselves, separated by ';'")
    p.add_argument("--duration", metavar="S", type=float, default=None,
                   help="seconds (default 60; still-poses: the whole tour)")
    p.add_argument("--control", default=None,
                   choices=["none", "damping", "damping+pd", "fig15"],
                   help="controllers: none, damping (eq. 19), damping+pd (eq. 19-21), fig15 "
                        "(none, damping from 20 s, PD from 40 s); default damping+pd "
                        "(still-poses: damping)")
    p.add_argument("--poses", metavar="N", type=int,
                   help="still-poses: number of generated distinct poses (default 8)")
    p.add_argument("--hold", metavar="S", type=float,
                   help="still-poses: seconds each pose is held (default 12)")
    p.add_argument("--joint-rate", metavar="DEG_S", type=float,
                   help="still-poses: peak joint rate of the moves in deg/s (default 5)")
    p.add_argument("--mounting-offsets", metavar="DEG",
                   help="mounting offset of each segment IMU in deg, comma-separated (the IMU "
                        "frame rotated from the segment's tangent; default [sim.sensors] or 0)")
    p.add_argument("--tcp-mounting-offset", metavar="DEG", type=float,
                   help="mounting offset of the TCP IMU in deg (default [sim.sensors] or 0)")
    p.add_argument("--mounting-roll", metavar="DEG",
                   help="roll of each segment IMU about its xi axis in deg, comma-separated "
                        "(out of the boom plane, after the offset; default [sim.sensors] or 0)")
    p.add_argument("--mounting-yaw", metavar="DEG",
                   help="yaw of each segment IMU about its zeta axis in deg, comma-separated "
                        "(after the roll; default [sim.sensors] or 0)")
    p.add_argument("--tcp-mounting-roll", metavar="DEG", type=float,
                   help="roll of the TCP IMU in deg (default [sim.sensors] or 0)")
    p.add_argument("--tcp-mounting-yaw", metavar="DEG", type=float,
                   help="yaw of the TCP IMU in deg (default [sim.sensors] or 0)")
    p.add_argument("--slew", metavar="T0:RATE:HOLD[:RAMP],...",
                   help="slews of the turret: from T0 s the slew rate ramps to RATE rad/s "
                        "(counter-clockwise seen from above; minimum jerk in RAMP s, default "
                        "3), holds HOLD s and ramps back to rest; several, comma-separated, "
                        "in time order, e.g. 10:0.1:15,40:-0.15:15")
    p.add_argument("--imu-axes", choices=["auto", "planar", "3"], default="auto",
                   help="IMU axes in the log: 3 adds f_n, omega_xi, omega_zeta of every IMU; "
                        "auto (default): 3 when the run slews or an IMU is mounted out of the "
                        "boom plane, planar otherwise")
    p.add_argument("--estimator", metavar="P",
                   help="measure the height for the PD with this causal estimator on the "
                        "simulated sensors (accel, accel_lp, observer, cf, cf3); default: true y_T")
    p.add_argument("--actuators", default="compliant",
                   help="ideal (rigid velocity servo), compliant (servo + oil-column joint "
                        "stiffness, default) or hydraulic (cylinders and valves, eq. 16-18)")
    p.add_argument("--sensors", choices=["realistic", "ideal"], default="realistic",
                   help="realistic: MEMS noise and biases (default); ideal: exact sensors")
    p.add_argument("--lowpass", metavar="HZ", type=float,
                   help="first-order accelerometer low pass, below fs/2 (the paper's sensors: 5 Hz)")
    p.add_argument("--fs", metavar="HZ", type=float, help="sample and control rate (default 100)")
    p.add_argument("--pumping-start", metavar="S", type=float,
                   help="time the pumping force starts (default 0; still-poses: no pumping "
                        "unless given)")
    p.add_argument("--no-pumping", action="store_true", help="no disturbance force")
    p.add_argument("--seed", metavar="N", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--boom", metavar="FILE", help="boom file (TOML); default: the shipped synthetic boom")
    p.add_argument("--modes", action="store_true",
                   help="print the linearised eigenfrequencies of the pose and exit (no --out)")
    p.add_argument("--extra", choices=list(EXTRA_CHOICES), default="all",
                   help="extra channels: all (joint angles, strain gauges, F_d, commands, "
                        "actuator states), basic (phi{i}, strain{i}, F_d) or none")
    p.add_argument("--compact", action="store_true",
                   help="smaller files: round channels to their resolution (f 1e-4 m/s^2, omega "
                        "1e-5 rad/s, positions 1e-5 m, angles 1e-6 rad, strain 1e-8 1/m) and "
                        "write MCAP in 1 s batches")
    p.add_argument("--out", metavar="FILE",
                   help="output log, .csv or .mcap (default out/sim-<scenario>.csv)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar or summary")


def check_options(args) -> None:
    """UsageError (exit 2, one line) for option values the simulator cannot use."""
    import math

    from tcpest.errors import UsageError

    def bad(opt, val, need):
        raise UsageError(f"{opt} {val:g} is not usable: {need}")

    d = args.duration
    if d is not None and not (math.isfinite(d) and d > 0):
        bad("--duration", d, "give a positive number of seconds, e.g. --duration 60")
    if args.fs is not None and not (math.isfinite(args.fs) and args.fs > 0):
        bad("--fs", args.fs, "give a positive sample rate in Hz, e.g. --fs 100")
    if args.lowpass is not None and not (math.isfinite(args.lowpass) and args.lowpass > 0):
        bad("--lowpass", args.lowpass, "give a positive corner frequency in Hz, e.g. --lowpass 5 "
                                       "(omit it for no low pass)")
    if args.pumping_start is not None and not math.isfinite(args.pumping_start):
        bad("--pumping-start", args.pumping_start, "give a finite time in s, e.g. --pumping-start 5")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed} is not usable: give a non-negative integer, e.g. --seed 0")


def mounting_angles(text: str | None, n: int, option: str = "--mounting-offsets"):
    """--mounting-offsets (or --mounting-roll, --mounting-yaw: ``option``) "a,b,..." -> n
    finite angles in deg (None when not given)."""
    import math

    from tcpest.errors import UsageError
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"{option} {text!r} is not a comma-separated list of angles in "
                         f"deg, e.g. {option} 0.3,-0.2,0.25,-0.15") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{option} {text}: give {n} finite angles in deg, one per "
                         "segment IMU")
    return vals


def _params(args, boom, scenario):
    """The simulator parameters of the options (:func:`tcpest.sim.params.simulation_params`)."""
    from tcpest.sim.params import simulation_params
    mounting = {f"mounting_{k}_deg": mounting_angles(getattr(args, f"mounting_{k}"),
                                                     boom.n_segments, f"--mounting-{k}")
                for k in ("offsets", "roll", "yaw")}
    mounting.update({f"tcp_mounting_{k}_deg": getattr(args, f"tcp_mounting_{k}")
                     for k in ("offset", "roll", "yaw")})
    return simulation_params(boom, scenario, args.duration, sensors=args.sensors, fs=args.fs,
                             lowpass=args.lowpass, pumping_start=args.pumping_start,
                             no_pumping=args.no_pumping, mounting=mounting)


def _attrs(args, scenario, boom) -> dict:
    """log.meta.attrs of a simulated log: scenario, sensors, boom; a tour's poses and holds."""
    out = {"scenario": scenario.name, "sensors": args.sensors, "boom": boom.source}
    if scenario.trajectory is not None:
        out["poses_deg"] = [list(p) for p in scenario.trajectory.poses_deg]
        out["holds_s"] = [list(h) for h in scenario.trajectory.holds()]
    return out


def default_out(scenario: str) -> str:
    """The log written without --out: out/sim-<scenario>.csv (like ``run``'s out/run-<log>)."""
    return f"out/sim-{scenario}.csv"


def run(args) -> int:
    import numpy as np

    from tcpest.boom import load_boom
    from tcpest.errors import UsageError
    from tcpest.estimate.stream import LoopEstimator
    from tcpest.io import write_log
    from tcpest.io.atomic import check_output
    from tcpest.sim.actuators import ACTUATORS
    from tcpest.sim.channels import select_channels
    from tcpest.sim.modes import format_modes, pose_modes
    from tcpest.sim.scenarios import check_slews, get_scenario, parse_slews
    from tcpest.sim.simulate import run_simulation
    from tcpest_cli.progress import Progress

    check_options(args)
    boom = load_boom(args.boom)
    scenario = get_scenario(args.scenario, boom.n_segments, args.pose, boom=boom,
                            poses=args.poses, hold_s=args.hold, joint_rate=args.joint_rate)
    if args.duration is None:
        args.duration = scenario.duration or 60.0
    if args.control is None:
        args.control = "damping" if scenario.trajectory is not None else "damping+pd"
    if args.actuators not in ACTUATORS:
        raise UsageError(f"--actuators {args.actuators}: unknown; choose from {', '.join(ACTUATORS)}")
    if args.modes:
        print(format_modes(pose_modes(boom, scenario, actuators=args.actuators)))
        return 0
    out_path = args.out if args.out is not None else default_out(scenario.name)
    if not str(out_path).lower().endswith((".csv", ".mcap")):
        raise UsageError(f"{out_path}: unknown output format; use .csv or .mcap")
    params = _params(args, boom, scenario)
    slew = None if args.slew is None else check_slews(parse_slews(args.slew), args.duration)
    estimator = LoopEstimator(args.estimator) if args.estimator else None
    check_output(out_path, [args.boom], force=args.force, flag="--out")
    with Progress(args.duration, f"simulate {scenario.name}", quiet=args.quiet) as bar:
        out = run_simulation(boom, scenario.phi, args.duration, control=args.control,
                             estimator=estimator, seed=args.seed, actuators=args.actuators,
                             params=params, progress=bar.update,
                             trajectory=scenario.trajectory, attrs=_attrs(args, scenario, boom),
                             slew=slew, imu_axes=args.imu_axes)
    log = select_channels(out.log, args.extra, args.compact)
    write_log(log, out_path, force=args.force, batch_seconds=1.0 if args.compact else None)
    if not args.quiet:
        y = out.log.truth["true_y_tcp"]
        late = out.t >= min(20.0, 0.5 * args.duration)
        print(f"wrote {out_path}: {out.log.n_samples} samples at {out.log.fs:g} Hz, N = "
              f"{out.model.n}, TCP height {np.mean(y):.3f} m, peak-to-peak after "
              f"{out.t[late][0]:g} s {np.ptp(y[late]):.3f} m"
              + ("" if slew is None else f", {len(slew.slews)} slew(s) up to "
                 f"{max(abs(s.rate) for s in slew.slews):g} rad/s")
              + (", 3-axis IMUs" if out.log.has_axes3 else ""), file=sys.stderr)
    return 0
