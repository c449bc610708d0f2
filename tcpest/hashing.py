"""SHA-256 of the inputs a result depends on (logs, rosbag2 folders, boom and params files)."""
from __future__ import annotations

import hashlib
from pathlib import Path


def _update(h, p: Path) -> None:
    with p.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)


def sha256_of(path) -> str | None:
    """Hex SHA-256 of a file's bytes; of a folder (a rosbag2 recording) the hash over its files'
    relative paths and bytes in sorted order; None when ``path`` is neither (e.g. in memory)."""
    try:
        p = Path(path)
        h = hashlib.sha256()
        if p.is_file():
            _update(h, p)
        elif p.is_dir():
            for f in sorted(x for x in p.rglob("*") if x.is_file()):
                h.update(f.relative_to(p).as_posix().encode() + b"\0")
                _update(h, f)
        else:
            return None
        return h.hexdigest()
    except (OSError, ValueError, TypeError):
        return None
