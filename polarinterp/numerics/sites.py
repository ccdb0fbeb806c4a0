r"""The sites of the matching (§5) from two keyframes' indices, and its problem.

Sources are the singular interior vertices of keyframe 0 and its boundary loops,
targets the same for keyframe 1, with their integer index numerators :math:`q^0, q^1`
(the index is :math:`q/N`); the cost of moving index from site ``i`` to ``j`` is the
squared geodesic distance :math:`D_{ij}^2` (to a loop: to its nearest vertex).

Loops: by default *every* boundary loop is a site on both sides (a loop whose index is
0 at both keyframes can still absorb index and re-emit it, which is how a singularity
crosses a hole, Fig. 12); ``loops="nonzero"`` keeps only loops with a nonzero index, as
the paper's text literally says.

Pair creation and annihilation: eq. (4) is infeasible when one side has no site at all
but the other has (a torus keyframe without singularities against one with a ±1 pair).
``zero_sites="auto"`` (default) then adds the other side's vertices as sites of index 0,
so a pair is created at (or annihilates into) a singularity's location at the cost of
moving one partner; ``"always"`` adds them in every case, ``"never"`` keeps eq. (4)
literally (and raises :class:`~polarinterp.errors.TopologyError` when it is infeasible).
These are the options of every built-in matcher (``MatcherOptions``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from polarinterp.errors import InputError, TopologyError
from polarinterp.field.matching import Indices
from polarinterp.mesh import TriMesh
from polarinterp.numerics.geodesics import Site, SiteGeodesics
from polarinterp.stages.matcher import MatchingProblem, Sites

__all__ = ["check_indices_compatible", "held_indices", "keyframe_sites", "matching_problem"]


def _sites(mesh: TriMesh, idx: Indices, loops: str) -> tuple[list[Site], np.ndarray]:
    sites: list[Site] = [("vertex", int(v)) for v in np.flatnonzero(idx.vertex)]
    q = [int(idx.vertex[v]) for v in np.flatnonzero(idx.vertex)]
    for b in range(mesh.n_boundary_loops):
        if loops == "all" or idx.boundary[b] != 0:
            sites.append(("loop", b))
            q.append(int(idx.boundary[b]))
    return sites, np.asarray(q, dtype=np.int64)


def check_indices_compatible(mesh: TriMesh, idx0: Indices, idx1: Indices) -> None:
    """Raise a typed error unless two keyframes' indices can be matched on ``mesh``.

    Raises
    ------
    InputError
        Different ``N``, or index arrays that do not fit the mesh.
    TopologyError
        An index sum that breaks the index theorem ``Σ I_v + Σ I_b = N χ``.
    """
    if idx0.N != idx1.N:
        raise InputError(f"keyframes have different symmetry orders N={idx0.N} and N={idx1.N}")
    for k, idx in enumerate((idx0, idx1)):
        if idx.vertex.shape != (mesh.n_vertices,) or idx.boundary.shape != (mesh.n_boundary_loops,):
            raise InputError(
                f"keyframe {k}: indices for {idx.vertex.shape[0]} vertices and "
                f"{idx.boundary.shape[0]} loops do not fit the mesh ({mesh.n_vertices} vertices, "
                f"{mesh.n_boundary_loops} loops)"
            )
        if np.any(idx.vertex[~mesh.interior_vertices] != 0):
            v = int(np.flatnonzero(idx.vertex * ~mesh.interior_vertices)[0])
            raise InputError(f"keyframe {k}: boundary vertex {v} carries a vertex index")
        s = int(idx.vertex.sum() + idx.boundary.sum())
        if s != idx.N * mesh.chi:
            raise TopologyError(
                f"keyframe {k}: indices sum to {s}, but the index theorem requires "
                f"N·χ = {idx.N}·{mesh.chi} = {idx.N * mesh.chi} (wrong mesh or corrupted field?)"
            )


def held_indices(mesh: TriMesh, idx0: Indices, idx1: Indices) -> np.ndarray:
    """Index numerators held still at the sharp cones, ``(|V|,)`` int64.

    A vertex whose angle defect no legal field can cancel at this ``N`` (a sharp cone of a
    coarse mesh, :func:`polarinterp.field.realisable.forced_indices`) carries at least
    its admissible index ``f`` nearest 0 in every legal field. Where both keyframes carry
    at least ``f`` there (same sign), ``f`` stays at the cone through the whole segment:
    only the rest of its index is matched and moved, so no frame leaves the cone with an
    index (0) that no legal connection can carry. Zero elsewhere.
    """
    from polarinterp.field.realisable import forced_indices

    held = np.zeros(mesh.n_vertices, dtype=np.int64)
    for v, f in mesh.cached(f"sites.forced:{idx0.N}", lambda: forced_indices(mesh, idx0.N)).items():
        a, b = int(idx0.vertex[v]), int(idx1.vertex[v])
        if (f > 0 and min(a, b) >= f) or (f < 0 and max(a, b) <= f):
            held[v] = f
    return held


def keyframe_sites(
    mesh: TriMesh,
    idx0: Indices,
    idx1: Indices,
    *,
    loops: str = "all",
    zero_sites: str = "auto",
    held: np.ndarray | None = None,
) -> tuple[Sites, Sites]:
    """The sites of §5 and their index numerators: ``(sources, targets)``.

    Singular interior vertices and boundary loops (every loop for ``loops="all"``, only
    nonzero ones for ``"nonzero"``); with ``zero_sites`` the other side's singular
    vertices are added as index-0 sites (pair creation): when one keyframe has no site
    (``"auto"``), ``"always"`` or ``"never"``. ``held`` ``(|V|,)`` (:func:`held_indices`)
    is subtracted from both keyframes' vertex indices first: it does not travel.

    Raises
    ------
    InputError, TopologyError
        Incompatible keyframes (:func:`check_indices_compatible`), bad options, or no
        site on one side only.
    """
    check_indices_compatible(mesh, idx0, idx1)
    if loops not in ("all", "nonzero"):
        raise InputError(f"loops must be 'all' or 'nonzero', got {loops!r}")
    if zero_sites not in ("auto", "always", "never"):
        raise InputError(f"zero_sites must be 'auto', 'always' or 'never', got {zero_sites!r}")
    if held is not None and np.any(held):
        idx0, idx1 = (replace(i, vertex=np.asarray(i.vertex) - held) for i in (idx0, idx1))
    src, q0 = _sites(mesh, idx0, loops)
    tgt, q1 = _sites(mesh, idx1, loops)
    if zero_sites == "always" or (zero_sites == "auto" and (not src) != (not tgt)):
        src0, tgt0 = list(src), list(tgt)
        src += [s for s in tgt0 if s[0] == "vertex" and s not in src0]
        tgt += [s for s in src0 if s[0] == "vertex" and s not in tgt0]
        q0 = np.concatenate([q0, np.zeros(len(src) - len(src0), dtype=np.int64)])
        q1 = np.concatenate([q1, np.zeros(len(tgt) - len(tgt0), dtype=np.int64)])
    if (not src) != (not tgt):
        raise TopologyError(
            "signed transport (eq. 4) is infeasible: one keyframe has no singularity or loop "
            "to match (set zero_sites to 'auto' to allow pair creation)"
        )
    return Sites.from_list(src, q0), Sites.from_list(tgt, q1)


def matching_problem(
    mesh: TriMesh,
    idx0: Indices,
    idx1: Indices,
    geodesics: SiteGeodesics,
    *,
    loops: str = "all",
    zero_sites: str = "auto",
    held: np.ndarray | None = None,
    sites: tuple[Sites, Sites] | None = None,
) -> MatchingProblem:
    """The matcher's input for two keyframes: sites and squared geodesic costs.

    Parameters
    ----------
    mesh : TriMesh
    idx0, idx1 : Indices
        Integer indices of the keyframes.
    geodesics : SiteGeodesics
        Site distances (prepared once per mesh and backend, shared with the splatter).
    loops, zero_sites : str
        See the module notes.
    held : ndarray of int64, shape (|V|,), optional
        Indices that stay where they are (:func:`held_indices`), left out of the sites.
    sites : (Sites, Sites), optional
        :func:`keyframe_sites` of the same arguments, when the caller has them already.

    Returns
    -------
    MatchingProblem
        ``cost`` of shape ``(len(sources), len(targets))``, squared distances.
    """
    if sites is None:
        sites = keyframe_sites(mesh, idx0, idx1, loops=loops, zero_sites=zero_sites, held=held)
    src, tgt = sites
    D = geodesics.distance_matrix(src.as_list(), tgt.as_list())
    return MatchingProblem(N=idx0.N, sources=src, targets=tgt, cost=D**2)
