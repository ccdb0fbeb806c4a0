"""Atomic file and directory output.

Every writer in polarinterp goes through one of the two context managers here, so a
crash, a ``KeyboardInterrupt`` or a bad value discovered half-way never leaves a
partial file or directory behind:

- :func:`atomic_write_path` yields a temporary path in the destination's directory
  (same file system, same extension, so extension-sniffing writers such as
  ``igl.write_triangle_mesh`` or ``numpy.savez`` behave); on success it is renamed over
  the destination with :func:`os.replace`, on any exception it is removed.
- :func:`atomic_output_dir` does the same for a whole output directory.

Both also:

- refuse an existing destination unless ``overwrite`` (:func:`check_destination`, the
  one rule ``run -o`` and ``design -o`` share), checked before the work starts and again
  just before the rename;
- turn an :class:`OSError` while creating, writing or renaming into one typed line
  naming the destination (:func:`polarinterp.io.files.os_error`): ``OutputError`` for a
  location the OS refuses (``/proc/x``, read-only, permissions), ``ResourceError`` for a
  full disk or an exceeded file-size limit;
- name their temporary outputs after the owning process and first remove those of dead
  runs in the same directory (:mod:`polarinterp.io.stale`), so a SIGKILL or native
  abort leaves nothing behind for longer than the next run.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from polarinterp.errors import InputError, OutputError
from polarinterp.io.files import os_error
from polarinterp.io.stale import clean_stale, owner_prefix

__all__ = [
    "MARKER",
    "atomic_output_dir",
    "atomic_write_path",
    "check_destination",
    "check_replaceable",
]


#: Longest file name most file systems take (``NAME_MAX``, bytes).
NAME_MAX = 255


def _check_room(dest: Path, prefix: str, suffix: str) -> None:
    """Refuse a name too long for its temporary sibling (``prefix`` + 8 random characters
    + ``suffix``): the OS said only "File name too long" of a name it would have taken."""
    own = len(os.fsencode(dest.name))
    need = len(os.fsencode(prefix)) + 8 + len(os.fsencode(suffix))
    if need > NAME_MAX:
        raise OutputError(
            f"{dest}: its name is {own} bytes; polarinterp writes it through a temporary "
            f"name beside it, {need - own} bytes longer and at most {NAME_MAX}: use a name of "
            f"at most {max(own - (need - NAME_MAX), 1)} bytes"
        )


def _umask_mode(base: int) -> int:
    """``base`` masked by the process umask (what :func:`open` would have produced)."""
    mask = os.umask(0)
    os.umask(mask)
    return base & ~mask


def _check_parent(path: Path) -> None:
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write, {parent_problem(parent)}")


def parent_problem(parent: Path) -> str:
    """Why ``parent`` (not a directory) cannot hold an output: it, or the nearest of its
    ancestors that exists, is a file; a symbolic link loop; or it does not exist."""
    import errno

    for p in (parent, *parent.parents):
        try:
            st = os.stat(p)
        except OSError as err:
            if err.errno == errno.ELOOP:
                return f"{p} is a symbolic link loop"
            continue
        if not stat.S_ISDIR(st.st_mode):
            return f"{p} is a file, not a directory"
        break
    return f"directory {parent} does not exist"


def _is_nonempty_dir(path: Path) -> bool:
    try:
        return path.is_dir() and any(path.iterdir())
    except OSError as exc:
        raise os_error(exc, path) from None


def _check_not_cwd(dest: Path) -> None:
    """Refuse an output directory that is (or holds) the current directory: the finished
    output is renamed onto it, so even an empty one would vanish from under the shell."""
    try:
        here, there = Path.cwd().resolve(), dest.resolve()
    except OSError:  # no current directory (deleted): nothing to protect
        return
    if here == there or there in here.parents:
        raise OutputError(
            f"{dest}: the output directory is the current directory or holds it; name a "
            "new directory (e.g. -o out)"
        )


def check_destination(
    path: str | os.PathLike[str], *, overwrite: bool, directory: bool = False
) -> None:
    """The one rule for existing outputs: refused unless ``overwrite``.

    Parameters
    ----------
    path : path
        The destination.
    overwrite : bool
        Allow replacing an existing file (or non-empty directory).
    directory : bool
        ``path`` is an output directory (an empty existing directory is fine; a file at
        ``path`` is always refused), else an output file (a directory is always refused).

    Raises
    ------
    OutputError
    """
    dest = Path(path)
    if directory:
        if dest.exists() and not dest.is_dir():
            raise OutputError(f"{dest}: output directory path exists and is not a directory")
        if not overwrite and _is_nonempty_dir(dest):
            raise OutputError(
                f"{dest}: output directory exists and is not empty "
                "(use --overwrite to replace it)"
            )
        return
    if dest.is_dir():
        raise OutputError(f"{dest}: cannot write a file, this path is a directory")
    if not overwrite and (dest.exists() or dest.is_symlink()):
        raise OutputError(f"{dest}: file exists (use --overwrite to replace it)")


def _fail(exc: BaseException, dest: Path, tmp: Path) -> BaseException:
    """The exception to propagate: an OSError becomes one typed line naming ``dest``."""
    if isinstance(exc, OSError):
        return os_error(exc, dest, tmp)
    return exc


@contextlib.contextmanager
def atomic_write_path(
    path: str | os.PathLike[str], *, overwrite: bool = True
) -> Iterator[Path]:
    """Yield a temporary path that replaces ``path`` only if the block succeeds.

    Parameters
    ----------
    path : str or PathLike
        Destination file. Its directory must exist; it must not be a directory.
    overwrite : bool, default True
        Replace an existing ``path``; with ``False`` an existing file is refused before
        the block runs and again before the rename (:func:`check_destination`).

    Yields
    ------
    Path
        A fresh, empty temporary file next to ``path`` whose name ends with the same
        suffix as ``path``. Write to it (open it by name); do not rename it yourself.

    Raises
    ------
    OutputError
        If the destination directory does not exist, ``path`` is a directory, exists
        without ``overwrite``, or the OS refuses the location (the message names it).
    ResourceError
        The disk is full or a file-size limit was exceeded.

    Notes
    -----
    On success the temporary file gets the usual ``0o666 & ~umask`` permissions, is
    flushed to disk and atomically renamed over ``path``. On any exception (including
    ``KeyboardInterrupt``) it is deleted and the exception propagates; an existing
    ``path`` is left untouched.
    """
    dest = Path(path)
    _check_parent(dest)
    check_destination(dest, overwrite=overwrite)
    clean_stale(dest.parent, dest.stem)
    try:
        prefix = owner_prefix(dest.stem)
        _check_room(dest, prefix, f".tmp{dest.suffix}")
        fd, tmp_name = tempfile.mkstemp(prefix=prefix, suffix=f".tmp{dest.suffix}", dir=dest.parent)
        os.close(fd)
    except OSError as exc:
        raise os_error(exc, dest, dest.parent / prefix) from None
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise InputError(f"{dest}: the writer did not produce the file")
        os.chmod(tmp, _umask_mode(0o666))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        check_destination(dest, overwrite=overwrite)
        os.replace(tmp, dest)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        err = _fail(exc, dest, tmp)
        if err is exc:
            raise
        raise err from None


#: The file a command's output directory carries (JSON: the command and polarinterp's
#: version); ``--overwrite`` replaces only a directory that has one.
MARKER = ".polarinterp"


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except (ValueError, OSError):
        return False
    return True


def check_replaceable(
    dest: Path, *, inputs: Sequence[str | os.PathLike[str]] = (), marker: bool = True
) -> None:
    """Refuse to replace an existing non-empty directory ``dest`` that is not only output.

    ``--overwrite`` deletes the old directory, so it is refused when that would delete
    the current directory, one of the command's ``inputs`` (its config, mesh, keyframes,
    the run being rendered), or — with ``marker`` — files no polarinterp command wrote
    (a directory without the :data:`MARKER` file: ``-o ~`` by mistake).

    Raises
    ------
    OutputError
    """
    cwd = Path.cwd()
    if _inside(cwd, dest):
        raise OutputError(f"{dest}: --overwrite would delete the current directory ({cwd}); "
                          "choose another output directory")
    for inp in inputs:
        p = Path(inp)
        if _inside(p, dest):
            raise OutputError(f"{dest}: --overwrite would delete this command's input {p}; "
                              "choose another output directory")
    if marker and not (dest / MARKER).is_file():
        try:
            names = sorted(e.name for e in dest.iterdir())
        except OSError as exc:
            raise os_error(exc, dest) from None
        if _written_before_markers(names):
            return
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        raise OutputError(
            f"{dest}: --overwrite replaces only a directory a polarinterp command wrote (it has "
            f"no {MARKER} file; it holds {shown}); remove it yourself or choose another output "
            "directory"
        )


#: What ``run`` and ``render`` wrote before their directories carried :data:`MARKER`: such a
#: directory (nothing else in it) is still replaced.
_RUN_OUTPUTS = frozenset({"field.npz", "singularities.json", "report.json", "frames",
                          "baseline.npz", "profile.html", "profile.txt"})
_RENDER_OUTPUT = re.compile(r"frame_[0-9]{4,}\.png|camera\.json|animation\.(gif|mp4)|sheet\.png|"
                            r"plots")


def _written_before_markers(names: list[str]) -> bool:
    """Whether ``names`` are exactly what a ``run`` or a ``render`` of an earlier version
    wrote (its report.json, resp. its camera.json, among them)."""
    if "report.json" in names and set(names) <= _RUN_OUTPUTS:
        return True
    return "camera.json" in names and all(_RENDER_OUTPUT.fullmatch(n) for n in names)


def _check_symlink(dest: Path) -> None:
    if dest.is_symlink():
        raise OutputError(
            f"{dest}: the output directory is a symbolic link (to {os.readlink(dest)}); give "
            "the directory itself"
        )


@contextlib.contextmanager
def atomic_output_dir(
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    command: str | None = None,
    inputs: Sequence[str | os.PathLike[str]] = (),
) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``path`` only if the block succeeds.

    Parameters
    ----------
    path : str or PathLike
        Destination directory. Its parent must exist; it must not be a symbolic link.
    overwrite : bool, default False
        If ``path`` is an existing non-empty directory, replace it (only after the block
        succeeded). Without it such a directory is refused before any work is done. It is
        refused even so when it holds the current directory or one of ``inputs``, and —
        with ``command`` — when it lacks the :data:`MARKER` file
        (:func:`check_replaceable`).
    command : str, optional
        The command writing it (``"run"``, ``"render"``): the new directory gets the
        :data:`MARKER` file naming it, and only such a directory is replaced.
    inputs : sequence of path
        The command's input files and directories, never deleted by ``overwrite``.

    Yields
    ------
    Path
        A fresh, empty temporary directory next to ``path``.

    Raises
    ------
    OutputError
        If ``path`` is an existing file, or a non-empty directory and ``overwrite`` is
        false, or its parent directory does not exist, or the OS refuses the location.
    ResourceError
        The disk is full or a file-size limit was exceeded while writing into it.

    Notes
    -----
    On exception the temporary directory is removed and an existing ``path`` is left
    untouched. On success an existing ``path`` is first moved aside, the temporary
    directory renamed into place, and the old one deleted. Temporary directories of dead
    runs next to ``path`` are removed first (:func:`polarinterp.io.stale.clean_stale`).
    """
    dest = Path(path)
    _check_parent(dest)
    _check_symlink(dest)
    _check_not_cwd(dest)
    check_destination(dest, overwrite=overwrite, directory=True)
    if overwrite and _is_nonempty_dir(dest):
        check_replaceable(dest, inputs=inputs, marker=command is not None)
    clean_stale(dest.parent, dest.name)
    prefix = owner_prefix(dest.name)
    _check_room(dest, prefix, ".old")  # the longer of its temporary names
    try:
        tmp = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=dest.parent))
    except OSError as exc:
        raise os_error(exc, dest, dest.parent / prefix) from None
    try:
        yield tmp
        if command is not None:
            from polarinterp import __version__

            (tmp / MARKER).write_text(
                json.dumps({"command": command, "polarinterp": __version__}) + "\n",
                encoding="utf-8",
            )
        _check_symlink(dest)
        check_destination(dest, overwrite=overwrite, directory=True)
        if overwrite and _is_nonempty_dir(dest):
            check_replaceable(dest, inputs=inputs, marker=command is not None)
        os.chmod(tmp, _umask_mode(0o777))
        if dest.exists():
            backup = Path(
                tempfile.mkdtemp(prefix=owner_prefix(dest.name), suffix=".old", dir=dest.parent)
            )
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
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        err = _fail(exc, dest, tmp)
        if err is exc:
            raise
        raise err from None
