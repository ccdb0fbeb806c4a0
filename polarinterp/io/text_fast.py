"""OBJ and OFF files of the common layout, read with numpy's C parser.

:mod:`polarinterp.io.mesh_io` parses text meshes line by line in Python: exact rules and
messages naming the line, but 4.5 s and 370 MB of peak memory for a million faces
(a 54 MB file; ~30× a file of bare ``v 0 0 0`` lines). Most files have a plain layout,
which this module reads in whole blocks with ``numpy.loadtxt`` (0.8 s and 230 MB for the
same file, its checks included; 1.0 s with CRLF lines):

- **OBJ**: no line starts with whitespace or a control byte (empty lines aside); every
  line whose keyword is ``v`` or ``f`` starts with ``"v "`` / ``"f "``; face entries are
  positive indices, optionally ``i/j/k``, without comments; those lines hold ASCII only,
  no control bytes but tabs, no underscores.
- **OFF**: after the header and counts, exactly ``nV + nF`` lines (then only blank
  ones), no comment lines among them, ASCII only, no underscores; each face starts with
  ``3``.
- Neither has a carriage return that does not end a line (``bytes.splitlines`` breaks
  lines there).

Each function returns ``None`` whenever the file is anything else *or* anything in it
would be an error (a quad, a bad number, an index out of range, a non-finite
coordinate): the line parser then reads it and names the line. So the result, when there
is one, is exactly the line parser's (same arrays, bit for bit: ``loadtxt`` rounds
decimal numbers correctly, as ``float`` does; tested on both paths).
"""

from __future__ import annotations

import io
import re

import numpy as np

__all__ = ["fast_obj", "fast_off"]

_SLASH = re.compile(rb"(?<=[0-9])/[^\s]*")  # "1/2/3" -> "1"; a token "/1" stays (an error)
#: Bytes the line parser reads differently from ``loadtxt``: other whitespace (``\x0b``,
#: ``\x0c``), control bytes, a carriage return that does not end a line (a line break
#: to ``bytes.splitlines``), anything beyond ASCII (``\xa0`` is whitespace to
#: ``loadtxt``).
#: The bytes both parsers read alike: printable ASCII, tab, line feed, carriage return.
_PLAIN = bytes([0x09, 0x0A, 0x0D, *range(0x20, 0x7F)])
_BARE_CR = re.compile(rb"\r(?!\n)")


def _odd(raw: bytes) -> bool:
    """Whether ``raw`` holds a byte the line parser reads differently from ``loadtxt``:
    other whitespace (``\\x0b``, ``\\x0c``) or control bytes, anything beyond ASCII
    (``\\xa0`` is whitespace to ``loadtxt``), or a carriage return that does not end a
    line (a line break to ``bytes.splitlines``). ``bytes.translate`` deletes the plain
    bytes at C speed: whatever is left is odd."""
    if raw.translate(None, _PLAIN):
        return True
    return b"\r" in raw and _BARE_CR.search(raw) is not None


