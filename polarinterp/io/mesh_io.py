"""Reading and writing triangle meshes (OBJ, OFF, PLY), entirely in Python.

No native code ever sees a user's mesh file: OBJ and OFF are parsed here line by line,
PLY by :mod:`polarinterp.io.ply` (``plyfile``, after a strict header check). The file is
first checked to be a regular file of a sane size (:mod:`polarinterp.io.files`). Rules:

- only triangles: polygons (quads, …) and 1- or 2-vertex faces are **refused** (with the
  line), because triangulating would renumber faces and break per-face field files;
- OBJ indices are 1-based (``0`` is refused), negative indices count back from the
  vertices read so far, forward references are checked against the final count;
  ``f 1/2/3 …`` texture/normal references are fine;
- OFF counts may be on the header line (``OFF 8 12 0``) or the next line; vertex lines
  may carry extra values (normals, colours) and face lines colours after the three
  indices; indices must be in ``[0, nV)``; the declared numbers of vertices and faces
  must be present;
- coordinates must be finite numbers.

Files of the common layout (no indented ``v``/``f`` lines, positive OBJ indices, an OFF
body without blank or comment lines) are read in blocks by numpy's C parser
(:mod:`polarinterp.io.text_fast`, 0.8 s instead of 4.5 s for a million faces, with the
same arrays); anything else, and every file with an error, line by line.

OBJ lines other than ``v`` and ``f`` (``vt``, ``vn``, ``g``, ``o``, ``s``, ``usemtl``,
``mtllib``, ``l``, ``p`` and non-standard ones such as the ``c`` cone and ``sm`` seam lines
of ``igea.obj``) are ignored. :func:`load_mesh` does not check manifoldness etc.: use
:func:`polarinterp.mesh.validate.validate_mesh` on the result.

:func:`save_mesh` writes atomically: OBJ and OFF as text with ``%.17g`` (exact round
trip), PLY as binary little-endian with float64 coordinates.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_write_path
from polarinterp.io.files import read_input_bytes

__all__ = ["SUPPORTED_MESH_EXTENSIONS", "load_mesh", "save_mesh"]

SUPPORTED_MESH_EXTENSIONS: tuple[str, ...] = (".obj", ".off", ".ply")


def _line_iter(data: bytes) -> Iterator[tuple[int, list[bytes]]]:
    """``(1-based line number, tokens)`` of the non-blank, non-comment lines."""
    for no, raw in enumerate(data.splitlines(), start=1):
        line = raw.split(b"#", 1)[0]
        toks = line.split()
        if toks:
            yield no, toks


def _floats(name: str, no: int, toks: list[bytes], what: str) -> tuple[float, float, float]:
    try:
        if any(b"_" in t for t in toks):  # Python's 1_0 is no number of these formats
            raise ValueError
        x, y, z = (float(t) for t in toks)
    except ValueError:
        raise InputError(
            f"{name}: line {no}: {what} coordinates are not numbers: "
            f"{b' '.join(toks).decode(errors='replace')[:60]!r}"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise InputError(f"{name}: line {no}: {what} has a non-finite coordinate")
    return x, y, z


def _polygon_error(name: str, no: int, k: int) -> InputError:
    return InputError(
        f"{name}: line {no}: face has {k} vertices; only triangles are supported "
        "(triangulating would renumber faces and break per-face field files)"
    )


def _int(name: str, no: int, tok: bytes, what: str) -> int:
    try:
        if b"_" in tok:  # Python's 1_0 is no number of these formats
            raise ValueError
        return int(tok)
    except ValueError:
        raise InputError(
            f"{name}: line {no}: bad {what} {tok.decode(errors='replace')[:30]!r}"
        ) from None


def _parse_obj(name: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    forward: tuple[int, int] | None = None  # (line, largest index past the vertices so far)
    for no, toks in _line_iter(data):
        kind = toks[0]
        if kind == b"v":
            if len(toks) < 4:
                raise InputError(f"{name}: line {no}: vertex needs 3 coordinates")
            verts.append(_floats(name, no, toks[1:4], "vertex"))
        elif kind == b"f":
            if len(toks) != 4:
                raise _polygon_error(name, no, len(toks) - 1)
            n_v = len(verts)
            tri = []
            for t in toks[1:]:
                i = _int(name, no, t.split(b"/", 1)[0], "face vertex reference")
                if i == 0 or -i > n_v:
                    raise InputError(
                        f"{name}: line {no}: face vertex index {i} is out of range "
                        f"({n_v} vertices before this line; OBJ indices start at 1)"
                    )
                if i > n_v and (forward is None or i > forward[1]):
                    forward = (no, i)
                tri.append(i - 1 if i > 0 else n_v + i)
            faces.append((tri[0], tri[1], tri[2]))
    if forward is not None and forward[1] > len(verts):
        raise InputError(
            f"{name}: line {forward[0]}: face vertex index {forward[1]} is out of range "
            f"(the file has {len(verts)} vertices)"
        )
    return _arrays(verts, faces)


def _arrays(
    verts: list[tuple[float, float, float]], faces: list[tuple[int, int, int]]
) -> tuple[np.ndarray, np.ndarray]:
    V = np.array(verts, dtype=np.float64).reshape(-1, 3)
    F = np.array(faces, dtype=np.int64).reshape(-1, 3)
    return V, F


_OFF_HEADERS = (b"OFF", b"NOFF", b"COFF", b"CNOFF", b"NCOFF")


def _parse_off(name: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    it = _line_iter(data)
    first = next(it, None)
    if first is None:
        raise InputError(f"{name}: empty file")
    no, toks = first
    if toks[0] not in _OFF_HEADERS:
        raise InputError(f"{name}: line {no}: expected 'OFF' header, got {toks[0][:20]!r}")
    if len(toks) > 1:
        counts: tuple[int, list[bytes]] | None = (no, toks[1:])
    else:
        counts = next(it, None)
    if counts is None:
        raise InputError(f"{name}: missing the 'nV nF nE' counts line after the OFF header")
    no, toks = counts
    if len(toks) not in (2, 3):
        raise InputError(f"{name}: line {no}: expected counts 'nV nF nE'")
    n_v = _int(name, no, toks[0], "vertex count")
    n_f = _int(name, no, toks[1], "face count")
    if n_v < 0 or n_f < 0:
        raise InputError(f"{name}: line {no}: negative counts")
    if n_v + n_f > len(data) // 2:  # every vertex / face line takes at least 2 bytes
        raise InputError(
            f"{name}: line {no}: counts {n_v} {n_f} exceed what a {len(data)}-byte file "
            "can hold (truncated file or wrong counts)"
        )
    verts: list[tuple[float, float, float]] = []
    for k in range(n_v):
        item = next(it, None)
        if item is None:
            raise InputError(f"{name}: file ends after {k} of {n_v} vertices")
        no, toks = item
        if len(toks) < 3:
            raise InputError(f"{name}: line {no}: vertex needs 3 coordinates")
        verts.append(_floats(name, no, toks[:3], "vertex"))
    faces: list[tuple[int, int, int]] = []
    for k in range(n_f):
        item = next(it, None)
        if item is None:
            raise InputError(f"{name}: file ends after {k} of {n_f} faces")
        no, toks = item
        size = _int(name, no, toks[0], "face size")
        if size != 3:
            raise _polygon_error(name, no, size)
        if len(toks) < 4:
            raise InputError(f"{name}: line {no}: face lists fewer than 3 vertices")
        tri = [_int(name, no, t, "face vertex index") for t in toks[1:4]]
        for i in tri:
            if not 0 <= i < n_v:
                raise InputError(
                    f"{name}: line {no}: face vertex index {i} is out of range [0, {n_v - 1}]"
                )
        faces.append((tri[0], tri[1], tri[2]))
    extra = next(it, None)
    if extra is not None:
        raise InputError(f"{name}: line {extra[0]}: data after the {n_v} vertices and {n_f} "
                         "faces the header declares (wrong counts?)")  # fmt: skip
    return _arrays(verts, faces)


_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x1f\x7f]")


def _check_text(name: str, ext: str, data: bytes) -> None:
    """OBJ and OFF are text formats: binary data is refused as such, with its offset."""
    m = _CONTROL.search(data, 0, 1 << 16)
    if m is not None:
        raise InputError(
            f"{name}: not a text {ext[1:].upper()} file (binary byte 0x{data[m.start()]:02x} "
            f"at offset {m.start()})"
        )


def load_mesh(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh from an OBJ, OFF or PLY file.

    Parameters
    ----------
    path : str or PathLike
        Mesh file; the extension (case-insensitive) selects the format.

    Returns
    -------
    V : numpy.ndarray
        ``(nV, 3)`` float64 vertex positions.
    F : numpy.ndarray
        ``(nF, 3)`` int64 triangles, 0-based, in file order.

    Raises
    ------
    InputError
        Missing file, not a regular file, too large, unsupported extension, empty or
        unreadable file, non-triangle faces, bad numbers or indices (with the line).
    """
    from polarinterp.io.ply import read_ply

    p = Path(path)
    name = str(p)
    ext = p.suffix.lower()
    if ext not in SUPPORTED_MESH_EXTENSIONS:
        raise InputError(
            f"{name}: unsupported mesh format {p.suffix or '(no extension)'!r}; "
            f"supported: {', '.join(SUPPORTED_MESH_EXTENSIONS)}"
        )
    data = read_input_bytes(p)
    if ext in (".obj", ".off") and data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]  # a UTF-8 byte-order mark (some Windows tools write one): text as usual
    if not data.strip():
        raise InputError(f"{name}: empty file")
    if ext in (".obj", ".off"):
        _check_text(name, ext, data)
    if ext in (".obj", ".off"):
        from polarinterp.io.text_fast import fast_obj, fast_off

        # the common layout by numpy's C parser; anything else, errors included, line by line
        got = (fast_obj if ext == ".obj" else fast_off)(data)
        V, F = got if got is not None else (_parse_obj if ext == ".obj" else _parse_off)(name, data)
    else:
        V, F = read_ply(name, data)
    if V.shape[0] == 0:
        raise InputError(f"{name}: no vertices")
    if F.shape[0] == 0:
        raise InputError(f"{name}: no faces")
    return np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64)


