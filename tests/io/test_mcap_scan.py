"""Linear MCAP scan: all conformance files, and damaged files recover every message before the damage."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from io_fixtures import make_log
from tcpest.errors import InputError
from tcpest.io import describe, read_log, write_log
from tcpest.io.mcap_scan import scan
from tcpest.io.reader import IngestWarning

from shared_data import CONFORMANCE, require  # noqa: E402
CONF_FILES = sorted(CONFORMANCE.glob("*/*.mcap"))


def _expected(json_path):
    """Topics, schema names and Message counts per channel from the conformance JSON."""
    recs = json.loads(Path(json_path).read_text())["records"]
    topics, schemas, counts, chan_schema = {}, {}, {}, {}
    for r in recs:
        f = dict(r["fields"])
        if r["type"] == "Channel":
            topics[int(f["id"])] = f["topic"]
            chan_schema[int(f["id"])] = int(f["schema_id"])
        elif r["type"] == "Schema":
            schemas[int(f["id"])] = f["name"]
        elif r["type"] == "Message":
            counts[int(f["channel_id"])] = counts.get(int(f["channel_id"]), 0) + 1
    return topics, schemas, counts, chan_schema


def test_conformance_set_is_complete():
    require(CONFORMANCE, "../shared/mcap-conformance")
    assert len(CONF_FILES) == 416


def test_describe_every_conformance_file():
    require(CONFORMANCE, "../shared/mcap-conformance")
    assert CONF_FILES
    failures = []
    for p in CONF_FILES:
        topics, schemas, counts, chan_schema = _expected(p.with_suffix(".json"))
        d = describe(p)
        got = {c["id"]: c for c in d["mcap"]["channels"]}
        ok = (d["warnings"] == [] and d["mcap"]["complete"]
              and {k: c["topic"] for k, c in got.items()} == topics
              and {k: c["messages"] for k, c in got.items()} == {k: counts.get(k, 0) for k in topics}
              and all(got[k]["schema"] == schemas.get(chan_schema[k]) for k in topics)
              and d["mcap"]["message_count"] == sum(counts.values()))
        if p.parent.name == "NoData":
            ok = ok and d["mcap"]["message_count"] == 0
        if not ok:
            failures.append(p.name)
    assert failures == []


# -- damaged files, written here from a good file ------------------------------------------
def _good_file(path, chunked=True, compression=CompressionType.ZSTD, n=600):
    """Two topics, messages m = 0..2n-1 (payload = struct of m), time order; returns path."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=compression, use_chunking=chunked)
        w.start(profile="", library="test")
        sid = w.register_schema("s", "jsonschema", b"{}")
        cids = [w.register_channel("/a", "json", sid), w.register_channel("/b", "json", sid)]
        for m in range(2 * n):
            w.add_message(cids[m % 2], 1000 * m, json.dumps({"m": m}).encode(), 1000 * m)
        w.finish()
    return path


def _reference_count(path):
    """Messages the mcap package's stream reader yields before the damage stops it."""
    k = 0
    try:
        with open(path, "rb") as f:
            for r in StreamReader(f).records:
                k += type(r).__name__ == "Message"
    except Exception:  # noqa: BLE001 - the reference stops at damage in its own way
        pass
    return k


def _cut(src, dst, n):
    dst.write_bytes(src.read_bytes()[:n])
    return dst


@pytest.mark.parametrize("frac", [0.13, 0.5, 0.77, 0.999])
def test_truncated_unchunked_recovers_exactly_the_complete_messages(tmp_path, frac):
    good = _good_file(tmp_path / "g.mcap", chunked=False)
    size = good.stat().st_size
    bad = _cut(good, tmp_path / "t.mcap", int(frac * size))
    res = scan(bad)
    assert res.damage is not None and not res.footer
    assert res.n_messages == _reference_count(bad)
    assert res.n_messages > 0 and res.stop_offset <= int(frac * size)


@pytest.mark.parametrize("comp", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE])
@pytest.mark.parametrize("frac", [0.2, 0.55, 0.9])
def test_truncated_chunked_recovers_a_prefix(tmp_path, comp, frac):
    from tcpest.io.mcap_json import read_series
    good = _good_file(tmp_path / "g.mcap", compression=comp)
    bad = _cut(good, tmp_path / "t.mcap", int(frac * good.stat().st_size))
    res = scan(bad)
    ref = _reference_count(bad)
    assert res.damage is not None
    # every complete chunk, plus the complete records of the cut chunk
    assert ref <= res.n_messages < 1200
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        series = read_series(bad)
    got = np.sort(np.concatenate([series["/a"]["m"], series["/b"]["m"]]))
    assert np.array_equal(got, np.arange(res.n_messages))  # a prefix, nothing invented


def test_writer_killed_before_finish(tmp_path):
    p = tmp_path / "k.mcap"
    f = open(p, "wb")
    w = Writer(f, chunk_size=2048)
    w.start()
    sid = w.register_schema("s", "jsonschema", b"{}")
    cid = w.register_channel("/a", "json", sid)
    for m in range(500):
        w.add_message(cid, m, json.dumps({"m": m}).encode(), m)
    f.close()  # no finish(): the last chunk, summary and footer are never written
    res = scan(p)
    assert res.damage.startswith("file ends without footer")
    assert res.n_messages == _reference_count(p) and 0 < res.n_messages < 500
    assert res.stop_offset == p.stat().st_size


