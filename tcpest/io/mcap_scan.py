"""Linear (non-seeking) scan of an MCAP file that survives damage.

Reads records front to back, expands chunks, never trusts the summary section, so it reads every
valid MCAP file (also those the indexed reader of the ``mcap`` package rejects) and recovers every
message before the point where a damaged file (truncated, no footer, corrupt chunk) stops making
sense. Messages are handed to a ``sink`` per chunk (or per block of un-chunked messages) as
numpy arrays of channel ids, log times and payload offsets into a byte buffer, so decoders can
work vectorised. Opcodes and the magic are the ``mcap`` package's; its readers are not used
(measured in docs/benchmarks.md#ingest-and-mcap-writing-python-benchmarksbench_ingestpy):
they build a Python object per record (several times slower), lose the whole of a chunk cut
short and read a corrupt chunk on without a word, where this scan keeps the complete records
of a cut chunk and stops at a corrupt one (its CRC) with a warning.
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field

import lz4.frame
import numpy as np
import zstandard
from mcap.opcode import Opcode
from mcap.writer import MCAP0_MAGIC as MAGIC

from tcpest.errors import InputError

#: The fixed part of a Message record: opcode, record length, then the fields before the
#: payload (31 bytes, packed); the scan gathers it, the bulk writer (mcap_bulk) lays it out.
MESSAGE_HEADER = np.dtype([("op", "u1"), ("length", "<u8"), ("channel_id", "<u2"),
                           ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])
_HEAD = MESSAGE_HEADER.itemsize
_REC = struct.Struct("<BQ")  # opcode, length: the start of every record
_BLOCK = 8 << 20  # bytes read at a time outside chunks
_MESSAGE, _DEFINITIONS = Opcode.MESSAGE, (Opcode.SCHEMA, Opcode.CHANNEL)  # the per-record tests


@dataclass
class SchemaInfo:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ChannelInfo:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict


@dataclass
class ScanResult:
    """What a scan found. ``damage`` is None for a complete, well-formed file."""

    path: str
    size: int
    profile: str = ""
    library: str = ""
    schemas: dict = field(default_factory=dict)  # id -> SchemaInfo
    channels: dict = field(default_factory=dict)  # id -> ChannelInfo
    counts: dict = field(default_factory=dict)  # channel id -> number of Message records
    time_range: dict = field(default_factory=dict)  # channel id -> [min, max] log_time (ns)
    attachments: list = field(default_factory=list)  # (name, media_type, n_bytes)
    metadata: list = field(default_factory=list)  # (name, dict)
    chunks: int = 0
    compressions: set = field(default_factory=set)
    footer: bool = False
    damage: str | None = None  # what went wrong, in words
    stop_offset: int | None = None  # byte offset where reading stopped because of the damage

    @property
    def n_messages(self) -> int:
        return sum(self.counts.values())

    def damage_message(self) -> str | None:
        """The one-line recovery warning, or None when the file was complete."""
        if self.damage is None:
            return None
        return (f"{self.path}: damaged MCAP ({self.damage}); recovered {self.n_messages} messages, "
                f"reading stopped at byte offset {self.stop_offset} of {self.size}")


class _Damage(Exception):
    def __init__(self, what: str, offset: int):
        super().__init__(what)
        self.what, self.offset = what, offset


def _str(buf, pos, end):
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    if pos + n > end:
        raise ValueError("string runs past record end")
    return bytes(buf[pos:pos + n]).decode("utf-8", "replace"), pos + n


def _map(buf, pos, end):
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    stop = pos + n
    if stop > end:
        raise ValueError("map runs past record end")
    out = {}
    while pos < stop:
        k, pos = _str(buf, pos, stop)
        v, pos = _str(buf, pos, stop)
        out[k] = v
    return out, stop


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _decompress_partial(compression: str, data: bytes) -> bytes:
    """As much of a cut-off chunk as can be decompressed."""
    if compression == "":
        return data
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if compression == "lz4":
        return lz4.frame.LZ4FrameDecompressor().decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


class _Scanner:
    def __init__(self, path, sink, want):
        self.res = ScanResult(path=str(path), size=os.path.getsize(path))
        self.sink = sink
        self.want = want  # callable(ChannelInfo) -> bool: which channels the sink wants

        self.wanted: set[int] = set()

    # -- records common to the data section and chunks ---------------------------------
    def _definition(self, op, buf, pos, end):
        r = self.res
        if op == Opcode.SCHEMA:
            (sid,) = struct.unpack_from("<H", buf, pos)
            name, p = _str(buf, pos + 2, end)
            enc, p = _str(buf, p, end)
            (n,) = struct.unpack_from("<I", buf, p)
            if p + 4 + n > end:
                raise ValueError("schema data runs past record end")
            r.schemas.setdefault(sid, SchemaInfo(sid, name, enc, bytes(buf[p + 4:p + 4 + n])))
        elif op == Opcode.CHANNEL:
            cid, sid = struct.unpack_from("<HH", buf, pos)
            topic, p = _str(buf, pos + 4, end)
            enc, p = _str(buf, p, end)
            meta, p = _map(buf, p, end)
            if cid not in r.channels:
                ch = ChannelInfo(cid, sid, topic, enc, meta)
                r.channels[cid] = ch
                r.counts.setdefault(cid, 0)
                if self.want is not None and self.want(ch, r.schemas.get(sid)):
                    self.wanted.add(cid)

    def _messages_np(self, buf, cid, lt, starts, ends):
        r = self.res
        for c in np.unique(cid):
            m = cid == c
            c = int(c)
            k = int(m.sum())
            r.counts[c] = r.counts.get(c, 0) + k
            lo, hi = int(lt[m].min()), int(lt[m].max())
            old = r.time_range.get(c)
            r.time_range[c] = [lo, hi] if old is None else [min(old[0], lo), max(old[1], hi)]
            if self.sink is not None and c in self.wanted:
                self.sink(buf, c, lt[m].astype(np.int64), starts[m], ends[m])

    def _batch(self, data, pos, n=None) -> str | None:
        """Hand the Message records at offsets ``pos`` of ``data[:n]`` on. A record cut by ``n``
        or shorter than its fixed part ends the batch: what it is, in words (else None)."""
        if not pos:
            return None
        p = np.asarray(pos, dtype=np.int64)
        n = len(data) if n is None else n
        whole = int(np.searchsorted(p, n - _HEAD, side="right"))  # fixed part inside data[:n]
        head = gather(np.frombuffer(data, dtype=np.uint8), p[:whole], 0, MESSAGE_HEADER)
        length = head["length"]  # uint64: compared as such, a huge one is no negative int64
        good = (length >= _HEAD - 9) & (length <= (n - 9 - p[:whole]).astype(np.uint64))
        k = whole if good.all() else int(np.argmin(good))
        if k:
            self._messages_np(data, head["channel_id"][:k].astype(np.int64), head["log_time"][:k],
                              p[:k] + _HEAD, p[:k] + 9 + length[:k].astype(np.int64))
        return None if k == p.size else "malformed message record"

    def _chunk(self, buf, pos, end, offset, partial=False):
        """Expand one Chunk record body buf[pos:end]; ``offset`` is the record's file offset.

        ``partial``: the record is cut off by the end of the file; recover the complete
        records at its start (decompressing as far as the data goes) and report the damage.
        """
        try:
            _, _, usize, crc = struct.unpack_from("<QQQI", buf, pos)
            comp, p = _str(buf, pos + 28, end)
            (n,) = struct.unpack_from("<Q", buf, p)
            p += 8
            if p + n > end and not partial:
                raise ValueError("chunk records run past the chunk record")
            raw = bytes(buf[p:min(p + n, end)])
            data = _decompress_partial(comp, raw) if partial else _decompress(comp, raw, usize)
        except Exception as exc:  # noqa: BLE001 - any failure here is damage
            if partial:
                raise _Damage("truncated chunk", offset) from None
            raise _Damage(f"corrupt chunk: {exc}", offset) from None
        if not partial:
            if len(data) != usize:
                raise _Damage(f"corrupt chunk: {len(data)} bytes after decompression, header "
                              f"says {usize}", offset)
            if crc != 0 and zlib.crc32(data) != crc:
                raise _Damage("corrupt chunk: CRC mismatch", offset)
            self.res.chunks += 1
        self.res.compressions.add(comp or "none")
        pos = []  # offsets of Message records; fields are gathered vectorised afterwards
        q, n = 0, len(data)
        unpack_rec, add, message, definitions = _REC.unpack_from, pos.append, _MESSAGE, _DEFINITIONS
        damaged = None
        try:
            while q + 9 <= n:
                op, length = unpack_rec(data, q)
                if op == message:
                    add(q)
                elif op in definitions:
                    if q + 9 + length > n:
                        break
                    self._batch(data, pos)
                    pos = []
                    add = pos.append
                    self._definition(op, data, q + 9, q + 9 + length)
                q += 9 + length
        except (ValueError, struct.error) as exc:
            damaged = str(exc)
        if damaged is None and q != n:
            damaged = "record runs past chunk end"
        damaged = self._batch(data, pos, n) or damaged
        if damaged is not None and not partial:
            raise _Damage(f"corrupt chunk: {damaged}", offset)
        if partial:
            raise _Damage(f"file cut inside the chunk starting at byte {offset}; the complete "
                          f"records of its first {len(data)} decompressed bytes were kept",
                          self.res.size)

    # -- the data section ------------------------------------------------------------
    def _record(self, op, buf, body, stop, offset) -> None:
        """One record of the data section other than Message and Footer: buf[body:stop]."""
        r = self.res
        try:
            if op == Opcode.CHUNK:
                self._chunk(buf, body, stop, offset)
            elif op in _DEFINITIONS:
                self._definition(op, buf, body, stop)
            elif op == Opcode.HEADER:
                r.profile, p = _str(buf, body, stop)
                r.library, _ = _str(buf, p, stop)
            elif op == Opcode.ATTACHMENT:
                name, p = _str(buf, body + 16, stop)
                media, p = _str(buf, p, stop)
                (n,) = struct.unpack_from("<Q", buf, p)
                r.attachments.append((name, media, int(n)))
            elif op == Opcode.METADATA:
                name, p = _str(buf, body, stop)
                meta, _ = _map(buf, p, stop)
                r.metadata.append((name, meta))
        except (ValueError, struct.error) as exc:
            raise _Damage(f"corrupt record (opcode 0x{op:02x}): {exc}", offset) from None

    def run(self) -> ScanResult:
        r = self.res
        with open(r.path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise InputError(f"{r.path}: not an MCAP file (bad magic); pass an MCAP or CSV log")
            buf, base, pos = b"", len(MAGIC), 0  # buf[0] is file offset `base`
            pending = []  # offsets in buf of the un-chunked Message records of this block
            try:
                while True:
                    if len(buf) - pos < 9:
                        self._batch(buf, pending)
                        pending = []
                        buf, base, pos = buf[pos:] + f.read(_BLOCK), base + pos, 0
                        if len(buf) == 0:
                            raise _Damage("file ends without footer (writer did not finish?)",
                                          base)
                        if len(buf) < 9:
                            raise _Damage("truncated record header", base)
                    op, length = _REC.unpack_from(buf, pos)
                    rec_off, refill = base + pos, pos + 9 + length > len(buf)
                    if op != _MESSAGE or refill:  # the messages before it, in order
                        self._batch(buf, pending)
                        pending = []
                    if rec_off + 9 + length > r.size:
                        if op == Opcode.CHUNK:
                            rest = buf[pos:] + f.read()
                            self._chunk(rest, 9, len(rest), rec_off, partial=True)
                        raise _Damage(f"truncated record: opcode 0x{op:02x} at byte {rec_off} "
                                      f"claims {length} bytes, past the end of the file", rec_off)
                    if refill:
                        need = 9 + length - (len(buf) - pos)
                        buf = buf[pos:] + f.read(max(need, _BLOCK))
                        base, pos = rec_off, 0
                    if op == _MESSAGE:
                        if length < _HEAD - 9:
                            raise _Damage(f"corrupt record (opcode 0x{op:02x}): message record "
                                          "too short", rec_off)
                        pending.append(pos)
                    elif op == Opcode.FOOTER:
                        r.footer = True
                        break
                    else:
                        self._record(op, buf, pos + 9, pos + 9 + length, rec_off)
                    pos += 9 + length
            except _Damage as d:
                self._batch(buf, pending)
                r.damage, r.stop_offset = d.what, d.offset
        return r


def scan(path, sink=None, want=None) -> ScanResult:
    """Scan an MCAP file front to back.

    ``want(channel, schema) -> bool`` selects channels whose messages go to
    ``sink(buf, channel_id, log_time_ns, starts, ends)``; payload k is ``buf[starts[k]:ends[k]]``.
    Damage does not raise: it is reported in ``ScanResult.damage`` / ``stop_offset``.
    """
    return _Scanner(path, sink, want).run()


def scan_parts(paths, sink=None, want=None, name=None) -> tuple[ScanResult, list[ScanResult]]:
    """Scan several MCAP files (the parts of one recording, in order) as one.

    Channels with the same topic, encodings and schema name get one id across the parts (so the
    sink sees one channel whose messages arrive part after part); schema ids likewise. Returns
    (merged result, per-part results); damage stays in the per-part results.
    """
    chan_ids, schema_ids = {}, {}
    merged = ScanResult(path=str(name if name is not None else paths[0]), size=0, footer=True)
    parts = []
    for path in paths:
        local = {}

        def want_part(ch, sc, _local=local):
            key = (ch.topic, ch.message_encoding, sc.name if sc else None, sc.encoding if sc else None)
            gid = chan_ids.setdefault(key, len(chan_ids) + 1)
            sid = schema_ids.setdefault(key[2:], len(schema_ids) + 1) if sc else 0
            _local[ch.id] = gid
            merged.channels.setdefault(gid, ChannelInfo(gid, sid, ch.topic, ch.message_encoding,
                                                        ch.metadata))
            if sc is not None:
                merged.schemas.setdefault(sid, SchemaInfo(sid, sc.name, sc.encoding, sc.data))
            return want is not None and want(merged.channels[gid], merged.schemas.get(sid))

        def sink_part(buf, cid, *rest, _local=local):
            sink(buf, _local[cid], *rest)

        res = scan(path, sink_part if sink is not None else None, want_part)
        for cid, n in res.counts.items():
            gid = local[cid]
            merged.counts[gid] = merged.counts.get(gid, 0) + n
            tr = res.time_range.get(cid)
            if tr:
                old = merged.time_range.get(gid)
                merged.time_range[gid] = tr if old is None else [min(old[0], tr[0]), max(old[1], tr[1])]
        merged.size += res.size
        merged.profile = merged.profile or res.profile
        merged.library = merged.library or res.library
        merged.attachments += res.attachments
        merged.metadata += res.metadata
        merged.chunks += res.chunks
        merged.compressions |= res.compressions
        merged.footer = merged.footer and res.footer
        parts.append(res)
    return merged, parts


def gather(arr, starts, offset: int, dtype: str) -> np.ndarray:
    """Vectorised read of one fixed-offset field (``dtype``, e.g. '<f8') at every start.

    ``arr`` is the buffer as a uint8 array (np.frombuffer)."""
    dt = np.dtype(dtype)
    idx = (starts + offset)[:, None] + np.arange(dt.itemsize)
    return arr[idx].copy().view(dt).reshape(-1)
