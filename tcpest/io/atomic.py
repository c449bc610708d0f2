"""Safe output: never overwrite without ``force``, always write via temp file + rename, and never
delete a file tcpest did not write.

:func:`check_output` is the one check every command runs on its outputs BEFORE any work: an
output may never be (or replace a folder holding) one of the command's inputs, a folder is
never replaced by ``--force`` unless it is one of ours (or empty), and an output file may not
be an existing folder.

Ownership: every folder tcpest writes into holds a manifest ``.tcpest-files`` listing the
files tcpest wrote there (:data:`MANIFEST`). ``--force`` replaces a file only when a manifest
(of its folder or of a folder above it) lists it, or when the caller recognises the content
as its own (``ours``, e.g. a regress baseline); when :func:`atomic_dir` replaces a folder, every
file of the old folder that no manifest lists survives: it is moved into the new folder, or,
when the new folder has a file of the same name, the command refuses before it starts
(:func:`foreign_files`).
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from tcpest.errors import OutputError, OutputExistsError, UsageError


#: the manifest of the files tcpest wrote into a folder (one relative POSIX path per line)
MANIFEST = ".tcpest-files"
_MANIFEST_HEAD = "# files written by tcpest into this folder; --force replaces only these\n"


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


def _manifest_lines(man: Path) -> list[str]:
    """The paths one manifest lists (relative to its folder); [] when it cannot be read."""
    try:
        lines = man.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return []
    return [s for s in (line.strip() for line in lines) if s and not s.startswith("#")]


def recorded_files(root) -> set[str]:
    """Relative paths (POSIX) under folder ``root`` that a manifest in it or below lists (used
    when ``root`` itself is replaced: the walk stays inside that output folder)."""
    root = Path(root)
    out: set[str] = set()
    if not root.is_dir():
        return out
    for man in root.rglob(MANIFEST):
        base = man.parent.relative_to(root)
        out.update((base / line).as_posix() for line in _manifest_lines(man))
    return out


def _files_under(root: Path) -> list[str]:
    return sorted(f.relative_to(root).as_posix() for f in root.rglob("*")
                  if (f.is_file() or f.is_symlink()) and f.name != MANIFEST)


def is_recorded(path) -> bool:
    """True when the manifest of ``path``'s folder, or of a folder above it, lists ``path``.

    Reads only the manifests of the folders on the way up (never walks a tree: an output in
    a large shared folder such as /tmp costs one small read per level).
    """
    p = Path(os.path.abspath(path))
    for folder in p.parents:
        man = folder / MANIFEST
        if man.is_file() and p.relative_to(folder).as_posix() in _manifest_lines(man):
            return True
        if folder == folder.parent:
            break
    return False


def record(folder, names) -> None:
    """Add ``names`` (paths relative to ``folder``) to the folder's manifest (created if absent).

    Appends one line per name (O_APPEND, so concurrent writers do not lose lines); duplicates
    are harmless.
    """
    folder = Path(folder)
    man = folder / MANIFEST
    new = not man.exists()
    with open(man, "a", encoding="utf-8") as fh:
        if new:
            fh.write(_MANIFEST_HEAD)
        for n in names:
            fh.write(Path(n).as_posix() + "\n")


def foreign_files(folder, new_names=None) -> list[str]:
    """Files of an existing output ``folder`` that tcpest did not write (no manifest lists them).

    A folder without any manifest (written by an older tcpest) counts every file as foreign
    except those the new output writes again (``new_names``: relative paths; those are taken
    to be tcpest's own names).
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    files = _files_under(folder)
    if any(folder.rglob(MANIFEST)):
        rec = recorded_files(folder)
        return [f for f in files if f not in rec]
    new = set(new_names or ())
    return [f for f in files if f not in new]


def _refuse_clash(folder: Path, clash: list[str]) -> OutputError:
    shown = ", ".join(str(folder / c) for c in clash[:3]) + (" ..." if len(clash) > 3 else "")
    return OutputError(f"{shown}: not written by tcpest and the new output would replace it; "
                       "move it out of the folder (tcpest never deletes a file it did not write) "
                       "or choose another output folder")


def check_output(path, inputs=(), *, force: bool = False, kind: str = "file",
                 marker: str | None = None, flag: str = "output", ours=None,
                 writes=None) -> Path:
    """Check an output before any work is done; returns it as a Path.

    ``kind``: ``"file"`` (one file, replaced with ``force``), ``"dir"`` (a folder replaced as a
    whole: with ``force`` only when it is empty or holds ``marker``, e.g. ``run.json``; never a
    file) or ``"into"`` (a folder files are written into; it must be a folder if it exists).
    Raises UsageError (an input would be destroyed), OutputError (cannot be written there, or
    ``--force`` would replace a file tcpest did not write) or OutputExistsError (exists, no
    ``force``). ``ours(path) -> bool`` recognises a file of the caller's own format that no
    manifest lists; ``writes``: the relative paths a ``"dir"`` output will contain (a file of
    the existing folder that tcpest did not write and that has one of these names is refused).
    """
    p = refuse_inputs(path, inputs, folder=kind == "dir", flag=flag)
    parent = _file_ancestor(p)
    if parent is not None:
        raise _not_a_directory(p, parent)
    if kind == "file":
        if p.is_dir():
            raise OutputError(f"{p}: {flag} is an existing folder, not a file; give a file name "
                              "(a folder is never replaced by a file)")
        return check_writable(p, force, ours=ours)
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
        if writes is not None:
            clash = sorted(set(foreign_files(p, writes)) & set(writes))
            if clash:
                raise _refuse_clash(p, clash)
    return p


def check_writable(path: str | Path, force: bool = False, ours=None) -> Path:
    """OutputExistsError if ``path`` exists and ``force`` is not set; OutputError if it exists
    and tcpest did not write it (no manifest lists it and ``ours(path)`` does not recognise it)."""
    p = Path(path)
    parent = _file_ancestor(p)
    if parent is not None:
        raise _not_a_directory(p, parent)
    if p.exists() and not force:
        raise OutputExistsError(f"{p}: output already exists; use --force to overwrite it")
    if p.is_file() and not is_recorded(p) and not (ours is not None and ours(p)):
        raise OutputError(f"{p}: exists and was not written by tcpest, so --force does not "
                          "replace it (tcpest never deletes a file it did not write); remove it "
                          "yourself or choose another name")
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path, force: bool = False, ours=None):
    """Yield a temporary path beside ``path``; on success rename it onto ``path`` and record it
    in the folder's manifest.

    On an exception the temporary file is removed and ``path`` is left untouched. An existing
    ``path`` is replaced only with ``force`` and only when tcpest wrote it (see
    :func:`check_writable`).
    """
    p = check_writable(path, force, ours=ours)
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
    if not is_recorded(p):
        record(p.parent, [p.name])


