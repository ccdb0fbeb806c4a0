"""Reading and writing PLY triangle meshes with ``plyfile`` (pure Python + numpy).

Why not libigl: its PLY reader aborts the whole process or loops forever on hostile
headers (a negative ``element`` count, an unusual property layout), so the process's fate
would be decided by native code on user input. ``plyfile`` is a small, maintained,
pure-Python reader: whatever goes wrong in it is a Python exception we can name.

Before ``plyfile`` sees the bytes, :func:`parse_ply_header` checks the header strictly
(known format and property types, non-negative counts) and that the body can hold the
declared elements (``count × minimal row size <= body size``), so a header claiming
``10^11`` vertices in a tiny file is refused instead of allocating terabytes. After
reading, every face must be a triangle with indices in range; the ``vertex`` element
needs ``x``, ``y``, ``z`` and the ``face`` element a ``vertex_indices`` (or
``vertex_index``) list. Other elements (``edge``, ``material`` …) and properties are
read and ignored.

A binary body's list lengths are checked first (a negative one is refused: ``plyfile``
would read ``-1`` as "the rest of the file"). When every vertex row and every face row
is of one size — any triangle mesh whose vertex element holds no lists — the two
elements are read straight from the bytes as numpy structured arrays
(:mod:`polarinterp.io.ply_layout`): ``plyfile``
builds a Python object per face (4 s for a million faces, against 0.08 s). ASCII
bodies and rows of varying size go through ``plyfile``.

Writing uses binary little-endian with float64 coordinates (exact round trip).
"""

from __future__ import annotations

import io
import re
import struct

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.ply_layout import INDEX_NAMES as _INDEX_NAMES
from polarinterp.io.ply_layout import (
    TRIANGLES_ONLY,
    PlyElementSpec,
    binary_layouts,
    read_uniform,
)
from polarinterp.io.ply_layout import TYPES as _TYPES

__all__ = ["PlyElementSpec", "parse_ply_header", "read_ply", "write_ply"]

_FORMATS = ("ascii", "binary_little_endian", "binary_big_endian")

def parse_ply_header(name: str, data: bytes) -> tuple[str, list[PlyElementSpec], int]:
    """Parse and check a PLY header.

    Returns
    -------
    fmt : str
    elements : list of PlyElementSpec
    body_start : int
        Byte offset of the first byte after ``end_header``.

    Raises
    ------
    InputError
        Not a PLY file, an unknown format or type, a bad or negative count, a missing
        ``vertex``/``face`` element or their properties, or a body too short for the
        declared counts (names the header line or the element).
    """
    end = re.search(rb"end_header[ \t]*\r?\n", data)
    if not data.startswith(b"ply") or end is None:
        raise InputError(f"{name}: not a PLY file (missing 'ply' or 'end_header')")
    header = data[: end.start()].decode("utf-8", errors="replace")  # comments may be UTF-8
    fmt = None
    elements: list[PlyElementSpec] = []
    for no, line in enumerate(header.splitlines(), start=1):
        toks = line.split()
        if not toks or toks[0] in ("comment", "obj_info") or (no == 1 and toks == ["ply"]):
            continue
        if not line.isascii():
            raise InputError(f"{name}: header line {no} contains non-ASCII characters")
        if toks[0] == "format" and len(toks) == 3 and fmt is None:
            if toks[1] not in _FORMATS:
                raise InputError(f"{name}: header line {no}: unsupported PLY format {toks[1]!r}")
            if toks[2] != "1.0":
                raise InputError(f"{name}: header line {no}: unsupported PLY version {toks[2]!r}")
            fmt = toks[1]
        elif toks[0] == "element" and len(toks) == 3:
            if not re.fullmatch(r"[0-9]{1,12}", toks[2]):
                raise InputError(
                    f"{name}: header line {no}: element count {toks[2][:20]!r} must be a "
                    "non-negative integer"
                )
            if any(e.name == toks[1] for e in elements):
                raise InputError(f"{name}: header line {no}: element {toks[1]!r} declared twice")
            elements.append(PlyElementSpec(toks[1], int(toks[2]), []))
        elif toks[0] == "property" and elements:
            if len(toks) == 5 and toks[1] == "list":
                ctype, itype, pname = toks[2], toks[3], toks[4]
                if ctype not in _TYPES or itype not in _TYPES or _TYPES[ctype][0] == "f":
                    raise InputError(
                        f"{name}: header line {no}: bad list types {ctype!r} {itype!r}"
                    )
                prop = (pname, itype, ctype)
            elif len(toks) == 3 and toks[1] in _TYPES:
                prop = (toks[2], toks[1], None)
            else:
                raise InputError(f"{name}: header line {no}: bad property line {line[:60]!r}")
            if any(p[0] == prop[0] for p in elements[-1].props):
                raise InputError(f"{name}: header line {no}: property {prop[0]!r} declared twice")
            elements[-1].props.append(prop)
        else:
            raise InputError(f"{name}: header line {no}: unexpected {line.strip()[:40]!r}")
    if fmt is None:
        raise InputError(f"{name}: PLY header has no 'format' line")
    for e in elements:  # rows of no bytes: plyfile would loop once per row, for nothing
        if e.count and not e.props:
            raise InputError(
                f"{name}: PLY element {e.name!r} declares {e.count} rows but no properties"
            )
    names = [e.name for e in elements]
    if "vertex" not in names or "face" not in names:
        raise InputError(f"{name}: PLY header needs 'element vertex' and 'element face'")
    vert = elements[names.index("vertex")]
    face = elements[names.index("face")]
    for pname, itype, ctype in face.props:
        if pname in _INDEX_NAMES and ctype is not None and _TYPES[itype][0] == "f":
            raise InputError(f"{name}: PLY face property {pname!r} holds {itype} numbers; vertex "
                             "indices are integers")  # fmt: skip
    vprops = {p[0]: p for p in vert.props}
    for axis in ("x", "y", "z"):
        if axis not in vprops or vprops[axis][2] is not None:
            raise InputError(f"{name}: PLY vertex element lacks a scalar {axis!r} property")
    if not any(p[0] in _INDEX_NAMES and p[2] is not None for p in face.props):
        raise InputError(f"{name}: PLY face element lacks a 'vertex_indices' list property")
    body_start = end.end()
    _check_room(name, fmt, elements, data, body_start)
    return fmt, elements, body_start


