"""Hydraulic joint actuators of the boom, paper section 2.2: cylinders, valves, servo compensation.

Per joint i a differential cylinder between two pins of the linkage drives the rigid-body angle
phi_i. Model, all SI unless noted (docs/hydraulics.md documents choices):

- Linkage, eq. (11): pin A on the previous body (the turret for joint 1) at distance ``anchor_a``
  from the joint, pin B on segment i at distance ``anchor_b``; the angle between them seen from
  the joint is gamma = gamma0 + phi_i. Pin-to-pin length by the law of cosines
  l = sqrt(a^2 + b^2 - 2 a b cos gamma); piston position s_p = f(phi) = l - closed_length.
  Lever arm df/dphi = a b sin(gamma) / l; generalised joint force tau = F df/dphi, eq. (12).
  A pose needs 0 < gamma < pi (positive lever arm; outside, the linkage is flipped) and the
  piston inside 0..stroke (`HydraulicActuators.check_linkage`, a ConfigError naming the joint).
- Chambers, eq. (16): V1 = V01 + A1 s_p, V2 = V02 - A2 s_p with V01 = dead_volume_1 and
  V02 = dead_volume_2 + A2 stroke.
- Valve flows, eq. (17), with signed opening areas A_v(s_v) = A_v,max s_v for the normalised spool
  position s_v in [-1, 1] (the sign gives the direction of eq. 17's case distinction). The square
  root of a pressure drop dp is regularised as dp / (dp^2 + dp_reg^2)^(1/4): equal to
  sign(dp) sqrt(|dp|) for |dp| >> dp_reg, linear near 0, so the right-hand side is Lipschitz
  (and flow reverses physically if a chamber exceeds the supply pressure).
- Force, eq. (18): F = p1 A1 - p2 A2 - F_R(v_p), F_R = d_v v_p + F_c tanh(v_p / v_c) (viscous plus
  smoothed Coulomb; v F_R >= 0, so friction only dissipates).
- Spool: first-order lag tau_v ds_v/dt = s_cmd - s_v.
- Servo compensation SC_i (`servo_compensation`): the steady state of eq. (16)-(17) at piston
  velocity v gives F_L = p1 A1 - p2 A2 = p_s A1 - p_t A2 - (v / (c s_v))^2 S for extension
  (F_L = p_t A1 - p_s A2 + (...)^2 S for retraction), S = A1^3 / A_v1^2 + A2^3 / A_v2^2,
  c = alpha sqrt(2 / rho). Solved for s_v with the desired piston velocity v_d = df/dphi u_i
  and the measured load force (low-passed by the pressure transducers: F_f, time constant
  t_load); saturated at |s_v| <= 1. Zero command gives a closed valve, so no drift term is
  needed (position drift is the controllers' k2 term, eq. 19).

- Stored energy (`stored_energy`): for the linear bulk modulus, V (beta (exp(p/beta) - 1) - p)
  per chamber, which makes boom + oil energy exactly conserved with closed valves and no
  friction (p^2 V / (2 beta) is its first-order term only).
- Integration: the coupled system is stiff (oil columns against strongly damped high Ritz modes,
  |lambda| up to ~2600 1/s); `HydraulicActuators.method` is a fixed-step extrapolated ROS2
  W-method (`Ros2`) with a cached Jacobian, a subclass of scipy's public
  ``scipy.integrate.OdeSolver`` (dense output ``scipy.integrate.DenseOutput``), which solve_ivp
  accepts as ``method``; the driver calls its ``integrate`` (the same steps without solve_ivp).

State ``x_act = [p1 (N, bar), p2 (N, bar), s_v (N, normalised), F_f (N, 100 kN)]``; pressures
and force are scaled so that all states have order-one magnitudes for the integrator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import DenseOutput, OdeSolver
from scipy.linalg.lapack import dgetrf, dgetrs

from tcpest.errors import ConfigError
from tcpest.sim.params import as_table
from tcpest.tomlfile import read_table, setting

#: Scale of the pressure states: x_act holds pressures in bar.
P_SCALE = 1e5
#: Scale of the filtered load-force states (N).
F_SCALE = 1e5


def _per_joint(unit: str, **bounds):
    """A per-joint list (one entry per joint, joint 1 first; () = the synthetic defaults)."""
    return setting((), shape="list", length="n", unit=unit, **bounds)


@dataclass(frozen=True)
class HydraulicParams:
    """Hydraulic parameters; per-joint fields are tuples of length N (joint 1 first).

    The defaults (``default_hydraulic_params``) are SYNTHETIC values for the shipped 4-segment
    boom, not a measured machine. Every field declares its unit and bounds for the typed reader
    (:func:`tcpest.tomlfile.read_table`); the cross-field rules are :func:`check_hydraulic_params`.
    """

    beta: float = setting(1.2e9, unit="Pa", gt=0)  # bulk modulus of the oil
    p_s: float = setting(320e5, unit="Pa", gt=0)  # supply pressure
    p_t: float = setting(3e5, unit="Pa", gt=0)  # tank pressure
    rho: float = setting(860.0, unit="kg/m^3", gt=0)  # oil density
    alpha: float = setting(0.65, gt=0, le=1)  # contraction coefficient of the valve orifices
    tau_v: float = setting(0.02, unit="s", gt=0)  # time constant of the spool lag
    dp_reg: float = setting(1e5, unit="Pa", gt=0)  # regularisation of sqrt(dp) near dp = 0
    v_coulomb: float = setting(5e-3, unit="m/s", gt=0)  # velocity scale of tanh-smoothed Coulomb
    t_load: float = setting(0.01, unit="s", gt=0)  # low pass of the measured load force
    bore: tuple[float, ...] = _per_joint("m", gt=0)  # piston diameter
    rod: tuple[float, ...] = _per_joint("m", gt=0)  # rod diameter
    anchor_a: tuple[float, ...] = _per_joint("m", gt=0)  # joint to pin on the previous body (turret)
    anchor_b: tuple[float, ...] = _per_joint("m", gt=0)  # joint to cylinder pin on segment i
    gamma0_deg: tuple[float, ...] = _per_joint("deg")  # angle between the pins at phi_i = 0
    closed_length: tuple[float, ...] = _per_joint("m", gt=0)  # pin-to-pin length at s_p = 0
    stroke: tuple[float, ...] = _per_joint("m", gt=0)  # usable stroke
    dead_volume_1: tuple[float, ...] = _per_joint("m^3", gt=0)  # piston side V01 (incl. hose)
    dead_volume_2: tuple[float, ...] = _per_joint("m^3", gt=0)  # rod side (V02 = this + A2 stroke)
    valve_area_1: tuple[float, ...] = _per_joint("m^2", gt=0)  # opening to chamber 1 at |s_v| = 1
    valve_area_2: tuple[float, ...] = _per_joint("m^2", gt=0)  # opening to chamber 2 at |s_v| = 1
    viscous_friction: tuple[float, ...] = _per_joint("N s/m", ge=0)  # d_v
    coulomb_friction: tuple[float, ...] = _per_joint("N", ge=0)  # F_c

    @property
    def n_joints(self) -> int:
        return len(self.bore)


# Synthetic defaults of the shipped 4-segment boom (docs/hydraulics.md: how chosen).
# Lever arm anchor_b, anchor_a = 3 anchor_b; gamma0 puts the largest lever arm (cos gamma = b/a)
# at the middle of the paper's poses; closed_length and stroke span gamma = 20..160 deg; dead
# volumes tuned so a frame FE of the boom gives the notes' 0.33 / 0.38 Hz; valves pass 0.15 rad/s
# (joint 4, which the PD control drives: 0.5 rad/s)
# at 50 bar per metering edge (valve_area_2 matched to the area ratio A2/A1).
_DEFAULT_4 = dict(
    bore=(0.250, 0.200, 0.160, 0.125),
    rod=(0.160, 0.120, 0.100, 0.080),
    anchor_a=(2.85, 2.16, 1.65, 1.20),
    anchor_b=(0.95, 0.72, 0.55, 0.40),
    gamma0_deg=(35.5, 105.5, 98.0, 53.0),
    closed_length=(1.98, 1.50, 1.15, 0.84),
    stroke=(1.77, 1.34, 1.03, 0.75),
    dead_volume_1=(0.070, 0.035, 0.015, 0.006),
    dead_volume_2=(0.070, 0.035, 0.015, 0.006),
    valve_area_1=(9.0e-5, 4.4e-5, 2.2e-5, 3.0e-5),
    viscous_friction=(2.0e4, 1.0e4, 5.0e3, 2.5e3),
    coulomb_friction=(3000.0, 2000.0, 1300.0, 800.0),
)


def _areas(bore, rod):
    a1 = math.pi / 4 * np.asarray(bore, float) ** 2
    return a1, a1 - math.pi / 4 * np.asarray(rod, float) ** 2


def _matched_valve_area_2(bore, rod, valve_area_1):
    a1, a2 = _areas(bore, rod)
    return tuple(float(v) for v in np.asarray(valve_area_1) * a2 / a1)


def default_hydraulic_params() -> HydraulicParams:
    """Synthetic defaults for the shipped 4-segment boom (not a measured machine)."""
    d = dict(_DEFAULT_4)
    d["valve_area_2"] = _matched_valve_area_2(d["bore"], d["rod"], d["valve_area_1"])
    return HydraulicParams(**d)


def hydraulic_params_from_table(table: dict | None, n_joints: int,
                                source: str = "<boom>") -> HydraulicParams:
    """Read a ``[hydraulics]`` table (SI units, keys as the HydraulicParams fields).

    Missing scalars take the defaults; missing per-joint lists take the synthetic 4-joint
    defaults, which exist only for N = 4 (other N must give every per-joint list). A missing
    ``valve_area_2`` is matched to the area ratio: valve_area_1 A2 / A1.
    """
    read = read_table(HydraulicParams, table, source=source, table="hydraulics",
                      context={"n": n_joints, "n_what": "the boom"})
    fill = {}
    for key in _DEFAULT_4:
        if not getattr(read, key):  # not in the table (an empty list is refused by the reader)
            if n_joints != 4:
                raise ConfigError(
                    f"{source}: [hydraulics].{key} missing; synthetic hydraulic defaults exist "
                    f"only for 4 joints, this boom has {n_joints}: give one value per joint")
            fill[key] = _DEFAULT_4[key]
    params = replace(read, **fill)
    _check_cylinders(params, source)  # before A2 enters the matched valve area
    if not params.valve_area_2:
        params = replace(params, valve_area_2=_matched_valve_area_2(params.bore, params.rod,
                                                                    params.valve_area_1))
    check_hydraulic_params(params, source)
    return params


def check_hydraulic_params(params: HydraulicParams, source: str = "<params>") -> None:
    """ConfigError for a value outside its declaration (parameters built in code are checked
    like a ``[hydraulics]`` table) or a physically impossible combination: p_s > p_t, one entry
    per joint in every list, rod thinner than bore, the stroke inside the reachable pin
    distance |a - b|..a + b."""
    read_table(HydraulicParams, as_table(params, source, "hydraulics"), source=source,
               table="hydraulics", context={"n": params.n_joints, "n_what": "bore"})
    if not params.p_s > params.p_t:
        raise ConfigError(f"{source}: [hydraulics] p_s ({params.p_s} Pa) must exceed p_t "
                          f"({params.p_t} Pa)")
    _check_cylinders(params, source)


def _check_cylinders(params: HydraulicParams, source: str) -> None:
    """ConfigError naming the joint: rod not thinner than bore, or a stroke outside the pin
    distances the linkage can reach."""
    for i in range(params.n_joints):
        j = i + 1
        if not params.rod[i] < params.bore[i]:
            raise ConfigError(f"{source}: [hydraulics] joint {j}: rod ({params.rod[i]} m) must be "
                              f"thinner than bore ({params.bore[i]} m)")
        a, b = params.anchor_a[i], params.anchor_b[i]
        lo, hi = abs(a - b), a + b
        if not lo <= params.closed_length[i] < params.closed_length[i] + params.stroke[i] <= hi:
            raise ConfigError(
                f"{source}: [hydraulics] joint {j}: closed_length..closed_length+stroke "
                f"({params.closed_length[i]}..{params.closed_length[i] + params.stroke[i]} m) "
                f"must lie inside the reachable pin distance |a-b|..a+b ({lo}..{hi} m)")


def hydraulic_params_for(boom) -> HydraulicParams:
    """Parameters of ``boom``: its ``[hydraulics]`` table over the synthetic defaults."""
    return hydraulic_params_from_table(boom.tables.get("hydraulics"), boom.n_segments, boom.source)


def _sqrt_reg(dp, dp_reg):
    """sign(dp) sqrt(|dp|) regularised to be linear for |dp| << dp_reg (Lipschitz)."""
    return dp / np.sqrt(np.sqrt(dp * dp + dp_reg * dp_reg))


class CylinderLinkage:
    """Two-pin cylinder linkage of every joint, eq. (11): s_p = f(phi) and its derivatives."""

    def __init__(self, params: HydraulicParams):
        self.a = np.asarray(params.anchor_a, float)
        self.b = np.asarray(params.anchor_b, float)
        self.gamma0 = np.radians(params.gamma0_deg)
        self.closed_length = np.asarray(params.closed_length, float)
        self.stroke = np.asarray(params.stroke, float)
        self._ab, self._2ab = self.a * self.b, 2 * self.a * self.b
        self._a2b2 = self.a ** 2 + self.b ** 2

    def length(self, phi):
        """Pin-to-pin length l(phi) in m (law of cosines)."""
        g = self.gamma0 + phi
        return np.sqrt(self.a ** 2 + self.b ** 2 - 2 * self.a * self.b * np.cos(g))

    def piston_position(self, phi):
        """s_p = f(phi) = l(phi) - closed_length in m, eq. (11)."""
        return self.length(phi) - self.closed_length

    def lever_arm(self, phi):
        """df/dphi = a b sin(gamma) / l in m (the generalised force is F df/dphi, eq. 12)."""
        g = self.gamma0 + phi
        return self.a * self.b * np.sin(g) / self.length(phi)

    def geometry(self, phi):
        """(s_p, df/dphi) in m with one evaluation of the trigonometry."""
        g = self.gamma0 + phi
        ell = np.sqrt(self._a2b2 - self._2ab * np.cos(g))
        return ell - self.closed_length, self._ab * np.sin(g) / ell

    def lever_arm_derivative(self, phi):
        """d^2 f / dphi^2 in m."""
        g = self.gamma0 + phi
        ell = self.length(phi)
        ab = self.a * self.b
        return ab * np.cos(g) / ell - (ab * np.sin(g)) ** 2 / ell ** 3


def oil_volumes(params: HydraulicParams, s_p):
    """Chamber volumes V1 = V01 + A1 s_p and V2 = V02 - A2 s_p in m^3, eq. (16)."""
    a1, a2 = _areas(params.bore, params.rod)
    v1 = np.asarray(params.dead_volume_1) + a1 * s_p
    v2 = np.asarray(params.dead_volume_2) + a2 * (np.asarray(params.stroke) - s_p)
    return v1, v2


def stored_energy(p, volume, beta):
    """Energy in J stored in oil at pressure p (Pa) in volume V for a constant bulk modulus.

    With dp = -beta dV / V at fixed oil mass, E = V (beta (exp(p/beta) - 1) - p) satisfies
    dE/dt = -p dV/dt exactly (= p^2 V / (2 beta) to first order in p / beta).
    """
    x = np.asarray(p) / beta
    return np.asarray(volume) * beta * (np.expm1(x) - x)


def joint_stiffness(boom, phi, params: HydraulicParams | None = None, tau=None) -> np.ndarray:
    """Oil-column joint stiffness k_cyl = beta (A1^2/V1 + A2^2/V2) (df/dphi)^2 in N m/rad, (N,).

    With the static joint torques ``tau`` (N m) the linkage's geometric term -tau f''/f' (the
    change of the lever arm under load) is added; it is about 1 % of k_cyl for the default boom.
    """
    params = hydraulic_params_for(boom) if params is None else params
    phi = np.asarray(phi, float)
    link = CylinderLinkage(params)
    a1, a2 = _areas(params.bore, params.rod)
    v1, v2 = oil_volumes(params, link.piston_position(phi))
    jac = link.lever_arm(phi)
    k = params.beta * (a1 ** 2 / v1 + a2 ** 2 / v2) * jac ** 2
    if tau is not None:
        k = k - np.asarray(tau, float) * link.lever_arm_derivative(phi) / jac
    return k


class _LinearDense(DenseOutput):
    def __init__(self, t_old, t, y_old, y):
        super().__init__(t_old, t)
        self.y_old, self.dy = y_old, y - y_old

    def _call_impl(self, t):
        w = (np.asarray(t) - self.t_old) / (self.t - self.t_old)
        return self.y_old[:, None] + self.dy[:, None] * np.atleast_1d(w) if np.ndim(t) else \
            self.y_old + self.dy * w


class Ros2(OdeSolver):
    """Fixed-step Rosenbrock-W method ROS2 (Verwer et al. 1999), second order for any Jacobian.

    (I - g h J) k1 = f(y); (I - g h J) k2 = f(y + h k1) - 2 k1; y+ = y + h (3 k1 + k2) / 2,
    g = 1 + 1/sqrt(2); L-stable for the exact J. J is a forward-difference Jacobian kept in
    ``cache`` across steps and solve_ivp calls and refreshed every ``refresh`` steps, so the
    stiff, strongly damped high modes and the pressure dynamics cost two f evaluations per step.
    With ``extrapolate`` each step is one h step and two h/2 steps combined by Richardson
    extrapolation, (4 y_{h/2} - y_h) / 3: third order, still L-stable (R(inf) = 0), 5 f per step
    (the h and the first h/2 step share f(y)).
    Use a subclass from :func:`ros2_method` as ``solve_ivp(method=...)``, or its
    :meth:`integrate` (the same steps without solve_ivp's per-call setup; the simulation driver's
    path). Meant for autonomous right-hand sides (the driver holds u and F_d over each call): an
    explicit time dependence is not in the Jacobian and costs an order.

    The cache belongs to one method class (``Ros2`` and every subclass get their own dict) and
    to one trajectory: a call that does not start at the (t, y) where the previous call of
    this class ended (a new run, another problem) forms a fresh Jacobian, so reusing a method
    for a second simulation never takes the first one's Jacobian.
    """

    gamma = 1.0 + 1.0 / math.sqrt(2.0)
    h_max = 0.005  # s, largest step
    refresh = 100  # steps between Jacobian updates
    extrapolate = True
    cache: dict = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "cache" not in cls.__dict__:
            cls.cache = {}  # never share the parent's Jacobian

    def __init__(self, fun, t0, y0, t_bound, vectorized=False, **extraneous):
        super().__init__(fun, t0, y0, t_bound, vectorized)
        self.h = (t_bound - t0) / self.n_steps(t0, t_bound)
        self.t_old = None
        self._continue(t0, self.y)

    @classmethod
    def _continue(cls, t0, y0) -> None:
        """Keep the cache only if this call continues where the last one ended."""
        c = cls.cache
        end = c.get("end")
        if end is None or end[1].shape != np.shape(y0) or not np.array_equal(end[1], y0) \
                or abs(end[0] - t0) > 1e-9 * max(1.0, abs(t0)):
            c.pop("jac", None)

    @classmethod
    def _ended(cls, t, y) -> None:
        cls.cache["end"] = (t, np.array(y, dtype=float))

    @classmethod
    def n_steps(cls, t0, t_bound) -> int:
        """Number of equal steps of at most h_max covering [t0, t_bound]."""
        return max(1, math.ceil(abs(t_bound - t0) / cls.h_max - 1e-9))

    @classmethod
    def _lu(cls, fun, t, y, f0, h):
        """LU factors (getrf) of I - g h J, J refreshed every ``refresh`` steps."""
        c = cls.cache
        if c.get("jac") is None or c["n"] != y.size or c["age"] >= cls.refresh:
            n = y.size
            jac = np.empty((n, n))
            eps = 1e-7 * np.maximum(1.0, np.abs(y))
            for k in range(n):
                yk = y.copy()
                yk[k] += eps[k]
                jac[:, k] = (fun(t, yk) - f0) / eps[k]
            c.update(jac=jac, n=n, age=0, lu={}, njev=c.get("njev", 0) + 1)
        lu = c["lu"].get(h)
        if lu is None:
            a = np.eye(y.size) - cls.gamma * h * c["jac"]
            lu_piv = dgetrf(a, overwrite_a=True)
            lu = c["lu"][h] = lu_piv[:2]
            c["nlu"] = c.get("nlu", 0) + 1
        return lu

    @classmethod
    def _ros2(cls, fun, t, y, h, f0):
        lu, piv = cls._lu(fun, t, y, f0, h)
        k1 = dgetrs(lu, piv, f0)[0]
        k2 = dgetrs(lu, piv, fun(t + h, y + h * k1) - 2.0 * k1, overwrite_b=True)[0]
        k2 *= 0.5 * h  # y+ = y + 1.5 h k1 + 0.5 h k2
        k2 += y
        k1 *= 1.5 * h
        k2 += k1
        return k2

    @classmethod
    def advance(cls, fun, t, y, h):
        """One (extrapolated) step of size h from (t, y); y is not modified."""
        f0 = fun(t, y)
        y_new = cls._ros2(fun, t, y, h, f0)
        if cls.extrapolate:
            h2 = h / 2
            y_mid = cls._ros2(fun, t, y, h2, f0)
            y_half = cls._ros2(fun, t + h2, y_mid, h2, fun(t + h2, y_mid))
            y_new = (4.0 * y_half - y_new) / 3.0
        cls.cache["age"] += 1
        return y_new

    @classmethod
    def integrate(cls, fun, t0, t_bound, y0, args=()):
        """y(t_bound) from y(t0) = y0 by the steps a solve_ivp call takes; fun(t, y, *args)."""
        f = (lambda t, y: fun(t, y, *args)) if args else fun
        n = cls.n_steps(t0, t_bound)
        h = (t_bound - t0) / n
        y = np.asarray(y0, dtype=float)
        cls._continue(t0, y)
        for i in range(n):
            y = cls.advance(f, t0 + i * h, y, h)
        cls._ended(t_bound, y)
        return y

    def _step_impl(self):
        t, y, h = self.t, self.y, self.h
        c = self.cache
        n_jac, n_lu = c.get("njev", 0), c.get("nlu", 0)
        y_new = self.advance(self.fun, t, y, h)
        self.njev += c["njev"] - n_jac
        self.nlu += c["nlu"] - n_lu
        self.t_old, self.y_old = t, y
        self.y = y_new
        self.t = t + h
        if abs(self.t_bound - self.t) < 1e-12 * max(1.0, abs(self.t)):
            self.t = self.t_bound
        self._ended(self.t, self.y)
        return True, None

    def _dense_output_impl(self):
        return _LinearDense(self.t_old, self.t, self.y_old, self.y)


def ros2_method(h_max: float = 0.005, refresh: int = 100, extrapolate: bool = True) -> type:
    """A :class:`Ros2` solver class with its own Jacobian cache (one per simulation)."""
    return type("Ros2", (Ros2,), {"h_max": h_max, "refresh": refresh, "extrapolate": extrapolate})


class HydraulicActuators:
    """Hydraulic actuators of all joints (the simulator's Actuators protocol), eq. (11)-(18).

    State x_act = [p1 (N, bar), p2 (N, bar), s_v (N, normalised in [-1, 1]), F_f (N, 1e5 N)];
    input u_cmd (N,) is the desired joint angular velocity in rad/s, turned into valve commands
    by the servo compensation.
    """

    def __init__(self, boom, params: HydraulicParams | None = None):
        self.params = hydraulic_params_for(boom) if params is None else params
        check_hydraulic_params(self.params, boom.source)
        n = boom.n_segments
        if self.params.n_joints != n:
            raise ConfigError(f"{boom.source}: hydraulic parameters have {self.params.n_joints} "
                              f"joints but the boom has {n} segments")
        p = self.params
        self.source = boom.source
        self.n = n
        self.n_states = 4 * n
        self.link = CylinderLinkage(p)
        self.a1, self.a2 = _areas(p.bore, p.rod)
        self.v01 = np.asarray(p.dead_volume_1, float)
        self.v02 = np.asarray(p.dead_volume_2, float) + self.a2 * np.asarray(p.stroke)
        self.c = p.alpha * math.sqrt(2.0 / p.rho)
        self.av1 = np.asarray(p.valve_area_1, float)
        self.av2 = np.asarray(p.valve_area_2, float)
        self.d_v = np.asarray(p.viscous_friction, float)
        self.f_c = np.asarray(p.coulomb_friction, float)
        # servo compensation constants: S = A1^3/Av1^2 + A2^3/Av2^2; force limits of the valve
        self.sc_s = self.a1 ** 3 / self.av1 ** 2 + self.a2 ** 3 / self.av2 ** 2
        self.f_ext = p.p_s * self.a1 - p.p_t * self.a2  # F_L at stall, extending
        self.f_ret = p.p_t * self.a1 - p.p_s * self.a2  # F_L at stall, retracting
        self.sc_reg = 1e-3 * p.p_s * self.a1  # N, smooth floor of the available force margin
        self._sc_reg2 = self.sc_reg ** 2
        self._sc_s_c2 = self.sc_s / self.c ** 2
        self._cav1, self._cav2 = self.c * self.av1, self.c * self.av2
        link = self.link
        # per-step constants of derivatives(), folded with the state scales P_SCALE, F_SCALE
        self._scalars = (p.p_s, p.p_t, p.dp_reg ** 2, 1.0 / p.tau_v, p.beta / P_SCALE)
        self._joint_constants = [tuple(float(v) for v in row) for row in zip(
            self.a1, self.a2, link._ab, link._a2b2, link.gamma0, link.closed_length,
            self.v01 / self.a1, self.v02 / self.a2, self.f_ext, self.f_ret,
            self._sc_s_c2, np.full(n, self._sc_reg2), self.d_v, self.f_c,
            self._cav1 / self.a1,
            self._cav2 / self.a2, np.full(n, 1.0 / p.v_coulomb),
            np.full(n, 1.0 / (p.t_load * F_SCALE)))]
        self._output_names = [f"{c}_{i + 1}" for i in range(n)
                              for c in ("p1", "p2", "s_v", "F", "s_p")]
        self._output_order = np.arange(5 * n).reshape(5, n).T.ravel()  # channel-major -> joint
        #: recommended integrator for the driver: extrapolated ROS2, 5 ms steps
        self.method = ros2_method()

    @classmethod
    def for_simulation(cls, boom, params=None) -> HydraulicActuators:
        """The actuators of ``boom``'s ``[hydraulics]`` table (the simulator's SimParams are
        not needed: the hydraulics have their own table)."""
        return cls(boom)

    # -- pieces of the model ------------------------------------------------------------------
    def split(self, x_act):
        """(p1, p2) in Pa, s_v, and the filtered load force F_f in N from a state vector."""
        n = self.n
        return (x_act[:n] * P_SCALE, x_act[n:2 * n] * P_SCALE, x_act[2 * n:3 * n],
                x_act[3 * n:4 * n] * F_SCALE)

    def valve_flows(self, s_v, p1, p2):
        """Flows into chamber 1 and out of chamber 2 in m^3/s, eq. (17a)-(17b)."""
        p = self.params
        pos = s_v >= 0
        dp1 = np.where(pos, p.p_s - p1, p1 - p.p_t)
        dp2 = np.where(pos, p2 - p.p_t, p.p_s - p2)
        return (self._cav1 * s_v * _sqrt_reg(dp1, p.dp_reg),
                self._cav2 * s_v * _sqrt_reg(dp2, p.dp_reg))

    def friction(self, v_p):
        """F_R(v_p) = d_v v_p + F_c tanh(v_p / v_c) in N (term of eq. 18)."""
        return self.d_v * v_p + self.f_c * np.tanh(v_p / self.params.v_coulomb)

    def servo_compensation(self, u_cmd, phi, p1, p2, f_load=None, lever_arm=None):
        """Valve command s_v (N,) in [-1, 1] making the pistons move at df/dphi u_cmd (SC_i).

        Eq. (17) inverted in its steady state with the load force f_load (N; default the
        measured p1 A1 - p2 A2). ``lever_arm`` (df/dphi, m) may be passed if already known.
        """
        f_f = p1 * self.a1 - p2 * self.a2 if f_load is None else f_load
        jac = self.link.lever_arm(phi) if lever_arm is None else lever_arm
        v_c = jac * u_cmd
        margin = np.where(v_c >= 0, self.f_ext - f_f, f_f - self.f_ret)
        margin = 0.5 * (margin + np.sqrt(margin * margin + self._sc_reg2))
        s = v_c * np.sqrt(self._sc_s_c2 / margin)
        return np.minimum(np.maximum(s, -1.0), 1.0)

    # -- Actuators protocol -------------------------------------------------------------------
    def initial_state(self, model, q0, tau_static) -> np.ndarray:
        """Pressures that hold ``tau_static`` (N m) at the joint angles q0[:N], valves centred.

        Of the pressure pairs with p1 A1 - p2 A2 = tau / f'(phi), the one the servo-compensated
        valve reaches when starting to move from rest: (p_s - p1) Av1^2/A1^2 = (p2 - p_t) Av2^2/A2^2
        (for the matched valve p1 + p2 = p_s + p_t; both directions start without a jump).
        ``model`` is not needed (accepted for the Actuators protocol). ConfigError naming the
        joint for a pose the linkage cannot take (:meth:`check_linkage`) or pressures outside
        (p_t, p_s).
        """
        p = self.params
        phi = np.asarray(q0, float)[:self.n]
        self.check_linkage(phi)
        force = np.asarray(tau_static, float) / self.link.lever_arm(phi)
        kap2 = (self.a1 * self.av2 / (self.a2 * self.av1)) ** 2
        p2 = (p.p_s * self.a1 + kap2 * p.p_t * self.a1 - force) / (kap2 * self.a1 + self.a2)
        p1 = p.p_s - kap2 * (p2 - p.p_t)
        bad = ~((p1 > p.p_t) & (p1 < p.p_s) & (p2 > p.p_t) & (p2 < p.p_s))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ConfigError(
                f"{self.source}: [hydraulics] joint {i + 1} cannot hold this pose: static "
                f"pressures p1 = {p1[i] / 1e5:.0f} bar, p2 = {p2[i] / 1e5:.0f} bar outside "
                "(p_t, p_s); use a "
                "larger bore or lever arm in [hydraulics] or another pose")
        f_l = p1 * self.a1 - p2 * self.a2
        self.method.cache.clear()  # a new run starts with a fresh Jacobian
        return np.concatenate([p1 / P_SCALE, p2 / P_SCALE, np.zeros(self.n), f_l / F_SCALE])

    def check_linkage(self, phi) -> None:
        """ConfigError naming the joint if the linkage cannot take the joint angles phi (rad).

        The pin angle gamma = gamma0 + phi must lie in (0, pi): outside it the law of cosines
        still gives a length but the lever arm a b sin(gamma) / l is <= 0 (a flipped linkage,
        the cylinder would push the wrong way); and the piston must be inside 0..stroke.
        """
        p = self.params
        phi = np.asarray(phi, float)[:self.n]
        gamma = self.link.gamma0 + phi
        bad = ~((gamma > 0) & (gamma < math.pi) & (self.link.lever_arm(phi) > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ConfigError(
                f"{self.source}: [hydraulics] joint {i + 1} at {np.degrees(phi[i]):.1f} deg "
                f"gives the linkage angle gamma = gamma0 + phi = {np.degrees(gamma[i]):.1f} deg "
                "outside (0, 180) deg (flipped linkage, lever arm <= 0); change "
                "[hydraulics] gamma0_deg or the pose")
        s_p = self.link.piston_position(phi)
        if np.any(s_p < 0) or np.any(s_p > np.asarray(p.stroke)):
            i = int(np.flatnonzero((s_p < 0) | (s_p > np.asarray(p.stroke)))[0])
            raise ConfigError(f"{self.source}: [hydraulics] joint {i + 1} at "
                              f"{np.degrees(phi[i]):.1f} deg puts "
                              f"the piston at {s_p[i]:.3f} m outside its stroke "
                              f"0..{p.stroke[i]} m; "
                              "change [hydraulics] gamma0_deg/closed_length/stroke or the pose")

    def derivatives(self, x_act, q, qd, u_cmd):
        """(d x_act / dt, tau_joint (N,) in N m): eq. (16)-(18), spool lag, servo compensation.

        Written per joint on Python floats (the simulator's hot path; N is small): the same
        formulas as :meth:`valve_flows`, :meth:`servo_compensation` and :meth:`friction`, which
        a test checks it against.
        """
        n = self.n
        x = x_act.tolist() if isinstance(x_act, np.ndarray) else list(x_act)
        phi = q[:n].tolist()
        phid = qd[:n].tolist()
        u = u_cmd.tolist() if isinstance(u_cmd, np.ndarray) else list(u_cmd)
        ps, pt, dpr2, inv_tau_v, bs = self._scalars
        dp1, dp2, dsv, dff, tau = [], [], [], [], []
        sqrt, cos, sin, tanh = math.sqrt, math.cos, math.sin, math.tanh
        for i, (a1, a2, ab, a2b2, g0, lc, l01, l02, fe, fr, sck, reg2, dv, fc,
                ka1, ka2, inv_vc, inv_tl) in enumerate(self._joint_constants):
            p1, p2 = x[i] * P_SCALE, x[n + i] * P_SCALE
            s_v, f_f = x[2 * n + i], x[3 * n + i] * F_SCALE
            g = g0 + phi[i]
            ell = sqrt(a2b2 - 2.0 * ab * cos(g))
            jac = ab * sin(g) / ell  # df/dphi, eq. (12)
            s_p = ell - lc  # eq. (11)
            v_p = jac * phid[i]
            # valve flows, eq. (17), regularised square roots (divided by A1, A2 below)
            if s_v >= 0.0:
                d1, d2 = ps - p1, p2 - pt
            else:
                d1, d2 = p1 - pt, ps - p2
            # chamber pressures, eq. (16): beta / V1 (q1 - A1 v_p), beta / V2 (A2 v_p - q2) in bar/s
            # with V1 = A1 (V01/A1 + s_p), V2 = A2 (V02/A2 - s_p)
            dp1.append(bs * (ka1 * s_v * d1 / sqrt(sqrt(d1 * d1 + dpr2)) - v_p) / (l01 + s_p))
            dp2.append(bs * (v_p - ka2 * s_v * d2 / sqrt(sqrt(d2 * d2 + dpr2))) / (l02 - s_p))
            # servo compensation and spool lag
            v_d = jac * u[i]
            m = fe - f_f if v_d >= 0.0 else f_f - fr
            m = 0.5 * (m + sqrt(m * m + reg2))
            s_cmd = v_d * sqrt(sck / m)
            s_cmd = 1.0 if s_cmd > 1.0 else (-1.0 if s_cmd < -1.0 else s_cmd)
            dsv.append((s_cmd - s_v) * inv_tau_v)
            f_l = p1 * a1 - p2 * a2
            dff.append((f_l - f_f) * inv_tl)
            # cylinder force with friction, eq. (18), and joint torque, eq. (12)
            tau.append((f_l - dv * v_p - fc * tanh(v_p * inv_vc)) * jac)
        return np.array(dp1 + dp2 + dsv + dff), np.array(tau)

    def energy(self, x_act, q) -> float:
        """Hydraulic stored energy in J, sum of V (beta (exp(p/beta) - 1) - p) over chambers."""
        p1, p2, _, _ = self.split(np.asarray(x_act, float))
        v1, v2 = oil_volumes(self.params, self.link.piston_position(np.asarray(q, float)[:self.n]))
        beta = self.params.beta
        return float(np.sum(stored_energy(p1, v1, beta)) + np.sum(stored_energy(p2, v2, beta)))

    def power_in(self, x_act, q=None) -> float:
        """Power in W the valve flows add to the stored energy: sum beta (exp(p/beta) - 1) q_in.

        With it and the cylinder power, d(energy)/dt = power_in - sum (p1 A1 - p2 A2) v_p.
        """
        p1, p2, s_v, _ = self.split(np.asarray(x_act, float))
        q1, q2 = self.valve_flows(s_v, p1, p2)
        beta = self.params.beta
        return float(np.sum(beta * np.expm1(p1 / beta) * q1 - beta * np.expm1(p2 / beta) * q2))

    def outputs(self, x_act, q, qd) -> dict[str, float]:
        """Channels p1_i, p2_i (Pa), s_v_i (-), F_i (N, eq. 18), s_p_i (m) for i = 1..N."""
        n = self.n
        x = np.asarray(x_act, float)
        p1, p2 = x[:n] * P_SCALE, x[n:2 * n] * P_SCALE
        s_p, jac = self.link.geometry(np.asarray(q, float)[:n])
        force = p1 * self.a1 - p2 * self.a2 - self.friction(jac * np.asarray(qd, float)[:n])
        values = np.concatenate((p1, p2, x[2 * n:3 * n], force, s_p))[self._output_order]
        return dict(zip(self._output_names, values.tolist()))
