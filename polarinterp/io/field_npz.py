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

A ``polarinterp run`` output (``field.npz``: ``vectors`` ``(n+1, nF, 3)``, ``magnitudes``
``(n+1, nF)`` and ``times``) is read too: ``frame`` picks one frame (default: the last).

Before anything is decompressed, the file is checked to be a regular file within the size
limit (:mod:`polarinterp.io.files`), and the archive members' declared sizes must fit in
that limit too (a zip bomb is refused); every member must be a ``.npy`` array.
Non-finite ``N`` (``inf``, ``nan``) is refused like any other non-integer ``N``.

Representative vectors need not be unit length; ``magnitudes``, when present, is the
field's magnitude (the reader does not renormalise anything). Zero vectors are refused
(a face without a direction cannot be matched). Other keys are refused too, so that a typo
(``magnitude``) is reported instead of silently ignored. Files are read with
``allow_pickle=False``; every error names the file and the key.
"""

from __future__ import annotations

import dataclasses
import os
import re
import struct
import zipfile
import zlib
from dataclasses import dataclass

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.atomic import atomic_write_path

__all__ = [
    "NPZ_KEYS",
    "RUN_KEYS",
    "FieldNPZ",
    "read_field_npz",
    "read_npz_arrays",
    "write_field_npz",
]

NPZ_KEYS: tuple[str, ...] = ("N", "vectors", "magnitudes", "V", "F")
RUN_KEYS: tuple[str, ...] = (*NPZ_KEYS, "times")
"""Keys of a ``polarinterp run`` ``field.npz`` (per-frame ``vectors`` and ``magnitudes``)."""

MAX_VECTOR_COMPONENT: float = 1e100
"""Largest accepted ``|component|`` of a field vector / magnitude; larger values would
overflow squared norms and products downstream (see ``docs/errors.md``)."""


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
    frame : int or None
        For one frame of a ``polarinterp run`` ``field.npz``: which (from 0); ``None``
        for a one-field file.
    frames : int
        How many frames the file holds (1 for a one-field file).
    """

    N: int
    vectors: np.ndarray
    magnitudes: np.ndarray | None = None
    V: np.ndarray | None = None
    F: np.ndarray | None = None
    frame: int | None = None
    frames: int = 1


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
        raise InputError(f"{name}: key 'N' must be one integer, got shape {n_arr.shape} "
                         f"dtype {n_arr.dtype}")
    n_val = n_arr.reshape(()).item()
    if not np.isfinite(n_val) or float(n_val) != int(n_val) or not 1 <= int(n_val) <= 64:
        raise InputError(f"{name}: key 'N' must be an integer in [1, 64], got {n_val}")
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
    big = (np.abs(vec) > MAX_VECTOR_COMPONENT).any(axis=1)
    if big.any():
        raise InputError(
            f"{name}: key 'vectors' row {int(np.argmax(big))} has a component beyond "
            f"{MAX_VECTOR_COMPONENT:g} in absolute value (rescale the field)"
        )
    zero = ~(np.abs(vec).max(axis=1, initial=0.0) > 1.0 / MAX_VECTOR_COMPONENT)
    if zero.any():
        raise InputError(
            f"{name}: key 'vectors' row {int(np.argmax(zero))} is the zero vector "
            f"(or below {1.0 / MAX_VECTOR_COMPONENT:g}; {int(zero.sum())} such rows)"
        )
    mags = None
    if magnitudes is not None:
        mags = np.asarray(magnitudes)
        if mags.shape != (nF,) or mags.dtype.kind not in "iuf":
            raise InputError(
                f"{name}: key 'magnitudes' must be a real ({nF},) array, got shape {mags.shape} "
                f"dtype {mags.dtype}"
            )
        mags = mags.astype(np.float64)
        bad = ~(np.isfinite(mags) & (mags >= 0) & (mags <= MAX_VECTOR_COMPONENT))
        if bad.any():
            r = int(np.argmax(bad))
            raise InputError(
                f"{name}: key 'magnitudes' entry {r} is {mags[r]} (must be finite, >= 0 "
                f"and <= {MAX_VECTOR_COMPONENT:g})"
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


def read_npz_arrays(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` archive, read safely.

    Raises
    ------
    InputError
        Not a regular file or too large (:func:`~polarinterp.io.files.check_input_file`),
        not a zip archive, a member that is not a ``.npy`` array, members whose declared
        sizes add up beyond the size limit, object arrays (no pickles are loaded), or a
        corrupt archive; names the file.
    """
    import io

    from polarinterp.io.files import input_limit, read_input_bytes

    name = str(path)
    data = read_input_bytes(path)
    if data[:6] == b"\x93NUMPY":
        raise InputError(f"{name}: not an .npz archive (a single .npy array)")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            infos = zf.infolist()
            limit = input_limit()
            total = sum(i.file_size for i in infos)
            if total > limit:
                raise InputError(
                    f"{name}: the archive declares {total} bytes of arrays, more than the "
                    f"limit of {limit} (set POLARINTERP_MAX_INPUT_BYTES to raise it)"
                )
            for i in infos:
                if not i.filename.endswith(".npy"):
                    raise InputError(f"{name}: archive member {i.filename!r} is not a .npy array")
            arrays: dict[str, np.ndarray] = {}
            for i in infos:
                with zf.open(i) as fh:
                    arrays[i.filename[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
    except InputError:
        raise
    except (
        OSError,
        ValueError,
        zipfile.BadZipFile,
        EOFError,
        RuntimeError,
        NotImplementedError,  # an unsupported compression method
        zlib.error,  # a corrupt deflate stream
        struct.error,
    ) as exc:
        msg = re.sub(r"<[^<>]* object at 0x[0-9a-fA-F]+>", "an expression",
                     " ".join(str(exc).split()))[:160]  # numpy's header parser names AST nodes
        raise InputError(f"{name}: cannot read as .npz ({msg})") from None
    return arrays


def read_field_npz(path: str | os.PathLike[str], *, frame: int | None = None) -> FieldNPZ:
    """Read a field ``.npz`` file (or one frame of a ``polarinterp run`` ``field.npz``).

    Parameters
    ----------
    path : str or PathLike
        The file.
    frame : int, optional
        For a run output (``vectors`` of shape ``(n+1, nF, 3)``): which frame
        (negative counts from the end; default: the last). A one-field file is one
        frame (``0`` or ``-1``).

    Returns
    -------
    FieldNPZ
        Validated contents.

    Raises
    ------
    InputError
        Missing/unreadable file, a missing or unknown key, a wrong shape or dtype,
        non-finite or out-of-range values, a zero vector, a bad ``N`` or ``frame``;
        names the file and the key.
    """
    name = str(path)
    arrays = read_npz_arrays(path)
    vec = arrays.get("vectors")
    per_frame = vec is not None and vec.ndim == 3
    allowed = RUN_KEYS if per_frame else NPZ_KEYS
    unknown = sorted(set(arrays) - set(allowed))
    if unknown:
        raise InputError(f"{name}: unknown key {unknown[0]!r}; allowed keys: {', '.join(allowed)}")
    for key in ("N", "vectors"):
        if key not in arrays:
            raise InputError(f"{name}: key {key!r} is missing")
    mags = arrays.get("magnitudes")
    if per_frame:
        assert vec is not None
        n = vec.shape[0]
        k = -1 if frame is None else int(frame)
        if not -n <= k < n:
            raise InputError(f"{name}: frame {k} out of range ({n} frames)")
        if mags is not None:
            if mags.shape != vec.shape[:2]:
                raise InputError(
                    f"{name}: key 'magnitudes' has shape {mags.shape}, expected {vec.shape[:2]}"
                )
            mags = mags[k]
        vec = vec[k]
    elif frame not in (None, 0, -1):
        raise InputError(f"{name}: frame {frame} out of range (the file holds one field)")
    rec = _check(name, arrays["N"], vec, mags, arrays.get("V"), arrays.get("F"))
    if per_frame:
        rec = dataclasses.replace(rec, frame=k % n, frames=n)
    return rec


def write_field_npz(
    path: str | os.PathLike[str],
    N: int,
    vectors: np.ndarray,
    *,
    magnitudes: np.ndarray | None = None,
    V: np.ndarray | None = None,
    F: np.ndarray | None = None,
    compress: bool = True,
    overwrite: bool = True,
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
    overwrite : bool, default True
        Replace an existing file (else :class:`~polarinterp.errors.OutputError`).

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
    with atomic_write_path(path, overwrite=overwrite) as tmp, open(tmp, "wb") as fh:
        save(fh, **arrays)
