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


# --- folders that cannot be renamed or written -----------------------------------------------
from mounts import read_only, unswappable  # noqa: E402,F401 (fixtures)


def _names(d):
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*"))


def test_a_folder_that_cannot_be_renamed_gets_its_files_replaced_inside(unswappable):
    """A mount point (a container volume), a folder whose parent may not change: the folder
    stays where it is (still the same folder) and its files are replaced one by one; tcpest's
    old files the new output lacks go, the user's files stay, nothing is left beside it."""
    d = unswappable.path
    ino = d.stat().st_ino
    with atomic_dir(d) as tmp:
        (tmp / "estimates.csv").write_text("1")
        (tmp / "estimates.mcap").write_text("1")
        (tmp / "figures").mkdir()
        (tmp / "figures" / "a.png").write_text("1")
    assert _names(d) == [MANIFEST, "estimates.csv", "estimates.mcap", "figures", "figures/a.png"]
    (d / "mynotes.txt").write_text("mine")
    (d / "figures" / "sketch.png").write_text("mine too")
    with atomic_dir(d, force=True) as tmp:
        (tmp / "estimates.csv").write_text("2")
        (tmp / "run.json").write_text("{}")
    assert d.stat().st_ino == ino, unswappable.mechanism
    assert _names(d) == [MANIFEST, "estimates.csv", "figures", "figures/sketch.png",
                         "mynotes.txt", "run.json"]
    assert (d / "estimates.csv").read_text() == "2" and (d / "mynotes.txt").read_text() == "mine"
    assert foreign_files(d) == ["figures/sketch.png", "mynotes.txt"]
    assert sorted(p.name for p in d.parent.iterdir()) == ["vol"]  # no temporary folder left
    # a user's file with an output's name stops it before anything changes
    (d / "report.html").write_text("the user's page")
    with pytest.raises(OutputError, match=r"report\.html: not written by tcpest"):
        with atomic_dir(d, force=True) as tmp:
            (tmp / "report.html").write_text("tcpest's page")
    assert (d / "report.html").read_text() == "the user's page"
    assert (d / "estimates.csv").read_text() == "2"
    # a failed write leaves the folder as it was
    with pytest.raises(RuntimeError):
        with atomic_dir(d, force=True) as tmp:
            (tmp / "estimates.csv").write_text("3")
            raise RuntimeError
    assert (d / "estimates.csv").read_text() == "2" and not list(d.glob(".*.tmp"))


def test_a_failed_swap_keeps_the_users_files(tmp_path, monkeypatch):
    """A rename error that is not about the folder's place (here EIO) is an OutputError; the
    old folder is back with every file, the user's too."""
    import errno

    from mounts import _simulate_busy
    d = tmp_path / "run"
    with atomic_dir(d) as tmp:
        (tmp / "estimates.csv").write_text("old")
    (d / "mynotes.txt").write_text("mine")
    _simulate_busy(monkeypatch, d, errno.EIO)
    with pytest.raises(OutputError, match="cannot write the output"):
        with atomic_dir(d, force=True) as tmp:
            (tmp / "estimates.csv").write_text("new")
    assert (d / "mynotes.txt").read_text() == "mine" and (d / "estimates.csv").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("kind, where", [("file", "x.csv"), ("file", "sub/deeper/x.csv"),
                                         ("dir", "run"), ("dir", ""), ("into", ""),
                                         ("into", "new")])
def test_a_read_only_folder_is_refused_before_any_work(read_only, kind, where):
    d = read_only.seal()
    out = d / where if where else d
    with pytest.raises(OutputError) as exc:
        check_output(out, kind=kind, flag="--out")
    msg = str(exc.value)
    assert msg.startswith(f"{d}: folder is not writable (") and "; choose an output in a " \
        "writable folder, or make" in msg and "\n" not in msg, (read_only.mechanism, msg)
    assert (f"so --out {out} cannot be written" in msg) == (out != d)
    assert not list(d.iterdir())


def test_replacing_inside_never_touches_anything_outside_the_folder(tmp_path, monkeypatch):
    """A hand-edited manifest naming ../x or a file behind a link, a link where the new output
    has a folder: nothing outside the folder is removed or written."""
    from mounts import _simulate_busy
    d = tmp_path / "vol"
    with atomic_dir(d) as tmp:
        (tmp / "estimates.csv").write_text("1")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "keep.png").write_text("theirs")
    (tmp_path / "precious.txt").write_text("theirs")
    (d / "linked").symlink_to(outside, target_is_directory=True)
    with open(d / MANIFEST, "a") as fh:
        fh.write("../precious.txt\nlinked/keep.png\n")
    _simulate_busy(monkeypatch, d)
    with atomic_dir(d, force=True) as tmp:
        (tmp / "estimates.csv").write_text("2")
    assert (d / "estimates.csv").read_text() == "2"
    assert (tmp_path / "precious.txt").read_text() == "theirs"
    assert (outside / "keep.png").read_text() == "theirs"
    with pytest.raises(OutputError, match="linked: not written by tcpest"):
        with atomic_dir(d, force=True) as tmp:
            (tmp / "linked").mkdir()
            (tmp / "linked" / "new.png").write_text("2")
    assert sorted(p.name for p in outside.iterdir()) == ["keep.png"]