def _line_starts(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive, before ``\\n``) of every line of ``buf`` (uint8)."""
    nl = np.flatnonzero(buf == 0x0A)
    starts = np.concatenate(([0], nl + 1))
    ends = np.concatenate((nl, [buf.size]))
    keep = starts < buf.size  # no empty line after a final newline
    return starts[keep], ends[keep]


def _gather(data: bytes, starts: np.ndarray, ends: np.ndarray, blank: int) -> bytes:
    """The lines ``[starts, ends]`` of ``data`` (each with its newline), joined, their
    first ``blank`` bytes (the ``"v "`` / ``"f "`` keyword) turned into spaces.

    Lines of one kind come in a few runs of consecutive lines (all vertices, then all
    faces): each run is one slice of the file.
    """
    if starts.size == 0:
        return b""
    buf = np.frombuffer(data + b"\n", dtype=np.uint8)
    # runs of consecutive lines: a line whose start follows the previous one's newline
    new_run = np.concatenate(([True], starts[1:] != ends[:-1] + 1))
    r0 = starts[new_run]
    r1 = ends[np.concatenate((new_run[1:], [True]))] + 1  # past each run's last newline
    out = np.concatenate([buf[a:b] for a, b in zip(r0.tolist(), r1.tolist(), strict=True)])
    if blank:
        run = np.cumsum(new_run) - 1
        shift = np.concatenate(([0], np.cumsum(r1 - r0)[:-1])) - r0
        pos = starts + shift[run]
        for k in range(blank):
            out[pos + k] = 0x20
    return out.tobytes()


def _load(blob: bytes, dtype: type, cols: tuple[int, ...] | None) -> np.ndarray | None:
    """``loadtxt`` of ``blob`` (``#`` starts a comment), or ``None`` on any parse error."""
    if b"_" in blob or _odd(blob):  # 1_0 is 10 to Python and numpy: not here
        return None
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "input contained no data": not a plain file
        try:
            return np.loadtxt(io.BytesIO(blob), dtype=dtype, comments="#", usecols=cols,
                              ndmin=2)  # fmt: skip
        except (ValueError, UserWarning):
            return None


def fast_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """``V (nV, 3)`` float64 and ``F (nF, 3)`` int64 of a plain OBJ file, else ``None``."""
    if b"\r" in data and _BARE_CR.search(data):  # a bare one breaks a line to the parser
        return None
    buf = np.frombuffer(data, dtype=np.uint8)
    starts, ends = _line_starts(buf)
    if starts.size == 0:
        return None
    pad = np.concatenate((buf, np.zeros(2, dtype=np.uint8)))
    c0, c1 = pad[starts], pad[starts + 1]
    # the line parser's cases: a line starting with whitespace or a control byte (but
    # empty lines), and "v"/"f" followed by anything but a space, a letter or a digit
    # ("v\t…", a bare "f", "v#…": a vertex or face to it, an error or not)
    empty = (c0 == 0x0A) | ((c0 == 0x0D) & (c1 == 0x0A))
    if ((c0 <= 0x20) & ~empty).any():
        return None
    keyword = (c0 == 0x76) | (c0 == 0x66)
    alnum = ((c1 | 0x20) >= 0x61) & ((c1 | 0x20) <= 0x7A) | ((c1 >= 0x30) & (c1 <= 0x39))
    if (keyword & (c1 != 0x20) & ~alnum).any():
        return None
    is_v = (c0 == 0x76) & (c1 == 0x20)
    is_f = (c0 == 0x66) & (c1 == 0x20)
    V = _load(_gather(data, starts[is_v], ends[is_v], 2), np.float64, (0, 1, 2))
    if V is None or V.shape[0] == 0 or not np.isfinite(V).all():
        return None
    fblob = _gather(data, starts[is_f], ends[is_f], 2)
    if b"-" in fblob or b"#" in fblob:  # relative indices, comments: the line parser's
        return None
    if b"/" in fblob:
        fblob = _SLASH.sub(b"", fblob)
    F = _load(fblob, np.int64, None) if fblob else np.zeros((0, 3), dtype=np.int64)
    if F is None or F.shape[1] != 3:
        return None
    if F.size and (F.min() < 1 or F.max() > V.shape[0]):
        return None
    return V, F - 1


def fast_off(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """``V (nV, 3)`` float64 and ``F (nF, 3)`` int64 of a plain OFF file, else ``None``."""
    buf = np.frombuffer(data, dtype=np.uint8)  # (odd bytes: :func:`_load` of each block)
    starts, ends = _line_starts(buf)
    lines = [data[a:b].split(b"#", 1)[0].split()
             for a, b in zip(starts[:2].tolist(), ends[:2].tolist(), strict=True)]  # fmt: skip
    if len(lines) < 2 or not lines[0] or lines[0][0] not in (b"OFF", b"NOFF", b"COFF"):
        return None
    head = lines[0][1:] if len(lines[0]) > 1 else lines[1]
    body = 1 if len(lines[0]) > 1 else 2
    if len(head) not in (2, 3) or not all(t.isdigit() for t in head):
        return None
    n_v, n_f = int(head[0]), int(head[1])
    s, e = starts[body:], ends[body:]
    while s.size and not data[int(s[-1]) : int(e[-1])].strip():  # blank lines at the end
        s, e = s[:-1], e[:-1]
    if s.size != n_v + n_f or n_v == 0:
        return None
    if (e <= s).any() or b"#" in data[int(s[0]) if s.size else len(data) :]:
        return None  # blank or comment lines in the body
    V = _load(_gather(data, s[:n_v], e[:n_v], 0), np.float64, (0, 1, 2))
    if V is None or V.shape[0] != n_v or not np.isfinite(V).all():
        return None
    if n_f == 0:
        return V, np.zeros((0, 3), dtype=np.int64)
    G = _load(_gather(data, s[n_v:], e[n_v:], 0), np.int64, (0, 1, 2, 3))
    if G is None or G.shape[0] != n_f or (G[:, 0] != 3).any():
        return None
    F = G[:, 1:]
    if F.min() < 0 or F.max() >= n_v:
        return None
    return V, np.ascontiguousarray(F)
