"""File formats: readers produce a SensorLog, writers take one. No estimator code here."""
