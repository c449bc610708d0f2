"""What the report says follows the run's facts: the reference's dropouts by one definition,
measured numbers with the digits they carry, captions from the run (kinematics, truth, what is
drawn), the calibration's fitted and unfitted parameters, progress from the first step."""
from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest

from html_parse import parse
from tcpest.evaluate.reference_view import reference_view
from tcpest.io import write_log
from tcpest.io.reference import write_reference
from tcpest.report import analysis as A
from tcpest.report import figures as F
from tcpest.report.blocks import fmt
from tcpest.runfolder import load_run_folder
from tcpest.sim.field import joint_move_log, make_reference
from tcpest_cli.main import main

DROPOUTS = [(20.0, 22.0), (40.0, 41.5)]


@pytest.fixture(scope="module")
def ref_run(tmp_path_factory):
    """A run against a reference with two dropouts and a skipped (NaN) row every 9 samples,
    which leaves many steps of two median steps that are not dropouts; its report."""
    d = tmp_path_factory.mktemp("refrun")
    log, _ = joint_move_log(60.0, fs=25.0, seed=4)
    log.truth = {}  # a field recording: the reference is the only truth
    write_log(log, d / "moves.csv")
    full, _ = joint_move_log(60.0, fs=25.0, seed=4)
    t, y, x = make_reference(full, rate=20, offset=1.5, noise=0.003, dropouts=DROPOUTS,
                             nan_every=9)
    write_reference(d / "moves.ref.csv", t, y, x)
    out = d / "run"
    assert main(["run", str(d / "moves.csv"), "--out", str(out), "--pipelines", "observer,cf3",
                 "--kinematics", "rigid", "--warmup", "10", "--reference", str(d / "moves.ref.csv"),
                 "-q", "--report"]) == 0
    return out


def test_one_definition_of_a_reference_dropout(ref_run):
    loaded = load_run_folder(ref_run)
    block = json.loads((ref_run / "metrics.json").read_text())["reference"]
    assert loaded.warmup == 10.0
    view, note = reference_view(loaded)
    assert view is not None, note
    d = np.diff(view.t_ref)
    assert np.sum(d >= 1.5 * np.median(d)) > 10  # the skipped rows: long steps, not dropouts
    assert len(block["gaps"]) == len(DROPOUTS)
    drop = view.dropouts()
    assert drop.sum() == len(DROPOUTS)
    for (a, b), i in zip(DROPOUTS, np.flatnonzero(drop)):
        assert view.t_ref[i] < a and view.t_ref[i + 1] > b  # each one the step across a dropout
    # the interval histogram counts exactly those, and says "dropouts"
    h = A.interval_histogram(d, float(np.median(d)), gap=drop)
    assert h["n_long"] == len(DROPOUTS) and h["n_regular"] == d.size - len(DROPOUTS)
    fig = F.sample_intervals(d, float(np.median(d)), drop, "dropouts")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(t.startswith(f"{len(DROPOUTS)} dropouts") for t in texts), texts
    # the error lines break at the dropouts and where samples are left out, nowhere else
    t_lines, errs = view.error_lines()
    shown = np.flatnonzero(view.shown)
    jumps = int(np.sum(np.diff(shown) > 1))
    inside = int(np.sum(drop[shown[:-1]] & (np.diff(shown) == 1)))
    assert int(np.isnan(t_lines).sum()) == jumps + inside and inside == len(DROPOUTS)
    # the table beside the histogram: the same number
    p = parse(ref_run / "report.html")
    rows = {r[0][0]: r[1][0] for tb in p.tables if tb and tb[0][0][0] == "reference" for r in tb[1:]}
    assert rows["dropouts (steps > 3 median steps)"] == str(len(DROPOUTS))


def test_measured_numbers_carry_their_significant_digits(ref_run):
    block = json.loads((ref_run / "metrics.json").read_text())["reference"]
    p = parse(ref_run / "report.html")
    rows = {r[0][0]: r[1][0] for tb in p.tables if tb and tb[0][0][0] == "reference" for r in tb[1:]}
    noise = rows["noise / mm (3-point estimate, an upper bound)"]
    digits = re.sub(r"^[0.]+", "", noise.replace(".", "").lstrip("0"))
    assert len(digits) <= 3, noise
    assert float(noise) == pytest.approx(1e3 * block["noise_m"], rel=5e-3)


