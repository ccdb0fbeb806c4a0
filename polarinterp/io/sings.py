"""Directional's singularity files (``.sings`` / ``.sing``).

Layout (``directional::write_singularities``)::

    N numSings
    vertex index          <- numSings lines; the fractional index is index / N

The reader is tolerant where Directional's own files are sloppy: blank lines and extra
whitespace are ignored, and a line whose two integers are glued by the sign of the second
(Directional's ``fertility.sings`` has ``13405-1``) is read as ``13405 -1``. Anything else
that is not two integers is an :class:`~polarinterp.errors.InputError` naming the file and
the 1-based line, as are a count that does not match the header, negative vertex ids, a
vertex listed twice, and (if ``n_vertices`` is given) vertex ids out of range. An index
of 0 is accepted and kept (it is not a singularity, but it is not ambiguous either).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_write_path

__all__ = ["Singularities", "read_sings", "write_sings"]

# two integers separated by whitespace, or glued where the second one starts with a sign
_PAIR = re.compile(r"\s*([+-]?[0-9]+)(?:\s+|(?=[+-]))([+-]?[0-9]+)\s*")
#: Digits a number of a ``.sings`` file may have (vertex ids and index numerators fit
#: int64; longer ones were int() errors or overflowed numpy's arrays).
_MAX_DIGITS = 18


def _pair(name: str, ln: int, m: re.Match[str]) -> tuple[int, int]:
    for g in (1, 2):
        if len(m.group(g).lstrip("+-")) > _MAX_DIGITS:
            from polarinterp.limits import shown

            raise InputError(f"{name}: line {ln}: {shown(m.group(g))} has more than "
                             f"{_MAX_DIGITS} digits")  # fmt: skip
    return int(m.group(1)), int(m.group(2))


@dataclass(frozen=True)
class Singularities:
    """Singular vertices of an N-RoSy field.

    Attributes
    ----------
    N : int
        Symmetry degree of the field.
    vertices : numpy.ndarray
        ``(k,)`` int64 vertex ids, in file order.
    indices : numpy.ndarray
        ``(k,)`` int64 index numerators (the index is ``indices / N``).
    """

    N: int
    vertices: np.ndarray
    indices: np.ndarray

    def as_dict(self) -> dict[int, int]:
        """``{vertex: index numerator}``."""
        return {int(v): int(i) for v, i in zip(self.vertices, self.indices, strict=True)}


def read_sings(path: str | os.PathLike[str], *, n_vertices: int | None = None) -> Singularities:
    """Read a Directional singularity file.

    Parameters
    ----------
    path : str or PathLike
        The ``.sings`` / ``.sing`` file.
    n_vertices : int, optional
        Number of mesh vertices; when given, vertex ids must be in ``[0, n_vertices)``.

    Returns
    -------
    Singularities
        ``N``, ``vertices`` ``(k,)`` and ``indices`` ``(k,)``.

    Raises
    ------
    InputError
        For a missing file, a bad header, an unparseable line, a count mismatch, a
        negative, repeated or out-of-range vertex; names the file and line.
    """
    from polarinterp.io.files import read_input_bytes

    p = Path(path)
    name = str(p)
    data = read_input_bytes(p)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{name}: line {line}: not UTF-8 text (byte {exc.start})") from None
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    if not numbered:
        raise InputError(f"{name}: empty file, expected a header line 'N numSings'")
    hline, head = numbered[0]
    m = _PAIR.fullmatch(head)
    if m is None:
        raise InputError(
            f"{name}: line {hline}: expected the header 'N numSings' (two integers), "
            f"got {head.strip()[:60]!r}"
        )
    N, count = _pair(name, hline, m)
    from polarinterp.field.nrosy import MAX_N

    if not 1 <= N <= MAX_N or count < 0:
        raise InputError(
            f"{name}: line {hline}: header needs 1 <= N <= {MAX_N} and numSings >= 0, got "
            f"{N} {count}"
        )
    body = numbered[1:]
    verts: list[int] = []
    idx: list[int] = []
    seen: dict[int, int] = {}
    for ln, text_line in body:
        if len(verts) == count:
            raise InputError(
                f"{name}: line {ln}: extra line, the header says {count} singularities"
            )
        m = _PAIR.fullmatch(text_line)
        if m is None:
            raise InputError(
                f"{name}: line {ln}: expected 'vertex index' (two integers), "
                f"got {text_line.strip()[:60]!r}"
            )
        v, i = _pair(name, ln, m)
        if v < 0:
            raise InputError(f"{name}: line {ln}: vertex id {v} is negative")
        if n_vertices is not None and v >= n_vertices:
            raise InputError(
                f"{name}: line {ln}: vertex {v} is out of range, the mesh has {n_vertices} vertices"
            )
        if v in seen:
            raise InputError(f"{name}: line {ln}: vertex {v} is listed twice (also line {seen[v]})")
        seen[v] = ln
        verts.append(v)
        idx.append(i)
    if len(verts) < count:
        raise InputError(
            f"{name}: the header says {count} singularities but the file has {len(verts)}"
        )
    return Singularities(
        N=N, vertices=np.array(verts, dtype=np.int64), indices=np.array(idx, dtype=np.int64)
    )


def write_sings(
    path: str | os.PathLike[str], N: int, vertices: np.ndarray, indices: np.ndarray
) -> None:
    """Write a Directional singularity file atomically.

    Parameters
    ----------
    path : str or PathLike
        Destination.
    N : int
        Symmetry degree (``>= 1``).
    vertices : array_like
        ``(k,)`` integer vertex ids.
    indices : array_like
        ``(k,)`` integer index numerators.

    Raises
    ------
    InputError
        If ``N < 1``, the arrays are not 1-D integer arrays of equal length, or a vertex
        id is negative.
    """
    v = np.asarray(vertices)
    i = np.asarray(indices)
    if int(N) != N or N < 1:
        raise InputError(f"{path}: N must be an integer >= 1, got {N}")
    if v.ndim != 1 or i.ndim != 1 or v.shape != i.shape:
        raise InputError(
            f"{path}: vertices and indices must be 1-D of equal length, got {v.shape}, {i.shape}"
        )
    for arr, what in ((v, "vertices"), (i, "indices")):
        if arr.size and arr.dtype.kind not in "iu":
            if arr.dtype.kind != "f" or not np.all(np.round(arr) == arr):
                raise InputError(f"{path}: {what} must be integers, got dtype {arr.dtype}")
    v = v.astype(np.int64)
    i = i.astype(np.int64)
    if (v < 0).any():
        raise InputError(f"{path}: vertex id {int(v[v < 0][0])} is negative")
    lines = [f"{int(N)} {v.size}"] + [
        f"{a} {b}" for a, b in zip(v.tolist(), i.tolist(), strict=True)
    ]
    with atomic_write_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
