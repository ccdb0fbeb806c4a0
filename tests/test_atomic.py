"""Atomic output: never a partial file or directory."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_output_dir, atomic_write_path


class BoomError(Exception):
    pass


def test_write_path_success_replaces(tmp_path: Path) -> None:
    dest = tmp_path / "out.obj"
    dest.write_text("old")
    with atomic_write_path(dest) as tmp:
        assert tmp.parent == tmp_path
        assert tmp.suffix == ".obj"  # extension-sniffing writers see the right format
        assert tmp != dest
        tmp.write_text("new")
        assert dest.read_text() == "old"  # not visible before the block ends
    assert dest.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.obj"]


def test_write_path_permissions_follow_umask(tmp_path: Path) -> None:
    dest = tmp_path / "perm.txt"
    old = os.umask(0o022)
    try:
        with atomic_write_path(dest) as tmp:
            tmp.write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(dest.stat().st_mode) == 0o644


def test_write_path_exception_keeps_old_and_cleans_up(tmp_path: Path) -> None:
    dest = tmp_path / "out.txt"
    dest.write_text("old")
    with pytest.raises(BoomError), atomic_write_path(dest) as tmp:
        tmp.write_text("partial")
        raise BoomError
    assert dest.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_write_path_exception_creates_nothing(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt), atomic_write_path(tmp_path / "new.txt") as tmp:
        tmp.write_text("partial")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_write_path_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"directory .*missing does not exist"):
        with atomic_write_path(tmp_path / "missing" / "f.txt"):
            pass
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match=r"this path is a directory"):
        with atomic_write_path(tmp_path / "d"):
            pass


def test_write_path_writer_removed_its_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"did not produce the file"):
        with atomic_write_path(tmp_path / "f.txt") as tmp:
            tmp.unlink()
    assert list(tmp_path.iterdir()) == []


def test_output_dir_creates(tmp_path: Path) -> None:
    dest = tmp_path / "run"
    with atomic_output_dir(dest) as tmp:
        assert tmp.is_dir() and tmp.parent == tmp_path and not dest.exists()
        (tmp / "frame0.rawfield").write_text("1 0\n")
    assert (dest / "frame0.rawfield").read_text() == "1 0\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_output_dir_exception_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(BoomError), atomic_output_dir(tmp_path / "run") as tmp:
        (tmp / "a").write_text("x")
        raise BoomError
    assert list(tmp_path.iterdir()) == []


def test_output_dir_refuses_non_empty_before_work(tmp_path: Path) -> None:
    dest = tmp_path / "run"
    dest.mkdir()
    (dest / "keep").write_text("precious")
    ran = False
    with pytest.raises(InputError, match=r"run: output directory exists and is not empty"):
        with atomic_output_dir(dest):
            ran = True
    assert not ran
    assert (dest / "keep").read_text() == "precious"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_output_dir_empty_existing_is_fine(tmp_path: Path) -> None:
    dest = tmp_path / "run"
    dest.mkdir()
    with atomic_output_dir(dest) as tmp:
        (tmp / "a").write_text("x")
    assert [p.name for p in dest.iterdir()] == ["a"]


def test_output_dir_overwrite_replaces_only_after_success(tmp_path: Path) -> None:
    dest = tmp_path / "run"
    dest.mkdir()
    (dest / "old").write_text("old")
    with pytest.raises(BoomError), atomic_output_dir(dest, overwrite=True) as tmp:
        (tmp / "new").write_text("new")
        raise BoomError
    assert [p.name for p in dest.iterdir()] == ["old"]  # untouched on failure
    with atomic_output_dir(dest, overwrite=True) as tmp:
        (tmp / "new").write_text("new")
        assert (dest / "old").exists()  # still there while working
    assert [p.name for p in dest.iterdir()] == ["new"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no backup left behind


def test_output_dir_path_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "run"
    f.write_text("x")
    with pytest.raises(InputError, match=r"exists and is not a directory"):
        with atomic_output_dir(f, overwrite=True):
            pass
    assert f.read_text() == "x"
