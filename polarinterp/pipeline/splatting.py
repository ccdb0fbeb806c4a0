r"""Curvature splatting (§6.1–6.2): indices dragged along geodesics.

For every nonzero :math:`T_{ij}` of the matching, :math:`T_{ij}` units of index move
from site ``i`` to site ``j`` along the vertex path between them at constant speed (by
arc length) and are snapped to the path vertex nearest (in arc length) to the exact
position. At every frame a unit sitting on an interior vertex adds to that vertex's
prescribed index; sitting on a boundary vertex (a path that touches the boundary, or
the loop end of a path) it adds to that loop's *budget* :math:`r_b`.

Timing (option ``loop_times = (τ₁, τ₂)``, the paper's ``(1/4, 3/4)``):

* vertex → vertex: travel during ``[0, 1]``;
* loop → vertex: in the loop's budget before ``τ₁``, travel during ``[τ₁, 1]``;
* vertex → loop: travel during ``[0, τ₂]``, in the target loop's budget after;
* loop → other loop: budget of the first before ``τ₁``, travel ``[τ₁, τ₂]``, budget of
  the second after;
* loop → same loop: in the budget at all times.

``loop_times=None`` is ``(0, 1)`` (no waiting). Frames 0 and n carry exactly the
keyframes' indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.geodesics import Site, SiteGeodesics
from polarinterp.pipeline.matching import Matching

__all__ = ["Splat", "splat"]


@dataclass
class Splat:
    """Prescribed index numerators per frame.

    Attributes
    ----------
    times : (n+1,) float
        ``k/n``.
    vertex : (n+1, |V|) int64
        Interior-vertex index numerators (0 on boundary vertices).
    budget : (n+1, |B|) int64
        Loop budgets ``r_b`` (index numerators; the curvature is ``2π r_b / N``).
    paths : list of (source, target, amount, path) tuples
        The vertex paths used.
    """

    times: np.ndarray
    vertex: np.ndarray
    budget: np.ndarray
    paths: list[tuple[Site, Site, int, np.ndarray]]

    @property
    def n(self) -> int:
        return int(self.times.shape[0]) - 1

    def index_sums(self) -> np.ndarray:
        """``(n+1,)`` ``Σ I_v + Σ r_b`` per frame (``N χ`` when consistent)."""
        return self.vertex.sum(axis=1) + self.budget.sum(axis=1)


def _window(a: Site, b: Site, loop_times: tuple[float, float]) -> tuple[float, float]:
    t1, t2 = loop_times
    la, lb = a[0] == "loop", b[0] == "loop"
    return (t1 if la else 0.0, t2 if lb else 1.0)


def splat(
    mesh: TriMesh,
    matching: Matching,
    n: int,
    *,
    loop_times: tuple[float, float] | None = (0.25, 0.75),
    geodesics: SiteGeodesics | None = None,
    spread: bool = False,
) -> Splat:
    """Place the matched indices at every frame (§6.1–6.2).

    Parameters
    ----------
    mesh : TriMesh
    matching : Matching
    n : int
        Number of intervals; frames ``k = 0..n`` at ``t_k = k/n``.
    loop_times : (τ₁, τ₂) or None
        When a loop's index starts to leave / finishes arriving (see module notes).
    geodesics : SiteGeodesics, optional
        Default: the one the matching used, else edge Dijkstra.
    spread : bool
        In the frames ``1..n−1``, move the excess of a vertex holding more than one unit
        of one sign (paths that overlap) to the nearest interior vertices whose closed
        one-ring is free of singularities, one unit each, so that principal matching can
        resolve every singularity (off by default: the paper snaps only).

    Returns
    -------
    Splat
    """
    if int(n) != n or n < 1:
        raise InputError(f"the number of frame intervals n must be an integer >= 1, got {n!r}")
    lt = (0.0, 1.0) if loop_times is None else (float(loop_times[0]), float(loop_times[1]))
    if not 0.0 <= lt[0] < lt[1] <= 1.0:
        raise InputError(f"loop_times must satisfy 0 <= τ1 < τ2 <= 1, got {loop_times!r}")
    sg = geodesics or matching.extra.get("site_geodesics") or SiteGeodesics(mesh)
    times = np.arange(n + 1) / n
    nV, nB = mesh.n_vertices, mesh.n_boundary_loops
    vertex = np.zeros((n + 1, nV), dtype=np.int64)
    budget = np.zeros((n + 1, nB), dtype=np.int64)
    vloop = mesh.topology.vertex_loop
    paths: list[tuple[Site, Site, int, np.ndarray]] = []
    for a, b, amount in matching.transfers():
        if a == b and a[0] == "loop":
            budget[:, a[1]] += amount
            paths.append((a, b, amount, np.zeros(0, dtype=np.int64)))
            continue
        path = sg.path(a, b)
        paths.append((a, b, amount, path))
        seg = np.linalg.norm(np.diff(mesh.V[path], axis=0), axis=1) if path.size > 1 else []
        s = np.concatenate([[0.0], np.cumsum(seg)])
        length = float(s[-1])
        ta, tb = _window(a, b, lt)
        for k, t in enumerate(times):
            if k == 0:
                where: tuple[str, int] | int = a if a[0] == "loop" else int(path[0])
            elif k == n:
                where = b if b[0] == "loop" else int(path[-1])
            elif t < ta and a[0] == "loop":
                where = a
            elif t > tb and b[0] == "loop":
                where = b
            else:
                u = min(max((t - ta) / (tb - ta), 0.0), 1.0)
                where = int(path[int(np.argmin(np.abs(s - u * length)))])
            if isinstance(where, tuple):
                budget[k, where[1]] += amount
            elif vloop[where] >= 0:
                budget[k, vloop[where]] += amount
            else:
                vertex[k, where] += amount
    if spread:
        for k in range(1, n):
            _spread_frame(mesh, vertex[k])
    return Splat(times, vertex, budget, paths)


def _spread_frame(mesh: TriMesh, I: np.ndarray) -> None:
    """Split every ``|I_v| > 1`` into unit singularities on nearby free vertices (in place)."""
    from scipy.sparse.csgraph import breadth_first_order

    crowded = np.flatnonzero(np.abs(I) > 1)
    if crowded.size == 0:
        return
    A = mesh.vertex_adjacency
    inner = mesh.interior_vertices
    for v in crowded:
        excess = int(abs(I[v])) - 1
        sign = int(np.sign(I[v]))
        I[v] = sign
        order = breadth_first_order(A, int(v), directed=False, return_predecessors=False)
        for u in order[1:]:
            if excess == 0:
                break
            ring = A.indices[A.indptr[u] : A.indptr[u + 1]]
            if inner[u] and I[u] == 0 and not np.any(I[ring]) and inner[ring].all():
                I[u] = sign
                excess -= 1
        if excess:  # no free vertex left: keep the rest where it was
            I[v] += sign * excess
