"""tcpest.io.mcap_bulk: the MCAP conformance suite's expected records, the ``mcap`` package's
validating readers, the TypeScript @mcap/core readers Foxglove is built on, and today's
per-message writer (kept here as the reference)."""
import io
import json
import os
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.stream_reader import StreamReader

from reference_writers import messages, reference_write_series
from shared_data import CONFORMANCE, require
from tcpest.io.mcap_bulk import BulkWriter, json_sample_block, write_json_samples
from tcpest.io.mcap_json import read_series
from tcpest.io.numtext import repr_text

HERE = Path(__file__).resolve().parent
FEATURES = {"ch": "chunked", "mx": "message_index", "chx": "chunk_index", "st": "statistics",
            "rsh": "repeat_schemas", "rch": "repeat_channels", "mdx": "metadata_index",
            "sum": "summary_offsets"}


# ------------------------------------------------------------------ the conformance suite
def _cases():
    if not CONFORMANCE.exists():
        return [pytest.param(None, id="conformance-suite-absent")]
    out = []
    for p in sorted(CONFORMANCE.glob("*/*.json")):
        case = json.loads(p.read_text())
        feats = case["meta"]["variant"]["features"]
        if "pad" in feats or any(r["type"] == "Attachment" for r in case["records"]):
            continue  # padding is a reader test; tcpest writes no attachments
        out.append(pytest.param(p, id=p.stem))
    return out


def _field(v):
    if isinstance(v, (bytes, bytearray, memoryview)):
        return [str(b) for b in bytes(v)]
    if isinstance(v, dict):
        return {str(k): str(x) for k, x in v.items()}
    return str(v)


def _as_conformance_json(data: bytes) -> list[dict]:
    """Every record of ``data`` in file order as the suite writes it: chunks expanded,
    MessageIndex records dropped, fields sorted, integers as decimal strings."""
    out = []
    for rec in StreamReader(io.BytesIO(data), validate_crcs=True).records:
        if isinstance(rec, MessageIndex):
            continue
        fields = sorted((k, _field(v)) for k, v in vars(rec).items())
        out.append({"type": type(rec).__name__, "fields": [list(f) for f in fields]})
    return out


def _write_case(expected: dict) -> bytes:
    feats = expected["meta"]["variant"]["features"]
    f = io.BytesIO()
    w = BulkWriter(f, compression="none", chunk_size=1 << 30,
                   **{flag: key in feats for key, flag in FEATURES.items()})
    for rec in expected["records"]:
        kind, d = rec["type"], dict(rec["fields"])
        if kind == "Header":
            w.start(profile=d["profile"], library=d["library"])
        elif kind == "Schema":
            sid = w.register_schema(d["name"], d["encoding"], bytes(map(int, d["data"])))
            assert sid == int(d["id"])
        elif kind == "Channel":
            cid = w.register_channel(d["topic"], d["message_encoding"], int(d["schema_id"]),
                                d["metadata"])
            assert cid == int(d["id"])
        elif kind == "Message":
            data = bytes(map(int, d["data"]))
            w.add_messages([int(d["channel_id"])], [int(d["log_time"])], data, [len(data)],
                           publish_times=[int(d["publish_time"])], sequences=[int(d["sequence"])])
        elif kind == "Metadata":
            w.add_metadata(d["name"], d["metadata"])
        elif kind == "DataEnd":
            break
    w.finish()
    return f.getvalue()


@pytest.mark.parametrize("case", _cases())
def test_conformance_case_record_by_record(case):
    """The suite's records written with the case's writer features give exactly its expected
    records: offsets, lengths, CRCs, statistics, indexes and summary offsets included."""
    require(CONFORMANCE, "MCAP conformance suite")
    expected = json.loads(case.read_text())
    got = _as_conformance_json(_write_case(expected))
    assert got == expected["records"]


