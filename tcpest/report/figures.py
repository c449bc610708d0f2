"""Report figures in the style of the paper (Agg backend); with paper_figures.py the only matplotlib of tcpest.

Every function takes arrays (no files, no estimators) and returns a Figure; :func:`to_png`
renders it. Heights in m, inclinations in deg, rates in deg/s, accelerations in m/s^2.
"""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 100
WIDTH = 10.0  # in
TRUTH_STYLE = dict(color="black", lw=1.6, label="truth")
_COLORS = {
    "accel": "#d62728", "accel_lp": "#ff7f0e", "observer": "#1f77b4", "cf": "#2ca02c",
    "cf3": "#17becf", "ekf_attitude": "#9467bd", "ekf": "#8c564b", "ekf_rts": "#e377c2",
}
_EXTRA = ["#7f7f7f", "#bcbd22", "#393b79", "#637939", "#8c6d31", "#843c39"]

plt.rcParams.update({
    "axes.grid": True, "grid.alpha": 0.35, "font.size": 9.5, "axes.titlesize": 10.5,
    "legend.fontsize": 8.5, "legend.framealpha": 0.85, "figure.dpi": DPI,
})


def color(name: str, i: int = 0) -> str:
    """The colour of a pipeline in every figure."""
    return _COLORS.get(name, _EXTRA[i % len(_EXTRA)])


def to_png(fig, dpi: int = DPI, colors: int = 192) -> bytes:
    """Render a figure to PNG bytes (palette PNG of ``colors`` colours, ~3x smaller) and close it."""
    from PIL import Image  # matplotlib's own dependency
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)  # constrained layout: no second "tight" draw
    plt.close(fig)
    if not colors:
        return buf.getvalue()
    buf.seek(0)
    img = Image.open(buf).convert("RGB").quantize(colors=colors, method=Image.Quantize.MEDIANCUT,
                                                  dither=Image.Dither.NONE)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=True)
    return out.getvalue()


def _zoom_window(t, warmup, span=20.0):
    """A window of ``span`` s after the warm-up (the paper plots ~20 s stretches)."""
    t0 = min(max(t[0], t[0] + warmup), t[-1])
    t1 = min(t0 + span, t[-1])
    if t1 - t0 < 0.5 * min(span, t[-1] - t[0]):
        t0 = max(t[0], t[-1] - span)
        t1 = t[-1]
    return t0, t1


def _pad_slice(mask):
    """The slice covering a boolean window mask plus one sample either side."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return slice(None)
    return slice(max(idx[0] - 1, 0), idx[-1] + 2)


def _ylim_from(ax, arrays, mask, pad=0.08):
    vals = [np.asarray(a)[mask] for a in arrays if a is not None]
    vals = [v[np.isfinite(v)] for v in vals]
    vals = [v for v in vals if v.size]
    if not vals:
        return
    lo = min(float(v.min()) for v in vals)
    hi = max(float(v.max()) for v in vals)
    span = hi - lo if hi > lo else max(abs(hi), 1e-3)
    ax.set_ylim(lo - pad * span, hi + pad * span)


def _warmup_shade(ax, t, warmup):
    if warmup > 0 and t[0] + warmup > t[0]:
        ax.axvspan(t[0], min(t[0] + warmup, t[-1]), color="0.85", alpha=0.5, lw=0,
                   label=f"warm-up ({warmup:g} s, excluded from statistics)")


def tcp_height(t, series: dict, truth=None, warmup=0.0, title="TCP height"):
    """TCP height y_T of every pipeline against the truth (paper Fig. 8, 12, 14).

    Top: whole log; bottom: a 20 s window after the warm-up.
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(WIDTH, 6.4), constrained_layout=True)
    t0, t1 = _zoom_window(t, warmup)
    zoom = (t >= t0) & (t <= t1)
    after = t >= t[0] + warmup
    zs = _pad_slice(zoom)
    for ax, mask, sl in ((a1, after, slice(None)), (a2, zoom, zs)):
        if truth is not None:
            ax.plot(t[sl], truth[sl], **TRUTH_STYLE)
        for i, (name, y) in enumerate(series.items()):
            ax.plot(t[sl], y[sl], color=color(name, i), lw=1.0, label=name, alpha=0.9)
        ax.set_xlabel("time t in s")
        ax.set_ylabel("TCP height $y_T$ in m")
        _ylim_from(ax, [truth, *series.values()], mask)
    _warmup_shade(a1, t, warmup)
    a1.set_xlim(t[0], t[-1])
    a2.set_xlim(t0, t1)
    a1.set_title(f"{title}: whole log (y range after the warm-up)")
    a2.set_title(f"{title}: {t0:.0f}-{t1:.0f} s")
    a1.legend(loc="upper right", ncol=4)
    return fig


