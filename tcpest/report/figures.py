"""Report figures in the style of the paper (Agg backend); with paper_figures.py the only matplotlib of tcpest.

Every function takes arrays (no files, no estimators) and returns a Figure; :func:`to_png`
renders it. Heights in m, inclinations in deg, rates in deg/s, accelerations in m/s^2. Axis
labels read "quantity / unit"; each pipeline keeps its colour (:mod:`tcpest.report.palette`);
legends sit outside the axes so they never cover data.
"""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from tcpest.report.analysis import interval_histogram  # noqa: E402
from tcpest.report.palette import EXACT_COLORS, TRUTH_COLOR, pipeline_color  # noqa: E402

DPI = 100
WIDTH = 10.0  # in
#: above every pipeline's line (matplotlib lines are at zorder 2): the truth is never buried
TRUTH_Z = 3
TRUTH_STYLE = dict(color=TRUTH_COLOR, lw=1.6, label="truth", zorder=TRUTH_Z)
#: Colours of the raw sensor channels (not pipelines) in the inclination figures.
CHANNEL_COLORS = {"f_xi": "#1F4E79", "f_zeta": "#7F2704", "omega": "#3B6E22"}

plt.rcParams.update({
    "axes.grid": True, "grid.alpha": 0.35, "font.size": 9.5, "axes.titlesize": 10.5,
    "legend.fontsize": 8.5, "legend.framealpha": 0.85, "figure.dpi": DPI,
})


def color(name: str) -> str:
    """The colour of a pipeline in every figure (fixed by its name)."""
    return pipeline_color(name)


def _legend_right(ax, **kw):
    """Legend outside the axes, right of them (constrained layout makes room)."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def _plain(v: float) -> str:
    """A tick value as a plain decimal (0.05, 2, 300), never 5x10^-2."""
    return np.format_float_positional(float(v), precision=6, trim="-")


def to_png(fig, dpi: int = DPI, colors: int = 192) -> bytes:
    """Render a figure to PNG bytes (palette PNG of ``colors`` colours, ~3x smaller) and close it.

    The palette holds every pipeline colour, the truth's black and white exactly, the rest from
    a median cut of the image: a pipeline with few pixels (a line under the truth, a legend
    swatch) keeps its own colour instead of a neighbour's."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)  # constrained layout: no second "tight" draw
    plt.close(fig)
    if not colors:
        return buf.getvalue()
    buf.seek(0)
    rgb = Image.open(buf).convert("RGB")
    exact = [tuple(int(255 * c + 0.5) for c in matplotlib.colors.to_rgb(h)) for h in EXACT_COLORS]
    cut = rgb.quantize(colors=max(colors - len(exact), 2), method=Image.Quantize.MEDIANCUT,
                       dither=Image.Dither.NONE)
    n_cut = len(cut.getpalette()) // 3
    pal = exact + [tuple(cut.getpalette()[3 * k:3 * k + 3]) for k in range(n_cut)]
    pal_img = Image.new("P", (1, 1))
    pal_img.putpalette([v for c in pal[:256] for v in c])
    img = rgb.quantize(palette=pal_img, dither=Image.Dither.NONE)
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


