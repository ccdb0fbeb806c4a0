r"""Edge-flip geodesic paths (Sharp & Crane 2020) with potpourri3d ``EdgeFlipGeodesicSolver``.

Starting from a Dijkstra edge path, intrinsic edge flips shorten it to a locally
shortest geodesic (a straight polyline on the surface, crossing faces). potpourri3d
returns only its 3D points; this backend recovers a *vertex path* from them:

1. find the mesh edge each point lies on (:func:`crossed_edges`);
2. the endpoints of those edges form a connected corridor of vertices around the
   geodesic (consecutive crossed edges share a triangle, hence a vertex);
3. return the shortest edge path from source to target inside the corridor —
   edge-connected, loop-free, and in the geodesic's homotopy class.

:meth:`distance_matrix` is the length of the geodesic polylines (not of the snapped
vertex paths); :meth:`path_points` returns the polyline itself. There is no
distance *field*: :meth:`distances` raises :class:`~polarinterp.errors.PluginError`
(the backend lacks the ``"distances"`` capability).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.geodesic import GeodesicSolver, PreparedGeodesic, dijkstra_path
from polarinterp.errors import InputError, PluginError, SolverError

__all__ = ["EdgeFlipGeodesic"]


class EdgeFlipOptions(BaseModel):
    """Options of :class:`EdgeFlipGeodesic`.

    Attributes
    ----------
    max_iterations : int or None
        Edge-flip iterations (``None``: potpourri3d's default, until converged).
    max_relative_length_decrease : float or None
        Stop when the path has shortened by this fraction.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_iterations: int | None = Field(None, ge=1, le=2**31 - 1)  # a C int
    max_relative_length_decrease: float | None = Field(None, gt=0, le=1)


def crossed_edges(
    graph: sp.csr_matrix, V: NDArray[np.float64], tree: object, points: NDArray[np.float64]
) -> NDArray[np.int64]:
    """For each polyline point, the mesh edge ``(a, b)`` it lies on, shape (k, 2).

    The edge is the one, among those incident to the point's 3 nearest vertices,
    with the smallest point-to-segment distance (a point at a vertex gets an edge
    incident to that vertex).
    """
    k = min(3, V.shape[0])
    _, near = tree.query(points, k=k)  # type: ignore[attr-defined]
    near = np.asarray(near).reshape(len(points), k)
    out = np.empty((len(points), 2), dtype=np.int64)
    for i, p in enumerate(points):
        best = (np.inf, int(near[i, 0]), int(near[i, 0]))
        for a in near[i]:
            nb = graph.indices[graph.indptr[a] : graph.indptr[a + 1]]
            if nb.size == 0:
                continue
            A = V[a]
            AB = V[nb] - A
            t = np.clip(((p - A) @ AB.T) / np.maximum((AB * AB).sum(1), 1e-300), 0.0, 1.0)
            dist = np.linalg.norm(A + t[:, None] * AB - p, axis=1)
            j = int(np.argmin(dist))
            if dist[j] < best[0]:
                best = (float(dist[j]), int(a), int(nb[j]))
        out[i] = best[1:]
    return out


def snap_polyline(
    graph: sp.csr_matrix,
    V: NDArray[np.float64],
    tree: object,
    points: NDArray[np.float64],
    source: int,
    target: int,
) -> NDArray[np.int64]:
    """Edge-connected, loop-free vertex path following a surface polyline.

    The vertices of the edges the polyline crosses (:func:`crossed_edges`) form a
    corridor around the geodesic; consecutive crossed edges lie in one triangle,
    so they share a vertex and the corridor's induced subgraph is connected. The
    result is the shortest edge path from ``source`` to ``target`` inside it.

    Parameters
    ----------
    graph : csr_matrix, shape (nV, nV)
        Edge lengths.
    V : ndarray, shape (nV, 3)
    tree : scipy.spatial.cKDTree
        Over ``V``.
    points : ndarray, shape (k, 3)
        The polyline (first point at ``source``, last at ``target``).
    source, target : int

    Returns
    -------
    ndarray of int
        Starts at ``source``, ends at ``target``, consecutive vertices adjacent,
        no vertex repeated.
    """
    corridor = np.unique(
        np.concatenate([crossed_edges(graph, V, tree, points).ravel(), [source, target]])
    )
    local = {int(v): i for i, v in enumerate(corridor)}
    sub = graph[corridor][:, corridor].tocsr()
    try:
        p = dijkstra_path(sub, local[int(source)], local[int(target)])
    except InputError:
        # corridor disconnected (a snapping failure): fall back to the whole mesh
        return dijkstra_path(graph, int(source), int(target))
    return corridor[p]


class _PreparedEdgeFlip(PreparedGeodesic):
    def __init__(
        self,
        V: NDArray[np.float64],
        F: NDArray[np.int64],
        solver: str,
        impl: object,
        options: EdgeFlipOptions,
    ) -> None:
        from scipy.spatial import cKDTree

        super().__init__(V, F, solver)
        self._impl = impl
        self._options = options
        self._tree = cKDTree(V)

    def path_points(self, source: int, target: int) -> NDArray[np.float64]:
        """The geodesic polyline from ``source`` to ``target``, shape (k, 3)."""
        if source == target:
            return self.V[[source]]
        o = self._options
        try:
            pts = self._impl.find_geodesic_path(  # type: ignore[attr-defined]
                int(source),
                int(target),
                max_iterations=o.max_iterations,
                max_relative_length_decrease=o.max_relative_length_decrease,
            )
        except (RuntimeError, ValueError) as err:
            raise SolverError(
                f"geodesic backend '{self.solver}': edge-flip path {source}->{target} failed: {err}"
            ) from err
        return np.asarray(pts, dtype=np.float64).reshape(-1, 3)

    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        raise PluginError(
            f"geodesic backend '{self.solver}' computes paths, not distance fields (it lacks "
            "the 'distances' capability); choose 'heat', 'exact' or 'dijkstra'"
        )

    def _distance_matrix(
        self, sources: NDArray[np.int64], targets: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        D = np.zeros((sources.size, targets.size))
        for i, s in enumerate(sources):
            for j, t in enumerate(targets):
                if s != t:
                    p = self.path_points(int(s), int(t))
                    D[i, j] = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
        return D

    def _path(self, source: int, target: int) -> NDArray[np.int64]:
        pts = self.path_points(source, target)
        return snap_polyline(self.graph, self.V, self._tree, pts, source, target)


class EdgeFlipGeodesic(GeodesicSolver):
    """Locally shortest geodesic paths by intrinsic edge flips (potpourri3d).

    Capabilities: ``paths``, ``polyline``. No distance fields.
    """

    name: ClassVar[str] = "edge-flip"
    capabilities: ClassVar[frozenset[str]] = frozenset({"paths", "polyline"})
    requires: ClassVar[tuple[str, ...]] = ("potpourri3d", "scipy")
    extra: ClassVar[str | None] = "potpourri3d"
    Options: ClassVar[type[BaseModel]] = EdgeFlipOptions
    options: EdgeFlipOptions

    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> _PreparedEdgeFlip:
        pp3d = self._import("potpourri3d")
        return _PreparedEdgeFlip(V, F, self.name, pp3d.EdgeFlipGeodesicSolver(V, F), self.options)
