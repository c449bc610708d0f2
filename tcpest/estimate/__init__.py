"""Estimators of the paper, one module each; they take arrays and parameters, never files."""
