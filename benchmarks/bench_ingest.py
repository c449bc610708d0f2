"""Ingest and MCAP-writing benchmark: the measured reasons for tcpest's own MCAP scan and writer.

1. Ingest: a 1-hour log (1.8 M IMU messages) to SensorLog against the practical floors: the mcap
   package's stream reader iterating every record of the same file without decoding messages;
   ``pandas.read_csv`` of the same CSV.
2. Writing: the hour's estimates (the fast pipelines' topics and the truth, one JSON message
   per sample and topic) by tcpest's bulk writer (``write_json_samples``, what ``tcpest run``
   writes) and by ``mcap.Writer`` (``mcap_json.write_series``: one ``add_message`` per message,
   the same messages); then the two writers alone, fed the same ready payloads uncompressed.
   Every file is scanned afterwards (untimed): the messages must be the same in every row.
3. Damage: messages recovered from damaged copies of a 10-minute JSON MCAP by tcpest's scan and
   by the mcap package's readers (intact or garbled, against the undamaged file), and the files
   of the MCAP conformance suite (when ``../shared/mcap-conformance`` is there) that each reads
   completely.

Each timed measurement runs in a fresh subprocess pinned to one core (``os.sched_setaffinity``),
timing only the call (imports and inputs excluded); the best of ``--repeat`` runs is reported
with the peak resident memory of that process (ru_maxrss, includes the interpreter, the
libraries and, for writing, the inputs).

    python benchmarks/bench_ingest.py [--repeat 3] [--duration 3600] [--no-docs]

Writes its tables into docs/benchmarks.md (block bench_ingest.py).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
CONFORMANCE = HERE.parent.parent / "shared" / "mcap-conformance"
PIPELINES = ["accel", "observer", "cf"]
META = {"source": "benchmarks/bench_ingest.py"}

CHILD = r"""
import json, os, resource, sys, time, warnings
try:
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
except (AttributeError, OSError):
    pass
sys.path.insert(0, sys.argv[1])
task, path = sys.argv[2], sys.argv[3]
import numpy, pandas
from mcap.stream_reader import StreamReader
from tcpest.io import read_log
import bench_ingest
warnings.simplefilter("ignore")
call = bench_ingest.write_call(task, path, sys.argv[4]) if task.startswith("write") else None
t0, c0 = time.perf_counter(), time.process_time()
if call is not None:
    call()
    n = None
elif task == "ingest":
    n = read_log(path).n_samples
elif task == "pandas":
    n = len(pandas.read_csv(path))
else:
    n = 0
    with open(path, "rb") as f:
        for rec in StreamReader(f).records:
            n += 1