def tcp_height(t, series: dict, truth=None, warmup=0.0, title="TCP height", reference=None):
    """TCP height y_T of every pipeline against the truth (paper Fig. 8, 12, 14).

    Top: whole log; bottom: a 20 s window after the warm-up. One legend, right of the panels.
    ``reference``: (t on the log's clock, y) of a reference instrument, drawn as points.
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(WIDTH, 6.4), constrained_layout=True)
    t0, t1 = _zoom_window(t, warmup)
    zoom = (t >= t0) & (t <= t1)
    after = t >= t[0] + warmup
    zs = _pad_slice(zoom)
    for ax, mask, sl in ((a1, after, slice(None)), (a2, zoom, zs)):
        if truth is not None:
            ax.plot(t[sl], truth[sl], **TRUTH_STYLE)
        for name, y in series.items():
            ax.plot(t[sl], y[sl], color=color(name), lw=1.0, label=name, alpha=0.9)
        if reference is not None:
            tr, yr = (np.asarray(a, float) for a in reference)
            inside = (tr >= t[sl][0]) & (tr <= t[sl][-1])
            ax.plot(tr[inside], yr[inside], ls="none", marker=".", ms=2.5 if ax is a1 else 4,
                    color=TRUTH_COLOR, label="reference instrument", zorder=TRUTH_Z + 0.5)
        ax.set_xlabel("time t / s")
        ax.set_ylabel("TCP height $y_T$ / m")
        _ylim_from(ax, [truth, *series.values()], mask)
    _warmup_shade(a1, t, warmup)
    a1.set_xlim(t[0], t[-1])
    a2.set_xlim(t0, t1)
    a1.set_title(f"{title}: whole log (y range after the warm-up)")
    a2.set_title(f"{title}: {t0:.0f}-{t1:.0f} s")
    _legend_right(a1)
    return fig


def segment_inclination(t, i, curves, theta_true, f_xi, f_zeta, omega, warmup=0.0):
    """Segment i: the inclination estimates ``curves`` (in drawing order, (pipeline, label,
    line width, alpha, theta, sets the y range)) and truth, with the measured accelerations and
    angular rate beneath (paper Fig. 10, 11). Angles in deg."""
    rows = 1 + 2 * (f_xi is not None) + (omega is not None)
    fig, axes = plt.subplots(rows, 1, figsize=(WIDTH, 2.0 * rows + 1.2), sharex=True,
                             constrained_layout=True, squeeze=False)
    axes = axes[:, 0]
    t0, t1 = _zoom_window(t, warmup, span=30.0)
    sl = _pad_slice((t >= t0) & (t <= t1))
    cut = lambda a: None if a is None else np.asarray(a)[sl]
    t, theta_true, f_xi, f_zeta, omega = map(cut, (t, theta_true, f_xi, f_zeta, omega))
    zoom = (t >= t0) & (t <= t1)
    deg = np.degrees
    ax = axes[0]
    limits = []
    for name, label, lw, alpha, th, sets_range in curves:
        ax.plot(t, deg(cut(th)), color=color(name), lw=lw, alpha=alpha, label=label)
        limits += [deg(cut(th))] * sets_range
    if theta_true is not None:
        ax.plot(t, deg(theta_true), color=TRUTH_COLOR, lw=1.3, ls="--", label=r"truth $\vartheta$",
                zorder=TRUTH_Z)
        limits.append(deg(theta_true))
    ax.set_ylabel(rf"inclination $\vartheta_{i}$ / deg")
    ax.set_title(f"Segment {i}: inclination, {t0:.0f}-{t1:.0f} s")
    _legend_right(ax)
    _ylim_from(ax, limits, zoom)
    r = 1
    if f_xi is not None:
        for arr, lab, key in ((f_xi, r"$f_\xi$", "f_xi"), (f_zeta, r"$f_\zeta$", "f_zeta")):
            ax = axes[r]
            ax.plot(t, arr, color=CHANNEL_COLORS[key], lw=0.8)
            ax.set_ylabel(f"measured {lab} / (m/s$^2$)")
            _ylim_from(ax, [arr], zoom)
            r += 1
    if omega is not None:
        ax = axes[r]
        ax.plot(t, np.degrees(omega), color=CHANNEL_COLORS["omega"], lw=0.8)
        ax.set_ylabel(r"gyro $\omega_g$ / (deg/s)")
        _ylim_from(ax, [np.degrees(omega)], zoom)
    axes[-1].set_xlabel("time t / s")
    axes[-1].set_xlim(t0, t1)
    return fig


def error_limits(values, margin: float = 0.1) -> tuple[float, float]:
    """y limits covering every finite value and 0, with ``margin`` of the span on either side."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    lo = min(float(v.min()), 0.0) if v.size else -1e-3
    hi = max(float(v.max()), 0.0) if v.size else 1e-3
    span = hi - lo if hi > lo else 1e-3
    return lo - margin * span, hi + margin * span


