"""The committed example reports (reports/<stem>/) exist for every sample log and are current.

Each reports/<stem>/report.html must hold the main sections results first (summary, key figures,
figures, data quality, then the appendix), and the SHA-256 recorded in
reports/<stem>/run.json must be that of sample_logs/<stem>.csv, so a report left stale after the
sample logs were regenerated fails here (regenerate: ``sh reports/make_reports.sh``).
"""
from __future__ import annotations

import hashlib
import json
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STEMS = sorted(p.stem for p in (ROOT / "sample_logs").glob("*.csv"))
SECTIONS = ("header", "key-figures", "figures", "data-quality", "appendix")


class _Sections(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids = []

    def handle_starttag(self, tag, attrs):
        if tag == "section":
            self.ids.append(dict(attrs).get("id"))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_there_are_sample_logs():
    assert STEMS, "no sample_logs/*.csv in the repository"


@pytest.mark.parametrize("stem", STEMS)
def test_example_report_exists_has_its_sections_and_matches_the_sample_log(stem):
    folder = ROOT / "reports" / stem
    html = folder / "report.html"
    assert html.is_file(), f"{html} missing: run sh reports/make_reports.sh"
    p = _Sections()
    p.feed(html.read_text(encoding="utf-8"))
    missing = [s for s in SECTIONS if s not in p.ids]
    assert not missing, f"{html}: sections {missing} missing"
    assert [s for s in p.ids if s in SECTIONS] == list(SECTIONS)  # results first, appendix last
    md = (folder / "report.md").read_text(encoding="utf-8").splitlines()
    h2 = [ln for ln in md if ln.startswith("## ")]
    assert h2[0] == "## 1 Summary" and h2[-1].startswith("## Appendix"), h2
    verdict = next(i for i, ln in enumerate(md) if ln.startswith("**Verdict"))  # "(band):" too
    assert verdict < md.index("## 2 Key figures")
    run = json.loads((folder / "run.json").read_text())
    log = ROOT / "sample_logs" / f"{stem}.csv"
    assert run["log"]["sha256"] == _sha256(log), (
        f"reports/{stem} was made from another version of {log.name}: "
        "regenerate with sh reports/make_reports.sh")
    assert (folder / "metrics.json").is_file() and (folder / "report.md").is_file()


def test_example_reports_can_be_compared(capsys):
    """compare works on the committed (metrics-only) example folders."""
    from tcpest_cli.main import main
    folders = [ROOT / "reports" / s for s in STEMS if (ROOT / "reports" / s / "metrics.json").is_file()]
    if len(folders) < 2:
        pytest.fail(f"need two example reports with metrics.json, found {folders}")
    assert main(["compare", *map(str, folders)]) == 0
    out = capsys.readouterr().out
    assert "metrics only" in out and "rmse / cm" in out
    assert main(["compare", *map(str, folders), "--all"]) == 0
    assert ".y_tcp.rmse" in capsys.readouterr().out
