"""tcpest compare: side-by-side metrics, differences and ratios, text/JSON/HTML."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from report_fixtures import make_run, write_pumping_log
from tcpest.boom import load_boom
from tcpest.evaluate.compare import compare_runs as _compare_runs
from tcpest.evaluate.compare import field_metrics, flat_metrics, to_text
from tcpest.report.compare_page import compare_html
from tcpest.runfolder import load_run_folder
from tcpest_cli.main import main


def compare_runs(dirs):
    return _compare_runs(dirs, [load_run_folder(d, need_estimates=False) for d in dirs])


def to_html(cmp, png):
    return compare_html(cmp, png)

PIPES = ("accel", "observer", "cf3")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("compare")
    log = write_pumping_log(d / "pose.csv", T=40.0, fs=50.0, seed=4)
    field = write_pumping_log(d / "field.csv", T=40.0, fs=50.0, seed=5, truth=False)
    a = make_run(log, d / "run_a", PIPES)
    # the same log with a boom 0.2 m higher: every height error moves by +0.2 m
    from importlib import resources
    boom_file = d / "high.toml"
    boom_file.write_text(resources.files("tcpest.data").joinpath("default_boom.toml").read_text()
                         .replace("base_height = 4.0", "base_height = 4.2"))
    b = make_run(log, d / "run_b", PIPES, boom=load_boom(boom_file))
    f = make_run(field, d / "run_field", PIPES)
    return {"a": a, "b": b, "field": f, "dir": d}


def test_diffs_and_ratios_against_the_first_run(runs):
    cmp = compare_runs([runs["a"], runs["b"]])
    ma = flat_metrics(json.loads((runs["a"] / "metrics.json").read_text()))
    mb = flat_metrics(json.loads((runs["b"] / "metrics.json").read_text()))
    assert cmp["runs"] == ["run_a", "run_b"]
    for k in ("observer.y_tcp.rmse", "cf3.y_tcp.bias", "accel.theta2.rmse"):
        assert cmp["metrics"][k] == [ma[k], mb[k]]
        assert cmp["diff"][k][1] == pytest.approx(mb[k] - ma[k])
        assert cmp["ratio"][k][1] == pytest.approx(mb[k] / ma[k])
    for p in PIPES:  # a rigid 0.2 m shift: bias +0.2, dynamic error and inclinations unchanged
        assert cmp["diff"][f"{p}.y_tcp.bias"][1] == pytest.approx(0.2, abs=1e-6)
        assert cmp["diff"][f"{p}.y_tcp.dyn_rmse"][1] == pytest.approx(0.0, abs=1e-9)
        assert cmp["ratio"][f"{p}.theta1.rmse"][1] == pytest.approx(1.0)
    text = to_text(cmp, full=True)
    assert "observer.y_tcp.rmse" in text and "run_b - run_a" in text and "run_b / run_a" in text


def test_field_metrics_closed_form():
    t = np.arange(0, 30, 0.01)
    ref = 2.0 + 0.1 * np.sin(2 * np.pi * 0.3 * t)
    other = ref + 0.05
    m = field_metrics(t, {"ekf_rts": ref, "observer": other}, warmup=10.0)
    after = t >= 10.0
    assert m["ekf_rts.y_tcp.signal_mean"] == pytest.approx(ref[after].mean())
    assert m["ekf_rts.y_tcp.signal_std"] == pytest.approx(0.1 / math.sqrt(2), rel=1e-3)
    assert m["observer.y_tcp.rms_diff_ref"] == pytest.approx(0.05)
    assert m["observer.y_tcp.signal_p2p"] == pytest.approx(0.2, rel=1e-3)
    assert not any(k.endswith((".std", ".mean", ".p2p")) for k in m)  # never an error's name
    assert "ekf_rts.y_tcp.rms_diff_ref" not in m


def test_compare_cli_text_json_html(runs, tmp_path, capsys):
    rc = main(["compare", str(runs["a"]), str(runs["b"]), str(runs["field"]), "--json"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["kinds"] == ["truth", "truth", "field"]
    assert js["metrics"]["observer.y_tcp.rmse"][2] is None  # the field run has no error metrics
    out = tmp_path / "cmp"
    rc = main(["compare", str(runs["a"]), str(runs["b"]), "--out", str(out), "--html", str(tmp_path / "c.html")])
    assert rc == 0
    for name in ("comparison.txt", "comparison.json", "comparison.html", "errors_box.png"):
        assert (out / name).is_file()
    assert (out / "errors_box.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (tmp_path / "c.html").read_text()
    assert "data:image/png;base64," in html and "observer.y_tcp.rmse" in html
    assert main(["compare", str(runs["a"]), str(runs["b"]), "--out", str(out)]) == 2  # exists
    assert main(["compare", str(runs["a"])]) == 2
    assert main(["compare", str(runs["a"]), str(tmp_path)]) == 2  # not a run folder
    assert to_html(compare_runs([runs["field"], runs["field"]]), None).count("No run has ground truth") == 1


def _metrics_only(src, dst):
    """A folder like a committed example report: run.json + metrics.json, no estimates.csv."""
    import shutil
    dst.mkdir()
    for name in ("run.json", "metrics.json"):
        shutil.copy(src / name, dst / name)
    return dst


def test_metrics_only_folders_are_compared_without_a_box_plot(runs, tmp_path, capsys):
    a_only = _metrics_only(runs["a"], tmp_path / "a_only")
    cmp = compare_runs([a_only, runs["b"]])
    ma = flat_metrics(json.loads((runs["a"] / "metrics.json").read_text()))
    mb = flat_metrics(json.loads((runs["b"] / "metrics.json").read_text()))
    assert cmp["kinds"] == ["truth", "truth"] and cmp["metrics_only"] == ["a_only"]
    for p in PIPES:
        k = f"{p}.y_tcp.bias"
        assert cmp["metrics"][k] == [ma[k], mb[k]]
        assert cmp["diff"][k][1] == pytest.approx(0.2, abs=1e-6)
    assert "a_only: no estimates.csv (metrics only" in to_text(cmp)
    out = tmp_path / "cmp"
    assert main(["compare", str(a_only), str(runs["b"]), "--out", str(out)]) == 0
    assert "metrics only" in capsys.readouterr().out
    html = (out / "comparison.html").read_text()
    assert "metrics only" in html
    assert (out / "errors_box.png").is_file()  # run_b still has its errors plotted
    b_only = _metrics_only(runs["b"], tmp_path / "b_only")
    out2 = tmp_path / "cmp2"
    assert main(["compare", str(a_only), str(b_only), "--out", str(out2)]) == 0
    assert not (out2 / "errors_box.png").exists()
    assert "No run folder holds estimates.csv" in (out2 / "comparison.html").read_text()
    # without estimates.csv a run needs truth metrics: a folder with neither is refused
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "run.json").write_text((runs["field"] / "run.json").read_text())
    assert main(["compare", str(a_only), str(empty)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_a_run_folder_cut_short_is_damaged(runs, tmp_path, capsys):
    import shutil
    bad = tmp_path / "cut"
    shutil.copytree(runs["a"], bad)
    text = (bad / "estimates.csv").read_text()
    (bad / "estimates.csv").write_text(text[: len(text) // 3])  # ends mid-line
    assert main(["compare", str(runs["a"]), str(bad)]) == 2
    assert "damaged run folder" in capsys.readouterr().err
    lines = text.splitlines(keepends=True)
    (bad / "estimates.csv").write_text("".join(lines[:48]))  # 47 complete rows
    from tcpest.errors import InputError
    with pytest.raises(InputError, match="47 rows"):
        compare_runs([runs["a"], bad])


def test_error_and_signal_statistics_are_never_paired(runs, capsys):
    cmp = compare_runs([runs["a"], runs["field"]])
    assert cmp["kinds"] == ["truth", "field"]
    # the truth run's error std and the field run's height std are different rows ...
    assert cmp["metrics"]["observer.y_tcp.std"][1] is None
    assert cmp["metrics"]["observer.y_tcp.signal_std"][0] is None
    # ... and no difference or ratio is ever taken between the two kinds
    assert all(d[1] is None for d in cmp["diff"].values())
    assert all(r[1] is None for r in cmp["ratio"].values())
    assert any("not compared with each other" in n for n in cmp["notes"])


def test_summary_first_best_marked_counts_as_integers(runs, tmp_path, capsys):
    assert main(["compare", str(runs["a"]), str(runs["b"])]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("runs (run_a: truth, run_b: truth)") and "20 s warm-up" in lines[0]
    head = lines[1].split()
    assert head[:3] == ["pipeline", "run", "kind"] and "rmse" in head and "dyn_rmse" in head
    ma = flat_metrics(json.loads((runs["a"] / "metrics.json").read_text()))
    mb = flat_metrics(json.loads((runs["b"] / "metrics.json").read_text()))
    for p in PIPES:  # the best of the two runs is marked, with its value in cm
        best = "run_a" if abs(ma[f"{p}.y_tcp.rmse"]) <= abs(mb[f"{p}.y_tcp.rmse"]) else "run_b"
        row = next(line for line in lines if line.split()[:2] == [p, best])
        assert f"{100 * min(ma[f'{p}.y_tcp.rmse'], mb[f'{p}.y_tcp.rmse']):.2f}*" in row
    assert "observer.y_tcp.bias" not in out  # the flat table only with --all
    assert main(["compare", str(runs["a"]), str(runs["b"]), "--all"]) == 0
    full = capsys.readouterr().out
    n_row = next(line for line in full.splitlines() if line.startswith("observer.y_tcp.n "))
    n = int(ma["observer.y_tcp.n"])
    assert n_row.split()[1:3] == [str(n), str(int(mb["observer.y_tcp.n"]))] and "e+" not in n_row
    # filters
    assert main(["compare", str(runs["a"]), str(runs["b"]), "--all", "--pipelines", "cf3",
                 "--metrics", "*.y_tcp.rmse,*.dyn_rmse"]) == 0
    filt = capsys.readouterr().out
    flat_rows = [line.split()[0] for line in filt.split("all metrics")[1].splitlines()[3:]
                 if line and not line.startswith("note")]
    assert set(flat_rows) == {"cf3.y_tcp.rmse", "cf3.y_tcp.dyn_rmse", "cf3.x_tcp.dyn_rmse"} | \
        {k for k in ma if k.startswith("cf3.theta") and k.endswith("dyn_rmse")}
    assert main(["compare", str(runs["a"]), str(runs["b"]), "--metrics", "nothing.*"]) == 2
    # --out writes the full table but prints only the summary
    out_dir = tmp_path / "c"
    assert main(["compare", str(runs["a"]), str(runs["b"]), "--out", str(out_dir)]) == 0
    printed = capsys.readouterr().out
    assert "observer.y_tcp.bias" not in printed and "wrote" in printed
    assert "observer.y_tcp.bias" in (out_dir / "comparison.txt").read_text()


@pytest.fixture(scope="module")
def ref_runs(tmp_path_factory):
    """Two runs of one field log against one reference file (another warm-up), and one against
    a second reference file of the same log."""
    from tcpest.io import write_log
    from tcpest.io.reference import write_reference
    from tcpest.sim.field import joint_move_log, make_reference
    d = tmp_path_factory.mktemp("refcmp")
    log, _ = joint_move_log(40.0, fs=25.0, seed=4)
    t, y, x = make_reference(log, rate=20, offset=1.0, noise=0.003)
    write_reference(d / "a.ref.csv", t, y, x)
    write_reference(d / "b.ref.csv", *make_reference(log, rate=10, offset=1.0, noise=0.01, seed=3))
    log.truth = {}
    write_log(log, d / "field.csv")
    runs = {}
    for name, ref, warm in (("r1", "a", "10"), ("r2", "a", "12"), ("r3", "b", "10")):
        assert main(["run", str(d / "field.csv"), "--out", str(d / name), "--pipelines",
                     "observer,cf3", "--kinematics", "rigid", "--warmup", warm, "--reference",
                     str(d / f"{ref}.ref.csv"), "-q"]) == 0
        runs[name] = d / name
    return runs


def test_compare_out_of_reference_runs_draws_their_errors(ref_runs, tmp_path, capsys):
    from tcpest.evaluate.compare import error_groups
    from tcpest.evaluate.reference_view import reference_view
    dirs = [ref_runs["r1"], ref_runs["r2"]]
    loaded = [load_run_folder(d) for d in dirs]
    groups = error_groups(["r1", "r2"], loaded)
    for lab, r in zip(["r1", "r2"], loaded):
        view, _ = reference_view(r)
        for p in ("observer", "cf3"):  # the errors at the reference's times, as the statistics
            assert np.array_equal(groups[p][lab], view.errors[p])
            rmse = float(np.sqrt(np.mean(view.errors[p] ** 2)))
            assert rmse == pytest.approx(r.metrics.stat(p, "rmse"), rel=1e-9)
    out = tmp_path / "cmp"
    assert main(["compare", *map(str, dirs), "--out", str(out)]) == 0
    assert "errors_box.png" in capsys.readouterr().out
    assert (out / "errors_box.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "fig-compare-box" in (out / "comparison.html").read_text()


def test_runs_of_different_logs_or_references_are_not_ranked(runs, ref_runs, tmp_path, capsys):
    other = write_pumping_log(tmp_path / "other.csv", T=40.0, fs=50.0, seed=9)
    c = make_run(other, tmp_path / "run_c", PIPES)
    cmp = compare_runs([runs["a"], c])
    assert cmp["groups"] == [0, 1]
    assert all(not r["best"] for r in cmp["summary"]["rows"])  # nothing starred across logs
    assert any("not ranked against each other" in n and "run_a | run_c" in n for n in cmp["notes"])
    text = to_text(cmp)
    assert "*" not in text.split("\n", 1)[1].split("note:")[0]
    assert "best per pipeline among runs of the same log and reference" in text.splitlines()[0]
    # within a group the best is still marked: a, b (same log) ranked, c apart
    cmp = compare_runs([runs["a"], runs["b"], c])
    assert cmp["groups"] == [0, 0, 1]
    assert any(r["best"] for r in cmp["summary"]["rows"] if r["run"] in ("run_a", "run_b"))
    assert all(not r["best"] for r in cmp["summary"]["rows"] if r["run"] == "run_c")
    # one log against two reference files: not ranked either; against one: ranked
    cmp = compare_runs([ref_runs["r1"], ref_runs["r2"], ref_runs["r3"]])
    assert cmp["kinds"] == ["reference"] * 3 and cmp["groups"] == [0, 0, 1]
    assert all(not r["best"] for r in cmp["summary"]["rows"] if r["run"] == "r3")
    assert sum(bool(r["best"].get("rmse")) for r in cmp["summary"]["rows"]
               if r["pipeline"] == "observer") == 1