def error_over_time(t, errors: dict, warmup=0.0, ylabel="TCP height error / m",
                    title="TCP height error $\\hat y_T - y_T$ per pipeline"):
    """Error of every pipeline over time, one panel per pipeline (name and rms in its legend),
    each with its own y range: every value after the warm-up plus a margin (start-up transients
    inside the shaded warm-up may leave it). One title for the figure."""
    n = max(len(errors), 1)
    fig, axes = plt.subplots(n, 1, figsize=(WIDTH, 1.6 * n + 0.9), sharex=True,
                             constrained_layout=True, squeeze=False)
    axes = axes[:, 0]
    after = t >= t[0] + warmup
    for ax, (name, e) in zip(axes, errors.items()):
        e = np.asarray(e, float)
        v = e[after]
        v = v[np.isfinite(v)]
        rms = float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")
        ax.plot(t, e, color=color(name), lw=0.8, label=f"{name}\nrms {100 * rms:.2f} cm")
        ax.axhline(0, color="black", lw=0.6)
        _warmup_shade(ax, t, warmup)
        ax.set_ylim(*error_limits(v))
        ax.set_ylabel(ylabel)
        handles, labels = ax.get_legend_handles_labels()
        _legend_right(ax, handles=handles[:1], labels=labels[:1])
    fig.suptitle(f"{title} (y range per panel: every value after the warm-up)")
    axes[-1].set_xlabel("time t / s")
    axes[-1].set_xlim(t[0], t[-1])
    return fig


def error_boxplot(errors: dict, ylabel="TCP height error / m", title="Error distribution per pipeline"):
    """Box plots of the errors of each pipeline (whiskers 1.5 IQR, outliers not drawn)."""
    fig, ax = plt.subplots(figsize=(WIDTH, 4.0), constrained_layout=True)
    names = list(errors)
    data = [np.asarray(errors[n])[np.isfinite(errors[n])] for n in names]
    bp = ax.boxplot(data, showfliers=False, patch_artist=True, widths=0.55)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=15 if len(names) > 6 else 0)
    for patch, name in zip(bp["boxes"], names):
        patch.set_facecolor(color(name.split(" ")[0]))
        patch.set_alpha(0.55)
    for k, d in enumerate(data, 1):
        if d.size:
            ax.plot(k, float(np.sqrt(np.mean(d ** 2))), marker="D", color="black", ms=5)
    ax.axhline(0, color="black", lw=0.6)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title} (box: quartiles, whiskers: 1.5 IQR, diamond: rmse)")
    return fig


def psd(spectra: dict, f_pump: float | None = None, pump_note: str = "", movement: tuple | None = None,
        fmax: float = 10.0):
    """PSD of the TCP movement and of each pipeline's error, pumping frequency marked.

    ``spectra``: name -> (f, p) of the errors ("<pipeline> error"); ``movement``: (f, p) of the
    (true) TCP height.
    """
    fig, ax = plt.subplots(figsize=(WIDTH, 4.6), constrained_layout=True)
    if movement is not None and movement[0].size:
        f, p = movement
        m = (f > 0) & (f <= fmax)
        ax.semilogy(f[m], p[m], **{**TRUTH_STYLE, "label": "TCP movement $y_T$"})
    for name, (f, p) in spectra.items():
        m = (f > 0) & (f <= fmax)
        if m.any():
            ax.semilogy(f[m], p[m], color=color(name.split(" ")[0]), lw=1.0, label=name)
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
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: _plain(v)))
    ax.set_xlabel("frequency / Hz")
    ax.set_ylabel(r"PSD / (m$^2$/Hz)")
    ax.set_title("Power spectral density (Welch, Hann); dotted: pumping frequency and harmonics")
    _legend_right(ax)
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
        for name, b in biases[seg].items():
            ax.plot(t, np.degrees(b), lw=1.1, color=color(name), label=name)
        _ylim_from(ax, [np.degrees(b) for b in biases[seg].values()], after, pad=0.25)
        _warmup_shade(ax, t, warmup)
        ax.set_ylabel(f"$\\hat b_{{g,{seg}}}$ / (deg/s)")
    _legend_right(axes[0])
    fig.suptitle("Gyro bias estimates per segment (observer state of eq. 27b, EKF bias states); "
                 "y range after the warm-up")
    axes[-1].set_xlabel("time t / s")
    axes[-1].set_xlim(t[0], t[-1])
    return fig


