"""The report of a real run: every section and figure, parsed (html.parser), not snapshot-matched.

Key-figure values are checked against an independent numpy computation from estimates.csv,
images are decoded as PNG and their sizes read from the IHDR chunk.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from html_parse import decode_data_uri, parse, png_size
from report_fixtures import make_run, write_pumping_log
from tcpest.errors import ConfigError, OutputExistsError
from tcpest.estimate.pipelines import DEFAULT_PIPELINES, PIPELINES
from tcpest.report import build_report
from tcpest.report.thresholds import Thresholds, load_thresholds

PIPES_TRUTH = DEFAULT_PIPELINES  # what `tcpest run --report` reports by default
SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.mcap"
PIPES_FIELD = ("accel", "observer", "cf3", "ekf_attitude", "ekf_rts")
TRUTH_FIGS = {"fig-tcp-height", "fig-error-time", "fig-error-box", "fig-psd", "fig-gyro-bias",
              "fig-sample-intervals"} | {f"fig-inclination-seg{i}" for i in range(1, 5)}
FIELD_FIGS = {"fig-tcp-height", "fig-psd", "fig-gyro-bias", "fig-sample-intervals",
              "fig-pipelines-vs-reference", "fig-pipelines-vs-reference-box", "fig-cycle-amplitude",
              "fig-nis"} | {f"fig-inclination-seg{i}" for i in range(1, 5)}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    # the bundled simulated sample log (flexible boom, realistic sensors) when present,
    # else a synthetic one with the same ingredients (pumping motion, noise, gyro bias)
    truth_log = SAMPLE if SAMPLE.is_file() else \
        write_pumping_log(d / "pump_truth.csv", T=60.0, fs=50.0, truth=True, gyro_bias=0.001)
    field_log = write_pumping_log(d / "pump_field.csv", T=60.0, fs=50.0, truth=False, seed=3)
    r_truth = make_run(truth_log, d / "run_truth", PIPES_TRUTH)
    r_field = make_run(field_log, d / "run_field", PIPES_FIELD)
    th = d / "thresholds.toml"
    th.write_text("[thresholds]\nrmse = [0.02, 0.05]\ndyn_rmse = [0.001, 0.01]\n")
    out_truth = build_report(r_truth, thresholds=th)
    out_field = build_report(r_field)
    return {"truth": r_truth, "field": r_field, "out_truth": out_truth, "out_field": out_field,
            "thresholds": th}


def _check_images(p: ReportParser, expected: set[str]):
    assert expected <= set(p.figures), f"missing figures {expected - set(p.figures)}"
    assert len(p.imgs) == len(p.figures)
    for fid, src in p.figures.items():
        w, h = png_size(decode_data_uri(src))
        assert 500 <= w <= 2000 and 200 <= h <= 2500, (fid, w, h)
    assert not p.external, f"external references in a self-contained report: {p.external}"


def test_truth_report_has_every_section_and_figure_in_order(runs):
    p = parse(runs["out_truth"]["html"])
    assert p.sections == ["header", "key-figures", "figures", "data-quality", "appendix"]
    titles = [h[2] for h in p.headings if h[0] == "h2"]
    assert [t.split()[0] for t in titles] == ["1", "2", "3", "4", "Appendix:"]
    _check_images(p, TRUTH_FIGS)
    # the figures appear in the order
    order = [f for f in p.figures]
    assert order.index("fig-tcp-height") < order.index("fig-inclination-seg1") < \
        order.index("fig-error-time") < order.index("fig-error-box") < order.index("fig-psd") < \
        order.index("fig-gyro-bias")
    text = " ".join(p.text)
    for needle in ("SHA-256", "duration", "rate / Hz", "IMUs", "base height / m", "numpy",
                   "k_theta", "Gaps", "NaN", "jitter", "Sample-interval histogram"):
        assert needle.lower() in text.lower(), needle
    # the run's date: a table row whose first cell is exactly "date", holding an ISO timestamp
    dates = [r[1][0] for tb in p.tables for r in tb if len(r) >= 2 and r[0][0].strip() == "date"]
    assert len(dates) == 1, dates
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d+)?([+-]\d{2}:\d{2}|Z)",
                        dates[0].strip()), dates[0]


def test_appendix_names_log_hash_versions_and_every_parameter(runs):
    import json
    run = json.loads((runs["truth"] / "run.json").read_text())
    p = parse(runs["out_truth"]["html"])
    text = " ".join(p.text)
    assert run["log"]["sha256"] in text
    prm = next(tb for tb in p.tables if [c[0] for c in tb[0]] == ["pipeline", "parameter", "value"])
    rows = {(r[0][0], r[1][0]): r[2][0] for r in prm[1:]}
    for pipe, block in run["parameters"].items():
        for k, v in block.items():
            assert (pipe, k) in rows, f"parameter {pipe}.{k} missing from the appendix"
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                assert float(rows[(pipe, k)]) == pytest.approx(v, rel=1e-6, abs=1e-12), (pipe, k)
        if not block:
            assert (pipe, "(none)") in rows
    vers = next(tb for tb in p.tables if [c[0] for c in tb[0]] == ["package", "version"])
    assert {r[0][0]: r[1][0] for r in vers[1:]} == {k: str(v) for k, v in run["versions"].items()}


def _flat_keys(d, prefix=""):
    """The dotted keys an old report printed: log.channel_info..., boom.base_height, observer.k_theta."""
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and v:
            yield from _flat_keys(v, key)
        elif prefix:
            yield key


def _json_keys(run: dict) -> set[str]:
    keys = set(_flat_keys({k: run[k] for k in ("log", "boom", "versions") if k in run}))
    keys |= set(_flat_keys(run.get("parameters") or {}))
    return {k for k in keys if k.count(".") >= 1}


def test_results_come_first_and_the_appendix_is_folded(runs):
    """Verdict and summary table open the page; log details only in the folded appendix; no
    flattened JSON key anywhere before it (HTML and Markdown)."""
    import json
    run = json.loads((runs["truth"] / "run.json").read_text())
    html = Path(runs["out_truth"]["html"]).read_text()
    i_verdict = html.index('class="verdict')
    i_summary = html.index("<table", i_verdict)
    i_key = html.index('<section id="key-figures">')
    i_app = html.index('<section id="appendix"><details><summary><h2>')
    assert i_verdict < i_summary < i_key < i_app
    assert html.index("</details></section>", i_app) > html.rindex("<table")  # every appendix table folded
    keys = _json_keys(run)
    assert "boom.base_height" in keys and "observer.k_theta" in keys  # the detector knows the old keys
    for k in keys:
        assert k not in html[:i_app], k  # before the appendix: none at all
        assert k not in html, k  # and readable labels in it, too
    assert run["log"]["sha256"] not in html[:i_app]  # log details wait in the appendix
    md = Path(runs["out_truth"]["md"]).read_text()
    lines = md.splitlines()
    h2 = [ln for ln in lines if ln.startswith("## ")]
    assert h2[0] == "## 1 Summary" and h2[-1].startswith("## Appendix")
    i_v = next(i for i, ln in enumerate(lines) if ln.startswith("**Verdict"))
    i_t = next(i for i, ln in enumerate(lines) if ln.startswith("| pipeline |"))
    assert i_v < i_t < lines.index("## 2 Key figures")
    before = "\n".join(lines[: lines.index(h2[-1])])
    for k in keys:
        assert k not in before, k


def test_verdict_names_the_best_causal_and_the_best_offline_pipeline(runs):
    """The headline: the lowest rmse among the causal pipelines and among the offline ones
    (independently computed from estimates.csv), each with its band, the criterion and the
    window; coloured by the lower of the two."""
    import json
    metrics = json.loads((runs["truth"] / "metrics.json").read_text())
    est = pd.read_csv(runs["truth"] / "estimates.csv")
    t = est["t"].to_numpy()
    after = t >= t[0] + 20.0
    rmse = {p: float(np.sqrt(np.mean((est[f"y_tcp_{p}"] - est["true_y_tcp"]).to_numpy()[after] ** 2)))
            for p in PIPES_TRUTH}
    assert metrics["evaluation"]["warmup_s"] == 20.0
    causal = min((p for p in rmse if PIPELINES[p].causal), key=rmse.get)
    offline = min((p for p in rmse if not PIPELINES[p].causal), key=rmse.get)
    assert offline == "ekf_rts"
    p = parse(runs["out_truth"]["html"])
    verdict = next(t for t in p.text if t.startswith("Best causal:"))
    m = re.fullmatch(r"Best causal: (\w+), TCP height RMSE ([0-9.]+) cm \((green|orange|red)\) "
                     r"over ([0-9]+) s after the 20 s warm-up; best offline: (\w+) ([0-9.]+) cm "
                     r"\((green|orange|red)\)(, no better than (\w+) here)?\.", verdict)
    assert m, verdict
    thr = load_thresholds(runs["thresholds"])
    assert m.group(1) == causal and float(m.group(2)) == pytest.approx(100 * rmse[causal], abs=0.006)
    assert m.group(3) == thr.band("rmse", rmse[causal])
    assert int(m.group(4)) == round(t[after][-1] - t[after][0])
    assert m.group(5) == offline and float(m.group(6)) == pytest.approx(100 * rmse[offline], abs=0.006)
    assert m.group(7) == thr.band("rmse", rmse[offline])
    assert (m.group(8) is not None) == (rmse[offline] >= rmse[causal])
    best = min(rmse, key=rmse.get)
    html = Path(runs["out_truth"]["html"]).read_text()
    assert f'class="verdict {thr.band("rmse", rmse[best])}"' in html
    # the summary table right after it: rmse/dyn_rmse/max_abs per pipeline, bands, the same best
    summary = next(tb for tb in p.tables if [c[0] for c in tb[0]] == [
        "pipeline", "estimate", "rmse / cm", "dyn_rmse / cm", "max_abs / cm"])
    rows = {r[0][0].replace(" ★", ""): r for r in summary[1:]}
    assert list(rows) == list(PIPES_TRUTH)
    for pipe in PIPES_TRUTH:
        assert rows[pipe][1][0] == ("causal" if PIPELINES[pipe].causal else "offline")
        assert float(rows[pipe][2][0]) == pytest.approx(100 * rmse[pipe], abs=0.006)
        assert thr.band("rmse", rmse[pipe]) in rows[pipe][2][1].split()
    assert "★" in rows[best][0][0] and sum("★" in r[0][0] for r in summary[1:]) == 1


def _highpass(x: np.ndarray, fs: float, w: float = 1.0) -> np.ndarray:
    """s/(s + w) by the bilinear transform s = K (1 - z^-1)/(1 + z^-1), K = 2 fs, as a recursion
    y[n] = (K (x[n] - x[n-1]) + (K - w) y[n-1]) / (K + w), started at rest (x[-1] = x[0], y = 0)."""
    K = 2.0 * fs
    y = np.zeros_like(x)
    for n in range(1, x.size):
        y[n] = (K * (x[n] - x[n - 1]) + (K - w) * y[n - 1]) / (K + w)
    return y


def test_key_figures_match_an_independent_computation(runs):
    import json
    est = pd.read_csv(runs["truth"] / "estimates.csv")
    t = est["t"].to_numpy()
    fs = 1.0 / float(np.median(np.diff(t)))
    after = t >= t[0] + 20.0
    truth = est["true_y_tcp"].to_numpy()
    stats = {}
    for pipe in PIPES_TRUTH:
        e_full = est[f"y_tcp_{pipe}"].to_numpy() - truth
        e, dyn = e_full[after], _highpass(e_full, fs)[after]
        a = np.abs(e)
        stats[pipe] = {"rmse": float(np.sqrt(np.mean(e ** 2))), "dyn_rmse": float(np.sqrt(np.mean(dyn ** 2))),
                       "max_abs": float(a.max()), "p95_abs": float(np.percentile(a, 95)),
                       "bias": float(e.mean())}
    p = parse(runs["out_truth"]["html"])
    table = next(tb for tb in p.tables if tb and [c[0] for c in tb[0]][:4] == ["pipeline", "rmse / cm",
                                                                             "dyn_rmse / cm", "max_abs / cm"]
                 and "p95_abs / cm" in [c[0] for c in tb[0]])
    header = [c[0] for c in table[0]]
    assert header[1:6] == [f"{m} / cm" for m in ("rmse", "dyn_rmse", "max_abs", "p95_abs", "bias")]
    rows = {r[0][0].split()[0]: r for r in table[1:]}
    thr = load_thresholds(runs["thresholds"])
    assert thr.dyn_rmse == (0.001, 0.01)  # the file's bands, not the defaults, colour the table
    for pipe in PIPES_TRUTH:
        for m, v in stats[pipe].items():
            cell = rows[pipe][header.index(f"{m} / cm")]
            assert float(cell[0]) == pytest.approx(100 * v, abs=0.006), (pipe, m)
            band = thr.band(m, v)
            assert band in ("green", "orange", "red")
            assert band in cell[1].split(), (pipe, m, v, cell)
    rmse = {pipe: st["rmse"] for pipe, st in stats.items()}
    best = min(rmse, key=rmse.get)
    assert "best" in rows[best][0][0] and "★" in rows[best][0][0]
    assert sum("★" in r[0][0] for r in table[1:]) == 1
    # the amplitude of the truth: a rigid boom with known angles, peak-to-peak per pumping window
    tr = rows["truth"]
    amp = float(tr[header.index("amplitude / cm")][0]) / 100
    y = truth[after]
    assert 0.5 * (y.max() - y.min()) < amp <= (y.max() - y.min()) + 1e-9
    # the pumping frequency and where it came from
    text = " ".join(p.text)
    m = re.search(r"Pumping frequency ([0-9.eE+-]+) Hz \(([^)]*)\)", text)
    assert m, "the report does not state the pumping frequency"
    f_pump, source = float(m.group(1)), m.group(2)
    metrics = json.loads((runs["truth"] / "metrics.json").read_text())
    attrs = (json.loads((runs["truth"] / "run.json").read_text())["log"].get("attrs") or {})
    if source.startswith("stated in log attrs."):
        stated = attrs
        for k in source[len("stated in log attrs."):].split("."):
            stated = stated[k]
        assert f_pump == pytest.approx(float(stated), rel=1e-3)
    else:
        assert source == "stated in metrics.json evaluation.f_pump", source
        assert f_pump == pytest.approx(metrics["evaluation"]["f_pump"], rel=1e-3)


def test_markdown_references_existing_pngs_same_set_as_html(runs):
    md = Path(runs["out_truth"]["md"])
    text = md.read_text()
    refs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert refs
    for r in refs:
        f = md.parent / r
        assert f.is_file(), r
        w, h = png_size(f.read_bytes())
        assert w > 500 and h > 200
    p = parse(runs["out_truth"]["html"])
    assert {Path(r).stem for r in refs} == set(p.figures)
    for heading in ("## 1 Summary", "## 2 Key figures", "## 3 Figures", "## 4 Data quality",
                    "## Appendix: log, boom, versions and parameters"):
        assert heading in text
    assert (md.parent / "metrics.json").is_file()  # the run's metrics stay beside the report


def test_field_log_yields_the_no_truth_sections(runs):
    p = parse(runs["out_field"]["html"])
    assert p.sections == ["header", "key-figures", "figures", "data-quality", "no-truth", "appendix"]
    _check_images(p, FIELD_FIGS)
    assert not {"fig-error-time", "fig-error-box"} & set(p.figures)
    h3 = {h[1] for h in p.headings if h[0] == "h3"}
    assert {"pipelines-vs-reference", "cycle-amplitude", "ekf-innovation"} <= h3
    text = " ".join(p.text)
    assert "No ground truth" in text and "true_y_tcp" in text
    assert "ekf_rts" in " ".join(h[2] for h in p.headings)  # compared against ekf_rts
    assert not (runs["field"] / "metrics.json").exists()
    # the EKF innovation table lists the two EKFs with the EKF's own summary numbers
    import json
    info = json.loads((runs["field"] / "run.json").read_text())["info"]
    nis_table = next(tb for tb in p.tables if tb and tb[0][0][0] == "pipeline" and tb[0][3][0] == "mean NIS")
    rows = {r[0][0]: r for r in nis_table[1:]}
    for pipe in ("ekf_attitude", "ekf_rts"):
        shown = rows[pipe][3][0]  # rounded to the digits shown: within half a unit of the last
        half_unit = 0.5 * 10.0 ** -len(shown.partition(".")[2])
        assert abs(float(shown) - info[pipe]["nis"]["mean"]) <= half_unit * (1 + 1e-9), shown


def test_existing_report_needs_force(runs):
    """Refused before any work; overwriting with --force is covered in tests/cli/test_report_cli.py."""
    before = Path(runs["out_truth"]["html"]).read_bytes()
    with pytest.raises(OutputExistsError):
        build_report(runs["truth"])
    assert Path(runs["out_truth"]["html"]).read_bytes() == before


CHECKS = [{"imu": "imu1", "verdict": "ok", "gain": 1.002, "coherence": 0.991, "message": "gyro matches"},
          {"imu": "imu2", "verdict": "warning", "gain": -0.98, "coherence": 0.95, "message": "gyro sign flipped?"},
          {"imu": "imu3", "verdict": "error", "gain": None, "coherence": 0.1, "message": "no signal"},
          {"imu": "tcp", "verdict": "no verdict", "gain": None, "coherence": None, "message": "too short"}]


@pytest.fixture(scope="module")
def field_extras(runs, tmp_path_factory):
    """The field run again, its run.json carrying a sensor check and a time window, reported with
    a progress callback: (build_report's result, the progress calls)."""
    import json
    run = tmp_path_factory.mktemp("extras") / "run"
    shutil.copytree(runs["field"], run, ignore=shutil.ignore_patterns("report.*", "figures"))
    rj = json.loads((run / "run.json").read_text())
    rj["log"].update(sensor_check=CHECKS, window={"start": 2.5, "end": 57.5})
    (run / "run.json").write_text(json.dumps(rj))
    calls = []
    out = build_report(run, progress=lambda done, total, what: calls.append((done, total, what)))
    return out, calls


def test_progress_is_reported_per_section_and_figure(runs, field_extras):
    """progress(done, total, what) as each step starts: first the reading (total not yet
    known), then 1..total in order, one call per step, the report unchanged."""
    out, calls = field_extras
    assert calls[0] == (0, 1, "reading the run folder")
    totals = {c[1] for c in calls[1:]}
    assert len(totals) == 1 and [c[0] for c in calls[1:]] == list(range(1, totals.pop() + 1))
    whats = [c[2] for c in calls]
    assert all(isinstance(w, str) and w for w in whats) and len(set(whats)) == len(whats)
    p = parse(out["html"])
    assert len(calls) > len(p.sections) + len(p.figures) // 2  # finer than one call per section
    assert whats[1] == "summary" and whats[-2].startswith("writing") and whats[-1].startswith("wrote")
    assert sum(w.startswith("figure") for w in whats) >= len(p.figures) - 3  # ~one per figure
    # the figures are the same with or without a progress callback, byte for byte
    ref = {f.name: f.read_bytes() for f in (runs["field"] / "figures").glob("*.png")}
    assert {f.name: f.read_bytes() for f in (out["html"].parent / "figures").glob("*.png")} == ref


def test_data_quality_shows_the_sensor_check_and_the_window(runs, field_extras, tmp_path):
    p = parse(field_extras[0]["html"])
    table = next(tb for tb in p.tables if [c[0] for c in tb[0]] == ["IMU", "verdict", "gain", "coherence",
                                                                     "message"])
    rows = {r[0][0]: r for r in table[1:]}
    assert list(rows) == ["imu1", "imu2", "imu3", "tcp"]
    assert [rows[k][1] for k in rows] == [("ok", "green"), ("warning", "orange"), ("error", "red"),
                                          ("no verdict", "")]
    assert float(rows["imu2"][2][0]) == pytest.approx(-0.98) and rows["imu3"][2][0] == "–"
    assert rows["imu2"][4][0] == "gyro sign flipped?"
    text = " ".join(p.text)
    assert "Time window: the run used 2.5 s to 57.5 s of the recording." in text
    assert "window 2.5-57.5 s of the recording" in text  # in the summary's one-line identity too
    # absent (a run folder written before the check existed): said so, no table
    run = tmp_path / "old_run"
    shutil.copytree(runs["field"], run, ignore=shutil.ignore_patterns("report.*", "figures"))
    rj = json.loads((run / "run.json").read_text())
    assert rj["log"].pop("sensor_check")  # today's runs record it
    (run / "run.json").write_text(json.dumps(rj))
    p = parse(build_report(run)["html"])
    assert "Sensor-configuration check: not recorded for this run." in " ".join(p.text)
    assert not any(tb[0][0][0] == "IMU" for tb in p.tables)


def test_field_verdict_names_the_reference_and_the_spread(runs):
    est = pd.read_csv(runs["field"] / "estimates.csv")
    t = est["t"].to_numpy()
    after = t >= t[0] + 20.0
    ref = est["y_tcp_ekf_rts"].to_numpy()
    rms = {p: float(np.sqrt(np.mean((est[f"y_tcp_{p}"].to_numpy() - ref)[after] ** 2)))
           for p in PIPES_FIELD if p != "ekf_rts"}
    lo, hi = min(rms, key=rms.get), max(rms, key=rms.get)
    p = parse(runs["out_field"]["html"])
    verdict = next(x for x in p.text if x.startswith("No ground truth in this log"))
    assert "no best pipeline" in verdict and "best causal" not in verdict.lower()
    m = re.search(r"differ from ekf_rts by ([0-9.]+) cm \((\w+)\) to ([0-9.]+) cm \((\w+)\) rms "
                  r"\(ekf_rts: the reference pipeline", verdict)
    assert m, verdict
    assert (m.group(2), m.group(4)) == (lo, hi)
    assert float(m.group(1)) == pytest.approx(100 * rms[lo], abs=0.006)
    assert float(m.group(3)) == pytest.approx(100 * rms[hi], abs=0.006)


def test_thresholds_file_validation(tmp_path):
    assert Thresholds().band("rmse", 0.01) == "green"
    assert Thresholds().band("rmse", 0.10) == "orange"
    assert Thresholds().band("rmse", 0.20) == "red"
    assert Thresholds().band("bias", -0.2) == "red"  # on |bias|
    assert Thresholds().band("amp", 0.1) is None
    f = tmp_path / "t.toml"
    f.write_text("[thresholds]\nrmse = [0.1, 0.05]\n")
    with pytest.raises(ConfigError, match="green_max <= orange_max"):
        load_thresholds(f)
    f.write_text("[thresholds]\nrmsee = [0.01, 0.05]\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) rmsee in \[thresholds\]"):
        load_thresholds(f)
    for text, msg in (("rmse = 0.05", "must be a list of numbers"),
                      ("rmse = [0.01, 0.05, 0.1]", r"has 3 entries but \[green_max, orange_max\] has 2"),
                      ("bias = [-0.01, 0.05]", "must not be negative"),
                      ("rmse = [0.01, nan]", "must be finite")):
        f.write_text(f"[thresholds]\n{text}\n")
        with pytest.raises(ConfigError, match=msg):
            load_thresholds(f)
    f.write_text("[thresholds]\nrmse = [0.01, 0.04]\n")
    th = load_thresholds(f)
    assert th.rmse == (0.01, 0.04) and th.dyn_rmse == Thresholds().dyn_rmse and th.source == str(f)
    with pytest.raises(ConfigError, match="not found"):
        load_thresholds(tmp_path / "missing.toml")


# --- headless Chromium (Debian package `chromium`, installed by .ci/browser.sh) ----------------
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHECK_JS = """<script>window.addEventListener('load', function () {
  var im = document.images, ok = 0;
  for (var i = 0; i < im.length; i++) { if (im[i].complete && im[i].naturalWidth > 0) ok++; }
  var d = document.createElement('div'); d.id = 'tcpest-check';
  d.textContent = 'images ' + ok + '/' + im.length; document.body.appendChild(d);
  console.log('TCPEST-CHECK-DONE');
});</script>"""


def _chromium(tmp: Path, *args) -> subprocess.CompletedProcess:
    from shared_data import require
    require(Path(CHROMIUM), "chromium (Debian package chromium; `sh .ci/browser.sh` installs it)")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp / 'profile'}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180)


