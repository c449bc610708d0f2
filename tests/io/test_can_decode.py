"""The vectorised CAN signal decoder against cantools' own decoding, on every layout it supports."""
import numpy as np
import pytest

cantools = pytest.importorskip("cantools")
from cantools.database.can import Message, Signal  # noqa: E402
from cantools.database.conversion import BaseConversion  # noqa: E402

from tcpest.errors import ConfigError  # noqa: E402
from tcpest.io.can_decode import clipped, decode, layout_of, payload_words, raw_values  # noqa: E402


def _message(start, length, order, signed, scale=1.0, offset=0.0, is_float=False, dlc=8):
    sig = Signal("S", start, length, byte_order=order, is_signed=signed,
                 conversion=BaseConversion.factory(scale=scale, offset=offset, is_float=is_float))
    return Message(0x123, "M", dlc, [sig], strict=True)


def _layouts(rng, count):
    """Random valid (start, length, byte order, signed) layouts, as cantools accepts them."""
    out = []
    while len(out) < count:
        order = "little_endian" if rng.random() < 0.5 else "big_endian"
        length = int(rng.integers(1, 65))
        start = int(rng.integers(0, 64))
        try:
            msg = _message(start, length, order, bool(rng.random() < 0.5),
                           scale=float(rng.choice([1.0, 0.001, 0.01, 0.5, -2.0])),
                           offset=float(rng.choice([0.0, -40.0, 1.5])))
        except Exception:  # cantools refuses a field outside the 8 bytes
            continue
        out.append(msg)
    return out


def test_random_layouts_match_cantools():
    """Every byte order, length 1..64, signed and unsigned, random start: value for value."""
    rng = np.random.default_rng(5)
    msgs = _layouts(rng, 300) + [_message(s, 64, o, sg) for s, o in ((0, "little_endian"),
                                                                    (7, "big_endian"))
                                 for sg in (False, True)]
    orders = [m.signals[0].byte_order for m in msgs]
    assert min(orders.count("little_endian"), orders.count("big_endian")) > 100
    assert {1, 64} <= {m.signals[0].length for m in msgs}
    payload = rng.integers(0, 256, (64, 8), dtype=np.uint8)
    for msg in msgs:
        lay = layout_of(msg, msg.signals[0])
        got = decode(payload, lay)
        want = np.array([msg.decode(bytes(p), decode_choices=False)["S"] for p in payload], float)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0,
                                   err_msg=f"{msg.signals[0].byte_order} start "
                                           f"{msg.signals[0].start} length {msg.signals[0].length}")


@pytest.mark.parametrize("order", ["little_endian", "big_endian"])
@pytest.mark.parametrize("length", [32, 64])
def test_float_signals_match_cantools(order, length):
    rng = np.random.default_rng(length)
    start = 0 if order == "little_endian" else 7
    msg = _message(start, length, order, False, is_float=True)
    vals = rng.normal(0, 100, 50).astype(np.float32 if length == 32 else np.float64)
    payload = np.array([np.frombuffer(msg.encode({"S": float(v)}), np.uint8) for v in vals])
    got = decode(payload, layout_of(msg, msg.signals[0]))
    np.testing.assert_array_equal(got, vals.astype(float))


def test_int16_closed_form_and_clipping():
    """Intel int16 at byte 0: raw = b0 + 256 b1 as two's complement; the extremes are counted."""
    msg = _message(0, 16, "little_endian", True, scale=0.001)
    lay = layout_of(msg, msg.signals[0])
    payload = np.array([[0x01, 0x00] + [0] * 6, [0xFF, 0xFF] + [0] * 6, [0x00, 0x80] + [0] * 6,
                        [0xFF, 0x7F] + [0] * 6, [0x00, 0x80] + [9] * 6], np.uint8)
    np.testing.assert_allclose(decode(payload, lay), [0.001, -0.001, -32.768, 32.767, -32.768])
    raw = raw_values(payload_words(payload, True), lay)
    assert clipped(raw, lay) == (2, 1)
    assert lay.n_bytes == 2 and lay.raw_limits == (-32768, 32767)


def test_short_payload_is_zero_padded_like_a_full_frame():
    msg = _message(0, 8, "little_endian", False)
    lay = layout_of(msg, msg.signals[0])
    np.testing.assert_array_equal(decode(np.array([[7], [200]], np.uint8), lay), [7.0, 200.0])


def test_motorola_bytes_needed():
    """A big-endian 16-bit signal with its MSB at DBC bit 7 occupies bytes 0 and 1 (DBC sawtooth)."""
    msg = _message(7, 16, "big_endian", False)
    lay = layout_of(msg, msg.signals[0])
    assert lay.n_bytes == 2
    np.testing.assert_array_equal(decode(np.array([[0x12, 0x34] + [0] * 6], np.uint8), lay),
                                  [0x1234])


def test_multiplexed_signal_is_refused():
    mux = Signal("Mux", 0, 8, is_multiplexer=True)
    sig = Signal("S", 8, 8, multiplexer_ids=[1], multiplexer_signal="Mux")
    msg = Message(0x10, "M", 8, [mux, sig], strict=True)
    with pytest.raises(ConfigError, match="M.S: multiplexed signal"):
        layout_of(msg, msg.get_signal_by_name("S"))