@pytest.mark.parametrize("v, digits, text", [
    (4.055302, 3, "4.06"), (0.0123456, 3, "0.0123"), (142.35, 3, "142"), (9.996, 3, "10"),
    (-8.24405, 4, "-8.244"), (0.0, 3, "0"), (2e-5, 3, "2e-05"), (1.7e9, 6, "1.7e+09"),
    (5e-3, 8, "0.005"), (float("nan"), 3, "–"), (None, 3, "–"), (True, 3, "true"), (12, 3, "12")])
def test_fmt_gives_significant_digits(v, digits, text):
    assert fmt(v, digits) == text


def test_captions_follow_the_run(ref_run):
    """A rigid run without truth columns: the TCP height caption names the rigid kinematics and
    the pipelines that fuse the TCP accelerometer, and no caption mentions a truth."""
    p = parse(ref_run / "report.html")
    caps = p.figure_captions
    tcp = caps["fig-tcp-height"]
    assert "rigid-body kinematics (eq. 22)" in tcp and "elastic" not in tcp
    assert "fused with the TCP accelerometer by cf3" in tcp and "observer" not in tcp.split("by")[-1]
    assert "points: the reference instrument" in tcp
    for fid, cap in caps.items():
        assert "truth" not in cap.lower(), (fid, cap)
    assert "observer (eq. 27)" in caps["fig-inclination-seg1"]
    assert "fig-nis" not in caps  # no EKF in this run


def test_the_tcp_height_caption_names_the_run_s_kinematics_and_its_truth(tmp_path):
    from report_fixtures import make_run, write_pumping_log
    from tcpest.boom import load_boom
    from tcpest.report import build_report
    boom = load_boom(None)
    assert boom.kinematics == "elastic"  # the shipped boom has the beam data
    log = write_pumping_log(tmp_path / "pump.csv", T=30.0, fs=25.0, seed=2)
    run = make_run(log, tmp_path / "run", ("observer", "cf"), boom=boom, warmup=10.0)
    assert json.loads((run / "run.json").read_text())["boom"]["kinematics"] == "elastic"
    cap = parse(build_report(run)["html"]).figure_captions["fig-tcp-height"]
    assert "elastic kinematics" in cap and "rigid" not in cap
    assert "black: the log's true TCP height" in cap and "fused with the TCP accelerometer by cf;" in cap


def test_the_calibration_table_says_what_was_fitted():
    from tcpest.report.section_quality import calibration_table
    from tcpest.runfolder import applied_calibration
    cal = {"imu_offsets_deg": [0.36015231948111814, -0.2523490178484892],
           "imu_offsets_se_deg": [0.012226554414401902, 0.014465315046746948],
           "tcp_imu_offset_deg": 0.0, "base_height_m": 4.06865389429431,
           "base_height_se_m": 0.005750957582215142, "base_height_input_m": 4.0,
           "base_x_m": 0.0041, "base_x_se_m": 0.0017, "fitted": ["offset1", "offset2", "base_height", "base_x"],
           "rms_before_m": 0.0406, "rms_after_m": 0.00105, "poses": 8}
    rows = {r[0]: r[1:] for r in calibration_table(*applied_calibration({"calibration": cal})).rows}
    assert rows["IMU 1 offset / deg"] == ["0.3602", "0.0122", "fitted"]
    assert rows["TCP IMU offset / deg"] == ["0", "–", "not fitted (none applied)"]
    assert rows["base height / m"] == ["4.069", "0.00575", "fitted (the boom file said 4 m)"]
    assert rows["reference's x of joint 1 / m"][2] == "fitted; reported, not applied"
    cal2 = dict(cal, fitted=["offset1", "offset2"], tcp_imu_offset_deg=0.2)
    rows = {r[0]: r[1:] for r in calibration_table(*applied_calibration({"calibration": cal2})).rows}
    assert rows["TCP IMU offset / deg"][2] == "not fitted (the boom file's value)"
    assert rows["base height / m"][2] == "not fitted (the boom file's value)"
    old = {k: v for k, v in cal.items() if k != "fitted"}  # a calibration that did not record it
    assert {r[3] for r in calibration_table(*applied_calibration({"calibration": old})).rows[:4]} \
        == {"not recorded"}