dt, cpu = time.perf_counter() - t0, time.process_time() - c0
out = {"s": dt, "cpu": cpu, "n": n, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
if call is not None:
    out.update(bench_ingest.digest(sys.argv[4]))
    os.unlink(sys.argv[4])
print(json.dumps(out))
"""


def measure(task: str, path: str, repeat: int, out: str = "") -> dict:
    best = None
    for _ in range(repeat):
        res = subprocess.run([sys.executable, "-c", CHILD, str(HERE), task, path, out],
                             capture_output=True, text=True)
        if res.returncode:
            raise SystemExit(f"{task} failed:\n{res.stderr}")
        r = json.loads(res.stdout.strip().splitlines()[-1])
        if best is None or r["s"] < best["s"]:
            best = r
    return best


# ------------------------------------------------------------------------------ ingest
def ingest_table(out, paths, repeat: int) -> None:
    rows = []
    for fmt, floor, target in (("ros2", "mcap StreamReader records", 1.5),
                               ("json", "mcap StreamReader records", 1.5),
                               ("csv", "pandas.read_csv", 1.3)):
        p = paths[fmt]
        ing = measure("ingest", p, repeat)
        flo = measure("pandas" if fmt == "csv" else "records", p, repeat)
        rows.append((fmt, os.path.getsize(p) / 1e6, ing, floor, flo, ing["s"] / flo["s"], target))
    name = {"ros2": "ROS 2 MCAP (CDR Imu, uncompressed)", "json": "JSON MCAP (sample msgs, zstd)",
            "csv": "canonical CSV"}
    out.print("| format | file MB | ingest to SensorLog s | floor | floor s | ratio | target | "
              "peak RSS ingest MB | peak RSS floor MB |")
    out.print("|---|---:|---:|---|---:|---:|---:|---:|---:|")
    for fmt, mb, ing, floor, flo, ratio, target in rows:
        ok = "met" if ratio <= target else "MISSED"
        out.print(f"| {name[fmt]} | {mb:.0f} | {ing['s']:.2f} | {floor} | {flo['s']:.2f} | "
                  f"{ratio:.2f} | <= {target} ({ok}) | {ing['rss_mb']:.0f} | {flo['rss_mb']:.0f} |")


# ------------------------------------------------------------------------------ writing
def estimates_file(csv_path: str) -> Path:
    """The hour's estimates (fast pipelines + truth) as .npz beside the log, made once."""
    npz = Path(csv_path).with_suffix(".estimates.npz")
    if not npz.exists():  # in a child, so that no measured process starts from its memory
        subprocess.run([sys.executable, __file__, "--estimates", csv_path, str(npz)], check=True)
    return npz


def _make_estimates(csv_path: str, npz: str) -> None:
    import numpy as np

    from tcpest.boom import load_boom
    from tcpest.io import read_log
    from tcpest.runfolder import estimate_topics
    from tcpest.runner import run_pipelines
    run = run_pipelines(read_log(csv_path), load_boom(None), PIPELINES)
    arrays = {"t": run.log.t}
    for topic, fields in estimate_topics(run).items():
        arrays.update({f"{topic}|{k}": v for k, v in fields.items()})
    with open(npz, "wb") as f:
        np.savez(f, **arrays)


def load_estimates(npz) -> tuple:
    """(t, {topic: {field: array}}) of an estimates file, in the order they were saved."""
    import numpy as np
    z = np.load(npz)
    topics: dict = {}
    for key in z.files[1:]:
        topic, field = key.split("|")
        topics.setdefault(topic, {})[field] = z[key]
    return z["t"], topics


def write_call(task: str, npz: str, out: str):
    """The timed call of a write task, its inputs prepared (untimed)."""
    import numpy as np
    from mcap.writer import CompressionType, Writer

    from tcpest.io.mcap_bulk import BulkWriter, json_sample_block, write_json_samples
    from tcpest.io.mcap_json import register_json_channel, series_times, write_series
    from tcpest.io.numtext import repr_text
    t, topics = load_estimates(npz)
    if task == "write-bulk":
        return lambda: write_json_samples(out, t, topics, force=True, metadata=META)
    if task == "write-series":
        return lambda: write_series(out, t, topics, force=True, metadata=META)
    _, ns = series_times(out, t, topics)
    blocks = [json_sample_block(repr_text(t[a:a + 4096]),
                                [(list(f), [repr_text(v[a:a + 4096]) for v in f.values()])
                                 for f in topics.values()], t[a:a + 4096].size)
              for a in range(0, t.size, 4096)]
    data = np.concatenate([b[0] for b in blocks])
    lengths = np.concatenate([b[1] for b in blocks])
    cids = np.tile(np.arange(1, len(topics) + 1, dtype=np.uint16), t.size)
    log_times = np.repeat(ns, len(topics))
    if task == "writer-bulk":
        def run():
            with open(out, "wb") as f:
                w = BulkWriter(f, compression="none")
                w.start(profile="", library="tcpest")
                for topic, fields in topics.items():
                    register_json_channel(w, topic, "tcpest.Sample", list(fields))
                w.add_messages(cids, log_times, data, lengths)
                w.finish()
        return run
    ends = np.cumsum(lengths).tolist()
    raw = data.tobytes()
    payloads = [raw[a:b] for a, b in zip([0] + ends[:-1], ends)]

    def run():
        with open(out, "wb") as f:
            w = Writer(f, compression=CompressionType.NONE)
            w.start(profile="", library="tcpest")
            for topic, fields in topics.items():
                register_json_channel(w, topic, "tcpest.Sample", list(fields))
            add = w.add_message
            for c, lt, p in zip(cids.tolist(), log_times.tolist(), payloads):
                add(c, lt, p, lt)
            w.finish()
    return run


def digest(path) -> dict:
    """Messages, MB and a digest of every channel's (topic, log times, payloads) of a file."""
    from tcpest.io.mcap_scan import scan
    hashes: dict = {}

    def sink(buf, cid, log_time, starts, ends):  # called per chunk: times, payloads apart
        times, payloads = hashes.setdefault(cid, (hashlib.sha256(), hashlib.sha256()))
        times.update(log_time.tobytes())
        mv = memoryview(buf)
        payloads.update(b"".join([mv[s:e] for s, e in zip(starts.tolist(), ends.tolist())]))

    res = scan(path, sink, lambda ch, sc: True)
    total = hashlib.sha256()
    for cid, ch in sorted(res.channels.items(), key=lambda kv: kv[1].topic):
        total.update(ch.topic.encode() + b"".join(h.digest() for h in hashes[cid]))
    return {"messages": res.n_messages, "mb": os.path.getsize(path) / 1e6,
            "digest": total.hexdigest()}


def write_table(out, csv_path: str, repeat: int) -> None:
    npz = str(estimates_file(csv_path))
    tmp = str(Path(npz).with_suffix(".out.mcap"))
    rows = [("write-bulk", "tcpest `write_json_samples` (BulkWriter), zstd level 1"),
            ("write-series", "tcpest `write_series` (mcap.Writer, one add_message per "
                             "message), zstd level 3"),
            ("writer-bulk", "BulkWriter.add_messages alone, payloads ready, uncompressed"),
            ("writer-mcap", "mcap.Writer.add_message alone, payloads ready, uncompressed")]
    res = {task: measure(task, npz, repeat, tmp) for task, _ in rows}
    first = res["write-bulk"]
    out.print(f"\nWriting the hour's estimates ({', '.join(PIPELINES)} and the truth: "
              f"{first['messages']} JSON sample messages; one core, best of {repeat})\n")
    out.print("| writer | s | CPU s | CPU us per message | file MB | peak RSS MB | same messages |")
    out.print("|---|---:|---:|---:|---:|---:|---|")
    for task, what in rows:
        r = res[task]
        same = "yes" if (r["digest"], r["messages"]) == (first["digest"], first["messages"]) \
            else "NO"
        out.print(f"| {what} | {r['s']:.2f} | {r['cpu']:.2f} | "
                  f"{1e6 * r['cpu'] / r['messages']:.2f} | {r['mb']:.0f} | {r['rss_mb']:.0f} | "
                  f"{same} |")
    ratio = lambda a, b: res[a]["cpu"] / res[b]["cpu"]
    out.print(f"\nIn CPU time mcap.Writer takes {ratio('write-series', 'write-bulk'):.1f}x "
              f"tcpest's bulk writer for the file tcpest writes (message text included), "
              f"{ratio('writer-mcap', 'writer-bulk'):.1f}x for the writing alone.")


# ------------------------------------------------------------------------------ damage
def readers(path) -> dict:
    """What each reader gets out of ``path``: {reader: (messages as (channel id, log time,
    payload hash), what stopped it: '' at the end of the file)} for tcpest's scan and the mcap
    package's stream and indexed readers (with their defaults)."""
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    from tcpest.io.mcap_scan import scan
    keys: list = []

    def sink(buf, cid, log_time, starts, ends):
        mv = memoryview(buf)
        keys.extend((cid, lt, hash(mv[s:e].tobytes()))
                    for lt, s, e in zip(log_time.tolist(), starts.tolist(), ends.tolist()))

    def stream(f):
        return (r for r in StreamReader(f).records if isinstance(r, Message))

    def indexed(f):
        return (m for _, _, m in make_reader(f).iter_messages())

    out = {"tcpest scan": (keys, scan(path, sink, lambda ch, sc: True).damage or "")}
    for name, messages in (("mcap StreamReader", stream), ("mcap make_reader", indexed)):
        got = []
        try:
            with open(path, "rb") as f:
                got.extend((m.channel_id, m.log_time, hash(m.data)) for m in messages(f))
        except Exception as exc:  # noqa: BLE001 - each reader stops at damage in its own way
            out[name] = (got, type(exc).__name__)
        else:
            out[name] = (got, "")
    return out


def _damaged_copies(path: str, folder: Path) -> list[tuple[str, Path]]:
    """Copies of ``path`` damaged at its 21st chunk: cut inside it, cut before it, 4 bytes
    flipped in it."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        ci = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    c = ci[min(20, len(ci) - 1)]
    data = Path(path).read_bytes()
    mid = c.chunk_start_offset + c.chunk_length // 2
    flipped = bytearray(data)
    flipped[mid:mid + 4] = bytes(b ^ 0xFF for b in flipped[mid:mid + 4])
    out = []
    for i, (what, damaged) in enumerate([
            ("cut inside a chunk (copy or download cut short)", data[:mid]),
            ("writer killed (complete chunks, no summary, no footer)", data[:c.chunk_start_offset]),
            ("4 bytes flipped inside a chunk, the rest intact", bytes(flipped))]):
        p = folder / f"damaged_{i}.mcap"
        p.write_bytes(damaged)
        out.append((what, p))
    return out


def damage_table(out, duration: float = 600.0) -> None:
    from hour_log import make_hour_log
    path = make_hour_log(duration=duration, formats=("json",))["json"]
    original = set(readers(path)["tcpest scan"][0])
    out.print(f"\nMessages recovered from damaged copies of a {duration / 60:g}-minute JSON MCAP "
              f"({len(original)} messages, zstd chunks; damage at the 21st chunk): intact ones, "
              "garbled ones (not in the original), then what stopped the reader; the mcap "
              "package's readers with their defaults\n")
    out.print("| damage | tcpest scan | mcap StreamReader | mcap make_reader |")
    out.print("|---|---|---|---|")
    for what, p in _damaged_copies(path, Path(path).parent):
        cells = []
        for name, (keys, stop) in readers(p).items():
            intact = sum(k in original for k in keys)
            cell = f"{intact}" + (f" + {len(keys) - intact} garbled" if len(keys) > intact else "")
            stop = ("warning: " + stop.split(";")[0].split(":")[0]) if name == "tcpest scan" \
                and stop else stop
            cells.append(cell + (f" ({stop})" if stop else ""))
        out.print(f"| {what} | " + " | ".join(cells) + " |")
        p.unlink()
    if not CONFORMANCE.is_dir():
        out.print("\n(MCAP conformance suite not present: its line is left out)")
        return
    files = sorted(CONFORMANCE.glob("*/*.mcap"))
    full = {"tcpest scan": 0, "mcap StreamReader": 0, "mcap make_reader": 0}
    for p in files:
        recs = json.loads(p.with_suffix(".json").read_text())["records"]
        expected = sum(r["type"] == "Message" for r in recs)
        for name, (keys, stop) in readers(p).items():
            full[name] += len(keys) == expected and not stop
    out.print(f"\nFiles of the MCAP conformance suite read completely (every message, no error), "
              f"of {len(files)}: " + ", ".join(f"{k} {v}" for k, v in full.items()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3600.0, help="log length in s (default 1 h)")
    ap.add_argument("--no-docs", action="store_true", help="print only, do not update the docs")
    ap.add_argument("--estimates", nargs=2, help=argparse.SUPPRESS)  # the estimates' child
    args = ap.parse_args(argv)
    if args.estimates:
        return _make_estimates(*args.estimates)
    from doctable import DocTable
    out = DocTable(__file__)
    from hour_log import make_hour_log
    paths = make_hour_log(duration=args.duration)
    load = os.getloadavg()[0]
    out.print(f"Ingest of a {args.duration / 3600:g} h log, 100 Hz, 4 segment + 1 TCP IMU "
              f"(one core, best of {args.repeat}; includes the sensor check). Load average at "
              f"the start: {load:.1f} on {os.cpu_count()} cores.\n")
    ingest_table(out, paths, args.repeat)
    write_table(out, paths["csv"], args.repeat)
    damage_table(out)
    out.publish(["--no-docs"] if args.no_docs else [])


if __name__ == "__main__":
    main()