def segment_inclination(t, i, theta_accel, theta_obs, theta_true, f_xi, f_zeta, omega, warmup=0.0,
                        extra: dict | None = None):
    """Segment i: inclination from the accelerometers alone, the observer and truth, with the
    measured accelerations and angular rate beneath (paper Fig. 10, 11). Angles in deg."""
    rows = 1 + 2 * (f_xi is not None) + (omega is not None)
    fig, axes = plt.subplots(rows, 1, figsize=(WIDTH, 2.0 * rows + 1.2), sharex=True,
                             constrained_layout=True, squeeze=False)
    axes = axes[:, 0]
    t0, t1 = _zoom_window(t, warmup, span=30.0)
    sl = _pad_slice((t >= t0) & (t <= t1))
    cut = lambda a: None if a is None else np.asarray(a)[sl]
    t, theta_accel, theta_obs, theta_true, f_xi, f_zeta, omega = map(
        cut, (t, theta_accel, theta_obs, theta_true, f_xi, f_zeta, omega))
    extra = {k: cut(v) for k, v in (extra or {}).items()}
    zoom = (t >= t0) & (t <= t1)
    deg = np.degrees
    ax = axes[0]
    if theta_accel is not None:
        ax.plot(t, deg(theta_accel), color=color("accel"), lw=0.8, alpha=0.8,
                label=r"accelerometer only $\vartheta_{a}$ (eq. 25)")
    for k, (name, th) in enumerate((extra or {}).items()):
        ax.plot(t, deg(th), color=color(name, k), lw=1.0, label=name)
    if theta_obs is not None:
        ax.plot(t, deg(theta_obs), color=color("observer"), lw=1.3, label=r"observer $\hat\vartheta$ (eq. 27)")
    if theta_true is not None:
        ax.plot(t, deg(theta_true), color="black", lw=1.3, ls="--", label=r"truth $\vartheta$")
    ax.set_ylabel(rf"inclination $\vartheta_{i}$ in deg")
    ax.set_title(f"Segment {i}: inclination, {t0:.0f}-{t1:.0f} s")
    ax.legend(loc="upper right", ncol=2)
    arrays = [theta_obs, theta_true] if (theta_obs is not None or theta_true is not None) else [theta_accel]
    _ylim_from(ax, [deg(a) for a in arrays if a is not None] + (
        [deg(theta_accel)] if theta_accel is not None else []), zoom)
    r = 1
    if f_xi is not None:
        for arr, lab, col in ((f_xi, r"$f_\xi$", "#1f77b4"), (f_zeta, r"$f_\zeta$", "#d62728")):
            ax = axes[r]
            ax.plot(t, arr, color=col, lw=0.8, label=f"measured {lab}")
            ax.set_ylabel(f"{lab} in m/s$^2$")
            ax.legend(loc="upper right")
            _ylim_from(ax, [arr], zoom)
            r += 1
    if omega is not None:
        ax = axes[r]
        ax.plot(t, np.degrees(omega), color="#2ca02c", lw=0.8, label=r"gyro $\omega_g$")
        ax.set_ylabel("angular rate in deg/s")
        ax.legend(loc="upper right")
        _ylim_from(ax, [np.degrees(omega)], zoom)
    axes[-1].set_xlabel("time t in s")
    axes[-1].set_xlim(t0, t1)
    return fig