def _open_and_check(tmp: Path, html: str, name: str):
    """Load a page with the image check injected: (marker text, console messages)."""
    page = tmp / name
    page.write_text(html.replace("</body>", CHECK_JS + "</body>"))
    res = _chromium(tmp, "--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000",
                    "--dump-dom", page.as_uri())
    m = re.search(r'id="tcpest-check">([^<]*)<', res.stdout)
    console = [ln for ln in res.stderr.splitlines()
               if ("CONSOLE" in ln or "Uncaught" in ln) and "TCPEST-CHECK-DONE" not in ln]
    return (m.group(1) if m else None), console


def test_html_report_opens_in_headless_chromium(runs, tmp_path):
    html = Path(runs["out_truth"]["html"]).read_text()
    n_img = len(parse(runs["out_truth"]["html"]).imgs)
    marker, console = _open_and_check(tmp_path, html, "report_check.html")
    assert marker == f"images {n_img}/{n_img}", marker
    assert console == [], console
    # the detection itself works: a console error and a broken image are seen
    bad = ("<!DOCTYPE html><html><body><img src='data:image/png;base64,AAAA'>"
           "<script>console.error('deliberate failure')</script></body></html>")
    marker_bad, console_bad = _open_and_check(tmp_path, bad, "control.html")
    assert marker_bad == "images 0/1"
    assert any("deliberate failure" in ln for ln in console_bad)
    # screenshot of the first screen, not blank
    shot = tmp_path / "first_screen.png"
    _chromium(tmp_path, "--hide-scrollbars", f"--screenshot={shot}", "--window-size=1280,900",
              Path(runs["out_truth"]["html"]).as_uri())
    assert shot.is_file()
    assert png_size(shot.read_bytes()) == (1280, 900)
    import matplotlib.image as mpimg
    img = mpimg.imread(shot)[..., :3]
    ink = np.mean(np.any(img < 0.8, axis=-1))  # share of clearly non-white pixels (text, tables)
    assert 0.01 < ink < 0.9 and img.std() > 0.02, (ink, img.std())