def test_conformance_files_byte_for_byte_where_the_layout_is_ours():
    """Chunked cases with every index are also identical to the suite's .mcap file."""
    require(CONFORMANCE, "MCAP conformance suite")
    case = CONFORMANCE / "TenMessages" / "TenMessages-ch-chx-mx-rch-rsh-st-sum.json"
    data = _write_case(json.loads(case.read_text()))
    assert data == case.with_suffix(".mcap").read_bytes()


@pytest.fixture(scope="module")
def series():
    rng = np.random.default_rng(5)
    n = 3001
    t = 1.7e9 + np.arange(n) / 100.0
    y = rng.normal(size=n) * 10
    y[[3, 50]] = np.nan, np.inf
    topics = {"/tcpest/estimate/a": {"y_tcp": y, "x_tcp": rng.normal(size=n) * 1e-6,
                                     "theta1": -np.abs(rng.normal(size=n)) * 1e20},
              "/tcpest/estimate/b": {"y_tcp": rng.normal(size=n), "bias1": np.zeros(n) - 0.0},
              "/tcpest/truth": {"y_tcp": np.round(y, 2)}}
    return t, topics


@pytest.mark.parametrize("compression,block", [("zstd", 4096), ("lz4", 100), ("none", 7)])
def test_json_samples_are_todays_messages(series, tmp_path, compression, block):
    t, topics = series
    names = {"/tcpest/truth": "tcpest.TruthSample"}
    reference_write_series(tmp_path / "ref.mcap", t, topics, {"source": "x"}, names)
    write_json_samples(tmp_path / "new.mcap", t, topics, metadata={"source": "x"},
                       schema_names=names, compression=compression, block=block)
    ref, new = messages(tmp_path / "ref.mcap"), messages(tmp_path / "new.mcap")
    assert len(new[0]) == 3 * t.size and new == ref
    back = read_series(tmp_path / "new.mcap")
    assert np.array_equal(back["/tcpest/estimate/a"]["t"], t)
    a = "/tcpest/estimate/a"
    assert np.array_equal(back[a]["x_tcp"], topics[a]["x_tcp"])


def _decode_json(encoding):
    return (lambda data: json.loads(data)) if encoding == "json" else None


class _JsonDecoderFactory:
    def decoder_for(self, message_encoding, schema):
        return _decode_json(message_encoding)


def test_mcap_readers_accept_every_variant(series, tmp_path):
    """The indexed and the streaming reader of the ``mcap`` package (CRCs validated) read
    every message; decoded payloads carry the numbers."""
    t, topics = series
    for i, kw in enumerate([{}, {"compression": "lz4"}, {"compression": "none"}]):
        p = tmp_path / f"f{i}.mcap"
        write_json_samples(p, t, topics, **kw, block=500)
        with open(p, "rb") as f:
            decoded = list(make_reader(f, validate_crcs=True, decoder_factories=[
                _JsonDecoderFactory()]).iter_decoded_messages(log_time_order=True))
        assert len(decoded) == 3 * t.size
        first = [d for _, c, _, d in decoded if c.topic == "/tcpest/estimate/a"][0]
        assert first["t"] == t[0] and first["y_tcp"] == topics["/tcpest/estimate/a"]["y_tcp"][0]
        with open(p, "rb") as f:
            n = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())
        assert n == 3 * t.size


def _records(data: bytes):
    """(opcode, body offset, body) of every record after the magic, front to back."""
    pos, out = 8, []
    while pos + 9 <= len(data) - 8:
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((op, pos, data[pos + 9:pos + 9 + length]))
        pos += 9 + length
    return out


