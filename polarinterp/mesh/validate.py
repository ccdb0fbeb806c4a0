"""Validation of triangle meshes ``(V, F)``.

:func:`validate_mesh` checks, in this order, and raises an :class:`~polarinterp.errors.InputError`
at the first failing check, naming the source (file name, when given) and the first
offending element plus how many there are:

1. shapes and dtypes: ``V`` is ``(nV, 3)`` real, ``F`` is ``(nF, 3)`` integer, ``nF >= 1``;
2. non-finite coordinates (vertex ``i``), and coordinates out of the numerics' range:
   ``|x| <= MAX_COORDINATE = 1e50`` and a bounding-box diagonal ``>= MIN_EXTENT = 1e-50``
   (products of up to four lengths and their inverses must stay finite and normal; runs
   were checked to work from 1e-70 to 1e70 on the torus and fail beyond 1e150 (overflow)
   and below 1e-80 (underflow); the pipeline is otherwise scale invariant);
3. face indices out of range (face ``f``, value);
4. a vertex repeated inside a face (face ``f``);
5. zero-area faces (face ``f``): twice the area ``|(x1-x0) x (x2-x0)|`` is at most
   ``ZERO_AREA_RTOL * mean(|e|^2)`` (mean over all face edges), with
   ``ZERO_AREA_RTOL = 1e-10``. The test is relative so it does not depend on the unit of
   the coordinates. The most needle-like faces among the shared test meshes have a ratio
   of about 5e-3 (beetle), far above the threshold; slivers that pass are handled by the
   clamped cotan weights downstream;
6. non-manifold edges (edge ``(a, b)`` shared by ``k > 2`` faces);
7. inconsistent orientation (the directed edge ``a -> b`` occurs in two faces ``f`` and
   ``g``: neighbours must traverse a shared edge in opposite directions);
8. non-manifold vertices ("bowtie": the faces around vertex ``v`` form more than one fan,
   i.e. they are not connected through edges incident to ``v``);
9. more than one connected component (how many, and a vertex of the second one, the
   components being ordered by their smallest vertex index);
10. unreferenced vertices (vertex ``i`` used by no face).

Unreferenced vertices are *refused* by default. Vertex indices are part of the command
line contract: users give ``--singularity VERTEX:INDEX`` in the numbering of their file and
``analyze`` reports vertex ids in it, so silently renumbering vertices would make both
wrong. ``drop_unreferenced=True`` (an explicit opt-in of the Python API; the command
line and configs refuse such meshes, so every id they take is in the file's numbering)
removes them, emits a :class:`UserWarning` saying how many, and returns the old-to-new
``vertex_map`` so callers can translate ids in both directions.

Everything is vectorised numpy/scipy (a few sorts of the ``3 nF`` half-edges and one
connected-components pass), so a 1M-face mesh validates in about a second or two.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from polarinterp.errors import InputError

__all__ = ["MAX_COORDINATE", "MIN_EXTENT", "ZERO_AREA_RTOL", "ValidMesh", "validate_mesh"]

ZERO_AREA_RTOL: float = 1e-10
"""Faces with ``2*area <= ZERO_AREA_RTOL * mean squared edge length`` are degenerate."""

MAX_COORDINATE: float = 1e50
"""Largest accepted ``|coordinate|`` (see check 2 of the module docstring)."""

MIN_EXTENT: float = 1e-50
"""Smallest accepted bounding-box diagonal."""


@dataclass(frozen=True)
class ValidMesh:
    """A mesh that passed :func:`validate_mesh`.

    Attributes
    ----------
    V : numpy.ndarray
        ``(nV, 3)`` float64 vertex positions, C-contiguous (shares memory with the input
        when that already was float64 and contiguous; so does ``F``).
    F : numpy.ndarray
        ``(nF, 3)`` int64 faces, consistently oriented (whether that orientation is the
        "outward" one is not checked).
    vertex_map : numpy.ndarray or None
        ``(nV_input,)`` int64 map from input vertex index to index in ``V`` (``-1`` for
        dropped vertices), or ``None`` when no vertex was dropped.
    """

    V: np.ndarray
    F: np.ndarray
    vertex_map: np.ndarray | None = None


def _more(count: int, what: str) -> str:
    return f" ({count} such {what} in total)" if count > 1 else ""


def _ordinal_component_vertex(labels: np.ndarray, referenced: np.ndarray) -> tuple[int, int]:
    """Number of components among referenced vertices, and the smallest vertex of the 2nd."""
    ref_idx = np.flatnonzero(referenced)
    lab = labels[ref_idx]
    uniq, first = np.unique(lab, return_index=True)
    order = np.sort(first)
    second = int(ref_idx[order[1]]) if uniq.size > 1 else -1
    return int(uniq.size), second


def validate_mesh(
    V: np.ndarray,
    F: np.ndarray,
    *,
    source: str | None = None,
    drop_unreferenced: bool = False,
) -> ValidMesh:
    """Check that ``(V, F)`` is an oriented manifold triangle mesh with one component.

    Parameters
    ----------
    V : array_like
        ``(nV, 3)`` real vertex positions.
    F : array_like
        ``(nF, 3)`` integer vertex indices per face (0-based).
    source : str, optional
        Name used in error messages (typically the file name); ``"mesh"`` if omitted.
    drop_unreferenced : bool, default False
        Drop vertices used by no face (with a warning) instead of refusing the mesh.

    Returns
    -------
    ValidMesh
        ``V`` as float64, ``F`` as int64, and ``vertex_map`` if vertices were dropped.

    Raises
    ------
    InputError
        At the first failing check (see the module docstring for the order); the message
        names ``source``, the first offending element and the number of offenders.
    """
    name = source if source else "mesh"
    V = np.asarray(V)
    F = np.asarray(F)

    # 1. shapes and dtypes
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"{name}: vertex array must have shape (nV, 3), got {V.shape}")
    if V.dtype.kind not in "fiu" or V.dtype == np.bool_:
        raise InputError(f"{name}: vertex coordinates must be real numbers, got dtype {V.dtype}")
    if F.ndim != 2 or F.shape[1] != 3:
        raise InputError(
            f"{name}: face array must have shape (nF, 3) (triangles only), got {F.shape}"
        )
    if F.dtype.kind not in "iu" or F.dtype == np.bool_:
        raise InputError(f"{name}: face indices must be integers, got dtype {F.dtype}")
    nV = V.shape[0]
    nF = F.shape[0]
    if nF == 0:
        raise InputError(f"{name}: mesh has no faces")
    V = np.ascontiguousarray(V, dtype=np.float64)

    # 2. non-finite coordinates
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"{name}: vertex {i} has a non-finite coordinate {V[i].tolist()}"
            + _more(int(bad.sum()), "vertices")
        )
    big = (np.abs(V) > MAX_COORDINATE).any(axis=1)
    if big.any():
        i = int(np.argmax(big))
        raise InputError(
            f"{name}: vertex {i} has a coordinate of magnitude "
            f"{float(np.abs(V[i]).max()):.3g}, beyond {MAX_COORDINATE:g} (rescale the mesh: "
            "the numerics multiply lengths and would overflow)" + _more(int(big.sum()), "vertices")
        )

    # 3. indices out of range (check before casting: uint64 may not fit int64)
    bad = ((F < 0) | (F >= nV)).any(axis=1)
    if bad.any():
        f = int(np.argmax(bad))
        row = F[f]
        val = int(row[(row < 0) | (row >= nV)][0])
        raise InputError(
            f"{name}: face {f} has vertex index {val} out of range [0, {nV - 1}]"
            + _more(int(bad.sum()), "faces")
        )
    F = np.ascontiguousarray(F, dtype=np.int64)

    # the vertices some face uses, as a mask (np.unique's sort: 0.026 s at 100k faces)
    referenced = np.bincount(F.reshape(-1), minlength=nV) > 0
    used = V[referenced]
    lo, hi = used.min(axis=0), used.max(axis=0)
    d = hi - lo
    dmax = float(np.abs(d).max())
    extent = dmax * float(np.sqrt(((d / dmax) ** 2).sum())) if dmax > 0 else 0.0
    if extent < MIN_EXTENT:
        raise InputError(
            f"{name}: the mesh's bounding-box diagonal is {extent:.3g}, below {MIN_EXTENT:g} "
            "(rescale the mesh: squared lengths would underflow)"
        )

    # 4. repeated vertex in a face
    bad = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if bad.any():
        f = int(np.argmax(bad))
        raise InputError(
            f"{name}: face {f} repeats a vertex {F[f].tolist()}" + _more(int(bad.sum()), "faces")
        )

    # 5. zero-area faces
    x0, x1, x2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e01, e12, e20 = x1 - x0, x2 - x1, x0 - x2
    mean_l2 = (
        np.einsum("ij,ij->i", e01, e01).sum()
        + np.einsum("ij,ij->i", e12, e12).sum()
        + np.einsum("ij,ij->i", e20, e20).sum()
    ) / (3.0 * nF)
    cr = np.cross(e01, x2 - x0)
    dbl_area = np.sqrt(np.einsum("ij,ij->i", cr, cr))
    bad = dbl_area <= ZERO_AREA_RTOL * mean_l2
    if bad.any():
        f = int(np.argmax(bad))
        raise InputError(
            f"{name}: face {f} {F[f].tolist()} has zero area "
            f"(2*area {dbl_area[f]:.3g} <= {ZERO_AREA_RTOL:g} * mean squared edge length)"
            + _more(int(bad.sum()), "faces")
        )

    # half-edges h = 3 f + i: F[f, i] -> F[f, (i+1) % 3]
    src = F.ravel()
    dst = F[:, [1, 2, 0]].ravel()
    lo = np.minimum(src, dst)
    hi = np.maximum(src, dst)

    # 6. non-manifold edges: sort half-edges by undirected key; runs of equal keys are
    # the faces sharing an edge
    ukey = lo * nV + hi
    order = np.argsort(ukey, kind="stable")
    su = ukey[order]
    over = np.flatnonzero(su[2:] == su[:-2])
    if over.size:
        key = su[over[0]]
        a, b = divmod(int(key), nV)
        lo_i = int(np.searchsorted(su, key, side="left"))
        hi_i = int(np.searchsorted(su, key, side="right"))
        faces = np.sort(order[lo_i:hi_i] // 3)
        n_bad = int(np.unique(su[over]).size)
        raise InputError(
            f"{name}: edge ({a}, {b}) is shared by {hi_i - lo_i} faces "
            f"{faces.tolist()} (non-manifold edge)" + _more(n_bad, "edges")
        )

    # 7. orientation: the two half-edges of an interior edge must point opposite ways
    pair = np.flatnonzero(su[1:] == su[:-1])
    h = order[pair]
    t = order[pair + 1]
    same = src[h] == src[t]
    if same.any():
        k = int(np.argmax(same))
        a, b = int(src[h[k]]), int(dst[h[k]])
        f, g = sorted((int(h[k]) // 3, int(t[k]) // 3))
        raise InputError(
            f"{name}: faces {f} and {g} both traverse edge {a}->{b} in the same direction "
            "(inconsistent orientation)" + _more(int(same.sum()), "edges")
        )

    # 8. non-manifold vertices: corners c = 3 f + i sit at vertex F[f, i]; half-edge h
    # starts at corner h and ends at corner end_corner[h]. Across an interior edge the
    # corners at the same vertex are joined; each vertex must end up with one fan.
    n_c = 3 * nF
    end_corner = (np.arange(n_c, dtype=np.int64).reshape(-1, 3)[:, [1, 2, 0]]).ravel()
    rows = np.concatenate([h, end_corner[h]])
    cols = np.concatenate([end_corner[t], t])
    gph = sp.csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n_c, n_c))
    n_fans, corner_label = connected_components(gph, directed=False)
    if n_fans != int(referenced.sum()):
        pairs = np.unique(src * n_c + corner_label)  # (vertex, fan) pairs
        fans = np.bincount(pairs // n_c, minlength=nV)
        bad = fans > 1
        v = int(np.argmax(bad))
        raise InputError(
            f"{name}: vertex {v} is non-manifold: its faces form {int(fans[v])} separate fans "
            "(bowtie)" + _more(int(bad.sum()), "vertices")
        )

    # 9. connected components (over referenced vertices)
    adj = sp.csr_matrix((np.ones(src.size, dtype=np.int8), (src, dst)), shape=(nV, nV))
    _, vlabel = connected_components(adj, directed=False)
    n_comp, second = _ordinal_component_vertex(vlabel, referenced)
    if n_comp > 1:
        raise InputError(
            f"{name}: mesh has {n_comp} connected components (one is expected); "
            f"vertex {second} is in the second"
        )

    # 10. unreferenced vertices
    unref = ~referenced
    if unref.any():
        n_un = int(unref.sum())
        i = int(np.argmax(unref))
        if not drop_unreferenced:
            raise InputError(
                f"{name}: vertex {i} is not used by any face"
                + _more(n_un, "vertices")
                + "; refusing because vertex ids must keep the file's numbering "
                "(remove them from the file first; in Python, validate_mesh(V, F, "
                "drop_unreferenced=True) returns the mesh without them and the old-to-new "
                "vertex_map)"
            )
        warnings.warn(
            f"{name}: dropped {n_un} unreferenced vertices (first: {i}); "
            "vertex ids are renumbered, see vertex_map",
            UserWarning,
            stacklevel=2,
        )
        vmap = np.full(nV, -1, dtype=np.int64)
        vmap[referenced] = np.arange(int(referenced.sum()), dtype=np.int64)
        return ValidMesh(V=np.ascontiguousarray(V[referenced]), F=vmap[F], vertex_map=vmap)

    return ValidMesh(V=V, F=F, vertex_map=None)
