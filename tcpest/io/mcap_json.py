"""tcpest's own MCAP convention: JSON channels (docs/formats.md#tcpest-json-mcap).

Message encoding ``json``, schema encoding ``jsonschema``. Two message shapes, both read:

* sample (default, Foxglove Plot friendly): one message per sample and topic,
  ``{"t": 12.34, "f_xi": 0.1, "f_zeta": 9.8, "omega": -0.02}``; schema ``tcpest.<Kind>Sample``.
* batch (bulk data): one message per block of ``batch_seconds`` with arrays,
  ``{"t": [...], "f_xi": [...], ...}``; schema ``tcpest.<Kind>Batch``.

``t`` is the sample time in s written as the shortest round-trip decimal (so CSV -> MCAP -> CSV
is exact); log_time = publish_time = round(t * 1e9) ns. NaN/inf are written as ``null`` and read
back as NaN. Topics of a sensor log: ``/tcpest/imu/seg{i}`` and ``/tcpest/imu/tcp``
(f_xi, f_zeta, omega; 3-axis IMUs also f_n, omega_xi, omega_zeta), ``/tcpest/truth`` (y_tcp, x_tcp, theta1..thetaN, i.e. the ``true_*``
columns without the prefix), ``/tcpest/extra`` (other columns by their canonical name).
A Metadata record ``tcpest`` holds the source, dt, units and time-base note.
"""
from __future__ import annotations

import io
import json
import math
import re

import numpy as np
import pandas as pd
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from tcpest.errors import InputError, UsageError
from tcpest.io.atomic import atomic_path
from tcpest.io.mcap_scan import scan
from tcpest.io.timebase import Channel
from tcpest.log import AXES3

IMU_TOPIC = "/tcpest/imu/{role}"
TRUTH_TOPIC = "/tcpest/truth"
EXTRA_TOPIC = "/tcpest/extra"
FORMAT_VERSION = "1"
_SEG = re.compile(r"^/tcpest/imu/seg(\d+)$")


def _schema(name: str, fields: list[str], batch: bool) -> bytes:
    num = {"type": ["number", "null"]}
    item = {"type": "array", "items": num} if batch else num
    props = {"t": ({"type": "array", "items": {"type": "number"}} if batch else {"type": "number"})}
    props["t"]["description"] = "sample time, s"
    props.update({f: dict(item) for f in fields})
    return json.dumps({"title": name, "type": "object", "properties": props,
                       "required": ["t", *fields]}, separators=(",", ":")).encode()


def number_texts(a: np.ndarray) -> list[str]:
    """Shortest round-trip decimals; NaN/inf -> null."""
    a = np.asarray(a, dtype=float)
    out = [repr(x) for x in a.tolist()]
    for i in np.flatnonzero(~np.isfinite(a)).tolist():
        out[i] = "null"
    return out


def register_json_channel(writer, topic: str, schema_name: str, fields: list[str],
                          batch: bool = False) -> int:
    """Register a JSON channel (schema encoding jsonschema) on an ``mcap`` Writer or a
    :class:`tcpest.io.mcap_bulk.BulkWriter`; its id."""
    sid = writer.register_schema(schema_name, SchemaEncoding.JSONSchema,
                                 _schema(schema_name, fields, batch))
    return writer.register_channel(topic, MessageEncoding.JSON, sid)


def sample_messages(t_texts: list[str], fields: dict) -> list[bytes]:
    """One JSON sample message per row, ``{"t":..,"<field>":..}`` (``t_texts``: the times as
    ``number_texts`` gives them, shared by the topics of one writer)."""
    tmpl = "{" + ",".join(f'"{k}":%s' for k in ["t", *fields]) + "}"
    cols = [t_texts] + [number_texts(v) for v in fields.values()]
    return [(tmpl % r).encode() for r in zip(*cols)]


