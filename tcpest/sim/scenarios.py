"""Simulation scenarios: the paper's pumping poses, user-defined poses, a tour of still poses
for the IMU mounting calibration (``still-poses``, a :class:`PoseTrajectory`), and the slews of
the turret that carries the boom (:class:`SlewProfile`, ``--slew``)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tcpest.errors import UsageError

#: largest |phi_i| (deg) of a pose: relative joint angles in [-180, 180] reach every configuration
POSE_LIMIT_DEG = 180.0
#: still-poses defaults: poses, hold per pose (s), peak joint rate of a move (deg/s), shortest move
STILL_POSES, HOLD_S, JOINT_RATE_DEG_S, MIN_MOVE_S = 8, 12.0, 5.0, 3.0
#: still-poses generated inclinations: segment 1 within 10..70 deg, the last within -60..0 deg,
#: the others in between (each range 60 deg wide); joints and TCP at least CLEARANCE_M above the
#: ground by the rigid chain (the sag of the default boom lowers the TCP by up to 2 m)
_THETA_FIRST, _THETA_LAST, _THETA_HALF = 40.0, -30.0, 30.0
CLEARANCE_M = 3.0
#: still-poses: joint position gain k2 of eq. (19) (1/s) unless the boom file's [sim.control]
#: sets one; the paper's 0.1 1/s, made for holding one pose while pumping, lets a joint creep for
#: tens of seconds after each move (the curvature change passes the damping's high pass)
TOUR_K2 = 1.0
#: slews: ramp time (s) when --slew leaves it out; largest |rate| (rad/s) taken as plausible
SLEW_RAMP_S, MAX_SLEW_RATE = 3.0, 1.0


def min_jerk(u):
    """Minimum-jerk step s(u) = 10 u^3 - 15 u^4 + 6 u^5 on u in [0, 1] (clipped), its derivative
    ds/du and its integral int_0^u s: rest to rest, no jump in value, rate or acceleration."""
    u = np.clip(u, 0.0, 1.0)
    u3 = u ** 3
    return (u3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2,
            u3 * u * (2.5 - 3 * u + u * u))


@dataclass(frozen=True)
class PoseTrajectory:
    """Desired joint angles phi_d(t) that visit ``poses_deg`` (deg, eq. 10) in turn: each held
    for ``hold_s`` seconds, the moves between them minimum-jerk profiles lasting ``move_s``
    (:func:`min_jerk` of the normalised time: rest to rest, no jump in rate or acceleration).
    The joints follow it through the velocity feedforward d phi_d/dt
    (:class:`tcpest.sim.control.BoomController`)."""

    poses_deg: tuple[tuple[float, ...], ...]
    hold_s: float
    move_s: tuple[float, ...]  # one per move, len(poses) - 1

    @property
    def starts(self) -> np.ndarray:
        """(M,) s: the time each hold starts."""
        return np.concatenate([[0.0], np.cumsum(self.hold_s + np.asarray(self.move_s))])

    @property
    def duration(self) -> float:
        """s: the end of the last hold."""
        return float(self.starts[-1] + self.hold_s)

    def holds(self) -> list[tuple[float, float]]:
        """(start, end) in s of every hold."""
        return [(float(a), float(a + self.hold_s)) for a in self.starts]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """phi_d (N,) in rad and d phi_d/dt (N,) in rad/s at time t (s)."""
        P = np.radians(np.asarray(self.poses_deg, float))
        k = int(np.searchsorted(self.starts, t, side="right")) - 1
        k = min(max(k, 0), len(P) - 1)
        dt = t - self.starts[k] - self.hold_s
        if k == len(P) - 1 or dt <= 0.0:
            return P[k], np.zeros(P.shape[1])
        T = self.move_s[k]
        s, ds, _ = min_jerk(dt / T)
        return P[k] + s * (P[k + 1] - P[k]), ds / T * (P[k + 1] - P[k])


@dataclass(frozen=True)
class Slew:
    """One slew of the turret: from ``t_start`` the slew rate ramps up to ``rate`` in ``ramp_s``
    (minimum jerk), holds it for ``hold_s``, and ramps back to rest in ``ramp_s``; it turns the
    boom by rate (ramp_s + hold_s). Rates in rad/s about +y0 (counter-clockwise seen from
    above), times in s."""

    t_start: float
    rate: float
    hold_s: float
    ramp_s: float = SLEW_RAMP_S

    @property
    def t_end(self) -> float:
        """s: the slew is over (rate and acceleration back to 0)."""
        return self.t_start + 2 * self.ramp_s + self.hold_s

    def motion(self, t):
        """(psi rad, Omega rad/s, dOmega/dt rad/s^2) of this slew alone at times t (s), exact."""
        t = np.asarray(t, dtype=float)
        R, T, H = self.rate, self.ramp_s, self.hold_s
        up = (t - self.t_start) / T
        down = (t - self.t_start - T - H) / T
        s_up, ds_up, S_up = min_jerk(up)
        s_dn, ds_dn, S_dn = min_jerk(down)
        held = np.clip(t - self.t_start - T, 0.0, H)
        # psi = R T S(u_up) + R held + R T (u_dn - S(u_dn)); Omega = R (s_up - s_dn)
        psi = R * (T * S_up + held + T * (np.clip(down, 0.0, 1.0) - S_dn))
        return psi, R * (s_up - s_dn), R * (ds_up - ds_dn) / T


@dataclass(frozen=True)
class SlewProfile:
    """The slews of one run, in time order and apart (:func:`check_slews`): the turret's slew
    angle psi(t), rate Omega(t) = d psi/dt and acceleration dOmega/dt, exact closed forms. The
    turret is at rest at psi = 0 before the first slew."""

    slews: tuple[Slew, ...]

    def __call__(self, t):
        """(psi rad, Omega rad/s, dOmega/dt rad/s^2) at times t (s, scalar or array)."""
        t = np.asarray(t, dtype=float)
        out = [np.zeros(t.shape) for _ in range(3)]
        for slew in self.slews:
            for acc, v in zip(out, slew.motion(t)):
                acc += v
        return tuple(out)

    @property
    def t_end(self) -> float:
        """s: the end of the last slew."""
        return max((s.t_end for s in self.slews), default=0.0)

    def as_list(self) -> list[list[float]]:
        """[[t_start, rate, hold_s, ramp_s], ...] (the log's meta.attrs["slews"])."""
        return [[s.t_start, s.rate, s.hold_s, s.ramp_s] for s in self.slews]


SLEW_FORMAT = "t0:rate:hold[:ramp] (s, rad/s, s, s), e.g. --slew 10:0.1:15,40:-0.15:15:4"


def parse_slews(text: str) -> SlewProfile:
    """--slew "t0:rate:hold[:ramp],..." -> a checked :class:`SlewProfile` (UsageError naming the
    bad entry)."""
    slews = []
    for item in text.split(","):
        parts = item.strip().split(":")
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            vals = []
        if len(vals) not in (3, 4):
            raise UsageError(f"--slew {text!r}: entry {item.strip()!r} is not "
                             f"{SLEW_FORMAT}") from None
        slews.append(Slew(*vals))
    return check_slews(SlewProfile(tuple(slews)))


def check_slews(profile: SlewProfile, duration: float | None = None) -> SlewProfile:
    """UsageError unless every slew has finite values, t_start >= 0, 0 < |rate| <=
    MAX_SLEW_RATE rad/s, hold_s >= 0, ramp_s > 0, the slews come in time order without
    overlapping, and (with ``duration``) each starts before the end of the run."""
    prev = None
    for k, s in enumerate(profile.slews, 1):
        what = (f"--slew entry {k} ({s.t_start:g}:{s.rate:g}:{s.hold_s:g}:{s.ramp_s:g}, "
                "t0:rate:hold:ramp)")
        vals = (s.t_start, s.rate, s.hold_s, s.ramp_s)
        if not all(math.isfinite(v) for v in vals):
            raise UsageError(f"{what}: every value must be finite; give {SLEW_FORMAT}")
        if s.t_start < 0:
            raise UsageError(f"{what}: starts before t = 0; give a start time >= 0 s")
        if not 0 < abs(s.rate) <= MAX_SLEW_RATE:
            raise UsageError(f"{what}: the rate must be non-zero and at most {MAX_SLEW_RATE:g} "
                             "rad/s in size (a pump slews at 0.05-0.2 rad/s; the rate is in "
                             "rad/s, not deg/s)")
        if s.hold_s < 0 or s.ramp_s <= 0:
            raise UsageError(f"{what}: the hold must be >= 0 s and the ramp > 0 s")
        if prev is not None and s.t_start < prev.t_end:
            raise UsageError(f"{what}: starts at {s.t_start:g} s, before the previous slew ends "
                             f"at {prev.t_end:g} s (ramp, hold, ramp); give the slews in time "
                             "order, each after the previous one")
        if duration is not None and s.t_start >= duration:
            raise UsageError(f"{what}: starts at {s.t_start:g} s, at or after the end of the "
                             f"{duration:g} s run; give a longer --duration or an earlier start")
        prev = s
    return profile


@dataclass(frozen=True)
class Scenario:
    """A pose (joint angles phi_i in deg, eq. 10) held by the controllers while pumping, or, with
    a ``trajectory``, a tour of poses starting at ``pose_deg``."""

    name: str
    pose_deg: tuple[float, ...]
    description: str = ""
    trajectory: PoseTrajectory | None = None

    @property
    def phi(self) -> np.ndarray:
        return np.radians(self.pose_deg)

    @property
    def duration(self) -> float | None:
        """The scenario's own length in s (a tour of poses), None for a held pose."""
        return None if self.trajectory is None else self.trajectory.duration


def paper_pose1(n: int) -> tuple[float, ...]:
    """Sprawled, weak pose of the paper's Fig. 4/5: 10, -10, -10, -10 deg (10, then -10 for N != 4)."""
    return (10.0,) + (-10.0,) * (n - 1)


SCENARIOS = {
    "paper-pose1": "joint angles 10, -10, -10, -10 deg: the sprawled, weak pose (Fig. 4, 5, 15)",
    "paper-pose2": "joint angles 60, -60, -45, 45 deg: the stiffer pose (Fig. 16, 17); 4 segments",
    "pose": "user pose from --pose PHI1,...,PHIN (deg, each within +-180)",
    "still-poses": "the IMU calibration tour: --poses N distinct poses (or --pose P1;P2;...), "
                   "each held --hold s, minimum-jerk moves between them",
}


def parse_pose(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--pose {text!r} is not a comma-separated list of angles in deg, "
                         "e.g. --pose 20,-10,-5,0") from None
    return vals


def check_pose(pose: tuple[float, ...], n: int) -> tuple[float, ...]:
    """UsageError unless ``pose`` has n finite joint angles phi_i (deg, eq. 10) with
    |phi_i| <= POSE_LIMIT_DEG. Returns the pose as floats."""
    pose = tuple(float(v) for v in pose)
    text = ",".join(f"{v:g}" for v in pose)
    if not all(math.isfinite(v) for v in pose):
        raise UsageError(f"--pose {text}: joint angles must be finite numbers in deg, "
                         "e.g. --pose 20,-10,-5,0")
    if len(pose) != n:
        raise UsageError(f"pose has {len(pose)} joint angles but the boom has {n} segments")
    for i, v in enumerate(pose, 1):
        if abs(v) > POSE_LIMIT_DEG:
            raise UsageError(f"--pose {text}: joint angle {i} = {v:g} deg is outside "
                             f"-{POSE_LIMIT_DEG:g}..{POSE_LIMIT_DEG:g} deg (phi_i is relative "
                             "to the previous segment); give angles in deg within "
                             f"+-{POSE_LIMIT_DEG:g}, e.g. --pose 20,-10,-5,0")
    return pose


def get_scenario(name: str, n: int, pose: str | tuple | None = None, *, boom=None,
                 poses: int | None = None, hold_s: float | None = None,
                 joint_rate: float | None = None) -> Scenario:
    """Scenario by name for an n-segment boom. ``pose`` (deg) defines the pose of scenario
    ``pose`` and is refused for the named paper poses (a log called paper-pose1 always holds
    the paper's pose). ``still-poses``: see :func:`still_poses_scenario` (``boom`` needed for
    generated poses; ``pose`` may list the poses, separated by ';')."""
    if name not in SCENARIOS:
        raise UsageError(f"unknown scenario {name!r}; use one of {', '.join(SCENARIOS)}")
    if name == "still-poses":
        return still_poses_scenario(n, pose, boom=boom, poses=poses, hold_s=hold_s,
                                    joint_rate=joint_rate)
    if poses is not None or hold_s is not None or joint_rate is not None:
        raise UsageError(f"--poses, --hold and --joint-rate belong to scenario still-poses, not "
                         f"{name}; drop them or use tcpest simulate still-poses")
    if isinstance(pose, str):
        pose = parse_pose(pose)
    if name != "pose":
        if pose is not None:
            raise UsageError(f"--pose overrides the pose of scenario {name}; use scenario "
                             f"'pose' for a free pose (tcpest simulate pose --pose "
                             f"{','.join(f'{float(v):g}' for v in pose)}), or drop --pose")
        if name == "paper-pose1":
            pose = paper_pose1(n)
        else:
            if n != 4:
                raise UsageError(f"paper-pose2 is defined for 4 segments, the boom has {n}; "
                                 "give the joint angles with scenario 'pose' and --pose")
            pose = (60.0, -60.0, -45.0, 45.0)
    elif pose is None:
        raise UsageError("scenario 'pose' needs --pose PHI1,...,PHIN (deg)")
    return Scenario(name, check_pose(pose, n), SCENARIOS[name])


def generated_poses(boom, count: int) -> list[tuple[float, ...]]:
    """``count`` distinct poses (joint angles in deg) spread over the working range: segment
    inclinations from a Halton sequence (unscrambled: deterministic) in 60 deg wide ranges from
    10..70 deg (segment 1) down to -60..0 deg (the last), keeping every joint and the TCP
    ``CLEARANCE_M`` above the ground (rigid chain)."""
    # here, not at the top: scipy.stats takes 1.5 s to import, and every tcpest command imports
    # this module for the choices of `tcpest simulate SCENARIO`
    from scipy.stats import qmc
    n = boom.n_segments
    centre = np.linspace(_THETA_FIRST, _THETA_LAST, n) if n > 1 else np.array([_THETA_FIRST])
    L = np.asarray(boom.segment_lengths, float)
    out, sampler = [], qmc.Halton(d=n, scramble=False)
    sampler.fast_forward(1)  # skip the corner point (0, ..., 0)
    for _ in range(100 * count):
        theta = centre + _THETA_HALF * (2.0 * sampler.random(1)[0] - 1.0)
        y = boom.base_height + np.cumsum(L * np.sin(np.radians(theta)))
        if y.min() >= CLEARANCE_M:
            out.append(tuple(float(v) for v in np.round(np.diff(theta, prepend=0.0), 3)))
            if len(out) == count:
                return out
    raise UsageError(f"{boom.source}: found only {len(out)} of {count} poses with the joints and "
                     f"the TCP {CLEARANCE_M:g} m above the ground; give the poses with --pose "
                     "P1;P2;... (deg)")


def still_poses_scenario(n: int, pose: str | tuple | None = None, *, boom=None,
                         poses: int | None = None, hold_s: float | None = None,
                         joint_rate: float | None = None) -> Scenario:
    """The calibration tour: ``poses`` generated poses (:func:`generated_poses`, default 8) or
    the poses given in ``pose`` ("p1;p2;..." of comma-separated angles in deg, or a tuple of
    poses), each held ``hold_s`` (default 12 s); every move takes 1.875 max|d phi| / joint_rate
    (the minimum-jerk profile's peak rate is ``joint_rate``, default 5 deg/s), at least 3 s."""
    hold_s = HOLD_S if hold_s is None else float(hold_s)
    rate = JOINT_RATE_DEG_S if joint_rate is None else float(joint_rate)
    if not (math.isfinite(hold_s) and hold_s > 0):
        raise UsageError(f"--hold {hold_s:g} is not usable: give a positive time in s, e.g. --hold 12")
    if not (math.isfinite(rate) and rate > 0):
        raise UsageError(f"--joint-rate {rate:g} is not usable: give a positive rate in deg/s, "
                         "e.g. --joint-rate 5")
    if pose is not None:
        if poses is not None:
            raise UsageError("give either --poses N (generated poses) or --pose P1;P2;... (the "
                             "poses themselves), not both")
        items = pose.split(";") if isinstance(pose, str) else list(pose)
        tour = [check_pose(parse_pose(p) if isinstance(p, str) else p, n) for p in items]
    else:
        count = STILL_POSES if poses is None else int(poses)
        if count < 1:
            raise UsageError(f"--poses {count} is not usable: give at least 1 pose, e.g. --poses 8")
        if boom is None:
            raise UsageError("scenario still-poses needs the boom to generate its poses")
        tour = generated_poses(boom, count)
    moves = tuple(max(MIN_MOVE_S, 1.875 * float(np.max(np.abs(np.subtract(b, a)))) / rate)
                  for a, b in zip(tour[:-1], tour[1:]))
    traj = PoseTrajectory(tuple(tuple(p) for p in tour), hold_s, moves)
    return Scenario("still-poses", traj.poses_deg[0], SCENARIOS["still-poses"], traj)
