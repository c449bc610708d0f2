"""Report figures read back from the matplotlib objects: colours, labels, titles, limits, bins, ticks."""
from __future__ import annotations

import io
import itertools

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from tcpest.estimate.pipelines import PIPELINES
from tcpest.report import analysis as A
from tcpest.report import figures as F
from tcpest.report import palette

REGISTRY = list(PIPELINES)


def _lab(color) -> np.ndarray:
    """CIELAB (D65) of an sRGB colour: an independent check that colours are far apart."""
    rgb = np.asarray(matplotlib.colors.to_rgb(color))
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ lin / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


@pytest.fixture
def ten_pipelines():
    """The registry with two more pipelines that declare no colour, as when someone adds them."""
    from dataclasses import replace
    from tcpest.estimate.pipelines import register, unregister
    added = [replace(PIPELINES[n], name=f"{n}_flex", color=None, reference_rank=None)
             for n in ("observer", "ekf")]
    for p in added:
        register(p)
    yield REGISTRY + [p.name for p in added]
    for p in added:
        unregister(p.name)


def _close(fig):
    plt.close(fig)


def test_ten_pipeline_names_get_ten_distinguishable_colours(ten_pipelines):
    assert len(ten_pipelines) == 10
    cols = [palette.pipeline_color(n) for n in ten_pipelines]
    assert len(set(cols)) == 10
    labs = [_lab(c) for c in cols + [palette.TRUTH_COLOR]]
    worst = min(np.linalg.norm(a - b) for a, b in itertools.combinations(labs, 2))
    assert worst > 20, worst  # CIE76: clearly different hues/lightness, truth (black) apart too


