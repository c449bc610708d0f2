"""Outputs are never overwritten without force and appear atomically."""
import pytest

from tcpest.errors import OutputExistsError
from tcpest.io.atomic import atomic_dir, atomic_path, write_text_atomic


def test_refuses_overwrite_without_force(tmp_path):
    p = tmp_path / "a.txt"
    write_text_atomic(p, "one")
    with pytest.raises(OutputExistsError, match="--force"):
        write_text_atomic(p, "two")
    assert p.read_text() == "one"
    write_text_atomic(p, "two", force=True)
    assert p.read_text() == "two"


def test_failed_write_leaves_nothing(tmp_path):
    p = tmp_path / "b.txt"
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_text("partial")
            raise RuntimeError("boom")
    assert not p.exists()
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir_replaces_only_when_complete(tmp_path):
    d = tmp_path / "run"
    with atomic_dir(d) as tmp:
        (tmp / "x").write_text("1")
    with pytest.raises(OutputExistsError):
        with atomic_dir(d):
            pass
    with pytest.raises(RuntimeError):
        with atomic_dir(d, force=True) as tmp:
            (tmp / "x").write_text("2")
            raise RuntimeError
    assert (d / "x").read_text() == "1"
    with atomic_dir(d, force=True) as tmp:
        (tmp / "y").write_text("3")
    assert sorted(p.name for p in d.iterdir()) == ["y"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_outputs_get_normal_permissions(tmp_path):
    import os
    mask = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "c.txt", "x")
        with atomic_dir(tmp_path / "d"):
            pass
    finally:
        os.umask(mask)
    assert (tmp_path / "c.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755


def test_unwritable_output_is_a_one_line_output_error(tmp_path):
    from tcpest.errors import OutputError
    parent_is_a_file = tmp_path / "f"
    parent_is_a_file.write_text("x")
    with pytest.raises(OutputError, match="cannot write the output"):
        write_text_atomic(parent_is_a_file / "out.txt", "y")
    with pytest.raises(OutputError, match="cannot write the output"):
        with atomic_dir(parent_is_a_file / "run"):
            pass
