"""``tcpest paper-figures``: PNGs and README of short runs, amplitudes equal to the library's,
no overwrite without --force, one-line errors.

The command is registered here the way ``cli/main.py`` lists it (``COMMANDS``), so the test runs
through the real entry point and its error funnel.
"""
import numpy as np
import pytest

from tcpest.estimate.stream import LoopEstimator
from tcpest.sim import paper
from tcpest_cli import cmd_paper_figures
from tcpest_cli import main as cli


@pytest.fixture(autouse=True)
def command(monkeypatch):
    monkeypatch.setitem(cli.COMMANDS, "paper-figures", cmd_paper_figures)


def test_writes_pngs_and_readme_with_the_librarys_amplitudes(tmp_path, capsys):
    out = tmp_path / "paper"
    assert cli.main(["paper-figures", "--out", str(out), "--duration", "4", "--no-hydraulic"]) == 0
    names = sorted(p.name for p in out.iterdir() if p.name != ".tcpest-files")
    assert names == ["README.md", "fig04_pose1_ideal_measurement.png",
                     "fig15_pose1_timeline.png", "fig17_pose2_timeline.png"]
    for n in names[1:]:
        assert (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "README.md").read_text()
    printed = capsys.readouterr().out
    for run in paper.paper_figure_set(LoopEstimator("cf"), duration=4.0, hydraulic=False):
        fig = run.run()  # the same deterministic runs through the library
        assert f"![{fig.name}]({fig.name}.png)" in text
        for amp in fig.amplitudes.values():
            assert f"{amp:.3f}" in text
        assert f"{fig.name}.png: " + ", ".join(f"{k} {v:.3f} m" for k, v in
                                              fig.amplitudes.items()) in printed
        assert np.isfinite(list(fig.amplitudes.values())).all()


def test_existing_files_are_kept_without_force(tmp_path, capsys):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "fig15_pose1_timeline.png").write_bytes(b"mine")
    assert cli.main(["paper-figures", "--out", str(out), "--duration", "4", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "fig15_pose1_timeline.png: output already exists; use --force" in err
    assert err.count("\n") == 1
    assert sorted(p.name for p in out.iterdir()) == ["fig15_pose1_timeline.png"]  # nothing ran
    assert (out / "fig15_pose1_timeline.png").read_bytes() == b"mine"
    # --force replaces only what tcpest wrote: the user's own file stays, nothing runs
    assert cli.main(["paper-figures", "--out", str(out), "--duration", "4", "--quiet",
                     "--force"]) == 2
    assert "not written by tcpest" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["fig15_pose1_timeline.png"]


def test_the_committed_set_can_be_regenerated_with_force():
    """reports/paper carries the manifest of the files the command writes there, so
    make_paper_figures.sh (--force) may replace them."""
    from pathlib import Path

    from tcpest.io.atomic import is_recorded
    folder = Path(__file__).resolve().parents[2] / "reports" / "paper"
    for run in paper.paper_figure_set(LoopEstimator("cf")):
        assert is_recorded(folder / f"{run.stem}.png"), run.stem
    assert is_recorded(folder / "README.md")


@pytest.mark.parametrize("opts, needle", [(["--duration", "0"], "--duration"),
                                          (["--duration", "nan"], "--duration"),
                                          (["--estimator", "ekf"], "no streaming height estimator")])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, opts, needle):
    out = tmp_path / "paper"
    assert cli.main(["paper-figures", "--out", str(out), *opts]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcpest: error: ") and needle in err and err.count("\n") == 1
    assert not out.exists()


def test_a_file_as_output_folder_is_refused(tmp_path, capsys):
    f = tmp_path / "x"
    f.write_text("")
    assert cli.main(["paper-figures", "--out", str(f), "--duration", "4"]) == 2
    assert "not a folder" in capsys.readouterr().err
