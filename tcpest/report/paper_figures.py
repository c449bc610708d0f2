"""The paper's simulator figures (Fig. 4, 15, 17, and a hydraulic Fig. 15), drawn from fresh runs.

Each function runs :func:`tcpest.sim.simulate.run_simulation` (the numerics; nothing is
re-implemented here), measures the peak-to-peak TCP movement per control phase, plots with
matplotlib (Agg, the helpers of :mod:`tcpest.report.figures`) and returns a :class:`PaperFigure`
with the full-run arrays it plotted. ``path=None`` skips the PNG.

Amplitude = peak-to-peak of the true y_T over the settled part of a phase: the last
``min(settle, half the phase)`` seconds before the phase ends (``settle`` = 10 s, three pumping
cycles at 0.3 Hz), so the switching transients are left out.

Regenerate everything:  python -m tcpest.report.paper_figures --out reports/paper [--force]
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tcpest.boom import Boom, load_boom
from tcpest.estimate.stream import LoopEstimator
from tcpest.sim.control import BoomController, ControlMode
from tcpest.sim.params import REALISTIC_SENSORS, SimParams, sim_params_for_boom
from tcpest.sim.scenarios import get_scenario
from tcpest.sim.simulate import run_simulation

SETTLE = 10.0  # s, the settled stretch at the end of a phase used for the amplitudes
CONTROLS = ("none", "damping", "damping+pd")
_CTRL_STYLE = {"none": dict(color="#d62728", lw=1.2), "damping": dict(color="#1f77b4", lw=1.2),
               "damping+pd": dict(color="#2ca02c", lw=1.5)}


@dataclass
class PaperFigure:
    """What a figure function plotted: full-run arrays (SI units: s, m, rad, rad/s, N) and the
    peak-to-peak amplitudes of the true y_T per control phase (m)."""

    name: str  # file stem, e.g. "fig04_pose1_ideal_measurement"
    title: str
    arrays: dict[str, np.ndarray]
    amplitudes: dict[str, float]  # control phase -> peak-to-peak y_T in m
    windows: dict[str, tuple[float, float]]  # control phase -> (t0, t1) s of the amplitude
    path: Path | None = None
    info: dict = field(default_factory=dict)


def amplitude(t, y, t0: float, t1: float, settle: float = SETTLE) -> tuple[float, tuple[float, float]]:
    """Peak-to-peak of y over the last min(settle, (t1 - t0) / 2) s of [t0, t1) and that window."""
    a = max(t0, t1 - min(settle, 0.5 * (t1 - t0)))
    m = (t >= a) & (t < t1)
    return float(np.ptp(y[m])), (float(a), float(t1))


def realistic_params(boom: Boom, base: SimParams | None = None) -> SimParams:
    """The boom's SimParams with the realistic MEMS sensors of the sample logs and Fig. 15
    (rate and accelerometer low pass kept), as ``tcpest simulate --sensors realistic``."""
    p = base or sim_params_for_boom(boom)
    if "sensors" in boom.tables.get("sim", {}):
        return p
    return replace(p, sensors=replace(REALISTIC_SENSORS, fs=p.sensors.fs,
                                      accel_lowpass=p.sensors.accel_lowpass))


def pd_command(out, params: SimParams, phi_d) -> np.ndarray:
    """PD part u_T (rad/s) of the last joint's command, eq. (20): the recorded command minus the
    damping part (19) that :class:`BoomController` computes from the recorded strain and joints."""
    log = out.log
    N = out.model.n
    ctrl = BoomController(N, phi_d, params.control, ControlMode.DAMPING, params.sensors.fs)
    strain = np.column_stack([log.extra[f"strain{i + 1}"] for i in range(N)])
    damp = np.array([ctrl.step(t, s, q, None)[-1] for t, s, q in zip(out.t, strain, out.q[:, :N])])
    return out.u[:, -1] - damp


# ---------------------------------------------------------------------------------------------
# figures


def pose1_ideal_measurement(path=None, *, boom: Boom | None = None, duration: float = 120.0,
                            actuators: str = "compliant", params: SimParams | None = None,
                            seed: int = 0, span: float = 20.0, settle: float = SETTLE,
                            force: bool = False) -> PaperFigure:
    """Fig. 4: paper-pose1 with control none / damping / damping+pd, PD on the true y_T.

    Sensors as ``params`` (default: the boom's, exact). 120 s by default: the uncontrolled boom
    (1.5 % structural damping near resonance) needs ~100 s to settle. Amplitudes over the last ``settle`` s;
    the plot shows the last ``span`` s (quasi steady state), with the PD command u_T and the
    last joint's motion phi_N - phi_N^d beneath.
    """
    boom = boom or load_boom(None)
    params = params or sim_params_for_boom(boom)
    sc = get_scenario("paper-pose1", boom.n_segments)
    N = boom.n_segments
    arrays: dict[str, np.ndarray] = {}
    amps, wins = {}, {}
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
        amps[ctrl], wins[ctrl] = amplitude(out.t, arrays[f"y_T_{key}"], 0.0, duration + 0.5 / params.sensors.fs, settle)
    title = ("Paper Fig. 4: PD control assuming ideal measurement of the TCP height "
             f"(paper-pose1, {actuators} actuators)")
    fig = PaperFigure("fig04_pose1_ideal_measurement", title, arrays, amps, wins,
                      info={"scenario": sc.name, "pose_deg": sc.pose_deg, "actuators": actuators,
                            "estimator": "ideal (true y_T)", "duration": duration, "seed": seed})
    if path is not None:
        fig.path = _write(path, _plot_pose1(fig, sc.phi[N - 1], span), force)
    return fig


def timeline(path=None, *, scenario: str = "paper-pose1", estimator: str = "cf",
             actuators: str = "compliant", boom: Boom | None = None, duration: float = 60.0,
             t_damping: float = 20.0, t_pd: float = 40.0, params: SimParams | None = None,
             seed: int = 0, settle: float = SETTLE, figure: str = "15",
             force: bool = False) -> PaperFigure:
    """Fig. 15 / 17: control ``fig15`` (none, damping from t_damping, + PD from t_pd) with the
    realistic sensors and ``estimator`` run causally in the loop; true y_T vs the estimate the
    PD used. ``params`` default: :func:`realistic_params`; t_damping/t_pd override its control."""
    boom = boom or load_boom(None)
    params = params or realistic_params(boom)
    params = replace(params, control=replace(params.control, t_damping=t_damping, t_pd=t_pd))
    sc = get_scenario(scenario, boom.n_segments)
    out = run_simulation(boom, sc.phi, duration, control="fig15", estimator=LoopEstimator(estimator), seed=seed,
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
    act = {"compliant": "compliant actuators", "ideal": "ideal servo",
           "hydraulic": "hydraulic actuators"}.get(actuators, actuators)
    title = (f"Paper Fig. {figure}: none -> damping ({t_damping:g} s) -> + PD ({t_pd:g} s), "
             f"realistic sensors, '{estimator}' estimate in the loop ({sc.name}, {act})")
    stem = {"15": "fig15_pose1_timeline", "17": "fig17_pose2_timeline"}.get(figure, f"fig{figure}")
    if actuators == "hydraulic":
        stem += "_hydraulic"
    fig = PaperFigure(stem, title, arrays, amps, wins,
                      info={"scenario": sc.name, "pose_deg": sc.pose_deg, "actuators": actuators,
                            "estimator": estimator, "duration": duration, "seed": seed,
                            "t_damping": t_damping, "t_pd": t_pd,
                            "estimate_amplitudes": est_amps,
                            "estimate_offset": float(np.mean(y_hat[t >= wins["none"][0]]
                                                             - y[t >= wins["none"][0]])),
                            "estimate_error_rms": err_rms})
    if path is not None:
        fig.path = _write(path, _plot_timeline(fig), force)
    return fig


def fig15_pose1(path=None, **kw) -> PaperFigure:
    """Fig. 15: :func:`timeline` in paper-pose1."""
    return timeline(path, scenario="paper-pose1", figure="15", **kw)


def fig17_pose2(path=None, **kw) -> PaperFigure:
    """Fig. 17: :func:`timeline` in paper-pose2 (the stiffer pose of Fig. 16), same gains."""
    return timeline(path, scenario="paper-pose2", figure="17", **kw)


def fig15_hydraulic(path=None, **kw) -> PaperFigure:
    """Fig. 15 with the hydraulic cylinders and valves (eq. 16-18) instead of the compliant servo."""
    return timeline(path, scenario="paper-pose1", figure="15", actuators="hydraulic", **kw)


# ---------------------------------------------------------------------------------------------
# plotting


def _key(ctrl: str) -> str:
    return ctrl.replace("+", "_")


def _two_lines(title: str) -> str:
    """Break a long title after its first colon."""
    head, sep, tail = title.partition(": ")
    return f"{head}:\n{tail}" if sep and len(title) > 80 else title


def _headroom(ax, below: float, above: float) -> None:
    """Extend the y range by fractions of it (room for legends and labels)."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo - below * (hi - lo), hi + above * (hi - lo))


def _write(path, png: bytes, force: bool) -> Path:
    from tcpest.io.atomic import write_bytes_atomic
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_bytes_atomic(path, png, force=force)


def _plot_pose1(fig: PaperFigure, phi_d_N: float, span: float) -> bytes:
    from tcpest.report.figures import WIDTH, plt, to_png
    a = fig.arrays
    t = a["t"]
    m = t >= t[-1] - span
    f, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(WIDTH, 7.6), sharex=True,
                                      constrained_layout=True,
                                      gridspec_kw={"height_ratios": [2.2, 1, 1]})
    for ctrl in CONTROLS:
        k = _key(ctrl)
        ax1.plot(t[m], a[f"y_T_{k}"][m], label=f"{ctrl} (peak-to-peak {fig.amplitudes[ctrl]:.3f} m)",
                 **_CTRL_STYLE[ctrl])
    ax1.set_ylabel(r"TCP height $y_T$ in m")
    ax1.set_title(_two_lines(fig.title))
    _headroom(ax1, 0.0, 0.22)
    ax1.legend(loc="upper center", ncol=3)
    ax2.plot(t[m], np.degrees(a["u_T"][m]), color="#2ca02c", lw=1.3,
             label=r"PD command $u_T$, eq. (20)")
    ax2.plot(t[m], np.degrees(a["u_N_damping_pd"][m]), color="#7f7f7f", lw=0.9, ls="--",
             label="whole last-joint command (damping + PD)")
    ax2.set_ylabel(r"$u_T$ in deg/s")
    _headroom(ax2, 0.0, 0.4)
    ax2.legend(loc="upper center", ncol=2)
    for ctrl in ("damping", "damping+pd"):
        ax3.plot(t[m], np.degrees(a[f"phi_N_{_key(ctrl)}"][m] - phi_d_N), label=ctrl,
                 **_CTRL_STYLE[ctrl])
    ax3.set_ylabel(r"$\varphi_N - \varphi_N^d$ in deg")
    ax3.set_xlabel("time t in s")
    _headroom(ax3, 0.0, 0.4)
    ax3.legend(loc="upper center", ncol=2, title="last joint's motion", title_fontsize=8.5)
    ax3.set_xlim(t[m][0], t[m][-1])
    return to_png(f)


