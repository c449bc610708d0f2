"""Drawing of the paper's simulator figures (Fig. 4, 15, 17) and their README, from the arrays
of a :class:`tcpest.sim.paper.PaperFigure` (any object with ``name``, ``kind``, ``title``,
``arrays``, ``amplitudes``, ``windows`` and ``info``); nothing is simulated here.

:func:`figure_png` renders one figure to PNG bytes with the helpers of
:mod:`tcpest.report.figures` (Agg); :func:`paper_readme` lists the figures with their measured
peak-to-peak amplitudes in Markdown.
"""
from __future__ import annotations

import numpy as np

from tcpest.report.figures import WIDTH, color, plt, to_png

_CTRL_STYLE = {"none": dict(color="#d62728", lw=1.2), "damping": dict(color="#1f77b4", lw=1.2),
               "damping+pd": dict(color="#2ca02c", lw=1.5)}


def figure_png(fig) -> bytes:
    """PNG bytes of a paper figure, by its ``kind``."""
    draw = {"ideal_measurement": ideal_measurement_png, "timeline": timeline_png}.get(fig.kind)
    if draw is None:
        raise ValueError(f"unknown paper figure kind {fig.kind!r}")
    return draw(fig)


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


def ideal_measurement_png(fig) -> bytes:
    """Fig. 4 (``fig.kind`` "ideal_measurement"): y_T per control over the last ``info["span"]`` s,
    the PD command u_T (eq. 20) and the last joint's motion phi_N - phi_N^d beneath; PNG bytes."""
    a = fig.arrays
    span = fig.info["span"]
    phi_d_N = np.radians(fig.info["pose_deg"][-1])
    t = a["t"]
    m = t >= t[-1] - span
    f, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(WIDTH, 7.6), sharex=True,
                                      constrained_layout=True,
                                      gridspec_kw={"height_ratios": [2.2, 1, 1]})
    for ctrl in fig.amplitudes:  # none, damping, damping+pd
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


def timeline_png(fig) -> bytes:
    """Fig. 15 / 17 (``fig.kind`` "timeline"): true y_T and the estimate the PD used with the
    control phases and their amplitude stretches, the estimate error and the last joint's
    command; PNG bytes."""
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


def paper_readme(figs, *, settle: float) -> str:
    """Markdown listing each figure with its measured amplitudes (``settle``: the stretch in s
    at the end of a phase they were measured over)."""
    lines = ["# The paper's simulator figures", "",
             "Generated by `tcpest paper-figures --out reports/paper --force` "
             "(or `sh reports/make_paper_figures.sh`) from fresh simulations of the default "
             "synthetic boom (tcpest.sim.paper, seed 0). Peak-to-peak = "
             f"max - min of the true TCP height y_T over the last {settle:g} s of each control "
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
