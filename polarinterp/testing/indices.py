"""Random, well-separated index sets on a mesh (tests and benchmarks of design and continuity).

:func:`separated_indices` draws interior vertices at least ``min_hops`` edges apart and
gives them index numerators ``±magnitude`` that satisfy the index theorem on a closed
mesh (on a mesh with boundary the loops take the rest). Vertices that cannot be regular
at this ``N`` (:func:`~polarinterp.field.realisable.forced_indices`) are included with the
index they need, so the set is one a design can realise whenever the singularities are
apart.
"""

from __future__ import annotations

import numpy as np

from polarinterp.field.realisable import forced_indices
from polarinterp.mesh import TriMesh

__all__ = ["separated_indices", "separated_vertices"]


def _ball(mesh: TriMesh, v: int, hops: int) -> np.ndarray:
    """Vertices within ``hops`` edges of ``v`` ``(k,)``."""
    A = mesh.vertex_adjacency
    mark = np.zeros(mesh.n_vertices, dtype=bool)
    mark[v] = True
    for _ in range(hops):
        mark |= (A @ mark.astype(float)) > 0
    return np.flatnonzero(mark)


def separated_vertices(
    mesh: TriMesh,
    count: int,
    *,
    seed: int = 0,
    min_hops: int = 4,
    avoid: tuple[int, ...] = (),
) -> list[int]:
    """``count`` random interior vertices, every two at least ``min_hops`` edges apart.

    Vertices within ``min_hops − 1`` edges of ``avoid`` are not drawn either. Boundary
    vertices are never drawn; vertices next to the boundary may be.

    Raises
    ------
    ValueError
        If the mesh has too few such vertices.
    """
    rng = np.random.default_rng(seed)
    free = mesh.interior_vertices.copy()
    for v in avoid:
        free[_ball(mesh, int(v), min_hops - 1)] = False
    picked: list[int] = []
    while len(picked) < count:
        cand = np.flatnonzero(free)
        if cand.size == 0:
            raise ValueError(
                f"{mesh.source}: only {len(picked)} interior vertices {min_hops} edges apart "
                f"(asked for {count})"
            )
        v = int(rng.choice(cand))
        picked.append(v)
        free[_ball(mesh, v, min_hops - 1)] = False
    return picked


def separated_indices(
    mesh: TriMesh,
    N: int,
    count: int,
    *,
    seed: int = 0,
    min_hops: int = 4,
    magnitude: int = 1,
) -> dict[int, int]:
    """``{vertex: I}``: ``count`` random singularities of index ``±magnitude / N``.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    count : int
        Singularities drawn (:func:`separated_vertices`; the forced cones come on top).
    seed : int
        Random generator seed (the result is deterministic in it).
    min_hops : int
        Every two drawn singularities (and forced cones) are at least this many edges
        apart.
    magnitude : int
        ``|I|`` of each drawn singularity.

    Returns
    -------
    dict of int to int

    Raises
    ------
    ValueError
        If the mesh has too few separated interior vertices, or (closed mesh) no choice
        of signs makes the indices sum to ``N χ``.
    """
    forced = forced_indices(mesh, N)
    picked = separated_vertices(mesh, count, seed=seed, min_hops=min_hops, avoid=tuple(forced))
    rng = np.random.default_rng([seed, 1])
    if mesh.n_boundary_loops:
        signs = rng.choice([-1, 1], size=count)
    else:
        target = N * mesh.chi - sum(forced.values())
        t = target // magnitude
        if target % magnitude or abs(t) > count or (count - abs(t)) % 2:
            raise ValueError(
                f"{mesh.source}: {count} singularities of index ±{magnitude}/{N} cannot sum "
                f"to N·χ = {N * mesh.chi} (with the forced cones: {target} more)"
            )
        plus = (count + t) // 2
        signs = np.array([1] * plus + [-1] * (count - plus))
        rng.shuffle(signs)
    out = {v: int(s) * magnitude for v, s in zip(picked, signs, strict=True)}
    out.update(forced)
    return out