def series_times(path, t, topics: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(t, t in ns)`` of a JSON sample MCAP about to be written, after checking that every
    field of ``topics`` (topic -> {field: (n,) array}) is on the time base ``t`` and that the
    times are finite and >= 0 (MCAP log times are unsigned ns)."""
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    for topic, fields in topics.items():
        for k, v in fields.items():
            if np.shape(v) != (n,):
                raise ValueError(f"{topic}.{k}: shape {np.shape(v)} does not match t ({n},)")
            if k == "t":
                raise ValueError(f"{topic}: field name 't' is reserved for the time")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite to be written as MCAP log times")
    if n and t.min() < 0:
        raise UsageError(f"{path}: times before 0 s (t starts at {t.min():g} s) cannot be "
                         "written as MCAP log times; shift the time base or write CSV")
    ns = np.round(t * 1e9).astype(np.int64)
    return t, ns


def write_series(path, t, topics: dict, *, force: bool = False, metadata: dict | None = None,
                 batch_seconds: float | None = None, schema_names: dict | None = None,
                 compression: str = "zstd"):
    """Write JSON-channel MCAP: per topic one message per sample (or per block of batch_seconds).

    ``topics`` maps topic -> {field: (n,) array}, all on the time base ``t`` (s, (n,)).
    ``schema_names`` maps topic -> schema name (default ``tcpest.Sample``/``tcpest.Batch``).
    """
    t, ns = series_times(path, t, topics)
    n = t.shape[0]
    batch = batch_seconds is not None
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    with atomic_path(path, force) as tmp, open(tmp, "wb") as f:
        w = Writer(f, compression=comp)
        w.start(profile="", library="tcpest")
        default = "tcpest.Batch" if batch else "tcpest.Sample"
        chans = [(register_json_channel(w, topic, (schema_names or {}).get(topic, default),
                                        list(fields), batch), list(fields), fields)
                 for topic, fields in topics.items()]
        if not batch:
            tstr = number_texts(t)
            rows = [(cid, sample_messages(tstr, fields)) for cid, _, fields in chans]
            add = w.add_message
            for i, lt in enumerate(ns.tolist()):
                for cid, msgs in rows:
                    add(cid, lt, msgs[i], lt)
        else:
            edges = np.searchsorted(t, t[0] + batch_seconds * np.arange(
                1, math.floor((t[-1] - t[0]) / batch_seconds) + 2)) if n else np.array([], int)
            bounds = np.unique(np.concatenate(([0], edges, [n])))
            for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
                if b <= a:
                    continue
                for cid, names, fields in chans:
                    body = {"t": "[" + ",".join(number_texts(t[a:b])) + "]"}
                    body.update({k: "[" + ",".join(number_texts(fields[k][a:b])) + "]" for k in names})
                    msg = "{" + ",".join(f'"{k}":{v}' for k, v in body.items()) + "}"
                    w.add_message(cid, int(ns[a]), msg.encode(), int(ns[a]))
        if metadata:
            w.add_metadata("tcpest", {str(k): str(v) for k, v in metadata.items()})
        w.finish()
    return path


_KEY = re.compile(r"^[A-Za-z0-9_]+$")
_NUMERIC = b"0123456789.-+eE,\nnulaNIfity"  # bytes of numbers, null, NaN, Infinity


class Collector:
    """Sink that turns JSON payloads into arrays with bounded memory.

    Fast path for sample messages in the layout the writer produces (``{"t":..,"k":..}``, no
    spaces, the keys of the channel's first message in the same order in every message): keys
    and braces are stripped with ``bytes.replace``, the rest checked to be nothing but numbers,
    one line and one value per key per message, and parsed once per channel by pandas' C
    parser. Anything else (batch messages, other layouts) goes through ``json.loads``.
    """

    def __init__(self, source):
        self.source = source
        self.parts: dict[int, list] = {}  # cid -> [("text", bytes, m) | ("arrays", dict)]
        self.template: dict[int, list | None] = {}
        self.bad = 0
        self.bad_values = 0  # non-numeric field values read as NaN

    def __call__(self, buf, cid, log_time, starts, ends):
        mv = memoryview(buf)
        data = b"".join([mv[s:e] for s, e in zip(starts.tolist(), ends.tolist())])
        m = starts.shape[0]
        if cid not in self.template:
            self.template[cid] = self._template(mv[int(starts[0]):int(ends[0])].tobytes())
        keys = self.template[cid]
        if keys is not None:
            pats = [f'{{"{keys[0]}":'.encode()] + [f',"{k}":'.encode() for k in keys[1:]]
            text = data.replace(pats[0], b"")
            for p in pats[1:]:
                text = text.replace(p, b",")
            text = text.replace(b"}", b"\n")
            # every key and brace gone (no letters other than null/NaN/Infinity, no quotes),
            # one line and len(keys) values per message
            if (not text.translate(None, _NUMERIC) and text.count(b"\n") == m
                    and text.count(b",") == m * (len(keys) - 1)):
                self.parts.setdefault(cid, []).append(("text", text, m))
                return
        self._json(cid, [mv[s:e].tobytes() for s, e in zip(starts.tolist(), ends.tolist())],
                   log_time)

    @staticmethod
    def _template(first: bytes):
        try:
            d = json.loads(first)
        except ValueError:
            return None
        if (not isinstance(d, dict) or not d or next(iter(d)) != "t"
                or not all(_KEY.match(k) for k in d)
                or not all(v is None or isinstance(v, (int, float)) for v in d.values())):
            return None
        return list(d)

    def _json(self, cid, data, log_time):
        try:
            msgs = json.loads(b"[" + b",".join(data) + b"]")
        except ValueError:
            msgs = []
            for d in data:
                try:
                    msgs.append(json.loads(d))
                except ValueError:
                    msgs.append(None)
        keep = [isinstance(m, dict) for m in msgs]
        self.bad += keep.count(False)
        if not all(keep):
            msgs = [m for m in msgs if isinstance(m, dict)]
            log_time = log_time[np.asarray(keep, bool)]
        if not msgs:
            return
        fields = {}
        if isinstance(msgs[0].get("t"), list):  # batch messages
            for k in msgs[0]:
                fields[k] = np.concatenate([self._floats(m.get(k, [])) for m in msgs])
        else:
            keys = list(msgs[0])
            for k in keys:
                fields[k] = self._floats([m.get(k) for m in msgs])
            if "t" not in fields:
                fields["t"] = log_time * 1e-9
        self.parts.setdefault(cid, []).append(("arrays", fields))

    def _floats(self, values) -> np.ndarray:
        """Values of one field as floats; a value that is not a number (or null) becomes NaN and
        is counted in ``bad_values`` (reported as an ingest warning), never an exception."""
        try:
            return np.asarray(values, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            vals = values if isinstance(values, list) else [values]
            out = np.full(len(vals), np.nan)
            for i, v in enumerate(vals):
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    out[i] = v
                elif v is not None:
                    self.bad_values += 1
            return out

    def _parse_text(self, cid, texts, m):

        keys = self.template[cid]
        df = pd.read_csv(io.BytesIO(b"".join(texts)), header=None, names=keys, engine="c",
                         na_values=["null"])
        if df.shape[0] != m:
            raise InputError(f"{self.source}: malformed JSON messages ({df.shape[0]} rows parsed "
                             f"for {m} messages)")
        out = {}
        for k in keys:
            col = df[k]
            if col.dtype.kind not in "fiu":
                col = pd.to_numeric(col, errors="coerce")
            out[k] = col.to_numpy(dtype=float)
        return out

    def result(self, cid) -> dict[str, np.ndarray]:
        """All fields of channel ``cid`` in message order; missing fields are NaN."""
        merged, texts, m = [], [], 0
        for part in self.parts.get(cid, []):
            if part[0] == "text":
                texts.append(part[1])
                m += part[2]
                continue
            if texts:
                merged.append(self._parse_text(cid, texts, m))
                texts, m = [], 0
            merged.append(part[1])
        if texts:
            merged.append(self._parse_text(cid, texts, m))
        self.parts[cid] = [("arrays", p) for p in merged]
        keys = []
        for p in merged:
            keys += [k for k in p if k not in keys]
        return {k: np.concatenate([p.get(k, np.full(p["t"].shape, np.nan)) for p in merged])
                for k in keys}


def _is_json(ch, schema) -> bool:
    return ch.message_encoding == MessageEncoding.JSON


def read_series(path) -> dict[str, dict[str, np.ndarray]]:
    """All JSON channels of an MCAP file: topic -> {"t": (m,), field: (m,)} in file order."""
    sink = Collector(str(path))
    res = scan(path, sink, _is_json)
    out = {}
    for cid, ch in res.channels.items():
        if ch.message_encoding == MessageEncoding.JSON:
            r = sink.result(cid)
            if ch.topic in out:
                prev = out[ch.topic]
                r = {k: np.concatenate([prev.get(k, []), r.get(k, [])]) for k in {*prev, *r}}
            out[ch.topic] = r
    return out


def log_topics(log) -> tuple[dict, dict]:
    """Topics and schema names of a SensorLog in the tcpest JSON convention."""
    topics, names = {}, {}
    for i in range(log.n_segments):
        top = IMU_TOPIC.format(role=f"seg{i + 1}")
        topics[top] = {"f_xi": log.f_xi[:, i], "f_zeta": log.f_zeta[:, i], "omega": log.omega[:, i]}
        topics[top].update({k: getattr(log, k)[:, i] for k in AXES3 if getattr(log, k) is not None})
        names[top] = "tcpest.ImuSample"
    if log.has_tcp:
        top = IMU_TOPIC.format(role="tcp")
        topics[top] = {"f_xi": log.tcp_f_xi, "f_zeta": log.tcp_f_zeta}
        if log.tcp_omega is not None:
            topics[top]["omega"] = log.tcp_omega
        topics[top].update({k: getattr(log, f"tcp_{k}") for k in AXES3
                            if getattr(log, f"tcp_{k}") is not None})
        names[top] = "tcpest.ImuSample"
    if log.truth:
        topics[TRUTH_TOPIC] = {k[len("true_"):]: v for k, v in log.truth.items()}
        names[TRUTH_TOPIC] = "tcpest.TruthSample"
    if log.extra:
        topics[EXTRA_TOPIC] = dict(log.extra)
        names[EXTRA_TOPIC] = "tcpest.ExtraSample"
    return topics, names


def write_json_log(log, path, *, force: bool = False, batch_seconds: float | None = None):
    """Write a SensorLog as tcpest JSON MCAP (sample messages unless ``batch_seconds``)."""
    topics, names = log_topics(log)
    if batch_seconds is not None:
        names = {k: v.replace("Sample", "Batch") for k, v in names.items()}
    m = log.meta
    meta = {"format_version": FORMAT_VERSION, "source": m.source, "source_format": m.format,
            "dt": repr(m.dt), "units": json.dumps(m.units), "time_base": m.time_base,
            "gaps": json.dumps([[g.index, g.t_before, g.t_after] for g in m.gaps])}
    return write_series(path, log.t, topics, force=force, metadata=meta,
                        batch_seconds=batch_seconds, schema_names=names)


def is_tcpest_json(res) -> bool:
    """Whether a scanned MCAP follows the tcpest JSON log convention."""
    return any(ch.message_encoding == MessageEncoding.JSON and _SEG.match(ch.topic)
               for ch in res.channels.values())


def want_log(ch, schema) -> bool:
    return ch.message_encoding == MessageEncoding.JSON and (
        ch.topic.startswith("/tcpest/imu/") or ch.topic in (TRUTH_TOPIC, EXTRA_TOPIC))


def json_channels(path, res, sink, optional_only: bool = False):
    """Time-base channels from a finished scan with a :class:`Collector`; (channels, warnings).

    ``optional_only``: only the truth and extra channels (beside the Imu topics of a ROS 2 file).
    """
    by_topic: dict[str, dict] = {}
    for cid, ch in res.channels.items():
        if want_log(ch, None) and cid in sink.parts:
            if optional_only and ch.topic not in (TRUTH_TOPIC, EXTRA_TOPIC):
                continue
            r = sink.result(cid)
            if r:
                by_topic.setdefault(ch.topic, r)
    segs = sorted(int(m.group(1)) for tp in by_topic if (m := _SEG.match(tp)))
    if not segs and not optional_only:
        present = ", ".join(sorted(c.topic for c in res.channels.values())) or "none"
        raise InputError(f"{path}: no tcpest IMU messages (topics present: {present}); "
                         "expected /tcpest/imu/seg1.. (see docs/formats.md#tcpest-json-mcap)")
    missing = [f"/tcpest/imu/seg{i}" for i in range(1, segs[-1] + 1) if i not in segs] if segs else []
    if missing:
        raise InputError(f"{path}: missing IMU topics {', '.join(missing)}; segment IMUs must be "
                         "numbered 1..N without holes")
    chans = []
    for top, r in by_topic.items():
        t = r.pop("t")
        if (m := _SEG.match(top)):
            i = int(m.group(1))
            need = ("f_xi", "f_zeta", "omega")
            prefix, name = f"imu{i}_", f"seg{i}"
        elif top == IMU_TOPIC.format(role="tcp"):
            need, prefix, name = ("f_xi", "f_zeta"), "tcp_", "tcp"
        elif top == TRUTH_TOPIC:
            chans.append(Channel("truth", t, {f"true_{k}": v for k, v in r.items()}, False))
            continue
        elif top == EXTRA_TOPIC:
            chans.append(Channel("extra", t, dict(r), False))
            continue
        else:
            continue
        lack = [k for k in need if k not in r]
        if lack:
            raise InputError(f"{path}: topic {top} lacks fields {', '.join(lack)}")
        chans.append(Channel(name, t, {prefix + k: v for k, v in r.items()
                                       if k in ("f_xi", "f_zeta", "omega") + AXES3}, True))
    chans.sort(key=lambda c: (not c.required, c.name != "seg1"))
    warns = [f"{path}: {sink.bad} JSON messages could not be parsed and were skipped"] if sink.bad else []
    if sink.bad_values:
        warns.append(f"{path}: {sink.bad_values} JSON field values are not numbers; read as NaN "
                     "(counted with the NaN samples)")
    return chans, warns
