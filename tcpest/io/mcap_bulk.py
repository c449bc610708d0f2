"""MCAP writing in bulk: whole blocks of messages at a time, Message records built with numpy.

The ``mcap`` package's ``Writer.add_message`` costs several microseconds of Python per message,
several times what this writer needs
(docs/benchmarks.md#ingest-and-mcap-writing-python-benchmarksbench_ingestpy), and a one-hour
run folder holds over a million. :class:`BulkWriter` takes arrays (channel ids, log times,
payload bytes and lengths), lays the Message records out with one vectorised header build per
block, cuts them into chunks of about ``chunk_size`` uncompressed bytes, compresses each chunk
(zstd, lz4 or none) and writes it with its MessageIndex records; ``finish`` writes the DataEnd
record (with the data section's CRC), the summary section (schemas, channels, statistics, chunk
and metadata indexes, summary offsets) and the footer with the summary CRC
(https://mcap.dev/spec). Every record but Message and MessageIndex is the ``mcap`` package's
(``mcap.records``). Memory stays bounded by one chunk.

:func:`write_json_samples` writes tcpest's JSON sample channels with it: one message per sample
and topic, ``{"t":..,"<field>":..}`` with every number as Python's ``repr`` prints it (NaN and
infinities ``null``), the layout of :func:`tcpest.io.mcap_json.write_series`.
"""
from __future__ import annotations

import struct
import zlib

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

from tcpest.errors import UsageError
from tcpest.io.atomic import atomic_path
from tcpest.io.mcap_json import register_json_channel, series_times
from tcpest.io.mcap_scan import MESSAGE_HEADER
from tcpest.io.numtext import join, repr_text

_HEAD = MESSAGE_HEADER.itemsize
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])  # of a MessageIndex record


def _encode(*records) -> bytes:
    """``mcap.records`` records as the ``mcap`` package serialises them."""
    out = RecordBuilder()
    for rec in records:
        rec.write(out)
    return out.end()


def _compressor(compression: str):
    if compression == "zstd":
        # level 1: on tcpest's JSON text both faster and smaller than the default level 3
        return "zstd", zstandard.ZstdCompressor(level=1).compress
    if compression == "lz4":
        return "lz4", lz4.frame.compress
    if compression in ("none", ""):
        return "", None
    raise UsageError(f"MCAP chunk compression {compression!r}: choose zstd, lz4 or none")


