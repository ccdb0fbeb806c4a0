"""Owner-tagged names for temporary outputs, and the removal of those of dead runs.

Every temporary file or directory :mod:`polarinterp.io.atomic` creates is hidden next to
its destination and named ``.<NAME>.pi<PID>-<START>-<HOST>-<RANDOM>.tmp[<ext>]`` (``.old``
for the backup of an output being replaced), where ``PID`` is the owning process,
``START`` its start time (clock ticks since boot, from ``/proc/<pid>/stat``; 0 where
there is no ``/proc``) and ``HOST`` the first 8 hex digits of the SHA-1 of the host name.

A process killed by SIGKILL, the OOM killer or a native abort cannot clean up; its
temporary outputs (up to hundreds of MB) would stay forever. :func:`clean_stale` is run
by the next atomic write into the same directory and removes an entry when it is
**certainly** dead:

- same host, and the process ``PID`` no longer exists, or exists with another start time
  (the pid was reused);
- another host (a shared file system), or an entry of the old naming scheme
  (``.<NAME>.<RANDOM>.tmp`` without an owner, and only for the ``NAME`` being written,
  so unrelated hidden files are never touched), only when it is older than
  :data:`STALE_AGE` (24 h) — no run's temporary output sits untouched that long;
- a dead run's ``.old`` backup is **restored** to its destination when that is missing
  (the run died between moving the old output aside and moving the new one in), else
  removed.

It warns once per cleaned directory with a :class:`~polarinterp.errors.PolarInterpWarning`
(printed by the CLI as one ``polarinterp: warning:`` line).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import socket
import time
import warnings
from pathlib import Path

from polarinterp.errors import PolarInterpWarning

__all__ = ["STALE_AGE", "clean_stale", "owner_prefix"]

STALE_AGE: float = 24 * 3600.0
"""Seconds after which an entry that cannot be attributed to a local process is stale."""

_OWNED = re.compile(
    r"^\.(?P<base>.+)\.pi(?P<pid>\d+)-(?P<start>\d+)-(?P<host>[0-9a-f]{8})-[A-Za-z0-9_]+"
    r"\.(?P<kind>tmp|old)(?P<ext>\..*)?$"
)
_LEGACY = re.compile(r"^\.(?P<base>.+)\.[A-Za-z0-9_]{8}\.(?P<kind>tmp|old)(?P<ext>\..*)?$")

_scanned: set[tuple[str, str]] = set()


def _host() -> str:
    return hashlib.sha1(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]


def _start_time(pid: int) -> int | None:
    """Start time of ``pid`` in clock ticks since boot; ``None`` if no such process.

    Returns 0 when ``/proc`` is unavailable but the process exists.
    """
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        if Path("/proc/self/stat").exists():
            return None
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return None
        except PermissionError:
            return 0
        return 0
    except OSError:
        return 0
    try:
        return int(data[data.rindex(b")") + 2 :].split()[19])
    except (ValueError, IndexError):
        return 0


def owner_prefix(base: str) -> str:
    """``.<base>.pi<pid>-<start>-<host>-``: the prefix of this process's temporary names."""
    pid = os.getpid()
    return f".{base}.pi{pid}-{_start_time(pid) or 0}-{_host()}-"


def _dead(m: re.Match[str], mtime: float, now: float) -> bool:
    if m.re is _LEGACY or m.group("host") != _host():
        return now - mtime > STALE_AGE
    pid, start = int(m.group("pid")), int(m.group("start"))
    now_start = _start_time(pid)
    if now_start is None:
        return True
    return start != 0 and now_start != 0 and now_start != start


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def clean_stale(
    parent: str | os.PathLike[str], base: str, *, force: bool = False
) -> list[str]:
    """Remove (or restore) the temporary outputs of dead runs in ``parent``.

    Parameters
    ----------
    parent : path
        A directory about to receive an atomic write.
    base : str
        The destination's base name (old-style names are only matched for it).
    force : bool
        Scan even if this process already scanned ``parent`` for ``base``.

    Returns
    -------
    list of str
        What was done, one phrase per entry (``"removed .out.pi12-…tmp"``).
    """
    key = os.path.abspath(parent)
    if (key, base) in _scanned and not force:
        return []
    _scanned.add((key, base))
    done: list[str] = []
    now = time.time()
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return []
    for entry in entries:
        name = entry.name
        if not name.startswith("."):
            continue
        m = _OWNED.match(name)
        if m is None:
            m = _LEGACY.match(name)
            if m is None or m.group("base") != base:
                continue
        try:
            mtime = entry.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        if not _dead(m, mtime, now):
            continue
        path = Path(entry.path)
        dest = path.parent / (m.group("base") + (m.group("ext") or ""))
        if m.group("kind") == "old" and entry.is_dir() and not dest.exists():
            try:
                os.replace(path, dest)
                done.append(f"restored {dest.name} from {name}")
                continue
            except OSError:
                pass
        _remove(path)
        if not path.exists():
            done.append(f"removed {name}")
    if done:
        warnings.warn(
            f"{key}: cleaned up after interrupted runs: " + "; ".join(done),
            PolarInterpWarning,
            stacklevel=3,
        )
    return done