def slew_rate_over_time(t, rate, intervals, warmup: float = 0.0):
    """The slew rate in deg/s over time (``rate`` rad/s), the slewing intervals (``intervals``:
    (t_start, t_end) in s, where the compensation was applied) shaded."""
    fig, ax = plt.subplots(figsize=(WIDTH, 3.4), constrained_layout=True)
    for k, (a, b) in enumerate(intervals):
        ax.axvspan(a, b, color="#E69F00", alpha=0.25, lw=0,
                   label="slewing: compensated" if k == 0 else None)
    _warmup_shade(ax, t, warmup)
    ax.plot(t, np.degrees(rate), color="#0072B2", lw=1.0, label="slew rate")
    ax.axhline(0, color="black", lw=0.6)
    ax.set_xlabel("time t / s")
    ax.set_ylabel("slew rate / (deg/s)")
    ax.set_xlim(t[0], t[-1])
    ax.set_title("Slew rate of the turret and the slewing intervals")
    _legend_right(ax)
    return fig


def alignment_curve(lags, corr, offset: float, method: str = "auto", runner_up=None,
                    windows=None, drift_ppm: float = 0.0, pivot: float = 0.0):
    """Clock alignment of a reference: correlation against lag with the chosen offset (and the
    runner-up peak); below, when the offset was found in windows, each window's offset over
    reference time with the clock model t_log - t_ref = offset + drift (t_ref - pivot).

    ``lags``/``corr``: the coarse correlation curve (s, dimensionless); ``runner_up``: (lag, r);
    ``windows``: records with t_ref_mid, offset_s (None: not analysed), used.
    """
    win = [w for w in (windows or []) if w.offset_s is not None]
    rows = 2 if win else 1
    fig, axes = plt.subplots(rows, 1, figsize=(WIDTH, 3.4 * rows), constrained_layout=True,
                             squeeze=False)
    ax = axes[0, 0]
    lags, corr = np.asarray(lags, float), np.asarray(corr, float)
    ax.plot(lags, corr, color="#0072B2", lw=1.1, label="correlation (reference, lag-free estimate)")
    ax.axvline(offset, color="black", ls="--", lw=1.0,
               label=f"{'chosen' if method == 'auto' else 'given'} offset {offset:+.4f} s")
    if runner_up is not None and runner_up[0] is not None:
        ax.plot([runner_up[0]], [runner_up[1]], ls="none", marker="o", mfc="none", color="#D55E00",
                ms=7, label=f"runner-up peak {runner_up[0]:+.2f} s (r = {runner_up[1]:.3f})")
    ax.set_xlabel("time offset t_log - t_ref / s")
    ax.set_ylabel("correlation r")
    ax.set_xlim(lags[0], lags[-1]) if lags.size > 1 else None
    ax.set_title("Clock alignment: correlation of the reference with the height estimate")
    _legend_right(ax)
    if win:
        ax2 = axes[1, 0]
        tw = np.array([w.t_ref_mid for w in win])
        ow = np.array([w.offset_s for w in win])
        ok = np.array([w.used for w in win])
        ax2.plot(tw[ok], 1e3 * (ow[ok] - offset), ls="none", marker="o", color="#0072B2",
                 label="window offset (used)")
        if (~ok).any():
            ax2.plot(tw[~ok], 1e3 * (ow[~ok] - offset), ls="none", marker="x", color="0.5",
                     label="window offset (not used)")
        tt = np.linspace(tw.min(), tw.max(), 50)
        ax2.plot(tt, 1e3 * drift_ppm * 1e-6 * (tt - pivot), color="black", lw=1.0,
                 label=f"clock model: drift {drift_ppm:+.3g} ppm")
        ax2.set_xlabel("reference time t_ref / s")
        ax2.set_ylabel("offset - chosen offset / ms")
        ax2.set_title("Offset per window (clock drift)")
        _legend_right(ax2)
    return fig


