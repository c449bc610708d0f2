"""Evaluation of estimates against ground truth: error statistics, comparisons, regressions."""