def _plot_timeline(fig: PaperFigure) -> bytes:
    from tcpest.report.figures import WIDTH, color, plt, to_png
    a = fig.arrays
    t = a["t"]
    est = fig.info["estimator"]
    f, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(WIDTH, 7.6), sharex=True,
                                      constrained_layout=True,
                                      gridspec_kw={"height_ratios": [2.2, 1, 1]})
    ax1.plot(t, a["y_T"], color="black", lw=1.4, label=r"true $y_T$")
    ax1.plot(t, a["y_hat"], color=color(est), lw=1.0, label=rf"estimate $\hat y_T$ used by the PD ({est})")
    ax1.set_ylabel(r"TCP height $y_T$ in m")
    ax1.set_title(_two_lines(fig.title))
    lo = min(np.min(a["y_T"]), np.min(a["y_hat"]))
    hi = max(np.max(a["y_T"]), np.max(a["y_hat"]))
    ax1.set_ylim(lo - 0.25 * (hi - lo), hi + 0.25 * (hi - lo))
    ax1.legend(loc="lower right", ncol=2)
    starts = {"none": 0.0, "damping": fig.info["t_damping"], "damping+pd": fig.info["t_pd"]}
    for ph, (w0, w1) in fig.windows.items():
        x0 = starts[ph]
        for ax in (ax1, ax2, ax3):
            if x0 > 0:
                ax.axvline(x0, color="#555555", ls="--", lw=0.9)
        ax1.axvspan(w0, min(w1, t[-1]), color="#cccccc", alpha=0.25, lw=0)
        ax1.text(0.5 * (x0 + min(w1, t[-1])), hi + 0.12 * (hi - lo),
                 f"{ph}\np2p {fig.amplitudes[ph]:.3f} m", ha="center", va="center", fontsize=9)
    ax2.plot(t, a["y_hat"] - a["y_T"], color=color(est), lw=0.9)
    ax2.set_ylabel("estimate error\n" + r"$\hat y_T - y_T$ in m")
    ax3.plot(t, np.degrees(a["u_N"]), color="#7f7f7f", lw=0.9)
    ax3.set_ylabel("last-joint command\n" + r"$u_N$ in deg/s")
    ax3.set_xlabel("time t in s (shaded: stretch of the peak-to-peak amplitude)")
    ax3.set_xlim(t[0], t[-1])
    return to_png(f)