def save_mesh(path: str | os.PathLike[str], V: np.ndarray, F: np.ndarray) -> None:
    """Write a triangle mesh atomically as OBJ, OFF or PLY (by extension).

    Parameters
    ----------
    path : str or PathLike
        Destination; extension ``.obj``, ``.off`` or ``.ply`` (case-insensitive).
    V : numpy.ndarray
        ``(nV, 3)`` vertex positions.
    F : numpy.ndarray
        ``(nF, 3)`` 0-based triangles.

    Raises
    ------
    InputError
        Unsupported extension, wrong shapes, non-finite coordinates or indices out of range.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in SUPPORTED_MESH_EXTENSIONS:
        raise InputError(
            f"{p}: unsupported mesh format {p.suffix or '(no extension)'!r}; "
            f"supported: {', '.join(SUPPORTED_MESH_EXTENSIONS)}"
        )
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise InputError(f"{p}: need V (nV, 3) and F (nF, 3), got {V.shape} and {F.shape}")
    if F.dtype.kind not in "iu":
        raise InputError(f"{p}: F must be integer, got dtype {F.dtype}")
    F = F.astype(np.int64)
    if not np.isfinite(V).all():
        raise InputError(f"{p}: vertex {int(np.argmin(np.isfinite(V).all(axis=1)))} is not finite")
    if F.size and (F.min() < 0 or F.max() >= V.shape[0]):
        raise InputError(f"{p}: face indices out of range [0, {V.shape[0] - 1}]")
    with atomic_write_path(p) as tmp:
        if ext == ".ply":
            from polarinterp.io.ply import write_ply

            with open(tmp, "wb") as fh:
                write_ply(fh, V, F)
        else:
            with open(tmp, "w", encoding="ascii", newline="\n") as fh:
                if ext == ".obj":
                    np.savetxt(fh, V, fmt="v %.17g %.17g %.17g")
                    np.savetxt(fh, F + 1, fmt="f %d %d %d")
                else:
                    fh.write(f"OFF\n{V.shape[0]} {F.shape[0]} 0\n")
                    np.savetxt(fh, V, fmt="%.17g %.17g %.17g")
                    np.savetxt(fh, F, fmt="3 %d %d %d")
