"""Safe output: never overwrite without ``force``, always write via temp file + rename."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from tcpest.errors import OutputError, OutputExistsError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _normal_mode(path: Path, directory: bool) -> None:
    """Give a temp file/dir the permissions a plain open()/mkdir() would (mkstemp uses 0600)."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


def _cannot_write(p: Path, exc: OSError) -> OutputError:
    return OutputError(f"{p}: cannot write the output ({exc.strerror or exc}); choose a writable "
                       "location")


def check_writable(path: str | Path, force: bool = False) -> Path:
    """Raise OutputExistsError if ``path`` exists and ``force`` is not set."""
    p = Path(path)
    if p.exists() and not force:
        raise OutputExistsError(f"{p}: output already exists; use --force to overwrite it")
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path, force: bool = False):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    p = check_writable(path, force)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    except OSError as exc:
        raise _cannot_write(p, exc) from None
    os.close(fd)
    _normal_mode(Path(tmp), directory=False)
    try:
        yield Path(tmp)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_bytes_atomic(path, data: bytes, force: bool = False) -> Path:
    with atomic_path(path, force) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path, text: str, force: bool = False) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"), force)


@contextlib.contextmanager
def atomic_dir(path: str | Path, force: bool = False):
    """Yield a temporary directory beside ``path``; on success it replaces ``path``.

    Used for run folders: either the whole folder appears or nothing changes. With ``force``
    an existing folder is replaced only after the new one is complete.
    """
    p = Path(path)
    if p.exists() and not force and (not p.is_dir() or any(p.iterdir())):
        raise OutputExistsError(f"{p}: output folder exists and is not empty; use --force to replace it")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent))
    except OSError as exc:
        raise _cannot_write(p, exc) from None
    _normal_mode(tmp, directory=True)
    try:
        yield tmp
        if p.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".old", dir=p.parent))
            os.replace(p, old / p.name)
            os.replace(tmp, p)
            import shutil
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, p)
    except BaseException:
        import shutil
        shutil.rmtree(tmp, ignore_errors=True)
        raise
