"""Outputs: the overwrite rule, OS errors as one line, stale temporaries of dead runs."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from polarinterp.cli import main
from polarinterp.errors import OutputError, PolarInterpWarning, ResourceError
from polarinterp.io.atomic import atomic_output_dir, atomic_write_path
from polarinterp.io.files import os_error
from polarinterp.io.stale import STALE_AGE, _host, _start_time, clean_stale, owner_prefix


def _err(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln]


def test_design_refuses_existing_output_without_overwrite(tmp_path: Path, capsys) -> None:
    out = tmp_path / "f.npz"
    out.write_bytes(b"precious")
    argv = ["design", "icosphere:1", "--N", "4", "--smoothest", "-o", str(out), "--quiet"]
    assert main(argv) == 2
    assert _err(capsys) == [f"polarinterp: error: {out}: file exists (use --overwrite to "
                            "replace it)"]
    assert out.read_bytes() == b"precious"
    assert main([*argv, "--overwrite"]) == 0
    assert out.read_bytes() != b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.npz"]


@pytest.mark.parametrize("where", ["/proc/polarinterp-x", "/sys/polarinterp-x"])
@pytest.mark.parametrize("cmd", ["design", "run"])
def test_impossible_output_location_is_one_line(capsys, where: str, cmd: str) -> None:
    if not Path(where).parent.is_dir():
        pytest.skip(f"{Path(where).parent} is absent")
    if cmd == "design":
        argv = ["design", "icosphere:1", "--N", "4", "--smoothest", "-o", where + ".npz"]
    else:
        argv = ["run", "--example", "-o", where, "-q"]
    assert main(argv) == 2
    lines = _err(capsys)
    assert len(lines) == 1 and lines[0].startswith(f"polarinterp: error: {where}")
    assert "cannot write" in lines[0]


def test_oserrors_map_to_typed_errors(tmp_path: Path) -> None:
    dest = tmp_path / "o.npz"
    full = os_error(OSError(errno.ENOSPC, "No space left on device"), dest)
    assert isinstance(full, ResourceError)
    assert str(full) == f"{dest}: cannot write: No space left on device"
    big = os_error(OSError(errno.EFBIG, "File too large"), dest)
    assert isinstance(big, ResourceError)
    denied = os_error(PermissionError(errno.EACCES, "Permission denied", "/elsewhere"), dest)
    assert isinstance(denied, OutputError) and str(denied) == "/elsewhere: Permission denied"


def test_file_size_limit_is_one_line_and_leaves_nothing(tmp_path: Path) -> None:
    """EFBIG (RLIMIT_FSIZE): ResourceError, no partial file, the process survives."""
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))\n"
        "from polarinterp.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    out = tmp_path / "out"
    p = subprocess.run(
        [sys.executable, "-c", code, "run", "--example", "-o", str(out), "-q"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    lines = [ln for ln in p.stderr.splitlines() if ln]
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and "File too large" in lines[0], p.stderr
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_temporaries_of_dead_runs_are_removed(tmp_path: Path) -> None:
    host = _host()
    dead = tmp_path / f".out.pi{_dead_pid()}-1-{host}-abc123.tmp"
    dead.mkdir()
    (dead / "field.npz").write_bytes(b"x" * 100)
    me = os.getpid()
    reused = tmp_path / f".out.pi{me}-{(_start_time(me) or 0) + 7}-{host}-def456.tmp"
    reused.mkdir()  # our pid, another start time: a dead run whose pid was reused
    alive = tmp_path / f"{owner_prefix('out')}ghi789.tmp"
    alive.mkdir()  # ours, alive: kept
    foreign = tmp_path / ".out.pi1-1-00000000-jkl012.tmp"
    foreign.mkdir()  # another host, young: kept
    legacy = tmp_path / ".out.abcd1234.tmp"
    legacy.mkdir()
    old = time.time() - STALE_AGE - 60
    os.utime(legacy, (old, old))  # old naming scheme, older than a day: removed
    other = tmp_path / ".notes.abcd1234.tmp"
    other.mkdir()
    os.utime(other, (old, old))  # old scheme but another name: never touched
    with pytest.warns(PolarInterpWarning, match=r"cleaned up after interrupted runs"):
        done = clean_stale(tmp_path, "out", force=True)
    assert sorted(done) == sorted(f"removed {p.name}" for p in (dead, reused, legacy))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.name for p in (alive, foreign, other)
    )


def test_backup_of_a_run_killed_mid_swap_is_restored(tmp_path: Path) -> None:
    backup = tmp_path / f".out.pi{_dead_pid()}-1-{_host()}-abc123.old"
    backup.mkdir()
    (backup / "report.json").write_text("{}")
    with pytest.warns(PolarInterpWarning, match=r"restored out from"):
        clean_stale(tmp_path, "out", force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert (tmp_path / "out" / "report.json").read_text() == "{}"


def test_atomic_writers_clean_the_parent_first(tmp_path: Path) -> None:
    stale_dir = tmp_path / f".run.pi{_dead_pid()}-1-{_host()}-abc123.tmp"
    stale_dir.mkdir()
    stale_file = tmp_path / f".f.pi{_dead_pid()}-1-{_host()}-abc123.tmp.npz"
    stale_file.write_bytes(b"x")
    # owner-tagged entries of any name go in the first scan of the directory
    with pytest.warns(PolarInterpWarning, match=r"removed .*\.f\.pi.*; removed|removed .*"
                      r"\.run\.pi.*; removed"), atomic_output_dir(tmp_path / "run") as tmp:
        (tmp / "a").write_text("x")
    with atomic_write_path(tmp_path / "f.npz") as tmp:
        tmp.write_bytes(b"y")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.npz", "run"]


def test_a_name_too_long_for_its_temporary_sibling_says_how_long_it_may_be(tmp_path, capsys):
    """A legal 250-byte name failed with the OS's 'File name too long' (of the hidden
    temporary name, ~40 bytes longer): now the message gives the longest that works."""
    import re

    from polarinterp.cli import main

    long = tmp_path / ("b" * 250)
    assert main(["run", "--example", "-o", str(long), "-q"]) == 2
    err = capsys.readouterr().err
    m = re.search(r"use a name of at most (\d+) bytes", err)
    assert m is not None and err.count("\n") == 1, err
    assert not long.exists() and list(tmp_path.iterdir()) == []
    fits = tmp_path / ("b" * int(m.group(1)))
    assert main(["run", "--example", "-o", str(fits), "-q"]) == 0
    assert (fits / "field.npz").is_file()
    assert main(["run", "--example", "-o", str(fits), "-q", "--overwrite"]) == 0  # its .old


def test_a_parent_that_is_a_file_or_a_link_loop_is_said_as_such(tmp_path, capsys):
    """Both were reported as 'directory … does not exist'."""
    from polarinterp.cli import main

    (tmp_path / "afile").write_text("x")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    for out, said in ((tmp_path / "afile" / "sub", f"{tmp_path / 'afile'} is a file, not a "
                       "directory"), (tmp_path / "afile" / "a" / "b", "is a file, not a"),
                      (tmp_path / "loop" / "x", "is a symbolic link loop"),
                      (tmp_path / "none" / "x", "does not exist")):  # fmt: skip
        assert main(["run", "--example", "-o", str(out), "-q"]) == 2
        err = capsys.readouterr().err
        assert said in err and err.count("\n") == 1, err
