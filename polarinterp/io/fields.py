"""Load and save :class:`~polarinterp.field.NRoSyField` objects by file suffix.

``.rawfield`` (Directional: all N vectors per face, checked against the mesh) and
``.npz`` (``N``, representative ``vectors`` and optional ``magnitudes``). The
representative of a ``.rawfield`` row is its first vector.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field.nrosy import NRoSyField
from polarinterp.io.field_npz import read_field_npz, write_field_npz
from polarinterp.io.rawfield import read_rawfield, write_rawfield
from polarinterp.mesh import TriMesh

FIELD_SUFFIXES = (".rawfield", ".npz")


def _suffix(path: Path) -> str:
    s = path.suffix.lower()
    if s not in FIELD_SUFFIXES:
        raise InputError(
            f"{path}: unsupported field format {s or '(none)'!r}; use one of "
            + ", ".join(FIELD_SUFFIXES)
        )
    return s


def load_field(
    mesh: TriMesh,
    path: str | os.PathLike[str],
    N: int | None = None,
    *,
    frame: int | None = None,
) -> NRoSyField:
    """Read a face field for ``mesh``.

    Parameters
    ----------
    N : int, optional
        Expected symmetry order; a file with another ``N`` is an :class:`InputError`.
    frame : int, optional
        For a ``polarinterp run`` ``field.npz``: which frame (default: the last).
    """
    return load_field_frame(mesh, path, N, frame=frame)[0]


def load_field_frame(
    mesh: TriMesh,
    path: str | os.PathLike[str],
    N: int | None = None,
    *,
    frame: int | None = None,
) -> tuple[NRoSyField, int | None, int]:
    """:func:`load_field`, and which frame of how many the file held.

    Returns
    -------
    field : NRoSyField
    frame : int or None
        The frame read from a ``polarinterp run`` ``field.npz`` (from 0); ``None`` for a
        one-field file.
    frames : int
        The file's number of frames (1 for a one-field file).
    """
    p = Path(path)
    which, count = None, 1
    if _suffix(p) == ".rawfield":
        if frame is not None:
            raise InputError(f"{p}: 'frame' applies to .npz files only")
        raw = read_rawfield(p, normals=mesh.face_normals, n_faces=mesh.n_faces)
        fN, vec, mag = raw.N, raw.representative, None
    else:
        rec = read_field_npz(p, frame=frame)
        if rec.vectors.shape[0] != mesh.n_faces:
            raise InputError(
                f"{p}: key 'vectors' has {rec.vectors.shape[0]} rows but the mesh has "
                f"{mesh.n_faces} faces"
            )
        _check_stored_mesh(p, rec.V, rec.F, mesh)
        fN, vec, mag = rec.N, rec.vectors, rec.magnitudes
        which, count = rec.frame, rec.frames
    if N is not None and fN != N:
        raise InputError(f"{p}: field has N={fN}, expected N={N}")
    field = NRoSyField.from_vectors(mesh, fN, vec, source=str(p))
    if mag is not None:
        field = NRoSyField(fN, field.angles, np.asarray(mag, dtype=float))
    return field, which, count


def _check_stored_mesh(p: Path, V: np.ndarray | None, F: np.ndarray | None, mesh: TriMesh) -> None:
    """An ``.npz`` that stores its mesh (``V``, ``F``: what ``design``/``run`` write) must
    be of ``mesh``: the same faces in the same order, the same vertices to 1e-6 of its size
    (float32 rounding of the same file passes). A
    field of a rotated or renumbered copy of the mesh has the same face count but means
    another field (its vectors would be projected onto the wrong faces)."""
    where = mesh.source or "the mesh"
    if F is not None:
        if F.shape != mesh.F.shape or not np.array_equal(F, mesh.F):
            bad = (int(np.flatnonzero((F != mesh.F).any(axis=1))[0]) if F.shape == mesh.F.shape
                   else None)  # fmt: skip
            at = f" (face {bad} differs)" if bad is not None else f" ({F.shape[0]} faces)"
            raise InputError(f"{p}: the field was stored with another mesh than {where}: its "
                             f"faces differ{at}")  # fmt: skip
    if V is not None:
        scale = float(np.ptp(mesh.V, axis=0).max()) or 1.0
        if V.shape != mesh.V.shape or not np.allclose(V, mesh.V, rtol=0.0, atol=1e-6 * scale):
            raise InputError(f"{p}: the field was stored with another mesh than {where}: its "
                             "vertices differ (a moved, scaled or renumbered copy?)")  # fmt: skip


def check_field_path(path: str | os.PathLike[str]) -> str:
    """The field format (``".rawfield"`` / ``".npz"``) of ``path``, or :class:`InputError`."""
    return _suffix(Path(path))


def save_field(
    mesh: TriMesh, field: NRoSyField, path: str | os.PathLike[str], *, overwrite: bool = True
) -> None:
    """Write ``field`` atomically as ``.rawfield`` (all N vectors) or ``.npz``.

    ``overwrite=False`` refuses an existing file (:func:`polarinterp.io.atomic.check_destination`).
    """
    p = Path(path)
    if _suffix(p) == ".rawfield":
        write_rawfield(p, field.all_vectors(mesh), overwrite=overwrite)
    else:
        unit = NRoSyField(field.N, field.angles, np.ones_like(field.magnitudes))
        write_field_npz(
            p,
            field.N,
            unit.vectors(mesh),
            magnitudes=field.magnitudes,
            V=mesh.V,
            F=mesh.F,
            overwrite=overwrite,
        )