def error_over_time(t, errors: dict, warmup=0.0, ylabel="TCP height error in m",
                    title="TCP height error $\\hat y_T - y_T$"):
    """Error of every pipeline over time, one panel per pipeline, each with its own y range
    (99.9 % of its |error| after the warm-up) so small errors stay readable."""
    n = max(len(errors), 1)
    fig, axes = plt.subplots(n, 1, figsize=(WIDTH, 1.55 * n + 0.9), sharex=True,
                             constrained_layout=True, squeeze=False)
    axes = axes[:, 0]
    after = t >= t[0] + warmup
    for k, (ax, (name, e)) in enumerate(zip(axes, errors.items())):
        e = np.asarray(e, float)
        v = np.abs(e[after])
        v = v[np.isfinite(v)]
        lim = float(np.percentile(v, 99.9)) * 1.15 if v.size else 1.0
        lim = lim if lim > 0 else 1e-3
        ax.plot(t, e, color=color(name, k), lw=0.8)
        ax.axhline(0, color="black", lw=0.6)
        _warmup_shade(ax, t, warmup)
        rms = float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")
        ax.text(0.005, 0.92, f"{name}  (rms {100 * rms:.2f} cm)", transform=ax.transAxes, va="top",
                fontweight="bold", bbox=dict(fc="white", ec="none", alpha=0.8))
        ax.set_ylim(-lim, lim)
        ax.set_ylabel("in m")
    axes[0].set_title(f"{title}, {ylabel} (own y range per panel: 99.9 % of |value| after the warm-up)")
    axes[-1].set_xlabel("time t in s")
    axes[-1].set_xlim(t[0], t[-1])
    return fig


def error_boxplot(errors: dict, ylabel="TCP height error in m", title="Error distribution per pipeline"):
    """Box plots of the errors of each pipeline (whiskers 1.5 IQR, outliers not drawn)."""
    fig, ax = plt.subplots(figsize=(WIDTH, 4.0), constrained_layout=True)
    names = list(errors)
    data = [np.asarray(errors[n])[np.isfinite(errors[n])] for n in names]
    bp = ax.boxplot(data, showfliers=False, patch_artist=True, widths=0.55)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=15 if len(names) > 6 else 0)
    for k, (patch, name) in enumerate(zip(bp["boxes"], names)):
        patch.set_facecolor(color(name.split(" ")[0], k))
        patch.set_alpha(0.55)
    for k, d in enumerate(data, 1):
        if d.size:
            ax.plot(k, float(np.sqrt(np.mean(d ** 2))), marker="D", color="black", ms=5,
                    label="rmse" if k == 1 else None)
    ax.axhline(0, color="black", lw=0.6)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title} (box: quartiles, whiskers: 1.5 IQR, diamond: rmse)")
    if data and any(d.size for d in data):
        ax.legend(loc="upper right")
    return fig