def sample_intervals(dt: np.ndarray, nominal: float, gap: np.ndarray, gaps_are: str = "gaps",
                     title: str = "Sample-interval histogram of the time base"):
    """Histogram of the sample intervals in ms (log counts) from
    :func:`tcpest.report.analysis.interval_histogram`, nominal period marked.

    A uniform time base is one bar at the nominal period; jitter spreads over the bins. The
    intervals of the mask ``gap`` (the recorded gaps, named ``gaps_are`` in the legend, e.g.
    "dropouts") are counted in the legend, not drawn.
    """
    h = interval_histogram(dt, nominal, gap=gap)
    fig, ax = plt.subplots(figsize=(WIDTH, 3.2), constrained_layout=True)
    edges = h["edges"] * 1e3
    if h["n_regular"]:
        ax.hist(0.5 * (edges[:-1] + edges[1:]), bins=edges, weights=h["counts"], color="#0072B2",
                alpha=0.8, log=True, label=f"{h['n_regular']} intervals (no {gaps_are})")
        ax.set_ylim(0.5, 3.0 * float(h["counts"].max()))
        ax.set_xlim(edges[0], edges[-1])
        ax.ticklabel_format(axis="x", useOffset=False)
    ax.axvline(nominal * 1e3, color="black", ls="--", lw=1.0, label=f"nominal {nominal * 1e3:.4g} ms")
    if h["n_long"]:
        ax.plot([], [], " ", label=f"{h['n_long']} {gaps_are}\nnot drawn, longest {h['max_long']:.3g} s")
    ax.set_xlabel("sample interval / ms")
    ax.set_ylabel("count")
    ax.set_title(title)
    _legend_right(ax)
    return fig


def cycle_amplitude(series: dict, f_pump: float):
    """TCP movement amplitude (peak-to-peak) per pumping cycle; ``series``: name -> (t_mid, amp)."""
    fig, ax = plt.subplots(figsize=(WIDTH, 3.8), constrained_layout=True)
    for name, (tm, a) in series.items():
        style = TRUTH_STYLE if name == "truth" else dict(color=color(name), lw=1.0, label=name)
        ax.plot(tm, np.asarray(a) * 100, marker=".", ms=3, **{**style, "label": name})
    ax.set_xlabel("time t / s (cycle centre)")
    ax.set_ylabel("peak-to-peak $y_T$ / cm")
    ax.set_title(f"TCP movement amplitude per pumping cycle (period {1 / f_pump:.3g} s)")
    ax.set_ylim(bottom=0)
    # outside the axes, right of them: the per-cycle points fill the whole plot area
    _legend_right(ax)
    return fig


