"""The report of a real run: every section and figure, parsed (html.parser), not snapshot-matched.

Key-figure values are checked against an independent numpy computation from estimates.csv,
images are decoded as PNG and their sizes read from the IHDR chunk.
"""
from __future__ import annotations

import base64
import re
import shutil
import subprocess
import struct
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from report_fixtures import make_run, write_pumping_log
from tcpest.errors import ConfigError, OutputExistsError
from tcpest.report import build_report
from tcpest.report.thresholds import Thresholds, load_thresholds

PIPES_TRUTH = ("accel", "accel_lp", "observer", "cf", "cf3", "ekf_rts")
SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.mcap"
PIPES_FIELD = ("accel", "observer", "cf3", "ekf_attitude", "ekf_rts")
TRUTH_FIGS = {"fig-tcp-height", "fig-error-time", "fig-error-box", "fig-psd", "fig-gyro-bias",
              "fig-sample-intervals"} | {f"fig-inclination-seg{i}" for i in range(1, 5)}
FIELD_FIGS = {"fig-tcp-height", "fig-psd", "fig-gyro-bias", "fig-sample-intervals",
              "fig-pipelines-vs-reference", "fig-pipelines-vs-reference-box", "fig-cycle-amplitude",
              "fig-nis"} | {f"fig-inclination-seg{i}" for i in range(1, 5)}


class ReportParser(HTMLParser):
    """Collects section ids (in order), headings, figures with their images, table cells."""

    def __init__(self):
        super().__init__()
        self.sections, self.headings, self.figures, self.imgs = [], [], {}, []
        self.external = []
        self.tables = []  # list of rows; row = list of (text, class)
        self._fig = None
        self._h = None
        self._cell = None
        self.text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a.get("id"))
        if tag in ("h2", "h3"):
            self._h = [tag, a.get("id"), ""]
        if tag == "figure":
            self._fig = a.get("id")
        if tag == "img":
            self.imgs.append(a.get("src", ""))
            if self._fig:
                self.figures[self._fig] = a.get("src", "")
        if tag in ("link", "script") or (tag == "img" and not a.get("src", "").startswith("data:")):
            self.external.append((tag, a))
        if tag == "table":
            self.tables.append([])
        if tag == "tr" and self.tables:
            self.tables[-1].append([])
        if tag in ("td", "th"):
            self._cell = ["", a.get("class") or ""]

    def handle_endtag(self, tag):
        if tag in ("h2", "h3") and self._h:
            self.headings.append(tuple(self._h))
            self._h = None
        if tag == "figure":
            self._fig = None
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append(tuple(self._cell))
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._h is not None:
            self._h[2] += data
        if self._cell is not None:
            self._cell[0] += data


def parse(path) -> ReportParser:
    p = ReportParser()
    p.feed(Path(path).read_text())
    return p


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk; AssertionError if not a PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def decode_data_uri(src: str) -> bytes:
    assert src.startswith("data:image/png;base64,"), src[:40]
    return base64.b64decode(src.split(",", 1)[1], validate=True)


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
    assert p.sections == ["header", "key-figures", "figures", "data-quality"]
    titles = [h[2] for h in p.headings if h[0] == "h2"]
    assert [t.split()[0] for t in titles] == ["1", "2", "3", "4"]
    _check_images(p, TRUTH_FIGS)
    # the figures appear in the order
    order = [f for f in p.figures]
    assert order.index("fig-tcp-height") < order.index("fig-inclination-seg1") < \
        order.index("fig-error-time") < order.index("fig-error-box") < order.index("fig-psd") < \
        order.index("fig-gyro-bias")
    text = " ".join(p.text)
    for needle in ("SHA-256", "duration", "rate / Hz", "IMUs", "boom.base_height", "versions.numpy",
                   "date", "k_theta", "Gaps", "NaN", "jitter", "Sample-interval histogram"):
        assert needle.lower() in text.lower(), needle


def test_header_names_log_hash_and_every_parameter(runs):
    import json
    run = json.loads((runs["truth"] / "run.json").read_text())
    p = parse(runs["out_truth"]["html"])
    text = " ".join(p.text)
    assert run["log"]["sha256"] in text
    for pipe, prm in run["parameters"].items():
        for k in prm:
            assert f"{pipe}.{k}" in text, f"parameter {pipe}.{k} missing from the header"


def test_key_figures_match_an_independent_computation(runs):
    est = pd.read_csv(runs["truth"] / "estimates.csv")
    t = est["t"].to_numpy()
    after = t >= t[0] + 20.0
    truth = est["true_y_tcp"].to_numpy()
    rmse = {}
    for pipe in PIPES_TRUTH:
        e = (est[f"y_tcp_{pipe}"].to_numpy() - truth)[after]
        rmse[pipe] = float(np.sqrt(np.mean(e ** 2)))
    p = parse(runs["out_truth"]["html"])
    table = next(tb for tb in p.tables if tb and tb[0][0][0] == "pipeline" and "rmse / cm" == tb[0][1][0])
    header = [c[0] for c in table[0]]
    rows = {r[0][0].split()[0]: r for r in table[1:]}
    thr = load_thresholds(runs["thresholds"])
    for pipe in PIPES_TRUTH:
        row = rows[pipe]
        cell = row[header.index("rmse / cm")]
        assert float(cell[0]) == pytest.approx(100 * rmse[pipe], abs=0.006)
        band = thr.band("rmse", rmse[pipe])
        assert band in cell[1].split()
    best = min(rmse, key=rmse.get)
    assert "best" in rows[best][0][0] and "★" in rows[best][0][0]
    assert sum("★" in r[0][0] for r in table[1:]) == 1
    # the amplitude of the truth: a rigid boom with known angles, peak-to-peak per pumping window
    tr = rows["truth"]
    amp = float(tr[header.index("amplitude / cm")][0]) / 100
    y = truth[after]
    assert 0.5 * (y.max() - y.min()) < amp <= (y.max() - y.min()) + 1e-9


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
    for heading in ("## 1 ", "## 2 Key figures", "## 3 Figures", "## 4 Data quality"):
        assert heading in text
    assert (md.parent / "metrics.json").is_file()  # the run's metrics stay beside the report


def test_field_log_yields_the_no_truth_sections(runs):
    p = parse(runs["out_field"]["html"])
    assert p.sections == ["header", "key-figures", "figures", "data-quality", "no-truth"]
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
        assert float(rows[pipe][3][0]) == pytest.approx(info[pipe]["nis"]["mean"], rel=1e-3)


def test_existing_report_needs_force(runs):
    """Refused before any work; overwriting with --force is covered in tests/cli/test_report_cli.py."""
    before = Path(runs["out_truth"]["html"]).read_bytes()
    with pytest.raises(OutputExistsError):
        build_report(runs["truth"])
    assert Path(runs["out_truth"]["html"]).read_bytes() == before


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
    with pytest.raises(ConfigError, match="unknown threshold"):
        load_thresholds(f)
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
    assert Path(CHROMIUM).exists(), "chromium not installed: run .ci/browser.sh (apt-get install chromium)"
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