def psd(spectra: dict, f_pump: float | None = None, pump_note: str = "", movement: tuple | None = None,
        fmax: float = 10.0):
    """PSD of the TCP movement and of each pipeline's error, pumping frequency marked.

    ``spectra``: name -> (f, p) of the errors; ``movement``: (f, p) of the (true) TCP height.
    """
    fig, ax = plt.subplots(figsize=(WIDTH, 4.6), constrained_layout=True)
    if movement is not None and movement[0].size:
        f, p = movement
        m = (f > 0) & (f <= fmax)
        ax.semilogy(f[m], p[m], **{**TRUTH_STYLE, "label": "TCP movement $y_T$"})
    for k, (name, (f, p)) in enumerate(spectra.items()):
        m = (f > 0) & (f <= fmax)
        if m.any():
            ax.semilogy(f[m], p[m], color=color(name.split(" ")[0], k), lw=1.0, label=name)
    tops = [float(np.max(p[(f > 0) & (f <= fmax)])) for f, p in [*spectra.values(), *([movement] if movement else [])]
            if np.any((f > 0) & (f <= fmax))]
    lows = [float(np.percentile(p[(f > 0) & (f <= fmax)], 5)) for f, p in spectra.values()
            if np.any((f > 0) & (f <= fmax))]
    if tops:
        top = max(tops) * 3
        bottom = max(min(lows) / 3 if lows else top * 1e-9, top * 1e-10)
        ax.set_ylim(bottom, top)
    if f_pump:
        ax.axvline(f_pump, color="0.3", ls=":", lw=1.4)
        for h in (2, 3):
            if h * f_pump < fmax:
                ax.axvline(h * f_pump, color="0.6", ls=":", lw=0.9)
        ax.text(f_pump, 0.98, f"  pumping {f_pump:.3g} Hz{pump_note}", transform=ax.get_xaxis_transform(),
                va="top", fontsize=8.5, color="0.2")
    ax.set_xscale("log")
    ax.set_xlim(0.02, fmax)
    ax.set_xlabel("frequency in Hz")
    ax.set_ylabel(r"PSD in m$^2$/Hz")
    ax.set_title("Power spectral density (Welch, Hann); dotted: pumping frequency and harmonics")
    ax.legend(loc="lower left", ncol=2)
    return fig


def bias_over_time(t, biases: dict, warmup: float = 0.0):
    """Gyro bias estimates in deg/s, one panel per segment; ``biases``: segment -> {pipeline: (n,) rad/s}.

    The y range covers the values after the warm-up (start-up transients may leave it).
    """
    segs = list(biases)
    fig, axes = plt.subplots(len(segs), 1, figsize=(WIDTH, 1.7 * len(segs) + 1.0), sharex=True,
                             constrained_layout=True, squeeze=False)
    axes = axes[:, 0]
    after = t >= t[0] + warmup
    for ax, seg in zip(axes, segs):
        for k, (name, b) in enumerate(biases[seg].items()):
            ax.plot(t, np.degrees(b), lw=1.1, color=color(name, k), label=name)
        _ylim_from(ax, [np.degrees(b) for b in biases[seg].values()], after, pad=0.25)
        _warmup_shade(ax, t, warmup)
        ax.set_ylabel(f"$\\hat b_{{g,{seg}}}$ in deg/s")
    axes[0].legend(loc="upper right", ncol=min(5, len(biases[segs[0]]) + 1))
    axes[0].set_title("Gyro bias estimates per segment (observer state of eq. 27b, EKF bias states); "
                      "y range after the warm-up")
    axes[-1].set_xlabel("time t in s")
    axes[-1].set_xlim(t[0], t[-1])
    return fig


#: Smallest half-width of the sample-interval histogram's x range, as a fraction of the nominal period.
MIN_INTERVAL_HALF_WIDTH = 0.05


def sample_intervals(dt: np.ndarray, nominal: float):
    """Histogram of the sample intervals in ms (log counts), nominal period marked.

    Intervals >= 1.5 nominal (gaps) are counted in the legend, not drawn, so the jitter of the
    regular intervals stays visible.
    """
    fig, ax = plt.subplots(figsize=(WIDTH, 3.2), constrained_layout=True)
    d = np.asarray(dt, float)
    d = d[np.isfinite(d)]
    long_ = d[d >= 1.5 * nominal]
    reg = d[d < 1.5 * nominal] * 1e3
    if reg.size:
        # centred on the nominal period; at least +-MIN_INTERVAL_HALF_WIDTH of it, so a uniform
        # log (float noise of ~1e-13 s) shows one narrow bar, not noise stretched into a spread
        nom = nominal * 1e3
        half = max(1.1 * float(np.max(np.abs(reg - nom))), MIN_INTERVAL_HALF_WIDTH * nom)
        lo, hi = nom - half, nom + half
        ax.hist(reg, bins=60, range=(lo, hi), color="#1f77b4", alpha=0.8, log=True,
                label=f"{reg.size} intervals < 1.5 nominal")
        ax.set_ylim(bottom=0.7)
        ax.ticklabel_format(axis="x", useOffset=False)
    ax.axvline(nominal * 1e3, color="black", ls="--", lw=1.0, label=f"nominal {nominal * 1e3:.4g} ms")
    if long_.size:
        ax.plot([], [], " ", label=f"{long_.size} longer interval(s) (gaps) not drawn, "
                                   f"max {long_.max():.3g} s")
    ax.set_xlabel("sample interval in ms")
    ax.set_ylabel("count")
    ax.set_title("Sample-interval histogram of the time base")
    ax.legend(loc="upper right")
    return fig