def _chunk_offsets(path):
    with open(path, "rb") as f:
        return sorted(ci.chunk_start_offset for ci in make_reader(f).get_summary().chunk_indexes)


@pytest.mark.parametrize("comp", [CompressionType.ZSTD, CompressionType.NONE])
def test_corrupt_chunk_stops_there(tmp_path, comp):
    good = _good_file(tmp_path / "g.mcap", compression=comp)
    with open(good, "rb") as f:
        ci = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    target = ci[2].chunk_start_offset
    data = bytearray(good.read_bytes())
    mid = target + ci[2].chunk_length // 2  # flip bytes in the middle of the third chunk
    data[mid:mid + 4] = bytes(b ^ 0xFF for b in data[mid:mid + 4])
    bad = tmp_path / "c.mcap"
    bad.write_bytes(bytes(data))
    res = scan(bad)
    expected = _messages_in_chunks(good, ci[:2])
    assert res.damage.startswith("corrupt chunk") and res.stop_offset == target
    assert res.n_messages == expected > 0
    d = describe(bad)  # describe never fails on damage
    assert not d["mcap"]["complete"]
    assert f"recovered {expected} messages, reading stopped at byte offset {target}" in d["warnings"][0]


def _messages_in_chunks(path, chunk_indexes):
    """Message count of the given chunks, decoded by the mcap package itself."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk
    data = path.read_bytes()
    k = 0
    for ci in chunk_indexes:
        rec = data[ci.chunk_start_offset + 9:ci.chunk_start_offset + ci.chunk_length]
        chunk = Chunk.read(ReadDataStream(io.BytesIO(rec)))
        k += sum(type(r).__name__ == "Message" for r in breakup_chunk(chunk))
    return k


@pytest.mark.parametrize("damage", ["truncate", "corrupt", "killed"])
def test_read_log_of_damaged_file_warns_and_keeps_the_prefix(tmp_path, damage):
    log = make_log(n=5000)
    good = tmp_path / "g.mcap"
    write_log(log, good)
    data = bytearray(good.read_bytes())
    with open(good, "rb") as f:
        summ = make_reader(f).get_summary()
    ci = sorted(summ.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(ci) >= 4
    if damage == "truncate":
        data = data[:ci[2].chunk_start_offset + ci[2].chunk_length // 3]
    elif damage == "corrupt":
        mid = ci[2].chunk_start_offset + ci[2].chunk_length // 2
        data[mid] ^= 0x55
    else:  # killed: complete chunks only, no message indexes of the last, no summary/footer
        data = data[:ci[3].chunk_start_offset]
    bad = tmp_path / "d.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(IngestWarning, match=r"damaged MCAP .*recovered \d+ messages, reading "
                                           r"stopped at byte offset \d+"):
        back = read_log(bad)
    assert any("recovered" in w and "byte offset" in w for w in back.meta.warnings)
    k = back.n_samples
    assert 0 < k < log.n_samples
    for name, v in back.columns().items():
        assert np.array_equal(v, log.columns()[name][:k]), name


@pytest.mark.parametrize("content", [
    b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR" + bytes(range(256)),
    bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8)),
    b"\x89MCAP",
])
def test_not_mcap_at_all(tmp_path, content):
    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(InputError, match=r"x\.mcap: (not a CSV or MCAP file|truncated MCAP)"):
        read_log(p)
    with pytest.raises(InputError):
        describe(p)


def test_bad_magic_in_scan(tmp_path):
    p = tmp_path / "x.bin"
    p.write_bytes(b"NOTMCAP!" + bytes(100))
    with pytest.raises(InputError, match="not an MCAP file"):
        scan(p)


def test_message_length_beyond_int64_in_a_chunk_without_crc_is_damage(tmp_path):
    """A Message length field of 2^63 or more (a corrupt chunk whose writer left the CRC at 0)
    ends the chunk's messages there; it is never read as a message with a negative end."""
    import struct

    good = _good_file(tmp_path / "g.mcap", compression=CompressionType.NONE)
    with open(good, "rb") as f:
        c = min(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = bytearray(good.read_bytes())
    body = c.chunk_start_offset + 9
    struct.pack_into("<I", data, body + 24, 0)  # uncompressed_crc = 0: not checked
    (clen,) = struct.unpack_from("<I", data, body + 28)
    records = body + 32 + clen + 8
    q, seen = records, 0
    while True:  # the third Message record of the chunk
        op, length = struct.unpack_from("<BQ", data, q)
        if op == 0x05:
            seen += 1
            if seen == 3:
                break
        q += 9 + length
    struct.pack_into("<Q", data, q + 1, 2 ** 63 + 40)
    bad = tmp_path / "b.mcap"
    bad.write_bytes(bytes(data))
    payloads = []
    res = scan(bad, lambda buf, cid, lt, s, e: payloads.extend(
        bytes(buf[a:b]) for a, b in zip(s.tolist(), e.tolist())), lambda ch, sc: True)
    assert res.damage.startswith("corrupt chunk") and res.stop_offset == c.chunk_start_offset
    assert res.n_messages == 2 and [json.loads(p)["m"] for p in payloads] == [0, 1]
