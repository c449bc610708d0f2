"""Today's run-folder writers before the bulk writers, kept as the reference the new writers
are compared with (byte for byte for estimates.csv, message by message for estimates.mcap)."""
import json

import numpy as np
import pandas as pd
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def _schema(name: str, fields: list[str], batch: bool) -> bytes:
    """tcpest.io.mcap_json's JSON schema of a channel, as it was."""
    num = {"type": ["number", "null"]}
    item = {"type": "array", "items": num} if batch else num
    props = {"t": ({"type": "array", "items": {"type": "number"}} if batch else {"type": "number"})}
    props["t"]["description"] = "sample time, s"
    props.update({f: dict(item) for f in fields})
    return json.dumps({"title": name, "type": "object", "properties": props,
                       "required": ["t", *fields]}, separators=(",", ":")).encode()


def _reprs(a: np.ndarray) -> list[str]:
    """Shortest round-trip decimals; NaN/inf -> null (tcpest.io.mcap_json, as it was)."""
    a = np.asarray(a, dtype=float)
    out = [repr(x) for x in a.tolist()]
    for i in np.flatnonzero(~np.isfinite(a)).tolist():
        out[i] = "null"
    return out


def reference_estimates_csv(path, cols) -> None:
    """tcpest.runfolder.write_estimates_csv before the bulk writers."""
    df = pd.DataFrame(cols)
    df["t"] = [repr(v) for v in np.asarray(cols["t"], float).tolist()]
    df.to_csv(path, index=False, float_format="%.10g")


def reference_write_series(path, t, topics, metadata=None, schema_names=None):
    """tcpest.io.mcap_json.write_series as it was before the bulk writer (sample messages):
    one ``Writer.add_message`` per sample and topic."""
    t = np.asarray(t, dtype=float)
    ns = np.round(t * 1e9).astype(np.int64)
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="tcpest")
        chans = []
        for topic, fields in topics.items():
            names = list(fields)
            sname = (schema_names or {}).get(topic, "tcpest.Sample")
            sid = w.register_schema(sname, "jsonschema", _schema(sname, names, False))
            cid = w.register_channel(topic, "json", sid)
            chans.append((cid, names, fields))
        tstr = _reprs(t)
        rows = []
        for cid, names, fields in chans:
            tmpl = "{" + ",".join(f'"{k}":%s' for k in ["t", *names]) + "}"
            cols = [tstr] + [_reprs(fields[k]) for k in names]
            rows.append((cid, [(tmpl % r).encode() for r in zip(*cols)]))
        for i, lt in enumerate(ns.tolist()):
            for cid, msgs in rows:
                w.add_message(cid, lt, msgs[i], lt)
        if metadata:
            w.add_metadata("tcpest", {str(k): str(v) for k, v in metadata.items()})
        w.finish()


def messages(path):
    """(topic, schema name, encoding, data, channel encoding, metadata, log time, publish
    time, sequence, payload) of every message in file order, and the metadata records."""
    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        msgs = [(c.topic, s.name, s.encoding, s.data, c.message_encoding, c.metadata, m.log_time,
                 m.publish_time, m.sequence, m.data)
                for s, c, m in r.iter_messages(log_time_order=False)]
        meta = [(m.name, m.metadata) for m in r.iter_metadata()]
    return msgs, meta
