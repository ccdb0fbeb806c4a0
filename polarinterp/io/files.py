"""Opening user files safely, and turning OS errors into one-line typed errors.

Every reader in polarinterp (meshes, ``.rawfield``, ``.npz``, ``.sings``, YAML configs)
gets its bytes through :func:`read_input_bytes` (or checks the path with
:func:`check_input_file` first when a library opens the file itself), so the same rules
hold for every input:

- the path must exist and be a **regular file** (after following symlinks): a
  directory, a FIFO (which would block forever), a character device such as
  ``/dev/zero`` (which would be read until memory runs out) or a socket is refused
  *before it is opened*;
- its size must not exceed a limit (:data:`MAX_INPUT_BYTES`, :data:`MAX_CONFIG_BYTES`;
  both can be raised with the environment variables ``POLARINTERP_MAX_INPUT_BYTES`` and
  ``POLARINTERP_MAX_CONFIG_BYTES``), and at most ``limit + 1`` bytes are ever read, so a
  file that grows while it is read cannot exhaust memory either;
- an :class:`OSError` (permission denied, I/O error, …) becomes an
  :class:`~polarinterp.errors.InputError` naming the path and the cause.

:func:`os_error` maps an :class:`OSError` raised while *writing* to an
:class:`~polarinterp.errors.OutputError` (bad location, permissions, read-only file
system) or a :class:`~polarinterp.errors.ResourceError` (disk full, quota, file-size
limit), with the path and the cause on one line.
"""

from __future__ import annotations

import errno
import os
import re
import stat
from typing import Any

from polarinterp.errors import InputError, OutputError, PolarInterpError, ResourceError

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_INPUT_BYTES",
    "check_input_file",
    "input_limit",
    "os_error",
    "read_input_bytes",
    "read_json_file",
]

MAX_INPUT_BYTES: int = 4 << 30
"""Default size limit of a mesh or field file (4 GiB: a 10M-face OBJ is about 0.6 GiB)."""

MAX_CONFIG_BYTES: int = 16 << 20
"""Default size limit of a YAML run config (16 MiB)."""

MAX_LIMIT: int = 1 << 62
"""Largest size limit the environment variables may set (a read's size must fit an index)."""

_ENV = {"input": "POLARINTERP_MAX_INPUT_BYTES", "config": "POLARINTERP_MAX_CONFIG_BYTES"}
_DEFAULT = {"input": MAX_INPUT_BYTES, "config": MAX_CONFIG_BYTES}

#: errno values that mean "the machine ran out of something", not "bad location".
_RESOURCE_ERRNOS = frozenset(
    e
    for e in (
        errno.ENOSPC,
        errno.EFBIG,
        getattr(errno, "EDQUOT", None),
        errno.ENOMEM,
        errno.EMFILE,
        errno.ENFILE,
    )
    if e is not None
)


def input_limit(kind: str = "input") -> int:
    """The size limit in bytes for ``kind`` (``"input"`` or ``"config"``).

    The environment variable (``POLARINTERP_MAX_INPUT_BYTES`` /
    ``POLARINTERP_MAX_CONFIG_BYTES``) overrides the default when it is a positive integer.

    Raises
    ------
    InputError
        If the environment variable is set but is not a positive integer.
    """
    var = _ENV[kind]
    raw = os.environ.get(var)
    if raw is None or raw.strip() == "":
        return _DEFAULT[kind]
    value = int(raw.strip()) if re.fullmatch(r"[0-9]+", raw.strip()) else 0  # no 1_000, no -1
    if not 1 <= value <= MAX_LIMIT:
        raise InputError(f"environment variable {var}={raw!r} must be a positive integer (bytes) "
                         f"of at most {MAX_LIMIT} (2^62)")
    return value


def _human(n: int) -> str:
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.1f} {unit}"
    return f"{n} bytes"


