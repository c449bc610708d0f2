"""Safe output: never overwrite without ``force``, always write via temp file + rename.

:func:`check_output` is the one check every command runs on its outputs BEFORE any work: an
output may never be (or replace a folder holding) one of the command's inputs, a folder is
never replaced by ``--force`` unless it is one of ours (or empty), and an output file may not
be an existing folder.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from tcpest.errors import OutputError, OutputExistsError, UsageError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _normal_mode(path: Path, directory: bool) -> None:
    """Give a temp file/dir the permissions a plain open()/mkdir() would (mkstemp uses 0600)."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


def _file_ancestor(p: Path) -> Path | None:
    """The nearest existing ancestor of ``p`` when it is not a folder (e.g. ``log.csv/sub``)."""
    for a in Path(p).parents:  # relative parents end with '.', which exists
        if a.exists() or a.is_symlink():
            return None if a.is_dir() else a
    return None


def _not_a_directory(p: Path, parent: Path) -> OutputError:
    return OutputError(f"{p}: cannot write the output: {parent} is a file, not a directory; "
                       "choose an output inside a folder")


def _cannot_write(p: Path, exc: OSError) -> OutputError:
    parent = _file_ancestor(p)
    if parent is not None:
        return _not_a_directory(p, parent)
    return OutputError(f"{p}: cannot write the output ({exc.strerror or exc}); choose a writable "
                       "location")


def _real(path) -> Path:
    """Absolute path with symlinks, ``.`` and ``..`` resolved (also for parts that do not exist)."""
    return Path(os.path.realpath(os.path.abspath(path)))


def _within(inner: Path, outer: Path) -> bool:
    """``inner`` equals ``outer`` or lies inside it (both resolved)."""
    return inner == outer or outer in inner.parents


def refuse_inputs(path, inputs=(), *, folder: bool = False, flag: str = "output") -> Path:
    """UsageError when writing ``path`` could destroy one of ``inputs``.

    Refused: ``path`` is an input (also through symlinks, ``./``, ``..``), lies inside an input
    folder, or, for a ``folder`` output (replaced as a whole), contains an input or is the
    current folder or one of its parents. ``inputs`` may hold None (unused options).
    """
    p = Path(path)
    if str(path) == "":
        raise UsageError(f"{flag}: empty path; give a file or folder name")
    rp = _real(p)
    for inp in inputs:
        if inp is None or str(inp) == "":
            continue
        ri = _real(inp)
        if rp == ri:
            raise UsageError(f"{p}: {flag} is the input {inp}; the input is never modified, "
                             "choose another output")
        if ri in rp.parents and ri.is_dir():
            raise UsageError(f"{p}: {flag} lies inside the input folder {inp}; the input is "
                             "never modified, choose an output outside it")
        if folder and rp in ri.parents:
            raise UsageError(f"{p}: {flag} folder contains the input {inp}; "
                             "choose a new folder outside the inputs")
    if folder and _within(_real(Path.cwd()), rp):
        raise UsageError(f"{p}: {flag} is the current folder or one of its parents and cannot be "
                         "replaced; give a new folder, e.g. out/run1")
    return p


def check_output(path, inputs=(), *, force: bool = False, kind: str = "file",
                 marker: str | None = None, flag: str = "output") -> Path:
    """Check an output before any work is done; returns it as a Path.

    ``kind``: ``"file"`` (one file, replaced with ``force``), ``"dir"`` (a folder replaced as a
    whole: with ``force`` only when it is empty or holds ``marker``, e.g. ``run.json``; never a
    file) or ``"into"`` (a folder files are written into; it must be a folder if it exists).
    Raises UsageError (an input would be destroyed), OutputError (cannot be written there) or
    OutputExistsError (exists, no ``force``).
    """
    p = refuse_inputs(path, inputs, folder=kind == "dir", flag=flag)
    parent = _file_ancestor(p)
    if parent is not None:
        raise _not_a_directory(p, parent)
    if kind == "file":
        if p.is_dir():
            raise OutputError(f"{p}: {flag} is an existing folder, not a file; give a file name "
                              "(a folder is never replaced by a file)")
        return check_writable(p, force)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: {flag} exists and is a file, not a folder; choose another "
                          "folder name (a file is never replaced by a folder)")
    if kind == "dir" and p.is_dir() and any(p.iterdir()):
        if marker is not None and not (p / marker).exists():
            raise OutputError(f"{p}: folder exists and is not a tcpest output folder (no {marker}); "
                              f"choose a new or empty folder (--force replaces only folders "
                              f"written by tcpest)")
        if not force:
            raise OutputExistsError(f"{p}: output folder exists and is not empty; use --force "
                                    "to replace it")
    return p


def check_writable(path: str | Path, force: bool = False) -> Path:
    """Raise OutputExistsError if ``path`` exists and ``force`` is not set."""
    p = Path(path)
    parent = _file_ancestor(p)
    if parent is not None:
        raise _not_a_directory(p, parent)
    if p.exists() and not force:
        raise OutputExistsError(f"{p}: output already exists; use --force to overwrite it")
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path, force: bool = False):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    p = check_writable(path, force)
    if p.is_dir():
        raise OutputError(f"{p}: output is an existing folder, not a file; give a file name")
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
    an existing folder is replaced only after the new one is complete; a file, the current
    folder or one of its parents is never replaced.
    """
    import shutil
    p = Path(path)
    parent = _file_ancestor(p)
    if parent is not None:
        raise _not_a_directory(p, parent)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: output exists and is a file, not a folder; choose another "
                          "folder name (a file is never replaced by a folder)")
    if p.exists() and not force and any(p.iterdir()):
        raise OutputExistsError(f"{p}: output folder exists and is not empty; use --force to replace it")
    if _within(_real(Path.cwd()), _real(p)):
        raise UsageError(f"{p}: output is the current folder or one of its parents and cannot be "
                         "replaced; give a new folder, e.g. out/run1")
    p = Path(os.path.abspath(p)) if p.name in ("", ".", "..") else p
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
            try:
                os.replace(p, old / p.name)
            except BaseException:
                old.rmdir()
                raise
            try:
                os.replace(tmp, p)
            except BaseException:
                os.replace(old / p.name, p)  # put the original back
                old.rmdir()
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, p)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
