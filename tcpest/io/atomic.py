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

Writability: :func:`check_output` also creates (and removes) a temporary file where the output
will go, so a read-only folder or file system is refused before any work. An existing output
folder that cannot be swapped as a whole (a mount point such as a container volume, a folder
whose parent is read-only: the rename fails with one of :data:`NO_SWAP`) keeps its place and
gets its files replaced one by one, each atomically (:func:`_replace_inside`).
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path

from tcpest.errors import OutputError, OutputExistsError, UsageError


#: the manifest of the files tcpest wrote into a folder (one relative POSIX path per line)
MANIFEST = ".tcpest-files"
_MANIFEST_HEAD = "# files written by tcpest into this folder; --force replaces only these\n"
#: errors of renaming an existing output folder (or of creating its temporary folder beside it)
#: that mean the folder cannot be swapped as a whole: a mount point (EBUSY), another file system
#: (EXDEV), a parent folder that may not change (EPERM, EACCES, EROFS)
NO_SWAP = frozenset({errno.EBUSY, errno.EXDEV, errno.EPERM, errno.EACCES, errno.EROFS})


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


def _walk(root: Path, pattern: str, skip: Path | None):
    """``root.rglob(pattern)`` without the subtree ``skip`` (a temporary folder inside root)."""
    for f in root.rglob(pattern):
        if skip is None or not (f == skip or skip in f.parents):
            yield f


def _manifests(root: Path, skip: Path | None = None) -> list[Path]:
    return list(_walk(root, MANIFEST, skip))


def recorded_files(root, skip: Path | None = None) -> set[str]:
    """Relative paths (POSIX) under folder ``root`` that a manifest in it or below lists (used
    when ``root`` itself is replaced: the walk stays inside that output folder); ``skip``: a
    subtree left out."""
    root = Path(root)
    out: set[str] = set()
    if not root.is_dir():
        return out
    for man in _manifests(root, skip):
        base = man.parent.relative_to(root)
        out.update((base / line).as_posix() for line in _manifest_lines(man))
    return out


def _files_under(root: Path, skip: Path | None = None) -> list[str]:
    return sorted(f.relative_to(root).as_posix() for f in _walk(root, "*", skip)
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


def foreign_files(folder, new_names=None, skip: Path | None = None) -> list[str]:
    """Files of an existing output ``folder`` that tcpest did not write (no manifest lists them).

    A folder without any manifest (written by an older tcpest) counts every file as foreign
    except those the new output writes again (``new_names``: relative paths; those are taken
    to be tcpest's own names). ``skip``: a subtree left out (the temporary folder inside it).
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    files = _files_under(folder, skip)
    if _manifests(folder, skip):
        rec = recorded_files(folder, skip)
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
        check_writable(p, force, ours=ours)
        check_folder_writable(p, kind, flag)
        return p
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
    check_folder_writable(p, kind, flag)
    return p


def _existing(p: Path) -> Path:
    """``p`` or its nearest existing ancestor."""
    for a in (p, *p.parents):
        if a.exists():
            return a
    return Path(os.path.abspath("."))


def check_folder_writable(path, kind: str = "file", flag: str = "output") -> Path:
    """OutputError unless tcpest can create files where output ``path`` goes (tried: a
    temporary file, removed at once), so that a read-only folder or file system stops a command
    before its work. The folder tried: for ``kind`` "into" and "dir" the existing folder
    ``path`` itself (a folder replaced as a whole is built beside it or, where that is not
    possible, inside it), else the folder ``path`` goes into (or its nearest existing ancestor,
    where the missing ones will be made). Returns the folder tried."""
    p = Path(os.path.abspath(path))
    folder = p if kind != "file" and p.is_dir() else _existing(p.parent)
    try:
        fd, probe = tempfile.mkstemp(prefix=".tcpest-probe.", suffix=".tmp", dir=folder)
    except OSError as exc:
        so = "" if folder == p else f", so {flag} {path} cannot be written"
        raise OutputError(f"{folder}: folder is not writable ({exc.strerror or exc}){so}; choose "
                          f"an output in a writable folder, or make {folder} writable") from None
    os.close(fd)
    os.unlink(probe)
    return folder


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
    """Yield a temporary directory; on success its files replace the folder ``path``.

    Used for run folders: either the whole folder appears or nothing changes. With ``force``
    an existing folder is replaced only after the new one is complete; a file, the current
    folder or one of its parents is never replaced. The new folder gets a manifest of what it
    holds; every file of the old folder that tcpest did not write (:func:`foreign_files`) is
    kept, and when the new folder holds a file of the same name nothing is replaced
    (OutputError naming the file). The temporary folder is built beside ``path`` and swapped in
    by renames; an existing folder that cannot be swapped (a mount point, a read-only parent:
    :data:`NO_SWAP`) gets it inside and its files replaced one by one (:func:`_replace_inside`).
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
    tmp = _temp_dir(p)
    try:
        yield tmp
        written = _files_under(tmp)
        record(tmp, [w for w in written if w not in recorded_files(tmp)])
        if p in tmp.parents:
            _replace_inside(p, tmp, written)
        elif p.exists():
            _swap(p, tmp, written)
        else:
            os.replace(tmp, p)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # gone after a swap; emptied or a failed try


def _temp_dir(p: Path) -> Path:
    """The temporary folder of :func:`atomic_dir`: beside ``p``, or inside the existing folder
    ``p`` when it is a mount point or nothing can be created beside it."""
    inside = p.is_dir() and os.path.ismount(p)
    try:
        if not inside:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent))
    except OSError as exc:
        if not (p.is_dir() and exc.errno in NO_SWAP):
            raise _cannot_write(p, exc) from None
        inside = True
    if inside:
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".tmp", dir=p))
        except OSError as exc:
            raise _cannot_write(p, exc) from None
    _normal_mode(tmp, directory=True)
    return tmp