def _kind_of(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_input_file(path: str | os.PathLike[str], *, kind: str = "input") -> int:
    """Check that ``path`` is an existing regular file within the size limit.

    Parameters
    ----------
    path : str or PathLike
    kind : {"input", "config"}
        Which size limit applies (:func:`input_limit`).

    Returns
    -------
    int
        The file's size in bytes.

    Raises
    ------
    InputError
        Missing path, not a regular file (directory, FIFO, device, socket), too large,
        or the path cannot be examined (the message names the path and the cause).
    """
    name = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{name}: file not found") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:  # embedded NUL byte in the path
        raise InputError(f"{name!r}: invalid path ({exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{name}: {_kind_of(st.st_mode)}, not a regular file; refusing to read it")
    limit = input_limit(kind)
    if st.st_size > limit:
        raise InputError(
            f"{name}: file is {_human(st.st_size)}, larger than the limit of {_human(limit)} "
            f"(set {_ENV[kind]} to raise it)"
        )
    return int(st.st_size)


def read_input_bytes(path: str | os.PathLike[str], *, kind: str = "input") -> bytes:
    """All bytes of a user file, after :func:`check_input_file`.

    Reads at most ``limit + 1`` bytes, so a file that grows while being read is refused
    instead of filling memory.

    Raises
    ------
    InputError
        See :func:`check_input_file`; also read errors and a file that grew past the limit.
    """
    size = check_input_file(path, kind=kind)
    limit = input_limit(kind)
    name = str(path)
    try:
        with open(path, "rb") as fh:
            # the size it has (a read of limit + 1 bytes would allocate them up front),
            # then the rest, if it grew, up to the limit
            data = fh.read(min(size, limit) + 1)
            while len(data) <= limit:
                more = fh.read(min(1 << 24, limit + 1 - len(data)))
                if not more:
                    break
                data += more
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise InputError(f"{name}: file grew beyond the limit of {_human(limit)} while reading")
    return data


def read_json_file(path: str | os.PathLike[str], *, kind: str = "input", what: str = "") -> Any:
    """A user's JSON file, parsed: ``json.loads`` of :func:`read_input_bytes`.

    Parameters
    ----------
    what : str
        Names the file's role in messages (e.g. ``"camera file"``).

    Raises
    ------
    InputError
        See :func:`read_input_bytes`; not UTF-8, not JSON (with the line), nested too
        deeply for the parser (``[[[…]]]`` a thousand levels down), or an integer of
        more digits than Python converts.
    """
    import json

    name = f"{path}" if not what else f"{path} ({what})"
    data = read_input_bytes(path, kind=kind)
    try:
        return json.loads(data.decode("utf-8"))
    except json.JSONDecodeError as err:
        raise InputError(f"{name}: not JSON (line {err.lineno}: {err.msg})") from None
    except UnicodeDecodeError as err:
        raise InputError(f"{name}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except RecursionError:
        raise InputError(f"{name}: JSON nested too deeply") from None
    except ValueError as err:  # an integer beyond int's digit limit
        raise InputError(f"{name}: cannot read the JSON ({err})") from None


def os_error(
    exc: OSError,
    path: str | os.PathLike[str] | None = None,
    temp: str | os.PathLike[str] | None = None,
) -> PolarInterpError:
    """The one-line typed error for an :class:`OSError` raised while writing output.

    Parameters
    ----------
    exc : OSError
    path : str or PathLike, optional
        The destination the user gave. The message names it when ``exc`` names no file,
        or names ``path``'s temporary stand-in ``temp`` (or a file inside it).
    temp : str or PathLike, optional
        The temporary file or directory standing in for ``path``.

    Returns
    -------
    ResourceError or OutputError
        :class:`~polarinterp.errors.ResourceError` for a full disk, an exceeded quota
        or file-size limit, or exhausted memory / file descriptors; else
        :class:`~polarinterp.errors.OutputError`.
    """
    cause = exc.strerror or str(exc)
    fname = os.fsdecode(exc.filename) if exc.filename is not None else None
    ours = fname is None or (
        temp is not None and os.path.abspath(fname).startswith(os.path.abspath(temp))
    ) or (path is not None and os.path.abspath(fname) == os.path.abspath(path))
    if ours:
        where = str(path) if path is not None else "output"
        msg = f"{where}: cannot write: {cause}"
    else:
        msg = f"{fname}: {cause}"
    if exc.errno in _RESOURCE_ERRNOS:
        return ResourceError(msg)
    return OutputError(msg)
