"""Format sniffing and the clear errors for files that are not logs at all."""
import pytest

from io_fixtures import make_log
from tcpest.errors import InputError, UsageError
from tcpest.io import read_log, sniff_format, write_log


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.csv: file not found"):
        read_log(tmp_path / "nope.csv")


def test_empty_file(tmp_path):
    (tmp_path / "e.csv").write_bytes(b"")
    with pytest.raises(InputError, match=r"e\.csv: empty file \(0 bytes\)"):
        read_log(tmp_path / "e.csv")


def test_directory(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        read_log(tmp_path)


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n" + bytes(200), b"\xff\xfe\xfd\xfc" * 100,
                                     bytes(range(256)) * 4])
def test_binary_is_not_csv_or_mcap(tmp_path, content):
    p = tmp_path / "x.dat"
    p.write_bytes(content)
    with pytest.raises(InputError, match=r"x\.dat: not a CSV or MCAP file"):
        read_log(p)


def test_text_that_is_not_a_canonical_csv(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("hello world\nthis is not a log\n")
    with pytest.raises(InputError, match="missing required columns: t, imu1_f_xi"):
        read_log(p)


def test_sniff_by_content_not_extension(tmp_path):
    log = make_log(n=50)
    write_log(log, tmp_path / "a.mcap")
    (tmp_path / "a.csv").write_bytes((tmp_path / "a.mcap").read_bytes())
    assert sniff_format(tmp_path / "a.csv") == "mcap"
    assert read_log(tmp_path / "a.csv").meta.format == "mcap-json"


def test_write_log_unknown_extension(tmp_path):
    with pytest.raises(UsageError, match="unknown output format '.txt'"):
        write_log(make_log(n=10), tmp_path / "x.txt")


def test_read_log_window_equals_the_window_of_the_whole_log(tmp_path):
    import numpy as np
    log = make_log(n=1000)
    p = tmp_path / "a.csv"
    write_log(log, p)
    w = read_log(p, start=2.0, end="+7.5")
    ref = read_log(p).window(2.0, "+7.5")
    np.testing.assert_array_equal(w.t, ref.t)
    np.testing.assert_array_equal(w.omega, ref.omega)
    assert w.t[0] == 2.0 and w.t[-1] == pytest.approx(7.49) and w.meta.window["start"] == 2.0
    assert w.meta.attrs["read_options"]["end"] == "+7.5"
    with pytest.raises(InputError, match=r"a\.csv: window start 20 s is after the last sample "
                                         r"\(the log spans 0 \.\. 9\.99 s\)"):
        read_log(p, start=20)


def test_unknown_sensor_check_mode(tmp_path):
    with pytest.raises(UsageError, match="unknown sensor_check 'off'"):
        read_log(tmp_path / "x.csv", sensor_check="off")
