"""The appendix of a run's report (folded in the HTML): the recording, the boom, the package
versions, the run, every parameter of every pipeline and what each pipeline derived.
"""
from __future__ import annotations

import dataclasses

from tcpest.report.blocks import fmt, kv_table, readable_rows, row_colors
from tcpest.report.context import ReportContext
from tcpest.report.document import Document, Table

#: Readable names of the run.json "log" keys in the appendix.
LOG_LABELS = {"source": "log file", "sha256": "SHA-256", "format": "format", "n_samples": "samples",
              "duration": "duration / s", "fs": "rate / Hz", "dt": "sample period / s",
              "n_segments": "segment IMUs (N)", "imus": "IMUs", "tcp_omega": "TCP gyro",
              "truth": "ground-truth columns", "time_base": "time base", "window": "time window / s"}
#: Readable names of the run.json "boom" keys.
BOOM_LABELS = {"source": "boom file", "label": "label", "synthetic": "synthetic (not a measured machine)",
               "base_height": "base height / m", "segment_lengths": "segment lengths / m",
               "imu_positions": "IMU positions (fraction of the segment)"}
#: run.json "log" keys not in the recording table (shown in section 4 or below it)
NOT_IN_RECORDING = ("gaps", "warnings", "nan_counts", "sensor_check", "channel_info", "attrs", "units")


def appendix(doc: Document, c: ReportContext) -> None:
    """Folded: the recording, boom, versions, the run, every parameter and each pipeline's info."""
    info = c.run.info
    doc.section("appendix", "Appendix: log, boom, versions and parameters", folded=True)
    _recording_tables(doc, c)
    doc.section("appendix-boom", "Boom", 3).add(
        kv_table(readable_rows(_recorded(c, info.boom, "boom"), BOOM_LABELS)
                 or [("boom", "not recorded")], "boom"))
    doc.section("appendix-versions", "Versions", 3).add(
        Table(["package", "version"], [[k, str(v)] for k, v in info.versions.items()]
              or [["versions", "not recorded"]]))
    _run_tables(doc, c)
    _parameter_tables(doc, c)


def _recorded(c: ReportContext, part, where: str) -> dict:
    """The fields of a run.json block that the folder records (an older one may lack some)."""
    return {f.name: getattr(part, f.name) for f in dataclasses.fields(part)
            if f"{where}.{f.name}" not in c.run.missing}


def _recording_tables(doc, c: ReportContext) -> None:
    s = doc.section("appendix-recording", "Recording", 3)
    rec = c.run.info.log
    pairs = [(LOG_LABELS.get(k, k.replace("_", " ")), _window_text(v) if k == "window" else v)
             for k, v in _recorded(c, rec, "log").items() if k not in NOT_IN_RECORDING]
    if not pairs and (log := c.log) is not None:
        pairs = [("log file", log.meta.source), ("samples", log.n_samples),
                 ("duration / s", log.duration), ("rate / Hz", log.fs),
                 ("segment IMUs (N)", log.n_segments), ("TCP IMU", log.has_tcp)]
    s.add(kv_table(pairs, "recording"))
    cols = rec.channel_info.get("columns") or []  # the reader's list of the recorded columns
    extra = [(f"unit of {k}", v) for k, v in rec.units.items()]
    extra += [("recorded columns", ", ".join(map(str, cols)))] if cols else []
    extra += readable_rows({f"log attribute {k}": v for k, v in rec.attrs.items()})
    if extra:
        s.add(kv_table(extra, "recording details", collapsed=True))


def _window_text(win) -> str:
    return f"{fmt(win.start, 6)} – {fmt(win.end, 6)}" if win is not None else fmt(win)


def _run_tables(doc, c: ReportContext) -> None:
    info = c.run.info
    s = doc.section("appendix-run", "Run", 3)
    pairs = [("date", info.date), ("command", " ".join(info.command) or None),
             ("pipelines", ", ".join(c.run.pipelines)), ("warm-up / s", c.warmup),
             ("ground truth", info.has_truth if info.has_truth is not None else c.has_truth)]
    s.add(kv_table([(k, v) for k, v in pairs if v is not None], "run"))
    if info.runtime_s:
        s.add(Table(["pipeline", "run time / s"], [[p, fmt(v, 6)] for p, v in info.runtime_s.items()],
                    colors=row_colors(info.runtime_s)))


def _parameter_tables(doc, c: ReportContext) -> None:
    s = doc.section("appendix-parameters", "Every parameter used", 3)
    rows = []
    for p, block in c.run.settings.parameters.items():
        rows += [[p, k, fmt(v, 8)] for k, v in readable_rows(block)] or [[p, "(none)", "–"]]
    s.add(Table(["pipeline", "parameter", "value"], rows or [["–", "none recorded", "–"]]))
    rows = []
    for p, i in c.run.info.pipeline_info.items():
        rows += [[p, k, fmt(v, 6)] for k, v in readable_rows({k: v for k, v in i.items()
                                                              if k != "parameters"})]
    if rows:
        s.add(Table(["pipeline", "item", "value"], rows, collapsed=True,
                    caption="what each pipeline derived (error dynamics, NIS summary, final states)"))
