"""The dispatcher: exit codes and one-line errors."""
import subprocess
import sys

from tcpest_cli.main import main


def test_no_command_is_usage_error(capsys):
    assert main([]) == 2


def test_unknown_option_is_usage_error():
    p = subprocess.run([sys.executable, "-m", "tcpest_cli", "--no-such-flag"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_version():
    p = subprocess.run([sys.executable, "-m", "tcpest_cli", "--version"], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.startswith("tcpest ")


def test_verbose_adds_traceback_but_keeps_exit_code(tmp_path):
    p = subprocess.run([sys.executable, "-m", "tcpest_cli", "info", str(tmp_path / "missing.csv"),
                        "--verbose"], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" in p.stderr and p.stderr.strip().splitlines()[-1].startswith("tcpest: error:")


def test_internal_error_is_exit_1_one_line(monkeypatch, capsys):
    import tcpest_cli.cmd_info as cmd_info

    def boom(args):
        raise RuntimeError("something broke")
    monkeypatch.setattr(cmd_info, "run", boom)
    assert main(["info", "x.csv"]) == 1
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: something broke" in err and len(err.strip().splitlines()) == 1
    assert main(["info", "x.csv", "--verbose"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err