class BulkWriter:
    """MCAP writer for arrays of messages (see the module docstring), with ``mcap.Writer``'s
    ``start``, ``register_schema``, ``register_channel``, ``add_metadata`` and ``finish``.

    ``stream``: a binary file opened for writing. The flags follow the writer features of the
    MCAP conformance suite: ``chunked`` (ch), ``message_index`` (mx), ``chunk_index`` (chx),
    ``statistics`` (st), ``repeat_schemas`` (rsh), ``repeat_channels`` (rch),
    ``metadata_index`` (mdx), ``summary_offsets`` (sum).
    """

    def __init__(self, stream, *, compression: str = "zstd", chunk_size: int = 1 << 20,
                 chunked: bool = True, message_index: bool = True, chunk_index: bool = True,
                 statistics: bool = True, repeat_schemas: bool = True,
                 repeat_channels: bool = True, metadata_index: bool = True,
                 summary_offsets: bool = True):
        self.f = stream
        self.compression, self._compress = _compressor(compression)
        self.chunk_size = int(chunk_size)
        self.chunked, self.message_index, self.chunk_index = chunked, message_index, chunk_index
        self.statistics, self.repeat_schemas = statistics, repeat_schemas
        self.repeat_channels, self.metadata_index = repeat_channels, metadata_index
        self.summary_offsets = summary_offsets
        self.offset = 0
        self.crc = 0  # of the data section so far
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}  # channel id -> messages
        self.n_messages = 0
        self.time_range: list[int] | None = None
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self._pending: list[bytes] = []  # Schema/Channel records for the next chunk
        self._reset_chunk()

    # -- low level -------------------------------------------------------------------------
    def _write(self, data) -> None:
        data = memoryview(data).cast("B")
        self.f.write(data)
        self.crc = zlib.crc32(data, self.crc)
        self.offset += len(data)

    def _reset_chunk(self) -> None:
        self._parts: list = []  # records of the open chunk (bytes or uint8 arrays)
        self._size = 0
        self._index: list = []  # (channel ids, log times, offsets) per block
        self._n_in_chunk = 0

    def start(self, profile: str = "", library: str = "tcpest") -> None:
        self._write(MCAP0_MAGIC)
        self._write(_encode(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=bytes(data))
        self._definition(self.schemas[sid])
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict | None = None) -> int:
        cid = len(self.channels) + 1
        self.channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                                     schema_id=schema_id, metadata=_strings(metadata or {}))
        self.counts[cid] = 0
        self._definition(self.channels[cid])
        return cid

    def _definition(self, record) -> None:
        rec = _encode(record)
        if self.chunked:
            self._parts.append(rec)
            self._size += len(rec)
        else:
            self._write(rec)

    def add_metadata(self, name: str, data: dict) -> None:
        """A Metadata record in the data section (between chunks)."""
        self._flush_chunk()
        rec = _encode(Metadata(name=name, metadata=_strings(data)))
        self.metadata_indexes.append(MetadataIndex(offset=self.offset, length=len(rec), name=name))
        self._write(rec)

    # -- messages --------------------------------------------------------------------------
    def add_messages(self, channel_ids, log_times, data, lengths, publish_times=None,
                     sequences=None) -> None:
        """Messages k = 0..m-1 with payload ``data[o_k:o_k + lengths[k]]`` (o: running sum),
        in this order; ``publish_times`` default to the log times, sequences to 0."""
        lengths = np.asarray(lengths, np.int64).reshape(-1)
        m = lengths.size
        if m == 0:
            return
        cid = np.broadcast_to(np.asarray(channel_ids, np.uint16), (m,))
        lt = np.broadcast_to(np.asarray(log_times, np.uint64), (m,))
        unknown = set(np.unique(cid).tolist()) - set(self.channels)
        if unknown:
            raise ValueError(f"messages on unregistered channel(s) {sorted(unknown)}")
        head = np.empty(m, MESSAGE_HEADER)
        head["op"], head["length"], head["channel_id"] = Opcode.MESSAGE, _HEAD - 9 + lengths, cid
        head["sequence"] = 0 if sequences is None else sequences
        head["log_time"] = lt
        head["publish_time"] = lt if publish_times is None else publish_times
        size = _HEAD + lengths
        ends = np.cumsum(size)
        payload = np.frombuffer(memoryview(data).cast("B"), np.uint8)
        pends = np.cumsum(lengths)
        k = 0
        while k < m:
            room = self.chunk_size - self._size if self.chunked else np.inf
            base = ends[k - 1] if k else 0
            stop = int(np.searchsorted(ends, base + room, side="right"))
            stop = min(max(stop, k + 1), m)  # at least one message per chunk
            self._append(head[k:stop], size[k:stop], payload, pends, k, stop)
            if self.chunked and self._size >= self.chunk_size:
                self._flush_chunk()
            k = stop
        for c, n in zip(*np.unique(cid, return_counts=True)):
            self.counts[int(c)] += int(n)
        self.n_messages += m
        lo, hi = int(lt.min()), int(lt.max())
        self.time_range = [lo, hi] if self.time_range is None else [
            min(self.time_range[0], lo), max(self.time_range[1], hi)]

    def _append(self, head, size, payload, pends, a: int, b: int) -> None:
        """Lay out Message records a..b-1 (headers + payloads) and add them to the chunk."""
        rec_start = np.concatenate(([0], np.cumsum(size)[:-1]))
        total = int(size.sum())
        out = np.empty(total + _HEAD, np.uint8)
        is_payload = np.ones(total + _HEAD, bool)
        # a header-sized element at every byte offset: one copy per header
        void = f"V{_HEAD}"
        np.ndarray((total + 1,), void, out, strides=(1,))[rec_start] = head.view(void)
        np.ndarray((total + 1,), void, is_payload, strides=(1,))[rec_start] = np.zeros(1, void)
        is_payload[total:] = False
        p0 = int(pends[a - 1]) if a else 0
        out[is_payload] = payload[p0:int(pends[b - 1])]
        out = out[:total]
        if not self.chunked:
            self._write(out)
            return
        self._index.append((head["channel_id"].copy(), head["log_time"].copy(),
                            (self._size + rec_start).astype(np.uint64)))
        self._parts.append(out)
        self._size += total
        self._n_in_chunk += b - a

    def _flush_chunk(self) -> None:
        if not self.chunked or self._n_in_chunk == 0:
            return  # definitions wait for the chunk of the next message
        records = b"".join(bytes(p) if not isinstance(p, bytes) else p for p in self._parts)
        cids = np.concatenate([i[0] for i in self._index])
        lts = np.concatenate([i[1] for i in self._index])
        offs = np.concatenate([i[2] for i in self._index])
        data = self._compress(records) if self._compress else records
        start, end = int(lts.min()), int(lts.max())
        chunk_start = self.offset
        self._write(_encode(Chunk(compression=self.compression, data=data,
                                  message_start_time=start, message_end_time=end,
                                  uncompressed_crc=zlib.crc32(records),
                                  uncompressed_size=len(records))))
        chunk_length = self.offset - chunk_start
        index_offsets = {}
        index_start = self.offset
        if self.message_index:
            for c in self.channels:
                sel = cids == c
                if not sel.any():
                    continue
                entries = np.empty(int(sel.sum()), _INDEX_ENTRY)
                entries["log_time"], entries["offset"] = lts[sel], offs[sel]
                raw = entries.tobytes()
                index_offsets[c] = self.offset
                self._write(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(raw), c, len(raw))
                            + raw)  # mcap.records.MessageIndex packs entry by entry
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=self.offset - index_start, compression=self.compression,
            compressed_size=len(data), uncompressed_size=len(records)))
        self._reset_chunk()

    # -- the end ---------------------------------------------------------------------------
    def finish(self) -> None:
        self._flush_chunk()
        if self._parts:  # definitions without any message: write them unchunked
            for p in self._parts:
                self._write(p)
            self._parts = []
        self._write(_encode(DataEnd(data_section_crc=self.crc)))
        summary_start = self.offset
        groups = []  # (opcode, records)
        if self.repeat_schemas:
            groups.append((Opcode.SCHEMA, list(self.schemas.values())))
        if self.repeat_channels:
            groups.append((Opcode.CHANNEL, list(self.channels.values())))
        if self.statistics:
            t0, t1 = self.time_range or (0, 0)
            groups.append((Opcode.STATISTICS, [Statistics(
                message_count=self.n_messages, schema_count=len(self.schemas),
                channel_count=len(self.channels), attachment_count=0,
                metadata_count=len(self.metadata_indexes), chunk_count=len(self.chunk_indexes),
                message_start_time=t0, message_end_time=t1,
                channel_message_counts={c: n for c, n in self.counts.items() if n})]))
        if self.chunk_index:
            groups.append((Opcode.CHUNK_INDEX, self.chunk_indexes))
        if self.metadata_index:
            groups.append((Opcode.METADATA_INDEX, self.metadata_indexes))
        summary, offsets = [], []
        pos = summary_start
        for op, recs in groups:
            if not recs:
                continue
            summary.append(_encode(*recs))
            offsets.append(SummaryOffset(group_opcode=op, group_start=pos,
                                         group_length=len(summary[-1])))
            pos += len(summary[-1])
        summary_offset_start = 0
        if self.summary_offsets and offsets:
            summary_offset_start = pos
            summary.append(_encode(*offsets))
        blob = b"".join(summary)
        footer = _encode(Footer(summary_start=summary_start if blob else 0,
                                summary_offset_start=summary_offset_start, summary_crc=0))[:-4]
        crc = zlib.crc32(footer, zlib.crc32(blob))  # the summary and the footer up to the CRC
        self.f.write(blob + footer + struct.pack("<I", crc) + MCAP0_MAGIC)


