"""Reports of runs: figures (matplotlib, only here), HTML and Markdown rendering, the builder.

``build_report(run_dir, log=None, thresholds=None, force=False)`` is the entry point used by
``tcpest report`` and ``tcpest run --report``.
"""


def build_report(run_dir, log=None, thresholds=None, force: bool = False, dpi: int = 100) -> dict:
    """Write report.html, report.md and figures/ into a run folder (see builder.build_report)."""
    from tcpest.report.builder import build_report as _build
    return _build(run_dir, log=log, thresholds=thresholds, force=force, dpi=dpi)
