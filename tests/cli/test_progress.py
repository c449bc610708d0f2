"""Progress display: drawn on a terminal only, never with -q, only for work longer than the delay."""
import io

from tcpest_cli.progress import Progress


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_drawn_on_a_terminal_with_stages():
    s = Tty()
    with Progress(4, "run", stream=s, delay=0, mininterval=0) as bar:
        bar.stage("reading", 0)
        bar.stage("observer", 1)
        bar.update(3)
    text = s.getvalue()
    assert "run: reading" in text and "run: observer" in text and "3/4" in text


def test_silent_when_not_a_terminal_or_quiet_or_fast():
    for stream, quiet, delay in ((io.StringIO(), False, 0), (Tty(), True, 0), (Tty(), False, 60)):
        with Progress(4, "run", stream=stream, quiet=quiet, delay=delay) as bar:
            bar.stage("reading", 1)
            bar.update(4)
        assert stream.getvalue() == "", (quiet, delay)
