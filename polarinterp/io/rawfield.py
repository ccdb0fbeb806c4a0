"""Directional's ``.rawfield`` format for face-based N-vector fields.

Layout (as written by ``directional::write_raw_field``)::

    N nF
    x0 y0 z0 x1 y1 z1 ... x(N-1) y(N-1) z(N-1)      <- face 0
    ...                                              <- nF rows in all

Every row holds the ``N`` vectors of one face, one after the other. Blank lines are
ignored (a trailing newline is normal); every error names the file and the 1-based line.

Checks against the mesh (when ``normals`` are given), per row, all relative to the length
``|v0|`` of the row's first vector and with one tolerance ``tol``:

- tangency: ``|v_k . n| / |v_k| < tol`` for every ``k``;
- equal lengths: ``| |v_k| - |v0| | / |v0| < tol``;
- CCW rotational symmetry: ``|v_k - R(2 pi k / N) v0| / |v0| < tol``, where ``R`` rotates
  about the unit face normal ``n`` (right-hand rule, i.e. CCW seen from the side ``n``
  points to).

The default ``tol = 1e-4`` was chosen from Directional's own files: they are written
with 6 significant digits, and ``bumpy``, ``lilium`` and ``rockerarm`` (with normals of
their meshes) have worst-case errors of 0.8e-6 (tangency), 1.4e-6 (lengths) and 1.4e-6
(rotation), so ``1e-4`` leaves a margin of ~70x while catching any real mistake (a
vector out of order is off by ``O(1)``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_write_path

__all__ = ["DEFAULT_TOL", "RawField", "check_nrosy_rows", "read_rawfield", "write_rawfield"]

DEFAULT_TOL: float = 1e-4
"""Relative tolerance of the tangency / symmetry checks (see the module docstring)."""


@dataclass(frozen=True)
class RawField:
    """A face-based N-vector field read from a ``.rawfield`` file.

    Attributes
    ----------
    N : int
        Number of vectors per face.
    vectors : numpy.ndarray
        ``(nF, N, 3)`` float64; ``vectors[f, k]`` is the ``k``-th vector of face ``f``.
    """

    N: int
    vectors: np.ndarray

    @property
    def n_faces(self) -> int:
        """Number of faces (rows)."""
        return int(self.vectors.shape[0])

    @property
    def representative(self) -> np.ndarray:
        """``(nF, 3)`` first vector of every face."""
        return self.vectors[:, 0, :]


def check_nrosy_rows(
    vectors: np.ndarray, normals: np.ndarray, tol: float = DEFAULT_TOL
) -> tuple[int, str] | None:
    """Find the first face whose N vectors are not a tangent, CCW, symmetric N-RoSy.

    Parameters
    ----------
    vectors : numpy.ndarray
        ``(nF, N, 3)`` vectors per face.
    normals : numpy.ndarray
        ``(nF, 3)`` face normals (need not be unit length).
    tol : float
        Relative tolerance (see the module docstring).

    Returns
    -------
    tuple of (int, str) or None
        ``(face, reason)`` of the first offending face, or ``None`` if all pass.
    """
    nF, N, _ = vectors.shape
    nrm = np.linalg.norm(normals, axis=1)
    n = normals / np.where(nrm > 0, nrm, 1.0)[:, None]
    lens = np.linalg.norm(vectors, axis=2)  # (nF, N)
    l0 = lens[:, 0]
    reasons: list[tuple[np.ndarray, str]] = []
    zero = ~(lens > 0).all(axis=1)
    reasons.append((zero, "has a zero vector"))
    safe = np.where(lens > 0, lens, 1.0)
    safe0 = safe[:, 0]
    tang = np.abs(np.einsum("fkx,fx->fk", vectors, n)) / safe
    reasons.append(((tang >= tol).any(axis=1), "is not tangent to the face (|v.n|/|v| >= tol)"))
    if N > 1:
        rel = np.abs(lens - l0[:, None]) / safe0[:, None]
        reasons.append(((rel >= tol).any(axis=1), "has vectors of unequal length"))
        v0 = vectors[:, 0, :]
        v0 = v0 - np.einsum("fx,fx->f", v0, n)[:, None] * n
        nxv0 = np.cross(n, v0)
        worst = np.zeros(nF)
        for k in range(1, N):
            a = 2.0 * np.pi * k / N
            rk = np.cos(a) * v0 + np.sin(a) * nxv0
            worst = np.maximum(worst, np.linalg.norm(vectors[:, k, :] - rk, axis=1) / safe0)
        reasons.append(
            (worst >= tol, f"is not {N} vectors rotated CCW by 2*pi/{N} about the face normal")
        )
    first = nF
    why = ""
    for mask, text in reasons:  # report the first face; among its problems, the first listed
        if mask.any():
            f = int(np.argmax(mask))
            if f < first:
                first, why = f, text
    return None if first == nF else (first, why)


def _parse_int(tok: str) -> int | None:
    try:
        return int(tok)
    except ValueError:
        return None


def read_rawfield(
    path: str | os.PathLike[str],
    *,
    normals: np.ndarray | None = None,
    n_faces: int | None = None,
    tol: float = DEFAULT_TOL,
) -> RawField:
    """Read a Directional ``.rawfield`` file.

    Parameters
    ----------
    path : str or PathLike
        The file.
    normals : numpy.ndarray, optional
        ``(nF, 3)`` face normals of the mesh; when given, every row is checked to be a
        tangent, equal-length, CCW set of ``N`` vectors at ``2 pi / N`` (see module
        docstring), and ``nF`` must match.
    n_faces : int, optional
        Expected number of faces (rows); defaults to ``len(normals)`` when given.
    tol : float, default :data:`DEFAULT_TOL`
        Relative tolerance of the row checks.

    Returns
    -------
    RawField
        ``N`` and ``vectors`` ``(nF, N, 3)``.

    Raises
    ------
    InputError
        Missing file or header, a bad number, a row with the wrong number of values,
        the wrong number of rows, an ``nF`` that does not match the mesh, or a row that
        fails the checks; the message names the file and the 1-based line.
    """
    from polarinterp.io.field_npz import MAX_VECTOR_COMPONENT
    from polarinterp.io.files import read_input_bytes

    p = Path(path)
    name = str(p)
    data = read_input_bytes(p)
    try:
        text = data.decode("utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{name}: line {line}: not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines()
    if "_" in text:  # Python reads 1_0 as 10; no number of this format has one
        at = next(i for i, ln in enumerate(lines) if "_" in ln)
        tok = next(t for t in lines[at].split() if "_" in t)
        raise InputError(f"{name}: line {at + 1}: {tok[:30]!r} is not a number")
    numbered = [(i + 1, ln.split()) for i, ln in enumerate(lines) if ln.strip()]
    for no, toks in numbered:
        if toks[0].startswith("#"):
            raise InputError(f"{name}: line {no}: a comment; Directional's rawfield format has "
                             "none (remove the line)")  # fmt: skip
    if not numbered:
        raise InputError(f"{name}: empty file, expected a header line 'N nF'")
    hline, head = numbered[0]
    n_val = _parse_int(head[0]) if len(head) == 2 else None
    f_val = _parse_int(head[1]) if len(head) == 2 else None
    if n_val is None or f_val is None:
        raise InputError(
            f"{name}: line {hline}: expected the header 'N nF' (two integers), "
            f"got {' '.join(head)[:60]!r}"
        )
    N, nF = n_val, f_val
    if not 1 <= N <= 64 or nF < 0:
        raise InputError(
            f"{name}: line {hline}: header needs 1 <= N <= 64 and nF >= 0, got {N} {nF}"
        )
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.ndim != 2 or normals.shape[1] != 3:
            raise InputError(f"normals must have shape (nF, 3), got {normals.shape}")
        if n_faces is None:
            n_faces = normals.shape[0]
        elif normals.shape[0] != n_faces:
            raise InputError(f"normals has {normals.shape[0]} rows but n_faces is {n_faces}")
    if n_faces is not None and nF != n_faces:
        raise InputError(f"{name}: line {hline}: header says {nF} faces but the mesh has {n_faces}")
    rows = numbered[1:]
    width = 3 * N
    for ln, toks in rows[:nF]:
        if len(toks) != width:
            raise InputError(f"{name}: line {ln} has {len(toks)} numbers, expected 3N = {width}")
    if len(rows) != nF:
        if len(rows) < nF:
            raise InputError(
                f"{name}: header says {nF} rows but the file has {len(rows)} "
                f"(ends at line {len(lines)})"
            )
        raise InputError(f"{name}: line {rows[nF][0]}: extra row, header says {nF} rows")
    try:
        flat = np.array([t for _, toks in rows for t in toks], dtype=np.float64)
    except ValueError:
        for ln, toks in rows:
            for t in toks:
                try:
                    float(t)
                except ValueError:
                    raise InputError(f"{name}: line {ln}: {t!r} is not a number") from None
        raise InputError(f"{name}: cannot parse the numbers of the field rows") from None
    vectors = flat.reshape(nF, N, 3) if nF else np.zeros((0, N, 3))
    finite = np.isfinite(vectors).all(axis=(1, 2))
    if not finite.all():
        r = int(np.argmin(finite))
        raise InputError(f"{name}: line {rows[r][0]} has a non-finite number")
    big = (np.abs(vectors) > MAX_VECTOR_COMPONENT).any(axis=(1, 2))
    if big.any():
        r = int(np.argmax(big))
        raise InputError(
            f"{name}: line {rows[r][0]} has a component beyond {MAX_VECTOR_COMPONENT:g} in "
            "absolute value (rescale the field)"
        )
    if normals is not None:
        bad = check_nrosy_rows(vectors, normals, tol)
        if bad is not None:
            r, why = bad
            raise InputError(f"{name}: line {rows[r][0]} (face {r}) {why} (tol {tol:g})")
    return RawField(N=N, vectors=vectors)


def write_rawfield(
    path: str | os.PathLike[str], vectors: np.ndarray, *, overwrite: bool = True
) -> None:
    """Write a face field in Directional's ``.rawfield`` format, atomically.

    Parameters
    ----------
    path : str or PathLike
        Destination file.
    vectors : numpy.ndarray
        ``(nF, N, 3)`` vectors per face (``(nF, 3)`` is taken as ``N = 1``).
    overwrite : bool, default True
        Replace an existing file (else :class:`~polarinterp.errors.OutputError`).

    Raises
    ------
    InputError
        If ``vectors`` has the wrong shape or contains non-finite values.

    Notes
    -----
    Numbers are written with ``%.17g`` (exact round trip of float64), space-separated,
    one face per line, which Directional's ``read_raw_field`` reads.
    """
    X = np.asarray(vectors, dtype=np.float64)
    if X.ndim == 2 and X.shape[1] == 3:
        X = X[:, None, :]
    if X.ndim != 3 or X.shape[2] != 3 or X.shape[1] < 1:
        raise InputError(f"{path}: vectors must have shape (nF, N, 3), got {X.shape}")
    if not np.isfinite(X).all():
        f = int(np.argmin(np.isfinite(X).all(axis=(1, 2))))
        raise InputError(f"{path}: face {f} has a non-finite vector component")
    nF, N, _ = X.shape
    with (
        atomic_write_path(path, overwrite=overwrite) as tmp,
        open(tmp, "w", encoding="utf-8", newline="\n") as fh,
    ):
        fh.write(f"{N} {nF}\n")
        if nF:
            np.savetxt(fh, X.reshape(nF, 3 * N), fmt="%.17g", delimiter=" ")
