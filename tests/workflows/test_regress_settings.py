"""tcpest regress with settings other than the baseline's: a given boom or params file (and the
kinematics, sensor check, clock alignment) is checked like a code change and stated in the
header and the JSON; settings that change what the statistics mean are exit 2 naming both
values; baselines of older tcpest versions are read with a note."""
from __future__ import annotations

import hashlib
import json
import math
from importlib import resources
from pathlib import Path

import pytest

from report_fixtures import write_pumping_log
from tcpest.io import write_log
from tcpest.io.reference import write_reference
from tcpest.sim.field import joint_move_log, make_reference
from tcpest_cli.main import main

PIPES = "accel,observer"
WARMUP = "10"
DY = 0.2  # m, the base-height error of the corrected boom file
OFFSET = 2.345  # s, clock offset of the reference instrument


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _default_boom_text() -> str:
    return resources.files("tcpest.data").joinpath("default_boom.toml").read_text()


def _boom_with_base_height(path: Path, h: float) -> Path:
    text = _default_boom_text().replace("base_height = 4.0", f"base_height = {h}")
    assert f"base_height = {h}" in text
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A log with truth (rigid boom, gyro bias) and its baseline made with the defaults."""
    d = tmp_path_factory.mktemp("regress_settings")
    log = write_pumping_log(d / "pose.csv", T=30.0, fs=25.0, seed=1, gyro_bias=0.001)
    baseline = d / "baseline.json"
    assert main(["regress", str(log), "--baseline", str(baseline), "--update-baseline",
                 "--pipelines", PIPES, "--warmup", WARMUP]) == 0
    return {"dir": d, "log": log, "baseline": baseline, "doc": json.loads(baseline.read_text())}


def _check(base, tmp_path, *extra, baseline=None):
    """(exit code, JSON summary, printed text) of a check of the log against the baseline."""
    out = tmp_path / f"summary{len(list(tmp_path.glob('summary*.json')))}.json"
    rc = main(["regress", str(base["log"]), "--baseline", str(baseline or base["baseline"]),
               "--json-out", str(out), *extra])
    return rc, (json.loads(out.read_text()) if out.exists() else None)


def _rows(summary) -> dict:
    return {r["metric"]: r for r in summary["logs"][0]["rows"]}


# --- a boom or params file that differs: checked like a code change --------------------------

def test_a_boom_file_with_the_base_height_0_2_m_off_is_a_regression_exit_3(base, tmp_path, capsys):
    """Every TCP height moves by the base offset: each pipeline's height error e becomes e + DY,
    so bias rises by exactly DY and rmse to sqrt(rmse^2 + 2 DY bias + DY^2), while the
    inclinations and the dynamic (high-passed) error do not move."""
    boom = _boom_with_base_height(tmp_path / "boom.toml", 4.0 + DY)
    capsys.readouterr()
    rc, s = _check(base, tmp_path, "--boom", str(boom))
    assert rc == 3 and s["status"] == "regression"
    default_sha = hashlib.sha256(resources.files("tcpest.data").joinpath(
        "default_boom.toml").read_bytes()).hexdigest()
    assert s["changes"] == [{"setting": "boom", "option": "--boom", "effect": "validated",
                             "baseline": {"path": None, "sha256": default_sha},
                             "current": {"path": str(boom), "sha256": _sha(boom)}}]
    assert s["settings"]["boom"] == str(boom) and s["settings"]["boom_sha256"] == _sha(boom)
    assert s["baseline_settings"]["boom_sha256"] == default_sha
    rows, before = _rows(s), base["doc"]["logs"]["pose.csv"]["metrics"]
    for p in PIPES.split(","):
        rmse, bias = before[f"{p}.y_tcp.rmse"], before[f"{p}.y_tcp.bias"]
        assert rows[f"{p}.y_tcp.bias"]["delta"] == pytest.approx(DY, abs=1e-9)
        assert rows[f"{p}.y_tcp.rmse"]["current"] == pytest.approx(
            math.sqrt(rmse ** 2 + 2 * DY * bias + DY ** 2), rel=1e-9)
        assert rows[f"{p}.y_tcp.rmse"]["status"] == "regression"
        assert rows[f"{p}.y_tcp.dyn_rmse"]["status"] in ("ok", "changed")
        assert rows[f"{p}.y_tcp.dyn_rmse"]["delta"] == pytest.approx(0.0, abs=1e-9)
    theta = [r for k, r in rows.items() if ".theta" in k]
    assert theta and all(r["status"] == "ok" for r in theta)
    printed = capsys.readouterr().out
    head = printed.split("pose.csv:")[0]  # the header comes before the tables
    assert "--boom differs from the baseline's (checked like a code change)" in head
    assert f"{boom}, sha256 {_sha(boom)}" in head and f"sha256 {default_sha}" in head
    assert "regress: REGRESSION (with the changed --boom)" in printed


def test_the_baselines_file_given_explicitly_is_no_change_exit_0(base, tmp_path, capsys):
    """The shipped default boom's bytes under another path, and a custom boom file given again
    (also as a copy elsewhere): the same SHA-256, so no change and exit 0."""
    same = tmp_path / "copy_of_default.toml"
    same.write_text(_default_boom_text())
    rc, s = _check(base, tmp_path, "--boom", str(same))
    assert rc == 0 and s["changes"] == []
    assert all(r["status"] == "ok" and r["delta"] == 0 for r in s["logs"][0]["rows"])
    custom = _boom_with_base_height(tmp_path / "b45.toml", 4.5)
    b2 = tmp_path / "b2.json"
    assert main(["regress", str(base["log"]), "--baseline", str(b2), "--update-baseline",
                 "--boom", str(custom)]) == 0
    copy = tmp_path / "elsewhere" / "b45.toml"
    copy.parent.mkdir()
    copy.write_bytes(custom.read_bytes())
    for given in (custom, copy):
        capsys.readouterr()
        rc, s = _check(base, tmp_path, "--boom", str(given), baseline=b2)
        assert rc == 0 and s["changes"] == [] and s["settings"]["boom"] == str(given)
        assert "differs from the baseline" not in capsys.readouterr().out


def test_a_better_params_file_is_exit_0_with_the_improvement_shown(base, tmp_path, capsys):
    """A baseline made with a slow bias gain k_b of eq. (27b), the observer started from
    b_hat_0 = 0 (start = "robust", not the fitted bias), leaves part of the gyro bias in the
    observer's inclinations; the tuned file (k_b ten times larger, k_theta and with it the
    noise bandwidth unchanged) pulls it out sooner: the observer's errors fall and none grows,
    the accelerometer-only pipeline (eq. 25, no observer gains) does not move."""
    slow, tuned = tmp_path / "slow.toml", tmp_path / "tuned.toml"
    slow.write_text("[observer]\nk_b = 1e-5\nstart = \"robust\"\n")
    tuned.write_text("[observer]\nk_b = 1e-4\nstart = \"robust\"\n")
    b = tmp_path / "slow.json"
    assert main(["regress", str(base["log"]), "--baseline", str(b), "--update-baseline",
                 "--pipelines", PIPES, "--warmup", WARMUP, "--params", str(slow)]) == 0
    capsys.readouterr()
    rc, s = _check(base, tmp_path, "--params", str(tuned), baseline=b)
    assert rc == 0 and s["status"] == "ok"
    assert s["changes"] == [{"setting": "params", "option": "--params", "effect": "validated",
                             "baseline": {"path": str(slow), "sha256": _sha(slow)},
                             "current": {"path": str(tuned), "sha256": _sha(tuned)}}]
    rows = _rows(s)
    for k in ("observer.y_tcp.rmse", "observer.y_tcp.bias", "observer.theta1.bias"):
        assert rows[k]["status"] == "improved" and abs(rows[k]["current"]) < abs(rows[k]["baseline"]), k
    assert not [k for k, r in rows.items() if r["status"] == "regression"]
    accel = [r for k, r in rows.items() if k.startswith("accel.")]
    assert accel and all(r["status"] == "ok" and r["delta"] == 0 for r in accel)
    n_improved = sum(r["status"] == "improved" for r in rows.values())
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if x.strip().startswith("observer.y_tcp.rmse "))
    assert line.rstrip().endswith("improved")
    assert f"({n_improved} improved)" in printed
    assert (f"regress: no regression, {n_improved} metrics improved (with the changed --params)"
            in printed)
    assert f"{slow}, sha256 {_sha(slow)}" in printed and f"{tuned}, sha256 {_sha(tuned)}" in printed


def test_kinematics_and_sensor_check_are_changes_to_validate(base, tmp_path):
    """--kinematics acts after the inclinations (eq. 22 vs the elastic beams): every theta
    metric is unchanged, the TCP height moves. --sensor-check only decides whether a log with
    findings runs: the numbers are identical."""
    rc, s = _check(base, tmp_path, "--kinematics", "rigid")
    assert rc in (0, 3)
    assert s["changes"] == [{"setting": "kinematics", "option": "--kinematics",
                             "effect": "validated", "baseline": None, "current": "rigid"}]
    rows = _rows(s)
    assert all(r["delta"] == 0 for k, r in rows.items() if ".theta" in k)
    assert rows["observer.y_tcp.rmse"]["delta"] != 0
    rc, s = _check(base, tmp_path, "--sensor-check", "warn")
    assert rc == 0 and s["settings"]["sensor_check"] == "warn"
    assert s["changes"] == [{"setting": "sensor_check", "option": "--sensor-check",
                             "effect": "validated", "baseline": "error", "current": "warn"}]
    assert all(r["delta"] == 0 for r in s["logs"][0]["rows"])


def test_elastic_kinematics_without_beam_data_is_exit_2_before_any_work(base, tmp_path, capsys):
    text = _default_boom_text()
    rigid = "\n".join(x for x in text.splitlines()
                      if not x.startswith(("EI", "mass_per_length")))
    boom = tmp_path / "rigid_only.toml"
    boom.write_text(rigid)
    capsys.readouterr()
    rc, s = _check(base, tmp_path, "--boom", str(boom), "--kinematics", "elastic")
    assert rc == 2 and s is None
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"tcpest: error: {boom}: elastic kinematics need") and "\n" not in err


# --- settings that change what the statistics mean: exit 2 naming both -----------------------

@pytest.mark.parametrize("extra, words", [
    (["--warmup", "5"], "--warmup 5 s differs from the baseline's 10 s"),
    (["--pipelines", "observer"], "--pipelines observer differs from the baseline's accel,observer"),
    (["--start", "2"], "--start 2 s differs from the baseline, made without --start (from the "
                       "first sample)"),
    (["--end", "+25"], "--end +25 differs from the baseline, made without --end (to the last "
                       "sample)"),
    (["--accel-units", "m/s^2"], "--accel-units m/s^2 differs from the baseline, made without "
                                 "--accel-units (not stated)"),
    (["--gyro-units", "rad/s"], "--gyro-units rad/s differs from the baseline, made without "
                                "--gyro-units (not stated)"),
    (["--reference"], "--reference <log stem>.ref.csv beside each log differs from the "
                      "baseline, made without --reference (no reference instrument)"),
])
def test_settings_that_change_the_statistics_are_exit_2_naming_both(base, tmp_path, capsys,
                                                                    extra, words):
    before = base["baseline"].read_bytes()
    capsys.readouterr()
    rc, s = _check(base, tmp_path, *extra)
    assert rc == 2 and s is None  # nothing written
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"tcpest: error: {base['baseline']}: ") and "\n" not in err
    assert words in err and "what the statistics mean" in err and "--update-baseline" in err
    assert base["baseline"].read_bytes() == before


def test_time_offset_without_any_reference_is_exit_2(base, tmp_path, capsys):
    capsys.readouterr()
    assert _check(base, tmp_path, "--time-offset", "1.5")[0] == 2
    err = capsys.readouterr().err
    assert "--time-offset needs --reference" in err and "the baseline has none" in err


def test_update_baseline_takes_a_statistics_setting_and_says_so(base, tmp_path, capsys):
    b = tmp_path / "b.json"
    b.write_bytes(base["baseline"].read_bytes())
    capsys.readouterr()
    rc, s = _check(base, tmp_path, "--warmup", "5", "--update-baseline", baseline=b)
    assert rc == 0 and s["updated_baseline"]
    assert s["changes"] == [{"setting": "warmup", "option": "--warmup", "effect": "statistics",
                             "baseline": 10.0, "current": 5.0}]
    assert json.loads(b.read_text())["settings"]["warmup"] == 5.0
    out = capsys.readouterr().out
    assert "--warmup differs from the baseline's (changes what the statistics mean; the new " \
           "baseline takes it)" in out
    assert "baseline: 10 s" in out and "now:      5 s" in out


def test_update_baseline_never_mixes_a_changed_kinematics(base, tmp_path, capsys):
    b = tmp_path / "b.json"
    doc = json.loads(base["baseline"].read_text())
    doc["logs"]["other.csv"] = doc["logs"]["pose.csv"]  # an entry of a log not re-run
    b.write_text(json.dumps(doc))
    capsys.readouterr()
    assert _check(base, tmp_path, "--kinematics", "rigid", "--update-baseline", baseline=b)[0] == 2
    err = capsys.readouterr().err
    assert "would mix settings" in err and "other.csv" in err and "kinematics" in err
    assert json.loads(b.read_text()) == doc


# --- baselines of older tcpest versions --------------------------------------------------------

NEW_KEYS = ("kinematics", "sensor_check", "reference", "time_offset", "max_offset")


def test_a_baseline_without_the_new_settings_is_read_with_a_note(base, tmp_path, capsys):
    doc = json.loads(base["baseline"].read_text())
    for k in NEW_KEYS:
        doc["settings"].pop(k)
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc))
    capsys.readouterr()
    rc, s = _check(base, tmp_path, baseline=old)
    assert rc == 0 and s["changes"] == []
    assert all(r["status"] == "ok" for r in s["logs"][0]["rows"])
    assert s["settings"]["kinematics"] is None and s["settings"]["sensor_check"] == "error"
    note = ("records no --reference, --kinematics, --sensor-check, --time-offset, --max-offset "
            "setting (written by an older tcpest), so they are not compared; used: --reference "
            "no reference instrument (default), --kinematics the boom file's (default), "
            "--sensor-check error (default), --time-offset auto (default), --max-offset 30 s "
            "(default)")
    assert len(s["notes"]) == 1 and note in s["notes"][0]
    assert f"note: {old} {note}" in capsys.readouterr().out
    # an option given for a setting the baseline does not record is used, and not a change
    rc, s = _check(base, tmp_path, "--kinematics", "rigid", baseline=old)
    assert s["changes"] == [] and s["settings"]["kinematics"] == "rigid"
    assert "--kinematics rigid (given)" in s["notes"][0]
    assert old.read_text() == json.dumps(doc)  # read, never rewritten


def test_a_baseline_from_before_settings_were_kept_is_read_with_a_note(base, tmp_path):
    doc = json.loads(base["baseline"].read_text())
    v1 = {"format": doc["format"], "version": 1, "pipelines": doc["pipelines"],
          "warmup": doc["warmup"], "logs": {"pose.csv": {"sha256": doc["logs"]["pose.csv"]["sha256"],
                                                          "metrics": doc["logs"]["pose.csv"]["metrics"]}}}
    old = tmp_path / "v1.json"
    old.write_text(json.dumps(v1))
    rc, s = _check(base, tmp_path, baseline=old)
    assert rc == 0 and s["changes"] == [] and s["settings"]["warmup"] == 10.0
    assert s["settings"]["pipelines"] == PIPES.split(",")
    for opt in ("--start", "--end", "--accel-units", "--gyro-units", "--boom", "--params"):
        assert opt in s["notes"][0].split("setting (")[0]
    # the warm-up and pipelines it does record are still its settings
    assert _check(base, tmp_path, "--warmup", "5", baseline=old)[0] == 2


# --- a reference instrument: whether one is used is a statistics setting, its clock a change --

@pytest.fixture(scope="module")
def field(tmp_path_factory):
    d = tmp_path_factory.mktemp("regress_reference")
    log, _ = joint_move_log(40.0, fs=25.0, seed=4)
    write_log(log, d / "moves.csv")
    write_reference(d / "moves.ref.csv", *make_reference(log, rate=20, offset=OFFSET, noise=0.003))
    baseline = d / "baseline.json"
    assert main(["regress", str(d / "moves.csv"), "--baseline", str(baseline), "--update-baseline",
                 "--pipelines", PIPES, "--warmup", "5", "--kinematics", "rigid",
                 "--reference"]) == 0
    return {"log": d / "moves.csv", "baseline": baseline, "doc": json.loads(baseline.read_text())}


def test_the_baselines_reference_applies_and_a_given_clock_offset_is_checked(field, tmp_path):
    """Without options the check uses the baseline's reference (beside the log) and kinematics.
    The true clock offset given explicitly is a stated change that leaves the rmse within
    tolerance (the baseline's auto alignment found it); an offset 1 s off compares the moving
    boom at the wrong times: the errors grow, exit 3."""
    assert field["doc"]["settings"]["reference"] == ""
    assert field["doc"]["settings"]["kinematics"] == "rigid"
    auto = field["doc"]["logs"]["moves.csv"]["reference"]["time_offset_s"]
    assert auto == pytest.approx(OFFSET, abs=0.01)
    rc, s = _check(field, tmp_path)
    assert rc == 0 and s["changes"] == [] and s["logs"][0]["kind"] == "reference"
    _, s = _check(field, tmp_path, "--time-offset", str(OFFSET))
    assert s["changes"] == [{"setting": "time_offset", "option": "--time-offset",
                             "effect": "validated", "baseline": "auto", "current": OFFSET}]
    assert s["logs"][0]["reference"]["time_offset_s"] == OFFSET
    for p in PIPES.split(","):
        assert _rows(s)[f"{p}.y_tcp.rmse"]["status"] in ("ok", "changed")
    rc, s = _check(field, tmp_path, "--time-offset", str(OFFSET + 1.0))
    assert rc == 3
    for p in PIPES.split(","):
        assert _rows(s)[f"{p}.y_tcp.rmse"]["status"] == "regression"
