"""Section 5 of a run's report, for a log without ground truth or reference: the pipelines
against the reference pipeline (over time and as box plots), the TCP movement amplitude per
pumping cycle and the EKF innovation statistics.
"""
from __future__ import annotations

from tcpest.report import figures as F
from tcpest.report.blocks import add_figure
from tcpest.evaluate.compare import FIELD_REFERENCE
from tcpest.report.context import ReportContext
from tcpest.report.document import Document
from tcpest.report.section_figures import nis_blocks


def no_truth_heading(doc: Document, c: ReportContext) -> None:
    s = doc.section("no-truth", "5 Without ground truth")
    s.add("!This log carries no ground truth (no true_y_tcp), so there are no error sections; "
          "instead the pipelines are compared with each other, the TCP movement amplitude is "
          "shown per pumping cycle, and the EKF innovations are checked for consistency.")


def reference_figures(doc, c: ReportContext) -> None:
    ref = c.ref
    if not (ref and len(c.heights) > 1):
        doc.sections[-1].add("Only one pipeline in this run, so nothing to compare it with.")
        return
    diffs = {p: y - c.yref for p, y in c.heights.items() if p != ref}
    doc.section("pipelines-vs-reference", f"Pipelines against {ref}", 3)
    add_figure(doc, "fig-pipelines-vs-reference", f"TCP height of each pipeline minus {ref}",
               c.png(F.error_over_time(c.t, diffs, c.warmup, ylabel=f"difference to {ref} / m",
                                       title=f"TCP height minus {ref}")),
               f"reference {ref}: the first of {', '.join(FIELD_REFERENCE)} present in the run")
    add_figure(doc, "fig-pipelines-vs-reference-box", f"Distribution of the differences to {ref}",
               c.png(F.error_boxplot({p: d[c.after] for p, d in diffs.items()},
                                     ylabel=f"difference to {ref} / m", title=f"TCP height minus {ref}")))


def cycle_amplitude_figure(doc, c: ReportContext) -> None:
    doc.section("cycle-amplitude", "TCP movement amplitude per pumping cycle", 3)
    if c.f_pump and any(a.size for _, a in c.amps.values()):
        add_figure(doc, "fig-cycle-amplitude", "TCP movement amplitude per pumping cycle",
                   c.png(F.cycle_amplitude(c.amps, c.f_pump)), f"pumping frequency {c.f_pump:.4g} Hz ({c.pump_src})")
    else:
        doc.sections[-1].add("No pumping frequency found, so no per-cycle amplitude.")


def nis_or_none(doc, c: ReportContext) -> None:
    if c.nis:
        nis_blocks(doc, c)
    else:
        doc.section("ekf-innovation", "EKF innovation statistics", 3).add(
            "No EKF pipeline (ekf_attitude, ekf, ekf_rts) in this run, so no innovation "
            "statistics; run with --pipelines including an EKF to get them.")
