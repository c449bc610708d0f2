"""rosbag2 folders: ``ros2 bag record -s mcap`` output read as one log (docs/formats.md#rosbag2-folders).

A rosbag2 folder holds ``metadata.yaml`` and one or more MCAP files, split by size or duration
(``bag_0.mcap``, ``bag_1.mcap``, ...). :func:`bag_parts` lists the parts in the order
``metadata.yaml`` gives (``relative_file_paths``), or, when it is missing or unreadable, by the
index at the end of their names, with a warning. A part listed but missing is a warning naming
it; the others are read. metadata.yaml is read with PyYAML's safe loader (:func:`parse_metadata`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from tcpest.errors import InputError

METADATA = "metadata.yaml"
_INDEX = re.compile(r"(\d+)(?=\.mcap$)")


def is_bag_dir(path, strict: bool = False) -> bool:
    """Whether ``path`` is a folder holding a rosbag2 recording: one with metadata.yaml or
    MCAP parts. ``strict`` (when searching folders for logs): metadata.yaml, or parts named as
    rosbag2 names them, ``<folder name>_<index>.mcap``; a plain folder of MCAP logs is not a bag."""
    p = Path(path)
    if not p.is_dir():
        return False
    if (p / METADATA).is_file():
        return True
    parts = [f for f in p.glob("*.mcap") if f.is_file()]
    if strict:
        return bool(parts) and all(re.fullmatch(re.escape(p.name) + r"_\d+\.mcap", f.name)
                                   for f in parts)
    return bool(parts)


@dataclass
class BagParts:
    """The parts of a rosbag2 folder, in reading order."""

    folder: Path
    files: list[Path]  # existing MCAP parts, in order
    listed: list[dict] = field(default_factory=list)  # metadata.yaml 'files' entries (path, messages, span)
    warnings: list[str] = field(default_factory=list)
    metadata: dict | None = None  # rosbag2_bagfile_information, None when missing/unreadable
    order: str = "metadata.yaml"  # or "file index"


def _by_index(folder: Path) -> list[Path]:
    files = [f for f in folder.glob("*.mcap") if f.is_file()]
    return sorted(files, key=lambda f: (int(m.group(1)) if (m := _INDEX.search(f.name)) else -1, f.name))


def _resolve(folder: Path, rel: str) -> Path:
    """A relative_file_paths entry: relative to the folder (also the older 'bag/bag_0.mcap')."""
    for cand in (folder / rel, folder.parent / rel, folder / Path(rel).name):
        if cand.is_file():
            return cand
    return folder / Path(rel).name


class _MetadataLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's core schema, the one yaml-cpp and ruamel.yaml
    (rosbag2's and rosbags' writers) follow (PyYAML's YAML 1.1 rules would read ``1e-09`` as
    text and ``yes``/``no``/``on``/``off`` as booleans); a key given twice in one mapping is
    refused (a damaged or hand-merged file: which of the two is meant cannot be known)."""

    yaml_implicit_resolvers: dict = {}

    def construct_mapping(self, node, deep=False):
        keys = []
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in keys:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark)
            keys.append(key)
        return super().construct_mapping(node, deep)


for _tag, _regexp, _first in (
        ("null", r"~|null|Null|NULL|", ["~", "n", "N", ""]),
        ("bool", r"true|True|TRUE|false|False|FALSE", list("tTfF")),
        ("int", r"[-+]?(?:0|[1-9][0-9]*)|0x[0-9a-fA-F]+", list("-+0123456789")),
        ("float", r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                  r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN)", list("-+.0123456789"))):
    _MetadataLoader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}",
                                          re.compile(f"^(?:{_regexp})$"), _first)