# Machado, Oliveira & Fernandes (2009), severity 1.0, on linear RGB: simulated colour vision.
CVD = {"normal": np.eye(3),
       "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                               [-0.003882, -0.048116, 1.051998]]),
       "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                                 [-0.011820, 0.042940, 0.968881]]),
       "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                               [0.004733, 0.691367, 0.303900]])}


def _lab_seen(color, vision) -> np.ndarray:
    """CIELAB (D65) of an sRGB colour as seen with ``vision`` (a CVD matrix on linear RGB)."""
    rgb = np.asarray(matplotlib.colors.to_rgb(color))
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    lin = np.clip(CVD[vision] @ lin, 0.0, 1.0)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ lin / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def _de2000(lab1, lab2) -> float:
    """CIEDE2000 colour difference (Sharma, Wu & Dalal 2005)."""
    (L1, a1, b1), (L2, a2, b2) = lab1, lab2
    cb = (np.hypot(a1, b1) + np.hypot(a2, b2)) / 2
    g = 0.5 * (1 - np.sqrt(cb ** 7 / (cb ** 7 + 25.0 ** 7)))
    a1p, a2p = (1 + g) * a1, (1 + g) * a2
    c1, c2 = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1, h2 = np.degrees(np.arctan2(b1, a1p)) % 360, np.degrees(np.arctan2(b2, a2p)) % 360
    dh = 0.0 if c1 * c2 == 0 else (h2 - h1 + 180) % 360 - 180
    dH = 2 * np.sqrt(c1 * c2) * np.sin(np.radians(dh / 2))
    lb, cbp = (L1 + L2) / 2, (c1 + c2) / 2
    hb = h1 + h2 if c1 * c2 == 0 else (h1 + h2) / 2 + (180 if abs(h1 - h2) > 180 else 0)
    T = (1 - 0.17 * np.cos(np.radians(hb - 30)) + 0.24 * np.cos(np.radians(2 * hb))
         + 0.32 * np.cos(np.radians(3 * hb + 6)) - 0.20 * np.cos(np.radians(4 * hb - 63)))
    sl = 1 + 0.015 * (lb - 50) ** 2 / np.sqrt(20 + (lb - 50) ** 2)
    sc, sh = 1 + 0.045 * cbp, 1 + 0.015 * cbp * T
    rt = -np.sin(np.radians(60 * np.exp(-(((hb - 275) / 25) ** 2)))) * 2 * np.sqrt(cbp ** 7 / (cbp ** 7 + 25.0 ** 7))
    dl, dc = L2 - L1, c2 - c1
    return float(np.sqrt((dl / sl) ** 2 + (dc / sc) ** 2 + (dH / sh) ** 2 + rt * (dc / sc) * (dH / sh)))


def test_de2000_reproduces_the_published_test_pairs():
    """Sharma et al. (2005), Table 1, pairs 1, 7, 17 and 25: the reference the palette check uses."""
    for lab1, lab2, de in [((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
                           ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
                           ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
                           ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644)]:
        assert _de2000(lab1, lab2) == pytest.approx(de, abs=1e-4)


#: pipelines whose height curves lie on top of each other in the figures
OVERLAPPING = (("observer", "cf", "cf3"), ("ekf", "ekf_rts"), ("accel", "accel_lp"))


def test_the_default_pipelines_are_told_apart_with_any_colour_vision():
    """Every pair of default pipelines and the truth stays apart under normal vision and
    simulated protan-, deuteran- and tritanopia; the pipelines whose curves overlap clearly so;
    every colour dark enough to read as a thin line on white."""
    from tcpest.estimate.pipelines import DEFAULT_PIPELINES
    cols = {p: palette.pipeline_color(p) for p in DEFAULT_PIPELINES} | {"truth": palette.TRUTH_COLOR}
    for vision in CVD:
        lab = {p: _lab_seen(c, vision) for p, c in cols.items()}
        for a, b in itertools.combinations(cols, 2):
            assert _de2000(lab[a], lab[b]) >= 10.0, (vision, a, b)
        for group in OVERLAPPING:
            for a, b in itertools.combinations(group, 2):
                assert _de2000(lab[a], lab[b]) >= 30.0, (vision, a, b)
    assert all(_lab_seen(c, "normal")[0] <= 75.0 for c in cols.values())  # no pale yellow lines


def test_registry_pipelines_have_their_own_colour_and_outsiders_are_stable():
    inside = {palette.pipeline_color(n) for n in REGISTRY}
    declared = [p.color for p in PIPELINES.values() if p.color]
    assert len(inside) == len(REGISTRY) <= len(declared) + len(palette.SPARE_COLORS)
    other = palette.pipeline_color("some_old_pipeline")
    assert other == palette.pipeline_color("some_old_pipeline") and other not in inside
    assert other != palette.TRUTH_COLOR


def _line_colors(ax) -> dict:
    return {ln.get_label(): matplotlib.colors.to_hex(ln.get_color()) for ln in ax.get_lines()}


def test_the_same_name_gets_the_same_colour_in_every_figure():
    """Fixed by name: two figures with the pipelines in opposite orders colour them alike."""
    t = np.linspace(0.0, 60.0, 601)
    series = {p: np.sin(t + k) for k, p in enumerate(REGISTRY)}
    fig1 = F.tcp_height(t, series, None, warmup=10.0)
    fig2 = F.error_boxplot({p: series[p] for p in reversed(REGISTRY)})
    fig3 = F.per_pipeline_boxes({p: {"run": series[p]} for p in reversed(REGISTRY)}, "y", "title")
    lines = _line_colors(fig1.axes[0])
    boxes = dict(zip([t.get_text() for t in fig2.axes[0].get_xticklabels()],
                     [matplotlib.colors.to_hex(p.get_facecolor()[:3]) for p in fig2.axes[0].patches]))
    panels = {ax.get_title(): matplotlib.colors.to_hex(ax.patches[0].get_facecolor()[:3])
              for ax in fig3.axes if ax.get_visible()}
    for p in REGISTRY:
        want = palette.pipeline_color(p).lower()
        assert lines[p] == boxes[p] == panels[p] == want, p
    assert len({lines[p] for p in REGISTRY}) == len(REGISTRY)
    for f in (fig1, fig2, fig3):
        _close(f)


def _overlaps_axes(fig, legend) -> bool:
    fig.canvas.draw()
    box = legend.get_window_extent()
    return any(box.overlaps(ax.get_window_extent()) for ax in fig.axes if ax.get_visible())


def test_the_truth_and_the_reference_are_drawn_on_top():
    t = np.linspace(0.0, 60.0, 601)
    series = {p: np.sin(t + k) for k, p in enumerate(REGISTRY)}
    fig = F.tcp_height(t, series, np.sin(t), warmup=10.0, reference=(t[::10], np.sin(t[::10])))
    for ax in fig.axes:
        z = {ln.get_label(): ln.get_zorder() for ln in ax.get_lines()}
        top = max(z[p] for p in REGISTRY)
        assert z["truth"] > top and z["reference instrument"] > top
    _close(fig)
    th = np.radians(np.sin(t))
    curves = [("accel", "accel", 0.8, 0.8, th + 0.01, True), ("ekf", "ekf", 1.0, 1.0, th, False),
              ("ekf_rts", "ekf_rts", 1.0, 1.0, th, False), ("observer", "observer", 1.3, 1.0, th, True)]
    fig = F.segment_inclination(t, 1, curves, th, None, None, None, warmup=10.0)
    z = {ln.get_label(): ln.get_zorder() for ln in fig.axes[0].get_lines()}
    truth = next(v for k, v in z.items() if k.startswith("truth"))
    assert truth > max(v for k, v in z.items() if not k.startswith("truth"))
    _close(fig)


def test_tcp_height_legend_covers_no_data():
    t = np.linspace(0.0, 120.0, 1201)
    series = {p: 0.1 * np.sin(t) + 0.01 * k for k, p in enumerate(REGISTRY)}
    fig = F.tcp_height(t, series, 0.1 * np.sin(t), warmup=20.0)
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert len(legends) == 1
    assert not _overlaps_axes(fig, legends[0])
    assert legends[0].get_window_extent().x1 <= fig.bbox.x1 + 1  # and inside the figure
    assert [t.get_text() for t in legends[0].get_texts()][:2] == ["truth", REGISTRY[0]]
    _close(fig)


# --- sample-interval histogram ------------------------------------------------------------------
def test_a_uniform_log_is_one_bin_at_the_nominal_interval():
    dt = np.diff(np.arange(12001) * 0.01)  # 10 ms with ~1e-15 s round-off
    assert np.ptp(dt) > 0  # the round-off is there
    h = A.interval_histogram(dt, 0.01, gap=np.zeros(dt.size, bool))
    full = np.flatnonzero(h["counts"])
    assert full.size == 1 and h["counts"].sum() == 12000
    lo, hi = h["edges"][full[0]], h["edges"][full[0] + 1]
    assert lo < 0.01 < hi and 0.01 - lo == pytest.approx(hi - 0.01)  # nominal at the bin centre
    assert h["edges"][0] <= 0.0095 and h["edges"][-1] >= 0.0105  # at least +-5 % around it
    assert h["n_long"] == 0


def test_jitter_spreads_over_the_bins_and_gaps_are_counted():
    rng = np.random.default_rng(7)
    dt = 0.01 + rng.normal(0.0, 2e-4, 5000)
    dt[[10, 20]] = [0.05, 2.0]  # two gaps
    h = A.interval_histogram(dt, 0.01, gap=A.gap_mask(dt.size, [11, 21]))
    assert h["n_long"] == 2 and h["max_long"] == 2.0 and h["n_regular"] == 4998
    assert h["counts"].sum() == 4998  # every regular interval in range
    assert np.count_nonzero(h["counts"]) >= 15
    reg = dt[dt < 0.015]
    assert h["edges"][0] < reg.min() and h["edges"][-1] > reg.max()
    # the mode bin holds the nominal value: the histogram is centred where the data are
    k = np.argmax(h["counts"])
    assert abs(0.5 * (h["edges"][k] + h["edges"][k + 1]) - 0.01) < 3 * np.diff(h["edges"])[0]
    with pytest.raises(ValueError):
        A.interval_histogram(dt, 0.01, gap=np.zeros(dt.size, bool), bins=40)


def _bars(ax) -> np.ndarray:
    return np.array([p.get_height() for p in ax.patches])


@pytest.mark.parametrize("jitter,bins_at_least,bins_at_most", [(0.0, 1, 1), (2e-4, 10, 41)])
def test_histogram_figure_shows_the_bins_unclipped(jitter, bins_at_least, bins_at_most):
    rng = np.random.default_rng(1)
    dt = np.diff(np.arange(3001) * 0.01) + rng.normal(0.0, jitter, 3000) if jitter else \
        np.diff(np.arange(3001) * 0.01)
    fig = F.sample_intervals(dt, 0.01, np.zeros(dt.size, bool))
    ax = fig.axes[0]
    bars = _bars(ax)
    assert bins_at_least <= np.count_nonzero(bars) <= bins_at_most
    assert bars.sum() == 3000
    lo, hi = ax.get_ylim()
    assert hi >= 2 * bars.max() and lo < 1  # the tallest bar well below the top, single counts shown
    assert not _overlaps_axes(fig, ax.get_legend())
    _close(fig)


# --- error over time ----------------------------------------------------------------------------
def test_error_figure_has_one_title_labelled_axes_and_margins():
    t = np.arange(0.0, 60.0, 0.02)
    after = t >= 10.0
    errors = {"observer": 0.01 * np.sin(t) - 0.03,  # all negative: used to sit on the bottom edge
              "cf": 0.2 * np.cos(3 * t), "ekf": np.where(t < 10.0, 1.0, 0.002 * np.sin(7 * t))}
    fig = F.error_over_time(t, errors, warmup=10.0)
    axes = fig.axes
    assert len(axes) == 3
    titles = [ax.get_title(loc) for ax in axes for loc in ("left", "center", "right") if ax.get_title(loc)]
    assert titles == [] and fig._suptitle is not None and fig._suptitle.get_text()  # exactly one title
    assert fig._suptitle.get_text().count("TCP height error") == 1
    for ax, (name, e) in zip(axes, errors.items()):
        assert ax.get_ylabel() == "TCP height error / m"
        lo, hi = ax.get_ylim()
        v = e[after]
        span = max(v.max(), 0) - min(v.min(), 0)
        assert lo <= v.min() - 0.05 * span and hi >= v.max() + 0.05 * span, name  # margins
        assert lo < 0 < hi  # zero line visible
        texts = [x.get_text() for x in ax.get_legend().get_texts()]
        assert texts[0].startswith(name) and "rms" in texts[0]
        assert not _overlaps_axes(fig, ax.get_legend())
    assert axes[-1].get_xlabel() == "time t / s"
    _close(fig)


def test_reference_difference_figure_says_what_it_shows():
    t = np.arange(0.0, 30.0, 0.05)
    fig = F.error_over_time(t, {"cf": 0.01 * np.sin(t)}, 5.0, ylabel="difference to ekf_rts / m",
                            title="TCP height minus ekf_rts")
    assert fig.axes[0].get_ylabel() == "difference to ekf_rts / m"
    assert fig._suptitle.get_text().startswith("TCP height minus ekf_rts")
    _close(fig)


# --- NIS ----------------------------------------------------------------------------------------
def _tick_labels(fig, ax):
    fig.canvas.draw()
    lo, hi = ax.get_ylim()
    return [(tk.get_loc(), tk.label1.get_text()) for tk in ax.yaxis.get_major_ticks()
            if lo <= tk.get_loc() <= hi and tk.label1.get_visible()]


@pytest.mark.parametrize("scale,low,high", [("log", 0.05, 30.0), ("log", 0.25, 1.6), ("linear", 0.8, 1.3)])
def test_nis_ticks_are_plain_decimals(scale, low, high):
    t = np.linspace(0.0, 100.0, 1001)
    norm = {"ekf": low + (high - low) * (0.5 + 0.5 * np.sin(t / 5))}
    fig = F.nis_over_time(t, norm, band=(0.9, 1.1))
    ax = fig.axes[0]
    assert ax.get_yscale() == scale
    ticks = _tick_labels(fig, ax)
    assert len(ticks) >= 3
    for loc, text in ticks:
        assert text and not any(ch in text for ch in "$^×e"), text
        assert float(text.replace("−", "-")) == pytest.approx(loc, rel=1e-6)
    minor = [tk.label1.get_text() for tk in ax.yaxis.get_minor_ticks() if tk.label1.get_visible()]
    assert all(m == "" for m in minor)
    _close(fig)


def test_figure_axis_labels_use_quantity_slash_unit():
    t = np.linspace(0.0, 60.0, 601)
    y = 0.1 * np.sin(t)
    figs = [F.tcp_height(t, {"observer": y}, y, 10.0), F.error_boxplot({"observer": y}),
            F.bias_over_time(t, {1: {"observer": 1e-3 + 0 * t}}, 10.0),
            F.psd({"observer error": A.welch_psd(y, 10.0)}, 0.3), F.cycle_amplitude({"observer": (t, y)}, 0.3)]
    for fig in figs:
        for ax in fig.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert " in " not in label, label
        _close(fig)


def test_every_title_and_legend_fits_inside_its_figure():
    """Long titles over axes narrowed by an outside legend are not cut off at the figure edge."""
    t = np.linspace(0.0, 90.0, 901)
    y = 0.1 * np.sin(t)
    series = {p: y + 0.01 * k for k, p in enumerate(REGISTRY)}
    figs = [F.tcp_height(t, series, y, 20.0), F.error_over_time(t, {p: v - y for p, v in series.items()}, 20.0),
            F.bias_over_time(t, {i: {p: 1e-3 + 0 * t for p in REGISTRY[2:]} for i in (1, 2)}, 20.0),
            F.psd({f"{p} error": A.welch_psd(v - y, 10.0) for p, v in series.items()}, 0.3,
                  movement=A.welch_psd(y, 10.0)),
            F.nis_over_time(t, {p: 0.3 + 0 * t for p in REGISTRY[5:]}, (0.9, 1.1)),
            F.cycle_amplitude({p: (t, v) for p, v in series.items()}, 0.3),
            F.sample_intervals(np.full(100, 0.01), 0.01, np.zeros(100, bool)), F.error_boxplot(series),
            F.segment_inclination(t, 1, [("accel", "accel", 0.8, 0.8, y, True),
                                         ("ekf", "ekf", 1.0, 1.0, y, False),
                                         ("observer", "observer", 1.3, 1.0, y, True)],
                                  y, y, y + 9.8, y, 20.0)]
    for fig in figs:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        texts = [ax.title for ax in fig.axes] + ([fig._suptitle] if fig._suptitle else [])
        texts += [ax.get_legend() for ax in fig.axes if ax.get_legend()]
        for a in texts:
            if a is None or (hasattr(a, "get_text") and not a.get_text()):
                continue
            box = a.get_window_extent(r)
            assert box.x0 >= -1 and box.x1 <= fig.bbox.x1 + 1 and box.y1 <= fig.bbox.y1 + 1, (a, box)
        _close(fig)


def _swatch_rgb(png: bytes, box, height) -> np.ndarray:
    """The median colour of the non-white pixels of a legend swatch (its window extent)."""
    from PIL import Image
    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)
    px = a[int(height - box.y1):int(height - box.y0) + 2, int(box.x0) + 2:int(box.x1) - 2]
    px = px.reshape(-1, 3)
    return np.median(px[px.sum(axis=1) < 600], axis=0)


def test_the_png_palette_keeps_each_pipeline_s_colour():
    """A palette PNG of a crowded TCP height figure (noisy accelerometer traces, the Kalman
    filters under the truth): each pipeline's legend swatch keeps its own colour, nearest its
    pipeline's among all, not a neighbour's after the colour reduction."""
    from tcpest.estimate.pipelines import DEFAULT_PIPELINES
    rng = np.random.default_rng(0)
    t = np.linspace(0, 120, 12001)
    truth = 3.6 + 0.1 * np.sin(2 * np.pi * 0.3 * t)
    series = {p: truth + (0.0 if p.startswith("ekf") else -0.2)
              + (0.25 if p.startswith("accel") else 0.0) * np.sin(7 * t + k) * rng.normal(size=t.size)
              for k, p in enumerate(DEFAULT_PIPELINES)}
    own = {p: np.array(matplotlib.colors.to_rgb(palette.pipeline_color(p))) * 255 for p in series}
    swatches = {}
    for colors in (0, 192):  # the rendering as drawn, and the report's palette PNG
        fig = F.tcp_height(t, series, truth, 20.0, reference=(t[::5], truth[::5]))
        fig.canvas.draw()
        leg = fig.axes[0].get_legend()
        boxes = {x.get_text(): ln.get_window_extent() for x, ln in zip(leg.get_texts(), leg.get_lines())}
        height = fig.bbox.height
        png = F.to_png(fig, colors=colors)
        swatches[colors] = {p: _swatch_rgb(png, boxes[p], height) for p in series}
    for p in series:
        got = swatches[192][p]
        assert min(own, key=lambda q: np.linalg.norm(own[q] - got)) == p, (p, got)
        assert np.linalg.norm(got - swatches[0][p]) < 40, (p, got, swatches[0][p])
