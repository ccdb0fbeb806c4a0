r"""Geodesic distances and vertex paths for the pipeline (§5, §6.1).

The pipeline only needs two operations, which every
:class:`polarinterp.solvers.geodesic.PreparedGeodesic` provides:

* ``distances(sources) -> (|V|,)`` — distance from the nearest source vertex;
* ``path(source, target) -> (k,)`` — a vertex path, consecutive vertices adjacent.

:class:`EdgeDijkstra` is the dependency-free fallback used when no geodesic backend
is passed: shortest paths along mesh edges (``scipy.sparse.csgraph.dijkstra``), an
upper bound on the geodesic distance (typically 5–15 % long). Loops are handled here:
the distance to a loop is the distance to its nearest vertex (§5).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh

__all__ = ["EdgeDijkstra", "GeodesicOracle", "Site", "SiteGeodesics", "default_geodesics"]

#: A matching site: ``("vertex", v)`` or ``("loop", b)``.
Site = tuple[str, int]


class GeodesicOracle(Protocol):
    """What the pipeline needs from a geodesic backend (a ``PreparedGeodesic``)."""

    def distances(self, sources: int | list[int] | np.ndarray) -> np.ndarray:
        """``(|V|,)`` distance from the nearest of ``sources``."""
        ...

    def path(self, source: int, target: int) -> np.ndarray:
        """Vertex path ``source → target`` ``(k,)``."""
        ...


class EdgeDijkstra:
    """Shortest edge paths on the mesh graph (the pipeline's fallback oracle).

    Parameters
    ----------
    mesh : TriMesh
    """

    solver = "edge-dijkstra"

    def __init__(self, mesh: TriMesh) -> None:
        e = mesh.topology.edges
        w = np.maximum(np.linalg.norm(mesh.V[e[:, 1]] - mesh.V[e[:, 0]], axis=1), 1e-300)
        nV = mesh.n_vertices
        G = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(nV, nV))
        self.graph = (G + G.T).tocsr()

    def distances(self, sources: int | list[int] | np.ndarray) -> np.ndarray:
        """``(|V|,)`` edge-path distance from the nearest source."""
        src = np.atleast_1d(np.asarray(sources, dtype=np.int64))
        return np.asarray(dijkstra(self.graph, directed=False, indices=src, min_only=True))

    def path(self, source: int, target: int) -> np.ndarray:
        """Shortest edge path ``source → target`` ``(k,)`` (``path[0] == source``)."""
        if source == target:
            return np.array([source], dtype=np.int64)
        _, pred = dijkstra(
            self.graph, directed=False, indices=int(target), return_predecessors=True
        )
        out = [int(source)]
        v = int(source)
        while v != target:
            v = int(pred[v])
            if v < 0:
                raise InputError(f"geodesic path: vertices {source} and {target} are not connected")
            out.append(v)
        return np.asarray(out, dtype=np.int64)


def default_geodesics(mesh: TriMesh) -> EdgeDijkstra:
    """The fallback oracle (:class:`EdgeDijkstra`), cached on the mesh."""
    g = mesh.__dict__.get("_pipeline_edge_dijkstra")
    if g is None:
        g = EdgeDijkstra(mesh)
        mesh.__dict__["_pipeline_edge_dijkstra"] = g
    return g


class SiteGeodesics:
    """Distances and paths between matching sites (singular vertices and boundary loops).

    Distance fields are computed once per site and cached.

    Parameters
    ----------
    mesh : TriMesh
    oracle : GeodesicOracle, optional
        A prepared geodesic backend for distances; default :func:`default_geodesics`.
    paths : GeodesicOracle, optional
        A prepared backend for the vertex paths (default: ``oracle``), e.g. an
        edge-flip backend that traces paths but has no distance fields.
    """

    def __init__(
        self,
        mesh: TriMesh,
        oracle: GeodesicOracle | None = None,
        paths: GeodesicOracle | None = None,
    ) -> None:
        self.mesh = mesh
        self.oracle = oracle if oracle is not None else default_geodesics(mesh)
        self.paths = paths if paths is not None else self.oracle
        self._fields: dict[Site, np.ndarray] = {}

    def _vertices(self, site: Site) -> np.ndarray:
        kind, i = site
        if kind == "vertex":
            return np.array([i], dtype=np.int64)
        if kind == "loop":
            return np.asarray(self.mesh.boundary_loops[i], dtype=np.int64)
        raise InputError(f"unknown site kind {kind!r} (expected 'vertex' or 'loop')")

    def field(self, site: Site) -> np.ndarray:
        """``(|V|,)`` distance to ``site`` (to a loop: to its nearest vertex)."""
        f = self._fields.get(site)
        if f is None:
            f = np.asarray(self.oracle.distances(self._vertices(site)), dtype=float)
            self._fields[site] = f
        return f

    def distance(self, a: Site, b: Site) -> float:
        """Distance between two sites (a loop to itself: 0)."""
        if a == b:
            return 0.0
        return float(self.field(a)[self._vertices(b)].min())

    def distance_matrix(self, sources: list[Site], targets: list[Site]) -> np.ndarray:
        """``(len(sources), len(targets))`` site distances."""
        return np.array([[self.distance(a, b) for b in targets] for a in sources]).reshape(
            len(sources), len(targets)
        )

    def path(self, a: Site, b: Site) -> np.ndarray:
        """Vertex path from site ``a`` to site ``b`` (between the nearest vertices)."""
        va, vb = self._vertices(a), self._vertices(b)
        if a == b:
            return va[:1]
        # nearest vertex of b to site a, then nearest vertex of a to that vertex
        end = int(vb[np.argmin(self.field(a)[vb])])
        if va.size == 1:
            start = int(va[0])
        else:
            d_end = self.field(("vertex", end))
            start = int(va[np.argmin(d_end[va])])
        return np.asarray(self.paths.path(start, end), dtype=np.int64)
