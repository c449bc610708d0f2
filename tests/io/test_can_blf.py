"""The vectorised BLF scan against python-can's BLFReader, frame by frame, on files python-can
writes: standard and extended ids, short frames, remote, error and CAN FD frames, payloads that
contain the object signature, objects split across containers, cut files."""
import numpy as np
import pytest

can = pytest.importorskip("can")

from tcpest.io.can_blf import read_blf_frames  # noqa: E402
from tcpest.io.can_frames import frames_from_messages  # noqa: E402


def _messages(rng, n):
    out = []
    for k in range(n):
        ts = 1715680800.0 + k * 0.0007 + rng.uniform(0, 1e-4)
        r = rng.random()
        if r < 0.02:
            out.append(can.Message(timestamp=ts, is_error_frame=True, arbitration_id=0, channel=0))
        elif r < 0.04:
            out.append(can.Message(timestamp=ts, is_remote_frame=True, arbitration_id=0x123,
                                   is_extended_id=False, dlc=8, channel=0))
        elif r < 0.06:
            out.append(can.Message(timestamp=ts, is_fd=True, arbitration_id=0x18DAF100,
                                   data=rng.integers(0, 256, 24, dtype=np.uint8).tobytes(), channel=0))
        else:
            ext = r < 0.3
            data = rng.integers(0, 256, int(rng.integers(0, 9)), dtype=np.uint8).tobytes()
            if r > 0.95:
                data = b"LOBJ" + bytes([48, 0, 0, 0])  # the object signature inside a payload
            out.append(can.Message(timestamp=ts, arbitration_id=int(rng.integers(0, 0x1FFFFFFF if ext else 0x7FF)),
                                   is_extended_id=ext, data=data, channel=int(rng.integers(0, 2))))
    return out


@pytest.fixture(scope="module")
def blf(tmp_path_factory):
    p = tmp_path_factory.mktemp("blf") / "mixed.blf"
    with can.BLFWriter(str(p), max_container_size=4096) as w:  # many containers, split objects
        for m in _messages(np.random.default_rng(2), 6000):
            w.on_message_received(m)
    return p


def _same(a, b):
    np.testing.assert_array_equal(a.t, b.t)  # bit for bit, as python-can computes them
    np.testing.assert_array_equal(a.key, b.key)
    np.testing.assert_array_equal(a.length, b.length)
    np.testing.assert_array_equal(a.data, b.data)
    assert (a.errors, a.remote, a.fd) == (b.errors, b.remote, b.fd)


def test_scan_equals_python_can(blf):
    fast = read_blf_frames(blf)
    ref = frames_from_messages(can.BLFReader(str(blf)), str(blf))
    assert fast.damage is None and fast.n > 5000
    assert fast.errors > 50 and sum(fast.remote.values()) > 50 and sum(fast.fd.values()) > 50
    assert (fast.length == 0).any() and (fast.key & 0x80000000).any()
    _same(fast, ref)


@pytest.mark.parametrize("frac", [0.25, 0.5, 0.77, 0.999])
def test_cut_file_gives_python_cans_prefix_with_damage(blf, tmp_path, frac):
    """A cut file: every complete object before the cut (what python-can yields from it too)."""
    data = blf.read_bytes()
    p = tmp_path / "cut.blf"
    p.write_bytes(data[:int(len(data) * frac)])
    fast = read_blf_frames(p)
    ref = frames_from_messages(can.BLFReader(str(p)), str(p))
    assert fast.damage is not None and "cut short" in fast.damage
    _same(fast, ref)
