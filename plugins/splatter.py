r"""Splatter ``geodesic`` (§6.1–6.2): matched indices dragged along geodesic paths.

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

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

from polarinterp.errors import InputError
from polarinterp.numerics.geodesics import Site, SiteGeodesics, site_geodesics
from polarinterp.stages.matcher import Sites
from polarinterp.stages.splatter import CurvatureSchedule, SplatProblem, Splatter

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["GeodesicSplatter", "GeodesicSplatterOptions", "splat"]


class GeodesicSplatterOptions(BaseModel):
    """Options of ``geodesic``.

    Attributes
    ----------
    loop_times : (float, float) or None, default (0.25, 0.75)
        The paper's timing rule: loop → point transfers leave the loop's budget at
        ``τ1``, point → loop ones are absorbed at ``τ2`` (loop → loop travel during
        ``[τ1, τ2]``); ``None`` means ``(0, 1)`` (no waiting).
    spread : bool, default True
        In the frames ``1..n-1``, split vertices holding more than one same-sign unit
        (overlapping paths) onto the nearest free interior vertices, so principal
        matching recovers every singularity; ``False`` snaps only (the paper).
    """

    model_config = ConfigDict(extra="forbid")

    loop_times: tuple[float, float] | None = (0.25, 0.75)
    spread: bool = True

    @model_validator(mode="after")
    def _order(self) -> GeodesicSplatterOptions:
        if self.loop_times is not None:
            t1, t2 = self.loop_times
            if not 0.0 <= t1 < t2 <= 1.0:
                raise ValueError(f"loop_times must satisfy 0 <= t1 < t2 <= 1, got {t1}, {t2}")
        return self


class GeodesicSplatter(Splatter):
    """Indices move at constant speed along geodesic vertex paths, snapped to vertices."""

    name: ClassVar[str] = "geodesic"
    Options: ClassVar[type[BaseModel]] = GeodesicSplatterOptions
    options: GeodesicSplatterOptions
    backend_kind: ClassVar[str | None] = "geodesic"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"paths"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def splat(self, mesh: TriMesh, problem: SplatProblem) -> CurvatureSchedule:
        """Per-frame indices and loop budgets (see :class:`~polarinterp.stages.Splatter`).

        The vertex paths come from the stage's ``geodesic`` backend, prepared once per
        mesh and shared with the runner's matching costs
        (:func:`~polarinterp.numerics.geodesics.site_geodesics`); a backend without
        distance fields (``edge-flip``) gets its loop end points from shortest edge paths.

        Raises
        ------
        InputError
            ``times`` not uniform on ``[0, 1]`` (the paths are traversed at constant
            speed in frame numbers).
        """
        times = np.asarray(problem.times, dtype=float)
        n = times.shape[0] - 1
        if n < 1 or not np.allclose(times, np.arange(n + 1) / n, atol=1e-12):
            raise InputError("splatter 'geodesic': times must be uniform k/n on [0, 1]")
        out = splat(
            mesh,
            problem.sources,
            problem.targets,
            problem.plan,
            n,
            loop_times=self.options.loop_times,
            geodesics=site_geodesics(mesh, self.backends.get("geodesic")),
            spread=self.options.spread,
        )
        return CurvatureSchedule(
            times=times.copy(),
            vertex_indices=out.vertex_indices,
            boundary_budget=out.boundary_budget,
            paths=out.paths,
        )


def _window(a: Site, b: Site, loop_times: tuple[float, float]) -> tuple[float, float]:
    t1, t2 = loop_times
    la, lb = a[0] == "loop", b[0] == "loop"
    return (t1 if la else 0.0, t2 if lb else 1.0)


def splat(
    mesh: TriMesh,
    sources: Sites,
    targets: Sites,
    plan: np.ndarray,
    n: int,
    *,
    loop_times: tuple[float, float] | None = (0.25, 0.75),
    geodesics: SiteGeodesics | None = None,
    spread: bool = False,
) -> CurvatureSchedule:
    """Place the matched indices at every frame (§6.1–6.2).

    Parameters
    ----------
    mesh : TriMesh
    sources, targets : Sites
        The matched sites of the two keyframes.
    plan : ndarray of int64, shape (len(sources), len(targets))
        The integral transport plan (row sums ``sources.index``, column sums
        ``targets.index``).
    n : int
        Number of intervals; frames ``k = 0..n`` at ``t_k = k/n``.
    loop_times : (τ₁, τ₂) or None
        When a loop's index starts to leave / finishes arriving (see module notes).
    geodesics : SiteGeodesics, optional
        Default: shortest edge paths (:func:`~polarinterp.numerics.geodesics.site_geodesics`
        without a backend).
    spread : bool
        In the frames ``1..n−1``, move the excess of a vertex holding more than one unit
        of one sign (paths that overlap) to the nearest interior vertices whose closed
        one-ring is free of singularities, one unit each, so that principal matching can
        resolve every singularity (off by default: the paper snaps only).

    Returns
    -------
    CurvatureSchedule
    """
    if int(n) != n or n < 1:
        raise InputError(f"the number of frame intervals n must be an integer >= 1, got {n!r}")
    lt = (0.0, 1.0) if loop_times is None else (float(loop_times[0]), float(loop_times[1]))
    if not 0.0 <= lt[0] < lt[1] <= 1.0:
        raise InputError(f"loop_times must satisfy 0 <= τ1 < τ2 <= 1, got {loop_times!r}")
    sg = geodesics or site_geodesics(mesh, None)
    times = np.arange(n + 1) / n
    nV, nB = mesh.n_vertices, mesh.n_boundary_loops
    vertex = np.zeros((n + 1, nV), dtype=np.int64)
    budget = np.zeros((n + 1, nB), dtype=np.int64)
    vloop = mesh.topology.vertex_loop
    paths: list[np.ndarray] = []
    src, tgt = sources.as_list(), targets.as_list()
    plan = np.asarray(plan, dtype=np.int64)
    for i, j in zip(*np.nonzero(plan), strict=True):
        a, b, amount = src[i], tgt[j], int(plan[i, j])
        if a == b and a[0] == "loop":
            budget[:, a[1]] += amount
            paths.append(np.zeros(0, dtype=np.int64))
            continue
        path = np.asarray(sg.path(a, b), dtype=np.int64)
        paths.append(path)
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
    return CurvatureSchedule(
        times=times, vertex_indices=vertex, boundary_budget=budget, paths=tuple(paths)
    )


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