def _strings(d: dict) -> dict[str, str]:
    return {str(k): str(v) for k, v in d.items()}


# ------------------------------------------------------------------------- tcpest JSON samples
def json_sample_block(t_text, fields_text: list[tuple[list[str], list]], n: int):
    """Payloads of one block of samples for several topics, interleaved sample by sample:
    (bytes, lengths). ``fields_text``: per topic (field names, their :class:`Text` columns)."""
    layouts = []
    for names, texts in fields_text:
        parts = [b'{"t":', t_text]
        for name, text in zip(names, texts):
            parts += [f',"{name}":'.encode(), text]
        layouts.append(parts + [b"}"])
    return join(layouts, n)


def write_json_samples(path, t, topics: dict, *, force: bool = False,
                       metadata: dict | None = None, schema_names: dict | None = None,
                       compression: str = "zstd", block: int = 4096, chunk_size: int = 1 << 20,
                       progress=None) -> str:
    """tcpest JSON sample MCAP (``topics``: topic -> {field: (n,) array} on the time base
    ``t``, s), the messages and schemas of :func:`tcpest.io.mcap_json.write_series` written in
    bulk; returns ``path``. ``progress(fraction)`` is called after each block."""
    t, ns = series_times(path, t, topics)
    n = t.shape[0]
    with atomic_path(path, force) as tmp, open(tmp, "wb") as f:
        w = BulkWriter(f, compression=compression, chunk_size=chunk_size)
        w.start(profile="", library="tcpest")
        chans = []
        for topic, fields in topics.items():
            name = (schema_names or {}).get(topic, "tcpest.Sample")
            chans.append((register_json_channel(w, topic, name, list(fields)), list(fields),
                          list(fields.values())))
        cids = np.array([c for c, _, _ in chans], np.uint16)
        for a in range(0, n, block):
            b = min(a + block, n)
            cols = [(names, [repr_text(v[a:b]) for v in values]) for _, names, values in chans]
            data, lengths = json_sample_block(repr_text(t[a:b]), cols, b - a)
            w.add_messages(np.tile(cids, b - a), np.repeat(ns[a:b], len(chans)), data, lengths)
            if progress:
                progress(b / n)
        if metadata:
            w.add_metadata("tcpest", metadata)
        w.finish()
    return path
