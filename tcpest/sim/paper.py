"""The runs behind the paper's simulator figures (Fig. 4, 15, 17, and a hydraulic Fig. 15).

Each function runs :func:`tcpest.sim.simulate.run_simulation` (nothing is re-implemented here),
measures the peak-to-peak TCP movement per control phase and returns a :class:`PaperFigure`
with the full-run arrays a figure shows; :mod:`tcpest.report.paper_plots` draws them and
``tcpest paper-figures`` writes the PNGs and a README.

Amplitude = peak-to-peak of the true y_T over the settled part of a phase: the last
``min(settle, half the phase)`` seconds before the phase ends (``settle`` = 10 s, three pumping
cycles at 0.3 Hz), so the switching transients are left out.

The timelines (Fig. 15, 17) run a causal estimator in the loop; it is passed in as an estimator
factory (e.g. ``tcpest.estimate.stream.LoopEstimator(name)``, see
:data:`tcpest.sim.simulate.EstimatorFactory`), since the simulator knows no estimator.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from tcpest.boom import Boom, load_boom
from tcpest.sim.control import BoomController, ControlMode
from tcpest.sim.params import SimParams, sim_params_for_boom, with_sensors
from tcpest.sim.scenarios import get_scenario
from tcpest.sim.simulate import EstimatorFactory, SimOutput, estimator_label, run_simulation

SETTLE = 10.0  # s, the settled stretch at the end of a phase used for the amplitudes
CONTROLS = ("none", "damping", "damping+pd")


@dataclass
class PaperFigure:
    """What a figure shows: full-run arrays (SI units: s, m, rad, rad/s, N) and the
    peak-to-peak amplitudes of the true y_T per control phase (m)."""

    name: str  # file stem, e.g. "fig04_pose1_ideal_measurement"
    kind: str  # "ideal_measurement" (Fig. 4) or "timeline" (Fig. 15, 17)
    title: str
    arrays: dict[str, np.ndarray]
    amplitudes: dict[str, float]  # control phase -> peak-to-peak y_T in m
    windows: dict[str, tuple[float, float]]  # control phase -> (t0, t1) s of the amplitude
    info: dict = field(default_factory=dict)


def amplitude(t, y, t0: float, t1: float,
              settle: float = SETTLE) -> tuple[float, tuple[float, float]]:
    """Peak-to-peak of y over the last min(settle, (t1 - t0) / 2) s of [t0, t1) and that window."""
    a = max(t0, t1 - min(settle, 0.5 * (t1 - t0)))
    m = (t >= a) & (t < t1)
    return float(np.ptp(y[m])), (float(a), float(t1))


def realistic_params(boom: Boom, base: SimParams | None = None) -> SimParams:
    """The boom's SimParams (or ``base``) with the realistic MEMS sensors of the sample logs and
    Fig. 15, as ``tcpest simulate --sensors realistic`` (:func:`tcpest.sim.params.with_sensors`)."""
    return with_sensors(base or sim_params_for_boom(boom), "realistic", boom)


def pd_command(out: SimOutput, params: SimParams, phi_d) -> np.ndarray:
    """PD part u_T (rad/s) of the last joint's command, eq. (20): the recorded command minus the
    damping part (19) that :class:`BoomController` computes from the recorded strain and joints."""
    log = out.log
    N = out.model.n
    ctrl = BoomController(N, phi_d, params.control, ControlMode.DAMPING, params.sensors.fs)
    strain = np.column_stack([log.extra[f"strain{i + 1}"] for i in range(N)])
    damp = np.array([ctrl.step(t, s, q, None)[-1] for t, s, q in zip(out.t, strain, out.q[:, :N])])
    return out.u[:, -1] - damp


def _key(ctrl: str) -> str:
    return ctrl.replace("+", "_")


def pose1_ideal_measurement(*, boom: Boom | None = None, duration: float = 120.0,
                            actuators: str = "compliant", params: SimParams | None = None,
                            seed: int = 0, span: float = 20.0,
                            settle: float = SETTLE) -> PaperFigure:
    """Fig. 4: paper-pose1 with control none / damping / damping+pd, PD on the true y_T.

    Sensors as ``params`` (default: the boom's, exact). 120 s by default: the uncontrolled boom
    (1.5 % structural damping near resonance) needs ~100 s to settle. Amplitudes over the last
    ``settle`` s; the figure shows the last ``span`` s (quasi steady state), with the PD command
    u_T (``arrays["u_T"]``) and the last joint's motion phi_N beneath.
    """
    boom = boom or load_boom(None)
    params = params or sim_params_for_boom(boom)
    sc = get_scenario("paper-pose1", boom.n_segments)
    N = boom.n_segments
    arrays: dict[str, np.ndarray] = {}
    amps, wins = {}, {}
    t_end = duration + 0.5 / params.sensors.fs
    for ctrl in CONTROLS:
        out = run_simulation(boom, sc.phi, duration, control=ctrl, seed=seed, actuators=actuators,
                             params=params, attrs={"scenario": sc.name})
        arrays["t"] = out.t
        key = _key(ctrl)
        arrays[f"y_T_{key}"] = out.log.truth["true_y_tcp"]
        arrays[f"phi_N_{key}"] = out.q[:, N - 1]
        arrays[f"u_N_{key}"] = out.u[:, -1]
        if ctrl == "damping+pd":
            arrays["u_T"] = pd_command(out, params, sc.phi)
        amps[ctrl], wins[ctrl] = amplitude(out.t, arrays[f"y_T_{key}"], 0.0, t_end, settle)
    title = ("Paper Fig. 4: PD control assuming ideal measurement of the TCP height "
             f"(paper-pose1, {actuators} actuators)")
    return PaperFigure("fig04_pose1_ideal_measurement", "ideal_measurement", title, arrays, amps,
                       wins, info={"scenario": sc.name, "pose_deg": sc.pose_deg,
                                   "actuators": actuators, "estimator": "ideal (true y_T)",
                                   "duration": duration, "seed": seed, "span": span})


_ACTUATOR_WORDS = {"compliant": "compliant actuators", "ideal": "ideal servo",
                   "hydraulic": "hydraulic actuators"}


def timeline(estimator: EstimatorFactory, *, scenario: str = "paper-pose1",
             actuators: str = "compliant", boom: Boom | None = None, duration: float = 60.0,
             t_damping: float = 20.0, t_pd: float = 40.0, params: SimParams | None = None,
             seed: int = 0, settle: float = SETTLE, figure: str = "15") -> PaperFigure:
    """Fig. 15 / 17: control ``fig15`` (none, damping from t_damping, + PD from t_pd) with the
    realistic sensors and the ``estimator`` factory's estimator run causally in the loop; true
    y_T vs the estimate the PD used. ``params`` default: :func:`realistic_params`;
    t_damping/t_pd override its control."""
    boom = boom or load_boom(None)
    params = params or realistic_params(boom)
    params = replace(params, control=replace(params.control, t_damping=t_damping, t_pd=t_pd))
    sc = get_scenario(scenario, boom.n_segments)
    out = run_simulation(boom, sc.phi, duration, control="fig15", estimator=estimator, seed=seed,
                         actuators=actuators, params=params, attrs={"scenario": sc.name})
    t = out.t
    y = out.log.truth["true_y_tcp"]
    y_hat = out.log.extra["y_meas"]
    arrays = {"t": t, "y_T": y, "y_hat": y_hat, "u_N": out.u[:, -1], "F_d": out.F_d}
    t_end = duration + 0.5 / params.sensors.fs
    phases = {"none": (0.0, t_damping), "damping": (t_damping, t_pd), "damping+pd": (t_pd, t_end)}
    amps, wins, est_amps, err_rms = {}, {}, {}, {}
    for ph, (a, b) in phases.items():
        amps[ph], wins[ph] = amplitude(t, y, a, b, settle)
        est_amps[ph] = amplitude(t, y_hat, a, b, settle)[0]
        m = (t >= wins[ph][0]) & (t < b)
        e = y_hat[m] - y[m]
        err_rms[ph] = float(np.sqrt(np.mean((e - e.mean()) ** 2)))
    name = estimator_label(estimator)
    title = (f"Paper Fig. {figure}: none -> damping ({t_damping:g} s) -> + PD ({t_pd:g} s), "
             f"realistic sensors, '{name}' estimate in the loop ({sc.name}, "
             f"{_ACTUATOR_WORDS.get(actuators, actuators)})")
    stem = {"15": "fig15_pose1_timeline", "17": "fig17_pose2_timeline"}.get(figure, f"fig{figure}")
    if actuators == "hydraulic":
        stem += "_hydraulic"
    settled = t >= wins["none"][0]
    info = {"scenario": sc.name, "pose_deg": sc.pose_deg, "actuators": actuators,
            "estimator": name, "duration": duration, "seed": seed, "t_damping": t_damping,
            "t_pd": t_pd, "estimate_amplitudes": est_amps,
            "estimate_offset": float(np.mean(y_hat[settled] - y[settled])),
            "estimate_error_rms": err_rms}
    return PaperFigure(stem, "timeline", title, arrays, amps, wins, info)


def fig15_pose1(estimator: EstimatorFactory, **kw) -> PaperFigure:
    """Fig. 15: :func:`timeline` in paper-pose1."""
    return timeline(estimator, scenario="paper-pose1", figure="15", **kw)


def fig17_pose2(estimator: EstimatorFactory, **kw) -> PaperFigure:
    """Fig. 17: :func:`timeline` in paper-pose2 (the stiffer pose of Fig. 16), same gains."""
    return timeline(estimator, scenario="paper-pose2", figure="17", **kw)


def fig15_hydraulic(estimator: EstimatorFactory, **kw) -> PaperFigure:
    """Fig. 15 with the hydraulic cylinders and valves (eq. 16-18), not the compliant servo."""
    return timeline(estimator, scenario="paper-pose1", figure="15", actuators="hydraulic", **kw)


@dataclass(frozen=True)
class PaperRun:
    """One figure of the set: its file stem and the call that computes it."""

    stem: str
    run: Callable[[], PaperFigure]


def paper_figure_set(estimator: EstimatorFactory, *, boom: Boom | None = None,
                     duration: float = 60.0, hydraulic: bool = True) -> list[PaperRun]:
    """The figures of ``reports/paper``: Fig. 4 (2 x ``duration`` s, the uncontrolled boom
    settles slowly), Fig. 15 and 17 with ``estimator`` in the loop (``duration`` s, switching
    at 1/3 and 2/3) and, with ``hydraulic``, the hydraulic Fig. 15."""
    boom = boom or load_boom(None)
    kw = dict(boom=boom, duration=duration, t_damping=duration / 3.0, t_pd=2.0 * duration / 3.0)
    runs = [PaperRun("fig04_pose1_ideal_measurement",
                     lambda: pose1_ideal_measurement(boom=boom, duration=2.0 * duration)),
            PaperRun("fig15_pose1_timeline", lambda: fig15_pose1(estimator, **kw)),
            PaperRun("fig17_pose2_timeline", lambda: fig17_pose2(estimator, **kw))]
    if hydraulic:
        runs.append(PaperRun("fig15_pose1_timeline_hydraulic",
                             lambda: fig15_hydraulic(estimator, **kw)))
    return runs
