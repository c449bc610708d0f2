"""The report's slewing part: what was compensated, the slew rate figure and the TCP height
errors while slewing and while not, checked against an independent computation from
estimates.csv; one line for a slew-rate source that never slews, nothing for a planar log."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from html_parse import parse
from slew_synth import luffing, ramp_slews, slewing_rigid_log
from tcpest.boom import load_boom
from tcpest.io import write_log
from tcpest_cli.main import main

WARMUP = 5.0


def _report(tmp, name, psi, pipelines="accel,observer"):
    boom = dataclasses.replace(load_boom(None), kinematics="rigid")
    t = np.arange(0, 45, 0.02)
    log = slewing_rigid_log(boom, t, luffing([0.6, 0.2, -0.1, -0.4], [0.1] * 4, [45.0] * 4), psi,
                            noise_f=0.02, noise_omega=1e-3)
    write_log(log, tmp / f"{name}.csv")
    out = tmp / name
    assert main(["run", str(tmp / f"{name}.csv"), "--out", str(out), "--pipelines", pipelines,
                 "--kinematics", "rigid", "--warmup", str(WARMUP), "--report", "-q"]) == 0
    return out, parse(out / "report.html")


@pytest.fixture(scope="module")
def slewed(tmp_path_factory):
    return _report(tmp_path_factory.mktemp("slewing"), "slewed",
                   ramp_slews([(12.0, 0.15, 8.0, 2.0), (30.0, -0.1, 5.0, 2.0)]))


def _table(p, first_two):
    return next(tb for tb in p.tables if [c[0] for c in tb[0]][:2] == first_two)


def test_the_errors_while_slewing_and_not_match_estimates_csv(slewed):
    out, p = slewed
    est = pd.read_csv(out / "estimates.csv")
    t = est["t"].to_numpy()
    after = t >= t[0] + WARMUP
    slewing = est["slewing"].to_numpy()[after] == 1
    assert 0.2 < slewing.mean() < 0.8  # both parts are there
    rows = {r[0][0]: [c[0] for c in r[1:]] for r in _table(p, ["pipeline", "rmse slewing / cm"])[1:]}
    assert list(rows) == ["accel", "observer"]
    for pipe, cells in rows.items():
        e = (est[f"y_tcp_{pipe}"] - est["true_y_tcp"]).to_numpy()[after]
        want = [np.sqrt(np.mean(e[slewing] ** 2)), np.sqrt(np.mean(e[~slewing] ** 2)),
                np.abs(e[slewing]).max(), np.abs(e[~slewing]).max()]
        for cell, v in zip(cells, want):
            assert float(cell) == pytest.approx(100 * v, abs=0.006), (pipe, cells, want)
    text = " ".join(p.text)
    assert f"slewing during {100 * slewing.mean():.3g} % of those samples" in text


def test_what_was_compensated_and_the_slew_rate_figure(slewed):
    out, p = slewed
    slew = json.loads((out / "run.json").read_text())["slew"]
    assert slew["applied"] and len(slew["intervals"]) == 2
    facts = {r[0][0]: r[1][0] for r in _table(p, ["slewing compensation", "value"])[1:]}
    assert facts["slew rate from"] == "gyros (--slew auto)"
    assert facts["radius model (centripetal acceleration removed, eq. S2)"] == "rigid"
    assert facts["iterations (converged)"] == f"{slew['iterations']} (true)"
    assert facts["slewing: intervals, time / s, share of the log"].startswith("2, ")
    assert float(facts["max |slew rate| / (deg/s)"]) == pytest.approx(
        np.degrees(slew["max_abs_rate_rad_s"]), rel=5e-3)
    ivals = _table(p, ["t start / s", "t end / s"])[1:]
    for row, iv in zip(ivals, slew["intervals"]):
        assert float(row[0][0]) == pytest.approx(iv["t_start"]) and float(row[1][0]) == pytest.approx(iv["t_end"])
        assert float(row[3][0]) == pytest.approx(np.degrees(iv["max_abs_rate"]), rel=5e-3)
    assert "slewing" in {h[1] for h in p.headings if h[0] == "h3"}
    assert "fig-slew-rate" in p.figures and "shaded" in p.figure_captions["fig-slew-rate"]
    assert (out / "figures" / "fig-slew-rate.png").is_file()


def test_a_slew_rate_that_never_slews_is_one_line_and_a_planar_log_nothing(tmp_path):
    _, p = _report(tmp_path, "still", None, pipelines="observer")
    text = " ".join(p.text)
    assert "Slewing: nothing compensated (the slew rate never rises above its noise)." in text
    assert "fig-slew-rate" not in p.figures
    assert not any(tb[0][0][0] == "slewing compensation" for tb in p.tables)
    from report_fixtures import make_run, write_pumping_log
    from tcpest.report import build_report
    run = make_run(write_pumping_log(tmp_path / "planar.csv", T=30.0, fs=25.0), tmp_path / "planar",
                   ("observer",), warmup=10.0)
    p = parse(build_report(run)["html"])
    assert "slewing" not in {h[1] for h in p.headings} and "Slewing" not in " ".join(p.text)