def cycle_amplitude(series: dict, f_pump: float):
    """TCP movement amplitude (peak-to-peak) per pumping cycle; ``series``: name -> (t_mid, amp)."""
    fig, ax = plt.subplots(figsize=(WIDTH, 3.8), constrained_layout=True)
    for k, (name, (tm, a)) in enumerate(series.items()):
        style = TRUTH_STYLE if name == "truth" else dict(color=color(name, k), lw=1.0, label=name)
        ax.plot(tm, np.asarray(a) * 100, marker=".", ms=3, **{**style, "label": name})
    ax.set_xlabel("time t in s (cycle centre)")
    ax.set_ylabel("peak-to-peak $y_T$ in cm")
    ax.set_title(f"TCP movement amplitude per pumping cycle (period {1 / f_pump:.3g} s)")
    ax.set_ylim(bottom=0)
    # outside the axes, right of them: the per-cycle points fill the whole plot area
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return fig


def nis_over_time(t, nis_norm: dict, band: tuple[float, float] | None = None, window_s: float = 10.0):
    """EKF normalised innovation squared divided by its dof, as running means (log y).

    ``nis_norm``: name -> (n,) running mean of NIS/dof; ``band``: the chi-square 95 % band of
    such a mean for a consistent filter.
    """
    fig, ax = plt.subplots(figsize=(WIDTH, 3.8), constrained_layout=True)
    for k, (name, v) in enumerate(nis_norm.items()):
        ax.plot(t, v, lw=1.1, color=color(name, k), label=f"{name} ({window_s:g} s mean)")
    ax.axhline(1.0, color="black", lw=0.9, ls="--", label="consistent filter: 1")
    if band:
        ax.axhspan(band[0], band[1], color="green", alpha=0.12, lw=0, label="95 % band of the mean")
    ax.set_yscale("log")
    ax.set_xlabel("time t in s")
    ax.set_ylabel("NIS / dof (dimensionless)")
    ax.set_xlim(t[0], t[-1])
    ax.set_title("EKF innovation consistency: normalised innovation squared per measurement dof")
    ax.legend(loc="best", ncol=2)
    return fig


def per_pipeline_boxes(groups: dict, ylabel: str, title: str):
    """One panel per pipeline with a box per group (e.g. per log or per run)."""
    names = list(groups)
    n = max(len(names), 1)
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH, 3.2 * rows + 0.4), constrained_layout=True,
                             squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for k, (ax, name) in enumerate(zip(axes.flat, names)):
        labels = list(groups[name])
        data = [np.asarray(groups[name][g])[np.isfinite(groups[name][g])] for g in labels]
        bp = ax.boxplot(data, showfliers=False, patch_artist=True)
        for p in bp["boxes"]:
            p.set_facecolor(color(name, k))
            p.set_alpha(0.55)
        ax.set_xticks(range(1, len(labels) + 1), [_short(lbl) for lbl in labels],
                      rotation=30 if len(labels) > 3 else 0, ha="right" if len(labels) > 3 else "center")
        ax.axhline(0, color="black", lw=0.6)
        ax.set_title(name)
        ax.set_ylabel(ylabel)
    fig.suptitle(title)
    return fig


def _short(label: str, n: int = 18) -> str:
    return label if len(label) <= n else label[: n - 1] + "…"
