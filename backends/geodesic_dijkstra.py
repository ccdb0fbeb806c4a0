r"""Dijkstra shortest edge paths (``scipy.sparse.csgraph.dijkstra``).

:math:`d_S(v)` is approximated by the shortest path *along mesh edges*, which is
never shorter than the geodesic distance and typically 5–15% longer (measured
~7% on the shared meshes). Paths are the exact shortest edge paths. No optional
module; no precomputation beyond the edge-length graph.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from polarinterp.backend_kinds.geodesic import GeodesicSolver, PreparedGeodesic, dijkstra_path
from polarinterp.options import NoOptions

__all__ = ["DijkstraGeodesic"]


class _PreparedDijkstra(PreparedGeodesic):
    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        from scipy.sparse.csgraph import dijkstra

        return np.asarray(
            dijkstra(self.graph, directed=False, indices=sources, min_only=True), dtype=np.float64
        )

    def _distance_matrix(
        self, sources: NDArray[np.int64], targets: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        from scipy.sparse.csgraph import dijkstra

        D = dijkstra(self.graph, directed=False, indices=sources)
        return np.asarray(D, dtype=np.float64)[:, targets]

    def _path(self, source: int, target: int) -> NDArray[np.int64]:
        return dijkstra_path(self.graph, source, target)


class DijkstraGeodesic(GeodesicSolver):
    """Shortest paths on the edge graph (upper bound on geodesic distance, ~7% long).

    Capabilities: ``distances``, ``paths``. Options: none.
    """

    name: ClassVar[str] = "dijkstra"
    capabilities: ClassVar[frozenset[str]] = frozenset({"distances", "paths"})
    requires: ClassVar[tuple[str, ...]] = ("scipy",)
    extra: ClassVar[str | None] = "scipy"
    Options: ClassVar[type[BaseModel]] = NoOptions

    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> _PreparedDijkstra:
        return _PreparedDijkstra(V, F, self.name)
