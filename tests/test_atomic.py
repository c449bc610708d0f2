"""Outputs are never overwritten without force and appear atomically."""
import pytest

from tcpest.errors import OutputError, OutputExistsError
from tcpest.io.atomic import (MANIFEST, atomic_dir, atomic_path, check_output, foreign_files,
                              is_recorded, write_text_atomic)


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
    assert sorted(p.name for p in d.iterdir()) == [MANIFEST, "y"]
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


# --- a file tcpest did not write is never deleted ---------------------------------------------

def test_replacing_a_folder_keeps_the_users_files(tmp_path):
    d = tmp_path / "run"
    with atomic_dir(d) as tmp:
        (tmp / "estimates.csv").write_text("old")
        (tmp / "figures").mkdir()
        (tmp / "figures" / "a.png").write_text("old")
    (d / "mynotes.txt").write_text("mine")
    (d / "figures" / "sketch.png").write_text("mine too")
    (d / "empty").mkdir()
    assert foreign_files(d) == ["figures/sketch.png", "mynotes.txt"]
    with atomic_dir(d, force=True) as tmp:
        (tmp / "estimates.csv").write_text("new")
    assert (d / "estimates.csv").read_text() == "new"
    assert not (d / "figures" / "a.png").exists()  # tcpest's own file: replaced with the folder
    assert (d / "mynotes.txt").read_text() == "mine"
    assert (d / "figures" / "sketch.png").read_text() == "mine too"
    assert (d / "empty").is_dir()
    # the survivors are still the user's: a second replacement keeps them again
    with atomic_dir(d, force=True) as tmp:
        (tmp / "estimates.csv").write_text("newer")
    assert (d / "mynotes.txt").read_text() == "mine"
    assert foreign_files(d) == ["figures/sketch.png", "mynotes.txt"]


def test_a_users_file_with_an_output_name_stops_the_replacement(tmp_path):
    d = tmp_path / "run"
    with atomic_dir(d) as tmp:
        (tmp / "estimates.csv").write_text("old")
    (d / "report.html").write_text("the user's own page")
    with pytest.raises(OutputError, match=r"report\.html: not written by tcpest") as exc:
        check_output(d, force=True, kind="dir", writes=["estimates.csv", "report.html"])
    assert "\n" not in str(exc.value)
    with pytest.raises(OutputError, match="not written by tcpest"):
        with atomic_dir(d, force=True) as tmp:
            (tmp / "report.html").write_text("tcpest's page")
    assert (d / "report.html").read_text() == "the user's own page"
    assert (d / "estimates.csv").read_text() == "old"


def test_force_replaces_only_files_tcpest_wrote(tmp_path):
    theirs = tmp_path / "theirs.txt"
    theirs.write_text("precious")
    with pytest.raises(OutputError, match="not written by tcpest"):
        write_text_atomic(theirs, "x", force=True)
    assert theirs.read_text() == "precious"
    mine = tmp_path / "mine.txt"
    write_text_atomic(mine, "1")
    assert is_recorded(mine) and not is_recorded(theirs)
    write_text_atomic(mine, "2", force=True)
    assert mine.read_text() == "2"
    # the caller may recognise its own format (e.g. a regress baseline made elsewhere)
    write_text_atomic(theirs, "3", force=True, ours=lambda p: p.read_text() == "precious")
    assert theirs.read_text() == "3"


def test_a_folder_written_by_an_older_version_keeps_what_the_new_one_does_not_write(tmp_path):
    d = tmp_path / "old"
    d.mkdir()
    (d / "run.json").write_text("{}")
    (d / "notes.txt").write_text("mine")
    with atomic_dir(d, force=True) as tmp:
        (tmp / "run.json").write_text('{"new": 1}')
    assert (d / "notes.txt").read_text() == "mine" and (d / "run.json").read_text() == '{"new": 1}'