LAYOUT_JS = """<script>window.addEventListener('load', function () {
  var v = document.querySelector('#header .verdict'), tb = document.querySelector('#header table');
  var d = document.createElement('div'); d.id = 'tcpest-layout';
  var a = v.getBoundingClientRect(), b = tb.getBoundingClientRect();
  d.textContent = [window.innerWidth, window.innerHeight, a.top, a.bottom, b.top, b.bottom].join(' ');
  document.body.appendChild(d);
});</script>"""


def _first_screen_layout(tmp: Path, html: str, name: str) -> dict:
    """Load a copy of the page at 1280x900 with a measuring script (the copy only) and read back
    the viewport and the positions of the verdict and the summary table (CSS px)."""
    page = tmp / name
    page.write_text(html.replace("</body>", LAYOUT_JS + "</body>"))
    res = _chromium(tmp, "--window-size=1280,900", "--hide-scrollbars", "--virtual-time-budget=10000",
                    "--dump-dom", page.as_uri())
    m = re.search(r'id="tcpest-layout">([^<]*)<', res.stdout)
    assert m, res.stderr[-2000:]
    keys = ("width", "height", "verdict_top", "verdict_bottom", "table_top", "table_bottom")
    return dict(zip(keys, map(float, m.group(1).split())))


EXAMPLE = Path(__file__).resolve().parents[2] / "reports" / "pose1" / "report.html"