def parse_metadata(text: str) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a metadata.yaml text; ValueError
    ("line N: ...") when the text is not one YAML document or lacks that mapping."""
    try:
        doc = yaml.load(text, Loader=_MetadataLoader)  # a SafeLoader: plain data only
    except yaml.MarkedYAMLError as exc:
        what = ", ".join(x for x in (exc.context, exc.problem) if x)
        mark = exc.problem_mark or exc.context_mark
        raise ValueError(f"line {mark.line + 1}: {what}" if mark else what) from None
    except yaml.YAMLError as exc:
        raise ValueError(" ".join(str(exc).split())) from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise ValueError("no rosbag2_bagfile_information")
    return info


def _read_metadata(folder: Path) -> tuple[dict | None, str | None]:
    path = folder / METADATA
    if not path.is_file():
        return None, f"{path}: missing"
    try:
        return parse_metadata(path.read_text(encoding="utf-8")), None
    except (ValueError, UnicodeDecodeError, OSError) as exc:
        return None, f"{path}: unreadable ({exc})"


def _ns(d, key):
    v = d.get(key) if isinstance(d, dict) else None
    return v if isinstance(v, int) else None


def bag_parts(folder) -> BagParts:
    """Parts of a rosbag2 folder (see the module docstring); InputError if it has none to read."""
    folder = Path(folder)
    info, problem = _read_metadata(folder)
    if info is not None:
        storage = str(info.get("storage_identifier") or "")
        if storage and storage != "mcap":
            raise InputError(f"{folder}: rosbag2 folder with {storage} storage; tcpest reads MCAP "
                             "bags: record with `ros2 bag record -s mcap` or convert the bag with "
                             "`ros2 bag convert` to MCAP storage")
        mode = str(info.get("compression_mode") or "").lower()
        if mode in ("file", "message"):
            raise InputError(f"{folder}: rosbag2 folder with {mode} compression "
                             f"({info.get('compression_format') or '?'}); tcpest reads bags whose "
                             "MCAP files use MCAP's own chunk compression: decompress it with "
                             "`ros2 bag convert` (or record with --storage-preset-profile instead "
                             "of --compression-mode)")
        rels = info.get("relative_file_paths")
        if isinstance(rels, list) and rels and all(isinstance(r, str) for r in rels):
            out = BagParts(folder, [], metadata=info)
            for entry in info.get("files") or []:
                if isinstance(entry, dict) and isinstance(entry.get("path"), str):
                    start = _ns(entry.get("starting_time"), "nanoseconds_since_epoch")
                    dur = _ns(entry.get("duration"), "nanoseconds")
                    out.listed.append({"path": entry["path"], "messages": entry.get("message_count"),
                                       "start_ns": start,
                                       "end_ns": start + dur if start is not None and dur is not None else None})
            for rel in rels:
                f = _resolve(folder, rel)
                if f.is_file():
                    out.files.append(f)
                else:
                    out.warnings.append(f"{folder}: part {rel} listed in {METADATA} is missing; "
                                        "the other parts are read (a gap where it was)")
            listed = {f.resolve() for f in out.files}
            extra = [f.name for f in _by_index(folder) if f.resolve() not in listed]
            if extra:
                out.warnings.append(f"{folder}: MCAP files not listed in {METADATA} ignored: "
                                    f"{', '.join(extra)}")
            if not out.files:
                raise InputError(f"{folder}: none of the parts listed in {METADATA} "
                                 f"({', '.join(rels)}) exists; the recording is empty")
            return out
        problem = f"{folder / METADATA}: lists no relative_file_paths"
    files = _by_index(folder)
    if not files:
        db3 = sorted(f.name for f in folder.glob("*.db3"))
        if db3:
            raise InputError(f"{folder}: rosbag2 folder with sqlite3 storage ({', '.join(db3)}); "
                             "tcpest reads MCAP bags: record with `ros2 bag record -s mcap` or "
                             "convert the bag with `ros2 bag convert`")
        raise InputError(f"{folder}: is a directory, not a log file or a rosbag2 folder (no "
                         f"{METADATA}, no *.mcap); pass a CSV or MCAP file or a rosbag2 folder")
    warns = [f"{problem}; parts taken in the order of their index: "
             f"{', '.join(f.name for f in files)}"]
    return BagParts(folder, files, warnings=warns, metadata=None, order="file index")


def part_summary(res) -> dict:
    """One scanned part of a rosbag2 folder: file, size, messages, time span (ns), completeness."""
    return {"file": res.path, "bytes": res.size, "messages": res.n_messages,
            "start_ns": min((v[0] for v in res.time_range.values()), default=None),
            "end_ns": max((v[1] for v in res.time_range.values()), default=None),
            "complete": res.damage is None}