# ---------------------------------------------------------------------------------------------
# regenerate reports/paper


def make_all(out_dir, *, duration: float = 60.0, hydraulic: bool = True, force: bool = False,
             boom: Boom | None = None) -> list[PaperFigure]:
    """Draw every figure into ``out_dir`` (PNG) and write ``out_dir/README.md`` with the amplitudes.

    Timelines run ``duration`` s (switching at 1/3 and 2/3), Fig. 4 runs 2 x ``duration``."""
    from tcpest.io.atomic import write_text_atomic
    out_dir = Path(out_dir)
    boom = boom or load_boom(None)
    t_d, t_p = duration / 3.0, 2.0 * duration / 3.0
    jobs = [(pose1_ideal_measurement, {}), (fig15_pose1, {}), (fig17_pose2, {})]
    if hydraulic:
        jobs.append((fig15_hydraulic, {}))
    from tcpest.io.atomic import check_writable
    for fn, _ in jobs:  # fail before minutes of simulation
        check_writable(out_dir / f"{_stem_of(fn)}.png", force)
    check_writable(out_dir / "README.md", force)
    figs = []
    for fn, kw in jobs:
        if fn is pose1_ideal_measurement:
            kw = dict(kw, duration=2.0 * duration)  # the uncontrolled boom settles slowly
        else:
            kw = dict(kw, duration=duration, t_damping=t_d, t_pd=t_p)
        stem = _stem_of(fn)
        print(f"paper figure {stem} ...", file=sys.stderr)
        figs.append(fn(out_dir / f"{stem}.png", boom=boom, force=force, **kw))
    write_text_atomic(out_dir / "README.md", readme(figs), force=force)
    return figs