@pytest.mark.parametrize("which", ["truth", "field", "example"])
def test_verdict_and_summary_table_are_on_the_first_screen(runs, tmp_path, which):
    """Headless Chromium, window 1280x900: the verdict and the whole summary table lie inside the
    first screen, the viewport the window leaves (the committed example report too: 8 pipelines)."""
    src = EXAMPLE if which == "example" else Path(runs[f"out_{which}"]["html"])
    html = src.read_text()
    assert "<script" not in html  # the shipped report stays script-free
    lay = _first_screen_layout(tmp_path, html, "layout.html")
    assert lay["width"] == 1280 and 700 <= lay["height"] <= 900, lay
    screen = lay["height"]
    assert 0 <= lay["verdict_top"] < lay["verdict_bottom"] <= lay["table_top"] < lay["table_bottom"] <= screen, lay
    # the measurement sees a table pushed off the first screen
    pushed = html.replace('<section id="header">', '<div style="height:1200px"></div><section id="header">')
    lay = _first_screen_layout(tmp_path, pushed, "pushed.html")
    assert lay["table_top"] > screen, lay


def test_three_segment_boom_with_a_gap(tmp_path):
    """N = 3 (nothing assumes 4) and a 2 s gap: three inclination figures, the gap listed."""
    from tcpest.boom import load_boom
    from tcpest.io import write_log
    from tcpest.log import SensorLog
    from report_fixtures import pumping_log
    bfile = tmp_path / "boom3.toml"
    bfile.write_text("[boom]\nbase_height = 3.0\nsegment_lengths = [8.0, 7.0, 6.0]\n")
    boom = load_boom(bfile)
    log = pumping_log(T=40.0, fs=25.0, boom=boom)
    keep = ~((log.t > 25.0) & (log.t < 27.0))
    log = SensorLog.from_columns({k: v[keep] for k, v in log.columns().items()}, log.meta)
    write_log(log, tmp_path / "gap3.csv")
    run = make_run(tmp_path / "gap3.csv", tmp_path / "run", ("observer",), boom=boom, warmup=10.0)
    out = build_report(run)  # the log is re-read from run.json for the raw-sensor panels
    p = parse(out["html"])
    segs = sorted(f for f in p.figures if f.startswith("fig-inclination-seg"))
    assert segs == ["fig-inclination-seg1", "fig-inclination-seg2", "fig-inclination-seg3"]
    gap_table = next(tb for tb in p.tables if tb and tb[0][0][0] == "first sample after")
    assert len(gap_table) == 2
    assert float(gap_table[1][3][0]) == pytest.approx(2.04, abs=0.05)  # 25.0 .. 27.04 s


