"""Atomic file and directory output.

Every writer in polarinterp goes through one of the two context managers here, so a
crash, a ``KeyboardInterrupt`` or a bad value discovered half-way never leaves a
partial file or directory behind:

- :func:`atomic_write_path` yields a temporary path in the destination's directory
  (same file system, same extension, so extension-sniffing writers such as
  ``igl.write_triangle_mesh`` or ``numpy.savez`` behave); on success it is renamed over
  the destination with :func:`os.replace`, on any exception it is removed.
- :func:`atomic_output_dir` does the same for a whole output directory.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from polarinterp.errors import InputError

__all__ = ["atomic_output_dir", "atomic_write_path"]


def _umask_mode(base: int) -> int:
    """``base`` masked by the process umask (what :func:`open` would have produced)."""
    mask = os.umask(0)
    os.umask(mask)
    return base & ~mask


def _check_parent(path: Path) -> None:
    parent = path.parent
    if not parent.is_dir():
        raise InputError(f"{path}: cannot write, directory {parent} does not exist")


@contextlib.contextmanager
def atomic_write_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path that replaces ``path`` only if the block succeeds.

    Parameters
    ----------
    path : str or PathLike
        Destination file. Its directory must exist; it must not be a directory.

    Yields
    ------
    Path
        A fresh, empty temporary file next to ``path`` whose name ends with the same
        suffix as ``path``. Write to it (open it by name); do not rename it yourself.

    Raises
    ------
    InputError
        If the destination directory does not exist or ``path`` is a directory.

    Notes
    -----
    On success the temporary file gets the usual ``0o666 & ~umask`` permissions, is
    flushed to disk and atomically renamed over ``path``. On any exception (including
    ``KeyboardInterrupt``) it is deleted and the exception propagates; an existing
    ``path`` is left untouched.
    """
    dest = Path(path)
    _check_parent(dest)
    if dest.is_dir():
        raise InputError(f"{dest}: cannot write a file, this path is a directory")
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{dest.stem}.", suffix=f".tmp{dest.suffix}", dir=dest.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise InputError(f"{dest}: the writer did not produce the file")
        os.chmod(tmp, _umask_mode(0o666))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def _is_nonempty_dir(path: Path) -> bool:
    return path.is_dir() and any(path.iterdir())


@contextlib.contextmanager
def atomic_output_dir(path: str | os.PathLike[str], *, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``path`` only if the block succeeds.

    Parameters
    ----------
    path : str or PathLike
        Destination directory. Its parent must exist.
    overwrite : bool, default False
        If ``path`` is an existing non-empty directory, replace it (only after the block
        succeeded). Without it such a directory is refused before any work is done.

    Yields
    ------
    Path
        A fresh, empty temporary directory next to ``path``.

    Raises
    ------
    InputError
        If ``path`` is an existing file, or a non-empty directory and ``overwrite`` is
        false, or its parent directory does not exist.

    Notes
    -----
    On exception the temporary directory is removed and an existing ``path`` is left
    untouched. On success an existing ``path`` is first moved aside, the temporary
    directory renamed into place, and the old one deleted.
    """
    dest = Path(path)
    _check_parent(dest)

    def refuse() -> None:
        if dest.exists() and not dest.is_dir():
            raise InputError(f"{dest}: output directory path exists and is not a directory")
        if not overwrite and _is_nonempty_dir(dest):
            raise InputError(
                f"{dest}: output directory exists and is not empty (use overwrite to replace it)"
            )

    refuse()
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    try:
        yield tmp
        refuse()
        os.chmod(tmp, _umask_mode(0o777))
        if dest.exists():
            backup = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".old", dir=dest.parent))
            os.rmdir(backup)
            os.replace(dest, backup)
            try:
                os.replace(tmp, dest)
            except BaseException:
                os.replace(backup, dest)
                raise
            shutil.rmtree(backup)
        else:
            os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
