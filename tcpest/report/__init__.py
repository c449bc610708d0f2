"""Reports of runs: figures (matplotlib, only here), HTML and Markdown rendering, the builder.

``build_report(run_dir, log=None, thresholds=None, force=False, progress=None, reference=None)``
is the entry
point used by ``tcpest report`` and ``tcpest run --report``; :mod:`tcpest.report.compare_page`
renders the page of ``tcpest compare`` and :mod:`tcpest.report.batch_summary` the summary of
``tcpest batch``.

The builder is imported when a report is built, not with the package: importing it loads
matplotlib and scipy.signal (2.7 s measured, against 0.14 s for ``tcpest.report.thresholds``,
which ``tcpest batch`` imports to check ``--thresholds`` before any log runs).
"""


def build_report(run_dir, log=None, thresholds=None, force: bool = False, dpi: int = 100,
                 progress=None, reference=None) -> dict:
    """Write report.html, report.md and figures/ into a run folder (see builder.build_report).

    ``progress(done: int, total: int, what: str)``, if given, is called after each step;
    ``reference``: the run's Reference (None: re-read from metrics.json's reference block).
    """
    from tcpest.report.builder import build_report as _build  # matplotlib: see the module docstring
    return _build(run_dir, log=log, thresholds=thresholds, force=force, dpi=dpi, progress=progress,
                  reference=reference)