def _stem_of(fn) -> str:
    return {pose1_ideal_measurement: "fig04_pose1_ideal_measurement",
            fig15_pose1: "fig15_pose1_timeline", fig17_pose2: "fig17_pose2_timeline",
            fig15_hydraulic: "fig15_pose1_timeline_hydraulic"}[fn]


def readme(figs: list[PaperFigure]) -> str:
    """Markdown listing each figure with its measured amplitudes."""
    lines = ["# The paper's simulator figures", "",
             "Generated by `python -m tcpest.report.paper_figures --out reports/paper --force` "
             "(or `sh reports/make_paper_figures.sh`) from fresh simulations of the default "
             "synthetic boom (tcpest.sim.simulate.run_simulation, seed 0). Peak-to-peak = "
             f"max - min of the true TCP height y_T over the last {SETTLE:g} s of each control "
             "phase (the shaded stretches; transients after switching left out).", ""]
    for f in figs:
        i = f.info
        lines += [f"## {f.title}", "", f"![{f.name}]({f.name}.png)", "",
                  f"- scenario {i['scenario']} ({', '.join(f'{v:g}' for v in i['pose_deg'])} deg), "
                  f"{i['actuators']} actuators, height for the PD: {i['estimator']}, "
                  f"{i['duration']:g} s",
                  "", "| control phase | stretch (s) | peak-to-peak y_T (m) |", "|---|---|---|"]
        for ph, amp in f.amplitudes.items():
            w0, w1 = f.windows[ph]
            lines.append(f"| {ph} | {w0:.0f}-{min(w1, i['duration']):.0f} | {amp:.3f} |")
        if "estimate_error_rms" in i:
            lines += ["", f"Estimate ({i['estimator']}) vs truth: mean offset "
                      f"{i['estimate_offset']:+.3f} m; peak-to-peak of the estimate per phase "
                      + ", ".join(f"{k} {v:.3f} m" for k, v in i["estimate_amplitudes"].items())
                      + "; RMS of the error about its mean "
                      + ", ".join(f"{k} {v:.3f} m" for k, v in i["estimate_error_rms"].items())
                      + "."]
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    from tcpest.errors import TcpestError
    ap = argparse.ArgumentParser(prog="python -m tcpest.report.paper_figures",
                                 description="Draw the paper's simulator figures (Fig. 4, 15, 17, "
                                             "hydraulic Fig. 15) into a folder with a README.md.")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder, e.g. reports/paper")
    ap.add_argument("--duration", type=float, default=60.0, metavar="S",
                    help="seconds per timeline run (default 60, switching at 1/3 and 2/3; "
                         "Fig. 4 runs twice as long)")
    ap.add_argument("--no-hydraulic", action="store_true", help="skip the hydraulic Fig. 15")
    ap.add_argument("--force", action="store_true", help="overwrite existing files")
    args = ap.parse_args(argv)
    try:
        figs = make_all(args.out, duration=args.duration, hydraulic=not args.no_hydraulic,
                        force=args.force)
    except TcpestError as exc:
        print(f"paper_figures: error: {exc}", file=sys.stderr)
        return 2
    for f in figs:
        print(f"{f.path}: " + ", ".join(f"{k} {v:.3f} m" for k, v in f.amplitudes.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
