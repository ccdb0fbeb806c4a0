"""Reading and writing triangle meshes (OBJ, OFF, PLY): one concept, one module.

:func:`load_mesh` reads with libigl's ``read_triangle_mesh`` but first scans the file
itself, because libigl silently misreads several kinds of broken input (checked with the
libigl 2.6 python bindings):

- polygons (quads, ...) are fan-triangulated in OBJ and OFF files: the face numbering
  then no longer matches per-face field files, so non-triangle faces are **refused**
  (with the line), as are 1- and 2-vertex faces, which libigl drops silently;
- OBJ face index ``0`` becomes ``-1``; OFF indices out of range are kept; both refused;
- a truncated PLY file can abort the whole process inside libigl; the scan checks that
  the declared vertices and faces are present before libigl sees the file;
- libigl prints warnings (one line per ignored OBJ line) on the C-level stdout/stderr;
  they are captured, and shown only in the message when libigl fails.

OBJ lines other than ``v`` and ``f`` (``vt``, ``vn``, ``g``, ``o``, ``s``, ``usemtl``,
``mtllib``, ``l``, ``p`` and non-standard ones such as the ``c`` cone and ``sm`` seam lines
of ``igea.obj``) are ignored, as libigl ignores them; texture/normal references in faces
(``f 1/2/3 ...``) are fine. After reading, the vertex and face counts libigl returns are
compared with the counts of the scan, so a file libigl misread cannot pass.
:func:`load_mesh` does not check manifoldness etc.: use
:func:`polarinterp.mesh.validate.validate_mesh` on the result.

:func:`save_mesh` writes atomically: OBJ and OFF as text with ``%.17g`` (exact round
trip), PLY as binary little-endian via libigl (its ASCII PLY writer keeps only 6 digits).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_write_path

__all__ = ["SUPPORTED_MESH_EXTENSIONS", "load_mesh", "save_mesh"]

SUPPORTED_MESH_EXTENSIONS: tuple[str, ...] = (".obj", ".off", ".ply")

try:  # C runtime, to flush libigl's buffered printf output before restoring fds
    _LIBC: ctypes.CDLL | None = ctypes.CDLL(None)
except OSError:  # pragma: no cover - non-POSIX
    _LIBC = None


@contextlib.contextmanager
def _capture_c_output() -> Iterator[list[str]]:
    """Redirect the process-level stdout/stderr (fds 1, 2) into a buffer.

    Yields a list that receives the captured text (one string) when the block exits.
    If the file descriptors cannot be duplicated (closed in a daemon, say), the block
    runs without capturing.
    """
    out: list[str] = []
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:
        yield out
        return
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield out
        finally:
            if _LIBC is not None:
                _LIBC.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            out.append(sink.read().decode("utf-8", errors="replace"))


def _line_iter(data: bytes) -> Iterator[tuple[int, list[bytes]]]:
    """``(1-based line number, tokens)`` of the non-blank, non-comment lines."""
    for no, raw in enumerate(data.splitlines(), start=1):
        line = raw.split(b"#", 1)[0]
        toks = line.split()
        if toks:
            yield no, toks


def _floats(name: str, no: int, toks: list[bytes], what: str) -> None:
    try:
        vals = [float(t) for t in toks]
    except ValueError:
        raise InputError(
            f"{name}: line {no}: {what} coordinates are not numbers: "
            f"{b' '.join(toks).decode(errors='replace')[:60]!r}"
        ) from None
    if not all(math.isfinite(x) for x in vals):
        raise InputError(f"{name}: line {no}: {what} has a non-finite coordinate")


def _polygon_error(name: str, no: int, k: int) -> InputError:
    return InputError(
        f"{name}: line {no}: face has {k} vertices; only triangles are supported "
        "(triangulating would renumber faces and break per-face field files)"
    )


def _scan_obj(name: str, data: bytes) -> tuple[int, int]:
    n_v = 0
    n_f = 0
    forward: list[tuple[int, int]] = []  # (line, index) referring past the vertices so far
    for no, toks in _line_iter(data):
        kind = toks[0]
        if kind == b"v":
            if len(toks) < 4:
                raise InputError(f"{name}: line {no}: vertex needs 3 coordinates")
            _floats(name, no, toks[1:4], "vertex")
            n_v += 1
        elif kind == b"f":
            if len(toks) != 4:
                raise _polygon_error(name, no, len(toks) - 1)
            for t in toks[1:]:
                try:
                    i = int(t.split(b"/", 1)[0])
                except ValueError:
                    raise InputError(
                        f"{name}: line {no}: bad face vertex reference "
                        f"{t.decode(errors='replace')!r}"
                    ) from None
                if i == 0 or -i > n_v:
                    raise InputError(
                        f"{name}: line {no}: face vertex index {i} is out of range "
                        f"({n_v} vertices before this line; OBJ indices start at 1)"
                    )
                if i > n_v:
                    forward.append((no, i))
            n_f += 1
    for no, i in forward:
        if i > n_v:
            raise InputError(
                f"{name}: line {no}: face vertex index {i} is out of range "
                f"(the file has {n_v} vertices)"
            )
    return n_v, n_f


_OFF_HEADERS = (b"OFF", b"NOFF", b"COFF", b"CNOFF", b"NCOFF")


def _scan_off(name: str, data: bytes) -> tuple[int, int]:
    it = _line_iter(data)
    first = next(it, None)
    if first is None:
        raise InputError(f"{name}: empty file")
    no, toks = first
    if toks[0] not in _OFF_HEADERS:
        raise InputError(f"{name}: line {no}: expected 'OFF' header, got {toks[0][:20]!r}")
    if len(toks) > 1:
        raise InputError(
            f"{name}: line {no}: put the counts on the line after {toks[0].decode()!r} "
            "(libigl cannot read them on the header line)"
        )
    counts = next(it, None)
    if counts is None:
        raise InputError(f"{name}: missing the 'nV nF nE' counts line after the OFF header")
    no, toks = counts
    try:
        n_v, n_f = int(toks[0]), int(toks[1])
    except (ValueError, IndexError):
        raise InputError(f"{name}: line {no}: expected counts 'nV nF nE'") from None
    if n_v < 0 or n_f < 0:
        raise InputError(f"{name}: line {no}: negative counts")
    for k in range(n_v):
        item = next(it, None)
        if item is None:
            raise InputError(f"{name}: file ends after {k} of {n_v} vertices")
        no, toks = item
        if len(toks) < 3:
            raise InputError(f"{name}: line {no}: vertex needs 3 coordinates")
        _floats(name, no, toks[:3], "vertex")
    for k in range(n_f):
        item = next(it, None)
        if item is None:
            raise InputError(f"{name}: file ends after {k} of {n_f} faces")
        no, toks = item
        try:
            vals = [int(t) for t in toks]
        except ValueError:
            raise InputError(f"{name}: line {no}: face entries must be integers") from None
        if vals[0] != 3:
            raise _polygon_error(name, no, vals[0])
        if len(vals) < 4:
            raise InputError(f"{name}: line {no}: face lists fewer than 3 vertices")
        for i in vals[1:4]:
            if not 0 <= i < n_v:
                raise InputError(
                    f"{name}: line {no}: face vertex index {i} is out of range [0, {n_v - 1}]"
                )
    return n_v, n_f


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def _scan_ply(name: str, data: bytes) -> tuple[int, int]:
    end = re.search(rb"end_header[ \t]*\r?\n", data)
    if not data.startswith(b"ply") or end is None:
        raise InputError(f"{name}: not a PLY file (missing 'ply' or 'end_header')")
    header = data[: end.start()].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str, str | None, str | None]]]] = []
    for no, line in enumerate(header, start=1):
        toks = line.split()
        if not toks or toks[0] in ("ply", "comment", "obj_info"):
            continue
        if toks[0] == "format" and len(toks) >= 2:
            fmt = toks[1]
        elif toks[0] == "element" and len(toks) == 3:
            try:
                elements.append((toks[1], int(toks[2]), []))
            except ValueError:
                raise InputError(f"{name}: header line {no}: bad element count") from None
        elif toks[0] == "property" and elements:
            if len(toks) == 5 and toks[1] == "list":
                elements[-1][2].append((toks[4], "list", toks[2], toks[3]))
            elif len(toks) == 3:
                elements[-1][2].append((toks[2], toks[1], None, None))
            else:
                raise InputError(f"{name}: header line {no}: bad property line")
        else:
            raise InputError(f"{name}: header line {no}: unexpected {line.strip()[:40]!r}")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"{name}: unsupported PLY format {fmt!r}")
    names = [e[0] for e in elements]
    if "vertex" not in names or "face" not in names:
        raise InputError(f"{name}: PLY header needs 'element vertex' and 'element face'")
    vert = elements[names.index("vertex")]
    face = elements[names.index("face")]
    if not {"x", "y", "z"} <= {p[0] for p in vert[2]}:
        raise InputError(f"{name}: PLY vertex element lacks x, y, z properties")
    lists = [p for p in face[2] if p[1] == "list"]
    if not lists or lists[0][0] not in ("vertex_indices", "vertex_index"):
        raise InputError(f"{name}: PLY face element lacks a 'vertex_indices' list property")
    n_v, n_f = vert[1], face[1]
    body = data[end.end() :]
    if fmt == "ascii":
        _scan_ply_ascii(name, body, len(header) + 2, elements)  # + the end_header line
    else:
        _scan_ply_binary(name, body, fmt, elements)
    return n_v, n_f


def _scan_ply_ascii(
    name: str,
    body: bytes,
    first_line: int,
    elements: list[tuple[str, int, list[tuple[str, str, str | None, str | None]]]],
) -> None:
    lines = [(no, raw.split()) for no, raw in enumerate(body.splitlines(), start=first_line)]
    lines = [(no, t) for no, t in lines if t]
    pos = 0
    n_v = next(e[1] for e in elements if e[0] == "vertex")
    for ename, count, props in elements:
        if ename not in ("vertex", "face"):
            pos += count  # one line per element
            continue
        if pos + count > len(lines):
            raise InputError(
                f"{name}: file ends inside the {ename} data "
                f"({max(0, len(lines) - pos)} of {count} {ename} lines present)"
            )
        if ename == "face":
            li = next(i for i, p in enumerate(props) if p[1] == "list")
            if any(p[1] == "list" for p in props[:li]):
                continue  # cannot locate the list reliably; libigl's counts are checked later
            for no, toks in lines[pos : pos + count]:
                try:
                    k = int(toks[li])
                    idx = [int(t) for t in toks[li + 1 : li + 1 + k]]
                except (ValueError, IndexError):
                    raise InputError(f"{name}: line {no}: bad face line") from None
                if k != 3:
                    raise _polygon_error(name, no, k)
                if len(idx) != 3 or not all(0 <= i < n_v for i in idx):
                    raise InputError(f"{name}: line {no}: face vertex index out of range")
        else:
            for no, toks in lines[pos : pos + count]:
                if len(toks) < len(props):
                    raise InputError(f"{name}: line {no}: vertex line has too few values")
        pos += count


def _scan_ply_binary(
    name: str,
    body: bytes,
    fmt: str,
    elements: list[tuple[str, int, list[tuple[str, str, str | None, str | None]]]],
) -> None:
    bo = "<" if fmt == "binary_little_endian" else ">"
    offset = 0
    n_v = next(e[1] for e in elements if e[0] == "vertex")
    for ename, count, props in elements:
        if any(p[1] == "list" for p in props) and ename != "face":
            return  # unknown variable-size element: rely on libigl's counts
        if ename == "face":
            if len(props) != 1 or props[0][1] != "list":
                return
            ctype, itype = props[0][2], props[0][3]
            if ctype not in _PLY_TYPES or itype not in _PLY_TYPES:
                raise InputError(f"{name}: unknown PLY list types {ctype!r}, {itype!r}")
            dt = np.dtype([("k", bo + _PLY_TYPES[ctype]), ("i", bo + _PLY_TYPES[itype], (3,))])
            need = offset + count * dt.itemsize
            avail = (len(body) - offset) // dt.itemsize
            rows = np.frombuffer(body, dtype=dt, count=min(count, max(avail, 0)), offset=offset)
            bad_k = np.flatnonzero(rows["k"] != 3)
            if bad_k.size:
                raise InputError(
                    f"{name}: face {int(bad_k[0])} has {int(rows['k'][bad_k[0]])} vertices; "
                    "only triangles are supported"
                )
            if len(body) < need:
                raise InputError(f"{name}: file ends inside the face data ({avail} of {count})")
            idx = rows["i"]
            bad = np.flatnonzero(((idx < 0) | (idx >= n_v)).any(axis=1))
            if bad.size:
                raise InputError(f"{name}: face {int(bad[0])} has a vertex index out of range")
            offset = need
        else:
            for p in props:
                if p[1] not in _PLY_TYPES:
                    raise InputError(f"{name}: unknown PLY property type {p[1]!r}")
            size = sum(np.dtype(_PLY_TYPES[p[1]]).itemsize for p in props)
            offset += count * size
            if len(body) < offset:
                raise InputError(f"{name}: file ends inside the {ename} data")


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
        Missing file, unsupported extension, empty or unreadable file, non-triangle
        faces, bad numbers or indices (with the line), or a file libigl reads
        differently from its declared content.
    """
    p = Path(path)
    name = str(p)
    ext = p.suffix.lower()
    if ext not in SUPPORTED_MESH_EXTENSIONS:
        raise InputError(
            f"{name}: unsupported mesh format {p.suffix or '(no extension)'!r}; "
            f"supported: {', '.join(SUPPORTED_MESH_EXTENSIONS)}"
        )
    if not p.exists():
        raise InputError(f"{name}: file not found")
    if not p.is_file():
        raise InputError(f"{name}: not a regular file")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror})") from None
    if not data.strip():
        raise InputError(f"{name}: empty file")
    if ext == ".obj":
        n_v, n_f = _scan_obj(name, data)
    elif ext == ".off":
        n_v, n_f = _scan_off(name, data)
    else:
        n_v, n_f = _scan_ply(name, data)
    if n_v == 0:
        raise InputError(f"{name}: no vertices")
    if n_f == 0:
        raise InputError(f"{name}: no faces")

    import igl  # local: importing libigl is slow and not needed for writing OBJ/OFF

    with _capture_c_output() as captured:
        try:
            V, F = igl.read_triangle_mesh(str(p))
            err = None
        except (RuntimeError, ValueError) as exc:
            err = str(exc)
    if err is not None:
        detail = " ".join(captured[0].split())[:200] if captured else ""
        raise InputError(f"{name}: libigl could not read the file ({detail or err})")
    V = np.asarray(V)
    F = np.asarray(F)
    if F.ndim != 2 or (F.size and F.shape[1] != 3):
        raise InputError(f"{name}: the file has non-triangle faces; only triangles are supported")
    if V.shape[0] != n_v or F.shape[0] != n_f:
        raise InputError(
            f"{name}: libigl read {V.shape[0]} vertices and {F.shape[0]} faces but the file "
            f"declares {n_v} and {n_f}; refusing a misread file"
        )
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
            import igl

            with _capture_c_output():
                igl.write_triangle_mesh(str(tmp), V, F, igl.FileEncoding.Binary)
        else:
            with open(tmp, "w", encoding="ascii", newline="\n") as fh:
                if ext == ".obj":
                    np.savetxt(fh, V, fmt="v %.17g %.17g %.17g")
                    np.savetxt(fh, F + 1, fmt="f %d %d %d")
                else:
                    fh.write(f"OFF\n{V.shape[0]} {F.shape[0]} 0\n")
                    np.savetxt(fh, V, fmt="%.17g %.17g %.17g")
                    np.savetxt(fh, F, fmt="3 %d %d %d")
