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

import numpy as np

from polarinterp.errors import InputError

__all__ = ["INDEX_NAMES", "TYPES", "PlyElementSpec", "binary_layouts", "read_uniform"]

TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
INDEX_NAMES = ("vertex_indices", "vertex_index")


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


def binary_layouts(
    name: str, fmt: str, elements: list[PlyElementSpec], data: bytes, start: int
) -> dict[str, tuple[int, np.dtype]]:
    """Check a binary body's list lengths; the layout of every element with uniform rows.

    ``plyfile`` reads a list length of ``-1`` as "the rest of the file", so a negative
    length is refused here, naming the row. An element's rows are taken to repeat the
    list lengths of the row at hand, which a strided view checks for a window of rows
    at once (the window doubles while rows repeat); a face whose vertex list is not of
    length 3 is refused right there, as :func:`polarinterp.io.ply.read_ply` would refuse
    it. A body that ends early is left to ``plyfile``'s end-of-file message.

    Returns
    -------
    dict
        ``element name -> (byte offset, structured dtype of one row)`` for each element,
        up to the first one whose rows differ in size (later offsets are unknown).
        Fields are ``p0, p1, …`` in property order, a list ``pi`` (shape ``(k,)``)
        preceded by its length ``pic``.
    """
    bo = "<" if fmt == "binary_little_endian" else ">"
    pos, n = start, len(data)
    layouts: dict[str, tuple[int, np.dtype]] = {}
    uniform = True
    for e in elements:
        first, row, window = pos, 0, 16
        fields = [(f"p{i}", bo + TYPES[t]) for i, (_, t, c) in enumerate(e.props) if c is None]
        if len(fields) == len(e.props):
            if uniform:
                layouts[e.name] = (pos, np.dtype(fields) if fields else np.dtype([]))
            pos += e.count * e.min_row_bytes()
            continue
        row_fields, changed = None, False
        while row < e.count:
            fields, lists, size = [], [], 0  # lists: (offset in row, length dtype, length)
            for i, (pname, t, c) in enumerate(e.props):
                dt = np.dtype(bo + TYPES[c if c else t])
                if pos + size + dt.itemsize > n:
                    return layouts
                if c is None:
                    fields.append((f"p{i}", dt))
                    size += dt.itemsize
                    continue
                k = int(np.frombuffer(data, dt, 1, pos + size)[0])
                if k < 0:
                    raise InputError(
                        f"{name}: {e.name} {row} has a negative list length ({k}) "
                        f"for {pname!r}"
                    )
                if e.name == "face" and pname in INDEX_NAMES and k != 3:
                    raise InputError(
                        f"{name}: face {row} has {k} vertices; only triangles are supported "
                        "(triangulating would renumber faces and break per-face field files)"
                    )
                fields += [(f"p{i}c", dt), (f"p{i}", np.dtype(bo + TYPES[t]), (k,))]
                lists.append((size, dt, k))
                size += dt.itemsize + k * np.dtype(TYPES[t]).itemsize
            w = min(e.count - row, window, (n - pos) // size)
            if w == 0:
                return layouts
            same = np.ones(w, dtype=bool)
            for off, dt, k in lists:
                same &= np.ndarray((w,), dt, data, pos + off, (size,)) == k
            run = w if same.all() else max(int(np.argmin(same)), 1)
            row_fields = row_fields or fields
            changed |= run < w
            window = window * 2 if run == w else 16
            row += run
            pos += run * size
        uniform &= not changed
        if uniform:
            layouts[e.name] = (first, np.dtype(row_fields or []))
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
    key = next(i for i, p in enumerate(face.props) if p[0] in INDEX_NAMES and p[2])
    F = rows("face")[f"p{key}"].astype(np.int64)
    return V, F
