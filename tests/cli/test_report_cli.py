"""tcpest report / tcpest run --report on the command line: files, exit codes, no overwrite."""
from __future__ import annotations

from report_fixtures import make_run, write_pumping_log
from tcpest_cli.main import main


def test_report_command(tmp_path, capsys):
    log = write_pumping_log(tmp_path / "pose.csv", T=30.0, fs=25.0, seed=7)
    run = make_run(log, tmp_path / "run", ("accel", "observer"), warmup=10.0)
    assert main(["report", str(run)]) == 0
    out = capsys.readouterr().out
    assert "report.html" in out and "report.md" in out
    for name in ("report.html", "report.md", "metrics.json"):
        assert (run / name).is_file()
    assert any((run / "figures").glob("*.png"))
    assert main(["report", str(run)]) == 2  # exists, no --force
    assert "--force" in capsys.readouterr().err
    assert main(["report", str(run), "--force"]) == 0
    bad = tmp_path / "t.toml"
    bad.write_text("[thresholds]\nrmse = 0.1\n")
    assert main(["report", str(run), "--force", "--thresholds", str(bad)]) == 2
    assert main(["report", str(tmp_path)]) == 2  # not a run folder
    assert "not a run folder" in capsys.readouterr().err


def test_run_with_report_flag(tmp_path):
    log = write_pumping_log(tmp_path / "pose.csv", T=30.0, fs=25.0, seed=8)
    out = tmp_path / "run"
    rc = main(["run", str(log), "--out", str(out), "--pipelines", "accel,observer", "--warmup", "10",
               "--report", "--quiet"])
    assert rc == 0
    assert (out / "report.html").is_file() and (out / "report.md").is_file()


def test_report_shows_its_progress_from_the_first_step(tmp_path, monkeypatch):
    """On a terminal `tcpest report` draws its progress, naming the step running now: the
    reading of the run folder while it is read, then each section and figure."""
    import io

    import tcpest.report.builder as builder
    import tcpest_cli.progress as progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    screen = Tty()
    real = progress.tqdm
    monkeypatch.setattr(progress, "tqdm", lambda *a, **k: real(*a, **{**k, "file": screen,
                                                                      "delay": 0, "mininterval": 0}))
    seen_while_reading = []
    load = builder.load_run_data
    monkeypatch.setattr(builder, "load_run_data",
                        lambda *a, **k: seen_while_reading.append(screen.getvalue()) or load(*a, **k))
    log = write_pumping_log(tmp_path / "pose.csv", T=30.0, fs=25.0, seed=7)
    run = make_run(log, tmp_path / "run", ("accel", "observer"), warmup=10.0)
    assert main(["report", str(run)]) == 0
    assert "report: reading the run folder" in seen_while_reading[0]
    drawn = screen.getvalue()
    for what in ("report: summary", "report: figure: TCP height", "report: data quality",
                 "report: writing report.html"):
        assert what in drawn, what
