"""The run folder's one owner: choose the estimate files, read them back from either, damage checks."""
import json
import shutil

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import InputError, UsageError
from tcpest.runfolder import load_run_folder, parse_outputs, write_run
from tcpest.runner import run_pipelines
from tcpest_cli.main import main

BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))


@pytest.fixture(scope="module")
def run():
    t = np.arange(0, 25, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd, noise_f=0.01, noise_omega=0.001)
    return run_pipelines(log, BOOM, ["accel", "observer", "cf3"], warmup=5.0)


def test_parse_outputs():
    assert parse_outputs(None) == ("csv", "mcap") and parse_outputs("mcap") == ("mcap",)
    assert parse_outputs("mcap, csv,mcap") == ("mcap", "csv")
    for bad in ("", "xlsx", "csv,xls"):
        with pytest.raises(UsageError, match="--outputs"):
            parse_outputs(bad)


def test_either_estimate_file_alone_reads_back_the_same_estimates(run, tmp_path):
    both = load_run_folder(write_run(run, tmp_path / "both"))
    csv_only = write_run(run, tmp_path / "csv", outputs=("csv",))
    mcap_only = write_run(run, tmp_path / "mcap", outputs=("mcap",))
    assert not (csv_only / "estimates.mcap").exists() and not (mcap_only / "estimates.csv").exists()
    assert json.loads((mcap_only / "run.json").read_text())["files"] == \
        ["estimates.mcap", "run.json", "metrics.json"]
    a, b = load_run_folder(csv_only).estimates.frame, load_run_folder(mcap_only).estimates.frame
    assert list(a.columns) == list(both.estimates.frame.columns)
    assert set(b.columns) == set(a.columns)
    for c in a.columns:  # the CSV keeps 10 significant digits, the MCAP the exact doubles
        np.testing.assert_allclose(b[c].to_numpy(float), a[c].to_numpy(float), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(b["y_tcp_observer"].to_numpy(), run.results["observer"].y_tcp)


def test_report_and_compare_work_on_a_folder_without_csv(run, tmp_path, capsys):
    mcap_only = write_run(run, tmp_path / "m", outputs=("mcap",))
    csv_only = write_run(run, tmp_path / "c", outputs=("csv",))
    assert main(["compare", str(mcap_only), str(csv_only), "--json"]) == 0
    cmp = json.loads(capsys.readouterr().out)
    assert all(r[1] == pytest.approx(1.0) for k, r in cmp["ratio"].items() if r[1] is not None)
    assert main(["report", str(mcap_only)]) == 0
    assert (mcap_only / "report.html").is_file()


def test_cli_outputs_option(tmp_path, capsys):
    log = tmp_path / "log.csv"
    from tcpest.io import write_log
    t = np.arange(0, 25, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    write_log(rigid_boom_log(BOOM, t, th, thd, thdd), log)
    out = tmp_path / "r"
    assert main(["run", str(log), "--outputs", "csv", "--out", str(out), "--pipelines", "observer",
                 "--warmup", "5", "-q"]) == 0
    assert (out / "estimates.csv").is_file() and not (out / "estimates.mcap").exists()
    assert main(["run", str(log), "--outputs", "xls", "--out", str(tmp_path / "x")]) == 2
    assert "--outputs 'xls'" in capsys.readouterr().err


def test_damage_checks_apply_to_the_mcap_estimates_too(run, tmp_path):
    d = write_run(run, tmp_path / "m", outputs=("mcap",))
    info = json.loads((d / "run.json").read_text())
    info["log"]["n_samples"] += 1
    (d / "run.json").write_text(json.dumps(info))
    with pytest.raises(InputError, match=r"damaged run folder \(estimates.mcap has 2500 rows, run.json "
                                         r"records 2501 samples\)"):
        load_run_folder(d)
    (d / "estimates.mcap").write_bytes((d / "estimates.mcap").read_bytes()[:100])
    with pytest.raises(InputError, match="damaged run folder"):
        load_run_folder(d)


def test_missing_or_file_run_folders(tmp_path):
    with pytest.raises(UsageError, match="run folder not found"):
        load_run_folder(tmp_path / "nope")
    (tmp_path / "f").write_text("x")
    with pytest.raises(UsageError, match="is a file, not a run folder"):
        load_run_folder(tmp_path / "f")


def test_no_truth_run_prints_statistics_over_the_warm_up_window(tmp_path, capsys):
    """One window everywhere: run's table, compare and the report all skip the warm-up."""
    from tcpest.io import write_log
    t = np.arange(0, 30, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd)
    log.truth = {}
    log.columns()
    p = tmp_path / "field.csv"
    write_log(log, p)
    out = tmp_path / "r"
    assert main(["run", str(p), "--pipelines", "accel", "--warmup", "10", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    row = next(line for line in printed.splitlines() if line.startswith("accel "))
    est = load_run_folder(out).estimates.frame
    y = est["y_tcp_accel"].to_numpy()[est["t"].to_numpy() >= 10.0]
    assert row.split()[1:3] == [f"{y.mean():.4f}", f"{y.std():.4f}"]
    assert "after the 10 s warm-up" in printed
    shutil.rmtree(out)


def test_the_folder_reads_back_as_the_run_that_wrote_it(run, tmp_path):
    """load_run_folder gives typed parts, not dicts: per pipeline its heights, inclinations and
    channels as the pipelines computed them, the truth, the settings and the statistics."""
    rec = load_run_folder(write_run(run, tmp_path / "r", outputs=("mcap",)))  # exact doubles
    est = rec.estimates
    assert est.pipelines == ("accel", "observer", "cf3") and rec.pipelines == list(est.pipelines)
    for p, r in run.results.items():
        np.testing.assert_array_equal(est.heights()[p], r.y_tcp)
        np.testing.assert_array_equal(est.channel("x_tcp", p), r.x_tcp)
        np.testing.assert_array_equal(est.theta(p, 2), r.theta[:, 1])
    np.testing.assert_array_equal(est.channel("bias3", "observer"), run.results["observer"].channels["bias3"])
    assert set(est.channels(r"bias\d+")) == {(f"bias{i}", "observer") for i in range(1, 5)}
    np.testing.assert_array_equal(est.truth(), run.log.truth["true_y_tcp"])
    np.testing.assert_array_equal(est.truth("theta4"), run.log.truth["true_theta4"])
    assert est.n_segments == 4 and est.channel("y_tcp", "ekf") is None and est.truth("nope") is None
    assert rec.settings.pipelines == ["accel", "observer", "cf3"] and rec.warmup == 5.0
    assert rec.settings.kinematics == BOOM.kinematics and rec.settings.outputs == ["mcap"]
    assert rec.info.log.n_samples == run.log.n_samples and rec.info.log.gaps == run.log.meta.gaps
    assert rec.info.boom.segment_lengths == [9.0, 8.0, 8.0, 7.5] and rec.metrics.kind == "truth"
    for p in run.results:
        for q, block in run.metrics["pipelines"][p].items():
            for k, v in block.items():
                assert rec.metrics.stat(p, k, q) == (None if v is None else pytest.approx(v)), (p, q, k)
    assert rec.metrics.evaluation.warmup_s == 5.0 and rec.reference is None and rec.alignment is None
    assert rec.missing == () and rec.notes == ()


def _rewrite(d, edit):
    info = json.loads((d / "run.json").read_text())
    edit(info)
    (d / "run.json").write_text(json.dumps(info))


def test_a_folder_of_an_older_version_loads_with_defaults_and_says_what_it_lacks(run, tmp_path):
    d = write_run(run, tmp_path / "old", outputs=("csv",))
    _rewrite(d, lambda i: [i.pop("outputs"), i["log"].pop("window"), i["log"].pop("sensor_check"),
                           i["boom"].pop("kinematics")])
    rec = load_run_folder(d)
    assert set(rec.missing) == {"outputs", "log.window", "log.sensor_check", "boom.kinematics"}
    assert rec.settings.outputs == [] and rec.info.log.window is None and rec.info.log.sensor_check == []
    assert rec.settings.kinematics is None
    assert len(rec.notes) == 1 and rec.notes[0].startswith("run.json lacks ")
    assert all(k in rec.notes[0] for k in rec.missing)
    assert rec.estimates.pipelines == ("accel", "observer", "cf3")


@pytest.mark.parametrize("edit, what", [
    (lambda i: i["log"].update(n_samples="2500"), 'run.json: log.n_samples is "2500", not a whole number'),
    (lambda i: i.update(pipelines="accel"), 'run.json: pipelines is "accel", not a list'),
    (lambda i: i["log"]["gaps"].append({"index": 3, "t_before": "a", "t_after": 1.0}),
     'run.json: log.gaps[0].t_before is "a", not a number'),
    (lambda i: i.update(boom=[1, 2]), "run.json: boom is [1, 2], not an object"),
])
def test_a_value_of_the_wrong_kind_is_a_damaged_run_folder(run, tmp_path, edit, what):
    d = write_run(run, tmp_path / "bad", outputs=("csv",))
    _rewrite(d, edit)
    with pytest.raises(InputError, match=r"damaged run folder \(") as exc:
        load_run_folder(d)
    assert what in str(exc.value) and "\n" not in str(exc.value)
    assert main(["report", str(d)]) == 2


def test_the_committed_example_reports_load_metrics_only():
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "reports"
    for d in sorted(p for p in root.iterdir() if (p / "metrics.json").is_file()):
        rec = load_run_folder(d, need_estimates=False)
        metrics = json.loads((d / "metrics.json").read_text())
        assert rec.estimates is None and rec.metrics.kind == "truth" and rec.pipelines
        for p in rec.pipelines:
            assert rec.metrics.stat(p, "rmse") == metrics["pipelines"][p]["y_tcp"]["rmse"]
