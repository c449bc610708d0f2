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
