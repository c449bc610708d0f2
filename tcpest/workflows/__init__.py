"""Workflows that run the pipelines over many logs: ``batch``, ``regress`` (above the runner)."""
