"""The bundled sample recordings are physically plausible: the TCP stays above the ground."""
from __future__ import annotations

import warnings
from importlib.resources import files
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tcpest.boom import load_boom
from tcpest.io import find_logs, read_log
from tcpest.io.reference import is_reference_file

SAMPLES = Path(__file__).resolve().parent.parent / "sample_logs"
LOGS = [p for p in find_logs(SAMPLES) if not is_reference_file(p)]
REFERENCES = sorted(SAMPLES.rglob("*.ref.csv"))


def test_the_samples_are_found():
    names = {p.name for p in LOGS}
    assert {"pose1.csv", "pose1.mcap", "pose2.csv", "pose2.mcap", "still.mcap", "pump"} <= names
    assert {p.name for p in REFERENCES} == {"still.ref.csv", "pump.ref.csv"}


@pytest.mark.parametrize("path", [*LOGS, Path(str(files("tcpest.data").joinpath("pose1.csv")))],
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_true_tcp_stays_above_the_ground(path):
    """true_y_tcp (m above the ground of base_height) is positive at every sample of every
    sample log that has truth."""
    boom = next((b for b in (path.parent / "boom.toml", path.parent.parent / "boom.toml")
                 if b.is_file() and SAMPLES in b.parents), None)  # a sample folder's boom file
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log(path, load_boom(boom) if boom else None, sensor_check="warn")
    if not log.has_truth:
        return  # a field-like log: its reference is checked below
    y = log.truth["true_y_tcp"]
    assert np.all(np.isfinite(y)) and y.min() > 0.0, f"{path}: TCP down to {y.min():.3f} m"


@pytest.mark.parametrize("path", REFERENCES, ids=lambda p: p.name)
def test_the_references_measure_the_tcp_above_the_ground(path):
    y = pd.read_csv(path)["y_tcp"].dropna().to_numpy()
    assert y.size and y.min() > 0.0