def _check_room(
    name: str, fmt: str, elements: list[PlyElementSpec], data: bytes, start: int
) -> None:
    """Refuse counts the body cannot hold (before anything allocates for them)."""
    body = len(data) - start
    if fmt == "ascii":
        lines = sum(1 for ln in data[start:].splitlines() if ln.strip())
        seen = 0
        for e in elements:
            if not e.props:
                continue
            if seen + e.count > lines:
                raise InputError(
                    f"{name}: file ends inside the {e.name} data "
                    f"({max(0, lines - seen)} of {e.count} {e.name} lines present)"
                )
            seen += e.count
        return
    need = 0
    for e in elements:
        need += e.count * e.min_row_bytes()
        if need > body:
            raise InputError(
                f"{name}: file ends inside the {e.name} data (the header declares "
                f"{e.count} {e.name} rows; the body has {body} bytes)"
            )


def read_ply(name: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Parse a whole PLY file (its bytes) into ``V`` ``(nV, 3)`` float64, ``F`` ``(nF, 3)`` int64.

    Raises
    ------
    InputError
        Everything :func:`parse_ply_header` refuses; a body ``plyfile`` cannot parse
        (with its message); non-finite coordinates; faces that are not triangles or
        reference a vertex out of range (names the face).
    """
    fmt, elements, _start = parse_ply_header(name, data)
    layouts = binary_layouts(name, fmt, elements, data, _start) if fmt != "ascii" else {}
    # (every binary body's list lengths are checked there, the uniform ones read directly)
    if "vertex" in layouts and "face" in layouts:
        V, F = read_uniform(elements, data, layouts)
    else:
        V, F = _read_plyfile(name, fmt, elements, data, _start)
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        raise InputError(f"{name}: vertex {int(np.argmax(bad))} has a non-finite coordinate")
    n_v = V.shape[0]
    out = np.flatnonzero(((F < 0) | (F >= n_v)).any(axis=1))
    if out.size:
        f = int(out[0])
        where = _row_namer(name, fmt, elements, data, _start)
        raise InputError(
            f"{where(f)} has a vertex index out of range [0, {n_v - 1}]: {F[f].tolist()}"
        )
    return V, F


def _read_plyfile(
    name: str, fmt: str, elements: list[PlyElementSpec], data: bytes, _start: int
) -> tuple[np.ndarray, np.ndarray]:
    """``V``, ``F`` by ``plyfile`` (ASCII bodies and binary ones with rows of varying size).

    ``plyfile`` gets the header as :func:`parse_ply_header` read it, in canonical form:
    ``\\n`` line ends, no trailing blanks, no comments (it refuses CRLF headers, blanks
    after ``end_header`` and non-ASCII comments, with messages of its own templates).
    """
    import plyfile

    lines = [" ".join(ln.split()) for ln in data[:_start].decode("utf-8", "replace").splitlines()]
    kept = [ln for ln in lines if ln and ln.split()[0] not in ("comment", "obj_info")]
    canonical = ("\n".join(kept) + "\n").encode("ascii") + data[_start:]
    try:
        # out-of-range numbers become inf (refused below as non-finite), not a numpy error
        with np.errstate(over="ignore", invalid="ignore"):
            ply = plyfile.PlyData.read(io.BytesIO(canonical))
    except (
        plyfile.PlyParseError,
        ValueError,
        TypeError,
        IndexError,
        KeyError,
        EOFError,
        OverflowError,
        UnicodeError,
        struct.error,
    ) as exc:
        el = getattr(exc, "element", None)
        if el is not None and "end-of-file" in str(getattr(exc, "message", "")):
            raise InputError(
                f"{name}: file ends inside the {el.name} data (row {exc.row} of {el.count})"
            ) from None
        msg = " ".join(str(exc).split())[:160]
        raise InputError(f"{name}: cannot parse the PLY data ({msg})") from None
    counts = {e.name: e.count for e in elements}
    for el in ply.elements:
        if len(el.data) != counts.get(el.name, -1):
            raise InputError(
                f"{name}: read {len(el.data)} {el.name} rows but the header declares "
                f"{counts.get(el.name)}"
            )
    vdata = ply["vertex"].data
    V = np.stack([np.asarray(vdata[a], dtype=np.float64) for a in ("x", "y", "z")], axis=1)
    where = _row_namer(name, fmt, elements, data, _start)
    fdata = ply["face"].data
    key = next(k for k in _INDEX_NAMES if k in (fdata.dtype.names or ()))
    lists = fdata[key]
    n_f = len(lists)
    if n_f == 0:
        return V, np.zeros((0, 3), dtype=np.int64)
    if lists.dtype == object:
        lens = np.fromiter((len(x) for x in lists), dtype=np.int64, count=n_f)
        bad = np.flatnonzero(lens != 3)
        if bad.size:
            f = int(bad[0])
            raise InputError(f"{where(f)} has {int(lens[f])} vertices; {TRIANGLES_ONLY}")
        F = np.array(list(lists), dtype=np.int64).reshape(n_f, 3)
    else:  # a fixed-length list (some plyfile versions)
        F = np.asarray(lists, dtype=np.int64).reshape(n_f, -1)
        if F.shape[1] != 3:
            raise InputError(f"{name}: faces have {F.shape[1]} vertices; only triangles")
    return V, F


def _row_namer(
    name: str, fmt: str, elements: list[PlyElementSpec], data: bytes, start: int
):
    """``f -> "FILE: line L (face f)"`` for ASCII files, ``"FILE: face f"`` for binary."""
    offset = 0
    for e in elements:
        if e.name == "face":
            break
        offset += e.count if e.props else 0
    first_line = data[:start].count(b"\n") + 1

    def where(f: int) -> str:
        if fmt != "ascii":
            return f"{name}: face {f}"
        k = -1
        for no, ln in enumerate(data[start:].splitlines(), start=first_line):
            if ln.strip():
                k += 1
                if k == offset + f:
                    return f"{name}: line {no} (face {f})"
        return f"{name}: face {f}"

    return where


def write_ply(fh: io.BufferedWriter, V: np.ndarray, F: np.ndarray) -> None:
    """Write a binary little-endian PLY (float64 ``x y z``, int32 ``vertex_indices``)."""
    import plyfile

    vert = np.empty(V.shape[0], dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    vert["x"], vert["y"], vert["z"] = V[:, 0], V[:, 1], V[:, 2]
    face = np.empty(F.shape[0], dtype=[("vertex_indices", "<i4", (3,))])
    face["vertex_indices"] = F
    plyfile.PlyData(
        [plyfile.PlyElement.describe(vert, "vertex"), plyfile.PlyElement.describe(face, "face")],
        text=False,
        byte_order="<",
    ).write(fh)
