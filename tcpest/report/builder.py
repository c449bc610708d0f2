"""Build the report of one run folder: ``report.html``, ``report.md`` + ``figures/*.png``.

Reads what ``tcpest run`` wrote (:func:`tcpest.runfolder.load_run_folder`, a
:class:`~tcpest.runfolder.RunRecord`) and, for the raw-sensor panels, the log itself (passed
in, or re-read from the path in run.json). Never re-runs an estimator.

Results come first: the summary (verdict, summary table), the key figures, the figures, data
quality, then an appendix with the log details, boom, versions and every parameter. One
module per section (``section_*``); :func:`report_steps` lists the steps (one per section or
figure, each reading the shared :class:`~tcpest.report.context.ReportContext`);
:func:`build_report` runs them, reporting progress.
"""
from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from functools import partial
from pathlib import Path

from tcpest.io.atomic import atomic_dir, check_writable, write_text_atomic
from tcpest.report import section_figures as S3
from tcpest.report import section_no_truth as S5
from tcpest.report.context import ReportContext, load_run_data, report_context
from tcpest.report.document import Document
from tcpest.report.html import render_html
from tcpest.report.markdown import figure_path, render_markdown
from tcpest.report.section_appendix import appendix
from tcpest.report.section_key_figures import key_figures
from tcpest.report.section_quality import data_quality, reference_quality
from tcpest.report.section_slewing import has_slewing_part, slewing
from tcpest.report.section_summary import summary
from tcpest.report.thresholds import Thresholds, load_thresholds

REPORT_FILES = ("report.html", "report.md", "figures")

Progress = Callable[[int, int, str], None]


def report_steps(c: ReportContext) -> list[tuple[str, Callable[[Document, ReportContext], None]]]:
    """The report's steps in document order: (what, step(doc, context)), one per section or figure."""
    steps = [("summary", summary), ("key figures", key_figures), ("figures", S3.figures_heading),
             ("figure: TCP height", S3.tcp_height_figure)]
    steps += [(f"figure: segment {i} inclination", partial(S3.inclination_figure, i=i))
              for i in c.segments]
    if c.has_errors:
        steps += [("figure: error over time", S3.error_time_figure),
                  ("figure: error distribution", S3.error_box_figure)]
    steps += [("figure: spectra", S3.psd_figure), ("figure: gyro bias", S3.bias_figure)]
    if c.has_errors and c.nis:
        steps.append(("figure: EKF innovations", S3.nis_blocks))
    if has_slewing_part(c):
        steps.append(("slewing", slewing))
    steps.append(("data quality", data_quality))
    if c.against_reference:
        steps.append(("reference and clock alignment", reference_quality))
    if not c.has_errors:
        steps += [("without truth", S5.no_truth_heading),
                  ("figures: pipelines against the reference", S5.reference_figures),
                  ("figure: amplitude per cycle", S5.cycle_amplitude_figure),
                  ("figure: EKF innovations", S5.nis_or_none)]
    steps.append(("appendix", appendix))
    return steps


def build_report(run_dir, log=None, thresholds=None, force: bool = False, dpi: int = 100,
                 progress: Progress | None = None, reference=None) -> dict:
    """Write report.html, report.md and figures/*.png into the run folder ``run_dir``.

    ``log``: the run's SensorLog (re-read from run.json's path when None); ``reference``: the
    run's Reference (re-read from metrics.json's reference block when None); ``thresholds``: a
    :class:`Thresholds`, a TOML path, or None for the defaults. Existing report files are kept
    unless ``force``. ``progress(done, total, what)`` is called as each step starts (``done``
    steps finished; first (0, 1, "reading the run folder") while the total is not known yet:
    then every section and figure, writing the files) and once at the end (done == total).
    Returns {"html": path, "md": path, "figures": [paths]}.
    """
    run_dir = Path(run_dir)
    th = thresholds if isinstance(thresholds, Thresholds) else load_thresholds(thresholds)
    for name in REPORT_FILES:
        check_writable(run_dir / name, force)
    say = progress or (lambda done, total, what: None)
    say(0, 1, "reading the run folder")
    c = report_context(*load_run_data(run_dir, log), th, dpi, reference)
    steps = report_steps(c)
    total = len(steps) + 2
    doc = Document(title=f"tcpest report: {c.log_name}",
                   subtitle=f"run folder {run_dir.name} · report generated "
                            f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")
    for done, (what, step) in enumerate(steps, 1):
        say(done, total, what)
        step(doc, c)
    say(total - 1, total, "writing report.html, report.md and figures/")
    figs = doc.figures()
    with atomic_dir(run_dir / "figures", force=True) as tmp:
        for f in figs:
            (tmp / f"{f.id}.png").write_bytes(f.png)
    write_text_atomic(run_dir / "report.md", render_markdown(doc), force)
    write_text_atomic(run_dir / "report.html", render_html(doc), force)
    say(total, total, "wrote report.html, report.md and figures/")
    return {"html": run_dir / "report.html", "md": run_dir / "report.md",
            "figures": [run_dir / figure_path(f) for f in figs]}