def nis_over_time(t, nis_norm: dict, band: tuple[float, float] | None = None, window_s: float = 10.0):
    """EKF normalised innovation squared divided by its dof, as running means.

    ``nis_norm``: name -> (n,) running mean of NIS/dof; ``band``: the chi-square 95 % band of
    such a mean for a consistent filter. A log axis with plain decimal ticks (0.5, 1, 2) when the
    values span a factor of 4 or more, else a linear one.
    """
    fig, ax = plt.subplots(figsize=(WIDTH, 3.8), constrained_layout=True)
    for name, v in nis_norm.items():
        ax.plot(t, v, lw=1.1, color=color(name), label=f"{name} ({window_s:g} s mean)")
    ax.axhline(1.0, color="black", lw=0.9, ls="--", label="consistent filter: 1")
    if band:
        ax.axhspan(band[0], band[1], color="green", alpha=0.12, lw=0, label="95 % band of the mean")
    vals = np.concatenate([np.asarray(v, float) for v in nis_norm.values()] + [np.array([1.0, *(band or ())])])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    lo, hi = float(vals.min()), float(vals.max())
    if hi / lo >= 4.0:
        ax.set_yscale("log")
        ax.set_ylim(lo / 1.3, hi * 1.3)
        ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_minor_formatter(NullFormatter())
    else:
        pad = 0.08 * (hi - lo)
        ax.set_ylim(max(lo - pad, 0.0), hi + pad)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: _plain(v)))
    ax.set_xlabel("time t / s")
    ax.set_ylabel("NIS / dof (dimensionless)")
    ax.set_xlim(t[0], t[-1])
    ax.set_title("EKF innovation consistency: normalised innovation squared per measurement dof")
    _legend_right(ax)
    return fig


def per_pipeline_boxes(groups: dict, ylabel: str, title: str):
    """One panel per pipeline (in its colour) with a box per group (e.g. per log or per run)."""
    names = list(groups)
    n = max(len(names), 1)
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH, 3.2 * rows + 0.4), constrained_layout=True,
                             squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        labels = list(groups[name])
        data = [np.asarray(groups[name][g])[np.isfinite(groups[name][g])] for g in labels]
        bp = ax.boxplot(data, showfliers=False, patch_artist=True)
        for p in bp["boxes"]:
            p.set_facecolor(color(name))
            p.set_alpha(0.55)
        ax.set_xticks(range(1, len(labels) + 1), [_short(lbl) for lbl in labels],
                      rotation=30 if len(labels) > 3 else 0, ha="right" if len(labels) > 3 else "center")
        ax.axhline(0, color="black", lw=0.6)
        ax.set_title(name)
        ax.set_ylabel(ylabel)
    fig.suptitle(title)
    return fig


def objective_convergence(histories: dict, ylabel: str, title: str):
    """Objective of every evaluation of a parameter search, one panel per pipeline.

    ``histories``: name -> (n, value, phase, start) with n the evaluation numbers, value the
    objective (NaN: infeasible, not drawn), phase the search phase of each evaluation and start
    the objective of the start parameters. Dots per phase, the best so far as a line in the
    pipeline's colour, the start as a dashed line; a log axis when the values span a factor 10.
    """
    names = list(histories)
    fig, axes = plt.subplots(max(len(names), 1), 1, figsize=(WIDTH, 2.6 * max(len(names), 1) + 0.5),
                             constrained_layout=True, squeeze=False)
    marks = {"start": ("s", "black"), "explore": ("o", "0.6"), "local": (".", "0.25")}
    for ax, name in zip(axes[:, 0], names):
        n, v, phase, start = histories[name]
        n, v, phase = np.asarray(n), np.asarray(v, float), np.asarray(phase)
        for ph, (m, c) in marks.items():
            sel = (phase == ph) & np.isfinite(v)
            if sel.any():
                ax.plot(n[sel], v[sel], ls="none", marker=m, color=c, ms=4, label=ph)
        best = np.fmin.accumulate(np.where(np.isfinite(v), v, np.inf))
        ax.step(n, np.where(np.isfinite(best), best, np.nan), where="post", color=color(name),
                lw=1.6, label="best so far")
        ax.axhline(start, color="black", lw=0.8, ls="--", label="start")
        ok = v[np.isfinite(v) & (v > 0)]
        if ok.size and ok.max() / ok.min() >= 10.0:
            ax.set_yscale("log")
        ax.set_title(name)
        ax.set_ylabel(ylabel)
        _legend_right(ax)
    axes[-1, 0].set_xlabel("evaluation")
    fig.suptitle(title)
    return fig


def _short(label: str, n: int = 18) -> str:
    return label if len(label) <= n else label[: n - 1] + "…"
