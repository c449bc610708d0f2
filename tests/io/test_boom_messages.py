"""Every boom-file error in the table of docs/boom-file.md ("Errors"), made and run through the
CLI: exit 2 and the documented one-line message ``<file>: <problem>; <what to do>``. The table
and the cases here must list the same errors (a new error is documented, a documented one is
tested)."""
from __future__ import annotations

import re
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import load_boom
from tcpest.io import write_log
from tcpest_cli.main import main

REPO = Path(__file__).resolve().parents[2]
DEFAULT = files("tcpest.data").joinpath("default_boom.toml").read_text()
#: <file>: <problem>; <what to do>, on one line
FORMAT = re.compile(r"^(?P<file>[^:;]+): (?P<problem>[^;]+?); (?P<todo>\S.*)$")


def _set(key: str, value: str, text: str = DEFAULT) -> str:
    """The boom file with ``key = value`` in [boom] (replaced, or added after [boom])."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith(f"{key} ="):
            lines[i] = f"{key} = {value}"
            return "\n".join(lines) + "\n"
    i = lines.index("[boom]")
    return "\n".join(lines[:i + 1] + [f"{key} = {value}"] + lines[i + 1:]) + "\n"


def _drop(*keys: str, text: str = DEFAULT) -> str:
    return "".join(line + "\n" for line in text.splitlines()
                   if not any(line.startswith(f"{k} =") for k in keys))


def _imu(role: str, key: str, value: str | None, text: str = DEFAULT) -> str:
    """The [[imu]] entry of ``role`` with ``key = value`` (None: the line removed)."""
    blocks = text.split("[[imu]]")
    for k, b in enumerate(blocks[1:], 1):
        if f'role = "{role}"' in b:
            lines = [ln for ln in b.split("\n") if not ln.startswith(f"{key} =")]
            if value is not None:
                lines.insert(1, f"{key} = {value}")
            blocks[k] = "\n".join(lines)
    return "[[imu]]".join(blocks)


CAL = "\n[calibration]\n"
#: case (the first column of the table) -> the boom file's text, or None for the special cases
CASES = {
    "not found": None,
    "a folder": None,
    "invalid TOML": DEFAULT.replace("[boom]", "[boom", 1),
    "no [boom] table": DEFAULT.replace("[boom]", "[frame]", 1),
    "missing key": _drop("base_height"),
    "wrong type": _set("base_height", '"high"'),
    "not a list": _set("segment_lengths", '"9.0"'),
    "not a boolean": _set("synthetic", '"yes"'),
    "not finite": _set("segment_lengths", "[9.0, nan, 8.0, 7.5]"),
    "implausible": _set("segment_lengths", "[9000.0, 8.0, 8.0, 7.5]"),
    "not positive": _set("segment_lengths", "[9.0, -8.0, 8.0, 7.5]"),
    "negative": _set("tip_mass", "-70.0"),
    "out of range": _set("imu_positions", "[0.5, 1.5, 0.5, 0.5]"),
    "empty list": _set("segment_lengths", "[]"),
    "list length": _set("mass_per_length", "[295.0, 235.0]"),
    "unknown choice": _set("kinematics", '"bent"'),
    "support_x1 outside segment 1": _set("support_x1", "12.0"),
    "elastic without beam data": _set("kinematics", '"elastic"', _drop("EI")),
    "[[imu]] without role": _imu("seg2", "role", None),
    "unknown role": _imu("seg2", "role", '"seg7"'),
    "duplicate role": _imu("seg2", "role", '"seg1"'),
    "bad axis": _imu("seg1", "xi", '"x"'),
    "same axis": _imu("seg1", "zeta", '"-x"'),
    "topic not a string": _imu("seg1", "topic", "3"),
    "[calibration] without offsets": DEFAULT + CAL + "tcp_imu_offset_deg = 0.1\n",
    "[calibration] offsets per segment": DEFAULT + CAL + "imu_offsets_deg = [0.1, 0.2, 0.3]\n",
    "segment count": None,
}


def documented() -> dict[str, str]:
    """case -> message of the table under "## Errors" in docs/boom-file.md."""
    text = (REPO / "docs" / "boom-file.md").read_text()
    section = text[text.index("\n## Errors\n") + len("\n## Errors\n"):]
    rows = {}
    for line in section.splitlines():
        if line.startswith("## "):
            break
        cells = ([c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
                 if line.startswith("|") else [])
        if len(cells) == 3 and cells[2].startswith("`"):
            rows[cells[0].strip("`")] = cells[2].strip("`").replace("\\|", "|")
    return rows


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    boom = load_boom(None)
    t = np.arange(0, 2, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    p = tmp_path_factory.mktemp("boom") / "log.csv"
    write_log(rigid_boom_log(boom, t, th, thd, thdd), p)
    return p


def test_the_table_documents_every_case():
    assert sorted(documented()) == sorted(CASES)


def _boom_arg(case: str, tmp_path: Path) -> str:
    if case == "not found":
        return "nope.toml"
    if case == "a folder":
        (tmp_path / "booms").mkdir()
        return "booms"
    text = CASES[case]
    if case == "segment count":  # a 3-segment boom for the 4-segment log
        text = _set("segment_lengths", "[9.0, 8.0, 8.0]", _drop(
            "mass_per_length", "EI", "joint_offsets", "imu_positions",
            text=DEFAULT.split('[[imu]]\nrole = "seg4"')[0]
            + "[[imu]]" + DEFAULT.split('[[imu]]\nrole = "seg4"')[1].split("[[imu]]", 1)[1]))
    (tmp_path / "boom.toml").write_text(text)
    return "boom.toml"


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_error_is_one_line_naming_file_problem_and_what_to_do(case, log, tmp_path,
                                                                   monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    boom = _boom_arg(case, tmp_path)
    assert main(["info", str(log), "--boom", boom]) == 2, case
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcpest: error: "), err
    message = lines[0][len("tcpest: error: "):]
    m = FORMAT.match(message)
    assert m and m["file"] == boom and len(m["todo"]) > 8, message
    want = documented()[case]
    pattern = ".*?".join(re.escape(part) for part in want.split("..."))
    assert re.fullmatch(pattern, message), f"{case}:\n  docs:   {want}\n  actual: {message}"