def _swap(p: Path, new: Path, written: list[str]) -> None:
    """Replace folder ``p`` by folder ``new`` (beside it) with two renames, the files of ``p``
    that tcpest did not write moved into ``new`` first; where ``p`` cannot be renamed
    (:data:`NO_SWAP`), its files are replaced one by one instead."""
    foreign = foreign_files(p, written)
    clash = [f for f in foreign if (new / f).exists() or (new / f).is_symlink()]
    if clash:
        raise _refuse_clash(p, clash)
    try:
        old = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".old", dir=p.parent))
        try:
            os.replace(p, old / p.name)
        except OSError:
            old.rmdir()
            raise
    except OSError as exc:
        if exc.errno not in NO_SWAP:
            raise _cannot_write(p, exc) from None
        _replace_inside(p, new, written)
        return
    try:
        _move_files(old / p.name, new, foreign)
        _keep_empty_dirs(old / p.name, new)
        os.replace(new, p)
    except BaseException:
        with contextlib.suppress(OSError):
            _move_files(new, old / p.name, [f for f in foreign if (new / f).exists()])
        os.replace(old / p.name, p)  # put the original back, the user's files in it
        old.rmdir()
        raise
    shutil.rmtree(old, ignore_errors=True)


def _move_files(src: Path, dst: Path, names: list[str]) -> None:
    for f in names:
        dest = dst / f
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(src / f, dest)


def _keep_empty_dirs(old: Path, new: Path) -> None:
    """Empty folders of the user's in ``old`` made again in ``new``."""
    for d in sorted((x for x in old.rglob("*") if x.is_dir()), reverse=True):
        rel = d.relative_to(old)
        if not any(d.iterdir()) and not (new / rel).exists():
            (new / rel).mkdir(parents=True, exist_ok=True)


def _put(src: Path, dest: Path) -> None:
    """Move file ``src`` onto ``dest`` atomically: a rename, or across file systems a copy to a
    temporary file beside ``dest`` renamed over it."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.replace(src, dest)
        return
    except OSError as exc:
        if exc.errno != errno.EXDEV:
            raise
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        with os.fdopen(fd, "wb") as out, open(src, "rb") as inp:
            shutil.copyfileobj(inp, out)
        _normal_mode(Path(tmp), directory=False)
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _replace_inside(p: Path, new: Path, written: list[str]) -> None:
    """Replace the contents of folder ``p``, which cannot be swapped as a whole, by the files of
    ``new`` (``written``: their relative paths), one file at a time and each atomically; the
    files of ``p`` tcpest wrote that the new output lacks are removed, every other file stays.

    The new names are entered into ``p``'s manifest before they arrive (an interruption leaves
    tcpest's files recorded as tcpest's); the manifest is rewritten at the end.
    """
    skip = new if p in new.parents else None
    clash = [f for f in foreign_files(p, written, skip)
             if (new / f).exists() or (new / f).is_symlink()]
    if clash:
        raise _refuse_clash(p, clash)
    stale = recorded_files(p, skip) - set(written)
    record(p, written)
    for w in written:
        _put(new / w, p / w)
    real = _real(p)
    for f in sorted(stale):
        target = p / f
        if ".." in Path(f).parts or not _within(_real(target.parent), real):
            continue  # never outside the folder (a hand-edited manifest, a link)
        if target.is_file() or target.is_symlink():
            target.unlink()
            _prune_empty(target.parent, p)
    for man in _manifests(p, skip):
        if man != p / MANIFEST:
            man.unlink()
    _write_manifest(p, written)


def _prune_empty(d: Path, top: Path) -> None:
    """Remove ``d`` and its parents below ``top`` while they are empty."""
    while d != top and top in d.parents:
        try:
            d.rmdir()
        except OSError:
            return
        d = d.parent


def _write_manifest(folder: Path, names) -> None:
    """The manifest of ``folder`` listing exactly ``names``, written atomically."""
    fd, tmp = tempfile.mkstemp(prefix=f".{MANIFEST}.", suffix=".tmp", dir=folder)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(_MANIFEST_HEAD + "".join(Path(n).as_posix() + "\n" for n in names))
    _normal_mode(Path(tmp), directory=False)
    os.replace(tmp, folder / MANIFEST)
