"""Drawing of the paper figures from arrays (no simulation here): valid PNGs of the paper's size,
the README lists every figure with its amplitudes."""
import struct

import numpy as np
import pytest

from tcpest.report.paper_plots import figure_png, paper_readme
from tcpest.sim.paper import PaperFigure

T = np.arange(0.0, 30.0, 0.01)
CTRL = ("none", "damping", "damping+pd")


def _png_size(data: bytes):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    w, h = struct.unpack(">II", data[16:24])
    assert data.endswith(b"IEND\xaeB`\x82")
    return len(data), w, h


def _wave(a, f=0.3):
    return a * np.sin(2 * np.pi * f * T)


@pytest.fixture
def fig4():
    arrays = {"t": T, "u_T": _wave(0.01)}
    for c, a in zip(CTRL, (0.2, 0.1, 0.05)):
        k = c.replace("+", "_")
        arrays[f"y_T_{k}"], arrays[f"phi_N_{k}"], arrays[f"u_N_{k}"] = _wave(a), _wave(1e-3), _wave(0.02)
    return PaperFigure("fig04_pose1_ideal_measurement", "ideal_measurement", "Paper Fig. 4: test",
                       arrays, dict(zip(CTRL, (0.4, 0.2, 0.1))), {c: (20.0, 30.0) for c in CTRL},
                       info={"scenario": "paper-pose1", "pose_deg": (10.0, -10.0, -10.0, -10.0),
                             "actuators": "compliant", "estimator": "ideal (true y_T)",
                             "duration": 30.0, "seed": 0, "span": 20.0})


@pytest.fixture
def fig15():
    y = _wave(0.2)
    arrays = {"t": T, "y_T": y, "y_hat": y - 0.1 + _wave(0.01, 2.0), "u_N": _wave(0.02), "F_d": _wave(700)}
    wins = {"none": (0.0, 10.0), "damping": (10.0, 20.0), "damping+pd": (20.0, 30.0)}
    return PaperFigure("fig15_pose1_timeline", "timeline", "Paper Fig. 15: test", arrays,
                       dict(zip(CTRL, (0.4, 0.2, 0.1))), wins,
                       info={"scenario": "paper-pose1", "pose_deg": (10.0, -10.0, -10.0, -10.0),
                             "actuators": "compliant", "estimator": "cf", "duration": 30.0,
                             "seed": 0, "t_damping": 10.0, "t_pd": 20.0,
                             "estimate_amplitudes": dict(zip(CTRL, (0.41, 0.21, 0.11))),
                             "estimate_offset": -0.1,
                             "estimate_error_rms": dict(zip(CTRL, (0.007, 0.007, 0.007)))})


@pytest.mark.parametrize("name", ["fig4", "fig15"])
def test_pngs_are_valid_and_of_the_paper_size(name, request):
    size, w, h = _png_size(figure_png(request.getfixturevalue(name)))
    assert 10_000 < size < 400_000
    assert 800 <= w <= 1200 and 600 <= h <= 1000  # ~10 x 7.6 in at dpi 100


def test_unknown_kind_is_refused(fig4):
    fig4.kind = "bode"
    with pytest.raises(ValueError, match="bode"):
        figure_png(fig4)


def test_readme_lists_figures_amplitudes_and_estimate(fig4, fig15):
    text = paper_readme([fig4, fig15], settle=10.0)
    assert text.startswith("# The paper's simulator figures")
    assert "over the last 10 s of each control phase" in text
    for f in (fig4, fig15):
        assert f"## {f.title}" in text and f"![{f.name}]({f.name}.png)" in text
    assert "| damping+pd | 20-30 | 0.100 |" in text
    assert "Estimate (cf) vs truth: mean offset -0.100 m" in text
    assert text.count("Estimate (") == 1  # only the timeline has an estimate