def _damage(src: Path, dst: Path, rows: int, cut_mid_line: bool) -> Path:
    """Copy a run folder with estimates.csv cut to ``rows`` data rows (the last one cut mid-line)."""
    shutil.copytree(src, dst)
    lines = (src / "estimates.csv").read_text().splitlines(keepends=True)
    kept = "".join(lines[: rows + 1])
    if cut_mid_line:
        kept = kept[: -len(lines[rows]) // 2]
    (dst / "estimates.csv").write_text(kept)
    return dst


@pytest.mark.parametrize("cut_mid_line", [True, False])
def test_a_damaged_run_folder_is_refused_exit_2(runs, tmp_path, capsys, cut_mid_line):
    """estimates.csv cut to 47 rows (run.json: all samples): no report from mixed data."""
    import json
    from tcpest.errors import InputError
    from tcpest_cli.main import main
    n = json.loads((runs["truth"] / "run.json").read_text())["log"]["n_samples"]
    assert n > 47
    bad = _damage(runs["truth"], tmp_path / "damaged", 47, cut_mid_line)
    for f in ("report.html", "report.md", "figures"):
        shutil.rmtree(bad / f) if (bad / f).is_dir() else (bad / f).unlink()
    with pytest.raises(InputError, match="damaged run folder"):
        build_report(bad)
    assert main(["report", str(bad)]) == 2
    assert "damaged run folder" in capsys.readouterr().err
    assert not (bad / "report.html").exists()
    assert main(["compare", str(runs["truth"]), str(bad)]) == 2  # compare reads it the same way
    assert "damaged run folder" in capsys.readouterr().err


def test_sample_interval_histogram_range_of_a_uniform_log():
    """Float noise of a uniform time base is not shown as spread: x range >= +-5 % of the period."""
    import matplotlib.pyplot as plt
    from tcpest.report import figures as F
    dt = np.diff(np.arange(12001) * 0.01)  # 10 ms with ~1e-15 s round-off
    fig = F.sample_intervals(dt, 0.01, np.zeros(dt.size, bool))
    lo, hi = fig.axes[0].get_xlim()
    plt.close(fig)
    assert lo <= 10.0 - 0.5 and hi >= 10.0 + 0.5, (lo, hi)
    assert hi - lo < 5.0  # still a close look at the nominal period
    jit = np.full(1000, 0.01)
    jit[10] = 0.0125  # a 2.5 ms late sample (not a gap) stays in range
    fig = F.sample_intervals(jit, 0.01, np.zeros(jit.size, bool))
    lo, hi = fig.axes[0].get_xlim()
    plt.close(fig)
    assert lo < 10.0 and hi > 12.5


def test_cycle_amplitude_legend_does_not_cover_the_data():
    import matplotlib.pyplot as plt
    from tcpest.report import figures as F
    tm = np.arange(1.5, 120, 3.33)
    series = {"truth": (tm, 0.2 + 0.01 * np.sin(tm))}
    series.update({p: (tm, 0.2 + 0.005 * k + 0.01 * np.sin(tm)) for k, p in enumerate(PIPES_FIELD)})
    fig = F.cycle_amplitude(series, 0.3)
    fig.canvas.draw()
    ax = fig.axes[0]
    leg, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    plt.close(fig)
    assert not leg.overlaps(box), (leg, box)
    assert leg.x0 >= box.x1 and leg.x1 <= fig.bbox.x1 + 1  # right of the axes, inside the figure
