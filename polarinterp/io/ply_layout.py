"""The layout of a PLY file's elements, and binary bodies read straight from the bytes.

:class:`PlyElementSpec` describes one ``element`` of a header (:mod:`polarinterp.io.ply`
parses it). For binary bodies, :func:`binary_layouts` checks every list length (a
negative one is refused: ``plyfile`` would read ``-1`` as "the rest of the file") and
finds the elements whose rows are all of one size; when the vertex and face elements
are such — any triangle mesh whose vertex element holds no lists — :func:`read_uniform`
reads them as numpy structured arrays (``plyfile`` builds a Python object per face: 4 s
for a million faces, against 0.08 s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from polarinterp.errors import InputError

__all__ = [
    "INDEX_NAMES",
    "TRIANGLES_ONLY",
    "TYPES",
    "PlyElementSpec",
    "binary_layouts",
    "face_key",
    "read_uniform",
]

TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
INDEX_NAMES = ("vertex_indices", "vertex_index")
#: Why a face of another size is refused (here and by :mod:`polarinterp.io.ply`).
TRIANGLES_ONLY = (
    "only triangles are supported (triangulating would renumber faces and break per-face "
    "field files)"
)


@dataclass
class PlyElementSpec:
    """One ``element`` of a PLY header.

    Attributes
    ----------
    name : str
    count : int
    props : list of (name, type, list_count_type or None)
    """

    name: str
    count: int
    props: list[tuple[str, str, str | None]]

    def min_row_bytes(self) -> int:
        """Smallest binary size of one row (a list counts only its length field)."""
        return sum(np.dtype(TYPES[c if c else t]).itemsize for _, t, c in self.props)


def face_key(face: PlyElementSpec) -> int:
    """Position of the face element's vertex list (``vertex_indices`` first, as ``plyfile``)."""
    for want in INDEX_NAMES:
        for i, (pname, _, c) in enumerate(face.props):
            if pname == want and c is not None:
                return i
    raise InputError(f"PLY face element lacks a {INDEX_NAMES[0]!r} list property")


def _row(
    bo: str, e: PlyElementSpec, data: bytes, pos: int
) -> tuple[np.dtype, tuple[int, ...]] | None:
    """The packed dtype and the list lengths of the row of ``e`` at ``pos``; ``None`` past
    the end of ``data``."""
    fields: list[Any] = []
    lengths: list[int] = []
    size = 0
    for i, (_, t, c) in enumerate(e.props):
        dt = np.dtype(bo + TYPES[c if c else t])
        if pos + size + dt.itemsize > len(data):
            return None
        if c is None:
            fields.append((f"p{i}", dt))
            size += dt.itemsize
            continue
        k = int(np.frombuffer(data, dt, 1, pos + size)[0])
        item = np.dtype(bo + TYPES[t])
        fields += [(f"p{i}c", dt), (f"p{i}", item, (max(k, 0),))]
        lengths.append(k)
        size += dt.itemsize + max(k, 0) * item.itemsize
    return np.dtype(fields), tuple(lengths)


def binary_layouts(
    name: str, fmt: str, elements: list[PlyElementSpec], data: bytes, start: int
) -> dict[str, tuple[int, np.dtype]]:
    """Check a binary body's list lengths; the layout of every element with uniform rows.

    ``plyfile`` reads a list length of ``-1`` as "the rest of the file", so a negative
    length is refused here, naming the row; so is a face whose vertex list is not of
    length 3, as :func:`polarinterp.io.ply.read_ply` would refuse it. An element's rows
    are first taken to repeat the first row's list lengths, which strided views check
    for windows of rows at once (the window doubles while rows repeat). At the first row
    that differs the element has rows of varying size: when neither it nor a later
    element has a signed list length (no negative one possible), the scan stops there;
    else it goes on row by row. A body that ends early returns nothing: ``plyfile``'s
    end-of-file message names the element.

    Returns
    -------
    dict
        ``element name -> (byte offset, structured dtype of one row)`` for each element
        before the first whose rows differ in size (later offsets are unknown). Fields
        are ``p0, p1, …`` in property order, a list ``pi`` (shape ``(k,)``) preceded by
        its length ``pic``.
    """
    bo = "<" if fmt == "binary_little_endian" else ">"
    signed = [any(c is not None and TYPES[c][0] == "i" for _, _, c in e.props) for e in elements]
    pos, n = start, len(data)
    layouts: dict[str, tuple[int, np.dtype]] = {}
    uniform = True
    for idx, e in enumerate(elements):
        lists = [(i, c) for i, (_, _, c) in enumerate(e.props) if c is not None]
        if not lists:
            if uniform:
                fields = [(f"p{i}", bo + TYPES[t]) for i, (_, t, _) in enumerate(e.props)]
                layouts[e.name] = (pos, np.dtype(fields))
            pos += e.count * e.min_row_bytes()
            continue
        key = face_key(e) if e.name == "face" else None
        first, row, window = pos, 0, 16
        first_dtype: np.dtype | None = None
        first_lengths: tuple[int, ...] | None = None
        while row < e.count:
            got = _row(bo, e, data, pos)
            if got is None:
                return {}
            row_dtype, lengths = got
            size = row_dtype.itemsize
            for (i, _), k in zip(lists, lengths, strict=True):
                if k < 0:
                    raise InputError(f"{name}: {e.name} {row} has a negative list length ({k}) "
                                     f"for {e.props[i][0]!r}")  # fmt: skip
                if i == key and k != 3:
                    raise InputError(f"{name}: face {row} has {k} vertices; {TRIANGLES_ONLY}")
            if first_lengths is None:
                first_dtype, first_lengths = row_dtype, lengths
            elif lengths != first_lengths:
                if not any(signed[idx:]):
                    return layouts  # rows of varying size, none of them negative
                uniform = False
            # the following rows with these lengths, checked in one strided view
            w = min(e.count - row, window, (n - pos) // size) if size else 0
            if w == 0:
                return {}
            same = np.ones(w, dtype=bool)
            for (i, _), k in zip(lists, lengths, strict=True):
                count_dtype, off = row_dtype.fields[f"p{i}c"][:2]
                same &= np.ndarray((w,), count_dtype, data, pos + off, (size,)) == k
            run = w if same.all() else max(int(np.argmin(same)), 1)
            window = window * 2 if run == w else 16
            row += run
            pos += run * size
        if uniform:
            layouts[e.name] = (first, first_dtype if first_dtype is not None else np.dtype([]))
    return layouts


def read_uniform(
    elements: list[PlyElementSpec], data: bytes, layouts: dict[str, tuple[int, np.dtype]]
) -> tuple[np.ndarray, np.ndarray]:
    """``V``, ``F`` of a binary body whose vertex and face rows are of one size each.

    Read straight from the bytes as structured arrays (``plyfile`` builds a Python list
    per face: seconds for a million faces).
    """
    spec = {e.name: e for e in elements}

    def rows(el: str) -> np.ndarray:
        off, dt = layouts[el]
        return np.frombuffer(data, dt, spec[el].count, off) if dt.itemsize else np.zeros(0)

    vert, face = spec["vertex"], spec["face"]
    vrows = rows("vertex")
    cols = {p[0]: f"p{i}" for i, p in enumerate(vert.props)}
    V = np.empty((vert.count, 3), dtype=np.float64)
    for j, axis in enumerate("xyz"):
        with np.errstate(over="ignore", invalid="ignore"):
            V[:, j] = vrows[cols[axis]]
    if face.count == 0:
        return V, np.zeros((0, 3), dtype=np.int64)
    F = rows("face")[f"p{face_key(face)}"].astype(np.int64)
    return V, F
