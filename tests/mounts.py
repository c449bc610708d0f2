"""Output folders tcpest cannot rename or cannot write, for the output-safety tests.

Real ones where the machine allows them: a tmpfs mounted at the folder (a mount point cannot be
renamed, EBUSY, like a container volume; mounted read-only nothing can be written, EROFS), or a
parent folder made immutable with ``chattr +i`` (the folder stays writable but cannot be
renamed, EPERM; root is not exempt from either, unlike mode bits). Where mounting or chattr is
not permitted the same errors are simulated by patching ``os.replace`` / ``tempfile`` (the
``simulated`` cases always run). Each fixture value says which mechanism it uses.
"""
from __future__ import annotations

import errno
import functools
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest


def _run(*cmd) -> bool:
    return subprocess.run(cmd, capture_output=True).returncode == 0


@functools.cache
def mount_allowed() -> bool:
    """Whether this process may mount a tmpfs (root with CAP_SYS_ADMIN)."""
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    with tempfile.TemporaryDirectory() as d:
        if not _run("mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", d):
            return False
        _run("umount", d)
    return True


@functools.cache
def chattr_allowed() -> bool:
    """Whether ``chattr +i`` works here (root, a file system with the immutable flag)."""
    if os.geteuid() != 0 or not shutil.which("chattr"):
        return False
    with tempfile.TemporaryDirectory() as d:  # where pytest's tmp_path lies
        ok = _run("chattr", "+i", d)
        _run("chattr", "-i", d)
    return ok


def _unavailable(what: str):
    """Skip outside CI; under CI the caller falls back to the simulated mechanism."""
    if not os.environ.get("CI"):
        pytest.skip(f"{what} is not permitted on this machine (the simulated case covers it)")


@dataclass
class Folder:
    """An output folder and how it was made what it is."""

    path: Path
    mechanism: str
    _seal: list = field(default_factory=list)

    def seal(self) -> Path:
        """Make the folder read-only now (its contents prepared before)."""
        for f in self._seal:
            f()
        self._seal.clear()
        return self.path


def _simulate_busy(monkeypatch, folder: Path, code: int = errno.EBUSY) -> None:
    real = os.replace

    def replace(src, dst, *a, **kw):
        if os.path.abspath(src) == str(folder):
            raise OSError(code, os.strerror(code), str(src))
        return real(src, dst, *a, **kw)

    monkeypatch.setattr(os, "replace", replace)


def _simulate_read_only(monkeypatch, folder: Path) -> None:
    for name in ("mkstemp", "mkdtemp"):
        real = getattr(tempfile, name)

        def fake(*a, _real=real, **kw):
            d = Path(os.path.abspath(kw.get("dir") or "."))
            if d == folder or folder in d.parents:
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(d))
            return _real(*a, **kw)

        monkeypatch.setattr(tempfile, name, fake)


@pytest.fixture(params=["mount point", "immutable parent", "simulated"])
def unswappable(request, tmp_path, monkeypatch):
    """An existing, writable, empty folder that cannot be renamed."""
    how = request.param
    parent = tmp_path / "parent"
    parent.mkdir()
    path = parent / "vol"
    path.mkdir()
    if how == "mount point" and not mount_allowed():
        _unavailable("mounting a tmpfs")
        how = "simulated"
    if how == "immutable parent" and not chattr_allowed():
        _unavailable("chattr +i")
        how = "simulated"
    if how == "mount point":
        assert _run("mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(path))
        request.addfinalizer(lambda: _run("umount", "-l", str(path)))
    elif how == "immutable parent":
        assert _run("chattr", "+i", str(parent))
        request.addfinalizer(lambda: _run("chattr", "-i", str(parent)))
    else:
        _simulate_busy(monkeypatch, path)
    return Folder(path, how)


@pytest.fixture(params=["read-only mount", "simulated"])
def read_only(request, tmp_path, monkeypatch):
    """A folder that becomes read-only (for root too) when ``seal()`` is called."""
    how = request.param
    path = tmp_path / "ro"
    path.mkdir()
    if how == "read-only mount" and not mount_allowed():
        _unavailable("mounting a tmpfs")
        how = "simulated"
    if how == "read-only mount":
        assert _run("mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(path))
        request.addfinalizer(lambda: _run("umount", "-l", str(path)))
        seal = [lambda: _run("mount", "-o", "remount,ro", str(path)) or pytest.fail("remount")]
    else:
        seal = [lambda: _simulate_read_only(monkeypatch, path)]
    return Folder(path, how, seal)
