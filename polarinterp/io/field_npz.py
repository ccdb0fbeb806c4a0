"""``.npz`` files holding one face-based N-RoSy field (and optionally its mesh).

Keys:

============== =========== ==================================================
key            shape       meaning
============== =========== ==================================================
``N``          ``()``      symmetry degree, integer ``>= 1`` (required)
``vectors``    ``(nF, 3)`` one representative vector per face (required)
``magnitudes`` ``(nF,)``   optional non-negative magnitude per face
``V``          ``(nV, 3)`` optional mesh vertices (together with ``F``)
``F``          ``(nF, 3)`` optional mesh faces (together with ``V``)
============== =========== ==================================================

Representative vectors need not be unit length; ``magnitudes``, when present, is the
field's magnitude (the reader does not renormalise anything). Zero vectors are refused
(a face without a direction cannot be matched). Other keys are refused too, so that a typo
(``magnitude``) is reported instead of silently ignored. Files are read with
``allow_pickle=False``; every error names the file and the key.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_write_path

__all__ = ["NPZ_KEYS", "FieldNPZ", "read_field_npz", "write_field_npz"]

NPZ_KEYS: tuple[str, ...] = ("N", "vectors", "magnitudes", "V", "F")


@dataclass(frozen=True)
class FieldNPZ:
    """Contents of a field ``.npz`` file.

    Attributes
    ----------
    N : int
        Symmetry degree.
    vectors : numpy.ndarray
        ``(nF, 3)`` float64 representative vectors.
    magnitudes : numpy.ndarray or None
        ``(nF,)`` float64, or ``None``.
    V : numpy.ndarray or None
        ``(nV, 3)`` float64 mesh vertices, or ``None``.
    F : numpy.ndarray or None
        ``(nF, 3)`` int64 mesh faces, or ``None``.
    """

    N: int
    vectors: np.ndarray
    magnitudes: np.ndarray | None = None
    V: np.ndarray | None = None
    F: np.ndarray | None = None


def _check(
    name: str,
    N: object,
    vectors: object,
    magnitudes: object | None,
    V: object | None,
    F: object | None,
) -> FieldNPZ:
    """Validate the arrays and return them as a :class:`FieldNPZ` (errors name ``name``)."""
    n_arr = np.asarray(N)
    if n_arr.shape not in ((), (1,)) or n_arr.dtype.kind not in "iuf":
        raise InputError(f"{name}: key 'N' must be one integer, got shape {n_arr.shape}")
    n_val = n_arr.reshape(()).item()
    if float(n_val) != int(n_val) or int(n_val) < 1:
        raise InputError(f"{name}: key 'N' must be an integer >= 1, got {n_val}")
    vec = np.asarray(vectors)
    if vec.ndim != 2 or vec.shape[1] != 3 or vec.dtype.kind not in "iuf":
        raise InputError(
            f"{name}: key 'vectors' must be a real (nF, 3) array, got shape {vec.shape} "
            f"dtype {vec.dtype}"
        )
    vec = vec.astype(np.float64)
    nF = vec.shape[0]
    finite = np.isfinite(vec).all(axis=1)
    if not finite.all():
        raise InputError(f"{name}: key 'vectors' row {int(np.argmin(finite))} is not finite")
    zero = ~(np.linalg.norm(vec, axis=1) > 0)
    if zero.any():
        raise InputError(
            f"{name}: key 'vectors' row {int(np.argmax(zero))} is the zero vector "
            f"({int(zero.sum())} such rows)"
        )
    mags = None
    if magnitudes is not None:
        mags = np.asarray(magnitudes)
        if mags.shape != (nF,) or mags.dtype.kind not in "iuf":
            raise InputError(
                f"{name}: key 'magnitudes' must be a real ({nF},) array, got shape {mags.shape}"
            )
        mags = mags.astype(np.float64)
        bad = ~(np.isfinite(mags) & (mags >= 0))
        if bad.any():
            r = int(np.argmax(bad))
            raise InputError(
                f"{name}: key 'magnitudes' entry {r} is {mags[r]} (must be finite and >= 0)"
            )
    if (V is None) != (F is None):
        missing = "F" if F is None else "V"
        raise InputError(f"{name}: key {missing!r} is missing ('V' and 'F' go together)")
    v_out = f_out = None
    if V is not None and F is not None:
        v_arr = np.asarray(V)
        f_arr = np.asarray(F)
        if v_arr.ndim != 2 or v_arr.shape[1] != 3 or v_arr.dtype.kind not in "iuf":
            raise InputError(f"{name}: key 'V' must be a real (nV, 3) array, got {v_arr.shape}")
        if not np.isfinite(v_arr).all():
            r = int(np.argmin(np.isfinite(v_arr).all(axis=1)))
            raise InputError(f"{name}: key 'V' row {r} is not finite")
        if f_arr.shape != (nF, 3) or f_arr.dtype.kind not in "iu":
            raise InputError(
                f"{name}: key 'F' must be an integer ({nF}, 3) array (one row per field "
                f"vector), got shape {f_arr.shape} dtype {f_arr.dtype}"
            )
        out = (f_arr < 0) | (f_arr >= v_arr.shape[0])
        if out.any():
            r = int(np.argmax(out.any(axis=1)))
            raise InputError(f"{name}: key 'F' row {r} has a vertex index out of range")
        v_out = v_arr.astype(np.float64)
        f_out = f_arr.astype(np.int64)
    return FieldNPZ(N=int(n_val), vectors=vec, magnitudes=mags, V=v_out, F=f_out)


def read_field_npz(path: str | os.PathLike[str]) -> FieldNPZ:
    """Read a field ``.npz`` file.

    Parameters
    ----------
    path : str or PathLike
        The file.

    Returns
    -------
    FieldNPZ
        Validated contents.

    Raises
    ------
    InputError
        Missing/unreadable file, a missing or unknown key, a wrong shape or dtype,
        non-finite values, a zero vector or a bad ``N``; names the file and the key.
    """
    p = Path(path)
    name = str(p)
    if not p.is_file():
        raise InputError(f"{name}: file not found")
    try:
        data = np.load(p, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            kind = "a single .npy array"
            arrays = None
        else:
            with data:
                arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{name}: cannot read as .npz ({exc})") from None
    if arrays is None:
        raise InputError(f"{name}: not an .npz archive ({kind})")
    unknown = sorted(set(arrays) - set(NPZ_KEYS))
    if unknown:
        raise InputError(f"{name}: unknown key {unknown[0]!r}; allowed keys: {', '.join(NPZ_KEYS)}")
    for key in ("N", "vectors"):
        if key not in arrays:
            raise InputError(f"{name}: key {key!r} is missing")
    return _check(
        name,
        arrays["N"],
        arrays["vectors"],
        arrays.get("magnitudes"),
        arrays.get("V"),
        arrays.get("F"),
    )


def write_field_npz(
    path: str | os.PathLike[str],
    N: int,
    vectors: np.ndarray,
    *,
    magnitudes: np.ndarray | None = None,
    V: np.ndarray | None = None,
    F: np.ndarray | None = None,
    compress: bool = True,
) -> None:
    """Write a field ``.npz`` file atomically (same checks as :func:`read_field_npz`).

    Parameters
    ----------
    path : str or PathLike
        Destination (written as given; no ``.npz`` suffix is appended).
    N : int
        Symmetry degree.
    vectors : numpy.ndarray
        ``(nF, 3)`` representative vectors.
    magnitudes : numpy.ndarray, optional
        ``(nF,)`` magnitudes.
    V, F : numpy.ndarray, optional
        ``(nV, 3)`` and ``(nF, 3)`` mesh, both or neither.
    compress : bool, default True
        Use ``numpy.savez_compressed``.

    Raises
    ------
    InputError
        If the arrays fail the checks (the message names the key).
    """
    rec = _check(str(path), N, vectors, magnitudes, V, F)
    arrays: dict[str, np.ndarray] = {"N": np.array(rec.N, dtype=np.int64), "vectors": rec.vectors}
    if rec.magnitudes is not None:
        arrays["magnitudes"] = rec.magnitudes
    if rec.V is not None and rec.F is not None:
        arrays["V"] = rec.V
        arrays["F"] = rec.F
    save = np.savez_compressed if compress else np.savez
    with atomic_write_path(path) as tmp, open(tmp, "wb") as fh:
        save(fh, **arrays)