def test_chunks_indexes_and_summary_are_consistent(series, tmp_path):
    """Chunk CRCs; every MessageIndex entry points at a Message record of its channel and log
    time inside its chunk; chunk indexes point at the chunks; statistics count the messages;
    the summary CRC covers the summary section."""
    t, topics = series
    p = tmp_path / "f.mcap"
    write_json_samples(p, t, topics, compression="zstd", block=700, chunk_size=100_000)
    data = p.read_bytes()
    chunk_index = []
    with open(p, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 3 * t.size
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 1
    assert sum(summary.statistics.channel_message_counts.values()) == 3 * t.size
    records = {pos: (op, body) for op, pos, body in _records(data)}
    for ci in summary.chunk_indexes:
        assert isinstance(ci, ChunkIndex)
        op, body = records[ci.chunk_start_offset]
        assert op == 0x06 and 9 + len(body) == ci.chunk_length
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        raw = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                      max_output_size=chunk.uncompressed_size)
        assert zlib.crc32(raw) == chunk.uncompressed_crc and len(raw) == ci.uncompressed_size
        for cid, off in ci.message_index_offsets.items():
            op, body = records[off]
            assert op == 0x07
            ch, nbytes = struct.unpack_from("<HI", body)
            assert ch == cid
            entries = np.frombuffer(body[6:6 + nbytes], dtype=[("t", "<u8"), ("o", "<u8")])
            chunk_index.append(entries.size)
            for lt, o in entries[:: max(1, entries.size // 20)].tolist():
                rop, _, rch, _, rlt = struct.unpack_from("<BQHIQ", raw, o)
                assert (rop, rch, rlt) == (0x05, cid, lt)
    assert sum(chunk_index) == 3 * t.size
    footer = data[-8 - 29:-8]
    op, length, s_start, so_start, crc = struct.unpack("<BQQQI", footer)
    assert zlib.crc32(footer[:-4], zlib.crc32(data[s_start:-8 - 29])) == crc


def test_bulk_writer_refuses_unknown_channels():
    w = BulkWriter(io.BytesIO())
    w.start()
    with pytest.raises(ValueError, match="unregistered"):
        w.add_messages([3], [0], b"{}", [2])


def test_json_sample_block_is_the_sample_message():
    t, y = np.array([0.0, 0.01]), np.array([1.5, np.nan])
    data, lengths = json_sample_block(repr_text(t), [(["y_tcp"], [repr_text(y)])], 2)
    assert bytes(data) == b'{"t":0.0,"y_tcp":1.5}{"t":0.01,"y_tcp":null}'
    assert lengths.tolist() == [21, 23]


# ------------------------------------------------------------------ the TypeScript readers
def _node_reader():
    """``node`` and a folder where @mcap/core and @mcap/support are installed (installed into a
    cache folder on first use); skipped without node or the packages, a failure under CI."""
    node, npm = shutil.which("node"), shutil.which("npm")
    default = Path.home() / ".cache" / "tcpest-tests" / "npm"
    cache = Path(os.environ.get("TCPEST_NPM_CACHE", default))
    pkg = cache / "node_modules" / "@mcap" / "core"
    if node and npm and not pkg.exists():
        cache.mkdir(parents=True, exist_ok=True)
        subprocess.run([npm, "install", "--prefix", str(cache), "--no-audit", "--no-fund",
                        "@mcap/core@2", "@mcap/support@1"], capture_output=True, timeout=600)
    require(Path(node or "/nonexistent/node"), "node (for the @mcap/core reader test)")
    require(pkg, "npm package @mcap/core")
    script = cache / "mcap_ts_read.mjs"
    shutil.copyfile(HERE / "mcap_ts_read.mjs", script)
    return node, script


def test_typescript_mcap_readers_read_the_file(series, tmp_path):
    node, script = _node_reader()
    t, topics = series
    p = tmp_path / "f.mcap"
    write_json_samples(p, t, topics, compression="zstd", block=1000)
    out = subprocess.run([node, str(script), str(p)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["footer"] and res["done"] and int(res["statistics"]["message_count"]) == 3 * t.size
    for kind in ("indexed", "stream"):
        for topic, fields in topics.items():
            got = res[kind][topic]
            assert got["count"] == t.size
            assert int(got["first_log_time"]) == round(t[0] * 1e9)
            assert int(got["last_log_time"]) == round(t[-1] * 1e9)
            assert got["first"]["t"] == t[0] and got["last"]["t"] == t[-1]
            for k, v in fields.items():
                for payload, value in ((got["first"], v[0]), (got["last"], v[-1])):
                    assert (payload[k] is None) if not np.isfinite(value) else payload[k] == value