def write_bytes_atomic(path, data: bytes, force: bool = False, ours=None) -> Path:
    with atomic_path(path, force, ours=ours) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path, text: str, force: bool = False, ours=None) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"), force, ours=ours)


@contextlib.contextmanager
def atomic_dir(path: str | Path, force: bool = False):
    """Yield a temporary directory beside ``path``; on success it replaces ``path``.

    Used for run folders: either the whole folder appears or nothing changes. With ``force``
    an existing folder is replaced only after the new one is complete; a file, the current
    folder or one of its parents is never replaced. The new folder gets a manifest of what it
    holds; every file of the old folder that tcpest did not write (:func:`foreign_files`) is
    moved into the new folder before the swap, and when the new folder holds a file of the same
    name nothing is replaced (OutputError naming the file).
    """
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
        written = _files_under(tmp)
        record(tmp, [w for w in written if w not in recorded_files(tmp)])
        if p.exists():
            _carry_foreign(p, tmp, written)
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


def _carry_foreign(old: Path, new: Path, written: list[str]) -> None:
    """Move the files of ``old`` that tcpest did not write into ``new`` (refuse on a clash)."""
    foreign = foreign_files(old, written)
    clash = [f for f in foreign if (new / f).exists() or (new / f).is_symlink()]
    if clash:
        raise _refuse_clash(old, clash)
    for f in foreign:
        dest = new / f
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(old / f, dest)
    for d in sorted((x for x in old.rglob("*") if x.is_dir()), reverse=True):
        rel = d.relative_to(old)
        if not any(d.iterdir()) and not (new / rel).exists():
            (new / rel).mkdir(parents=True, exist_ok=True)  # an empty folder of the user's
