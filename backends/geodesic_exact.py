r"""Exact polyhedral geodesic distances (MMP) with libigl ``igl.exact_geodesic``.

:math:`d_S(v)` is the exact length of the shortest path on the polyhedral surface
(Mitchell–Mount–Papadimitriou, libigl's implementation). ``exact_geodesic``
returns an *empty* array unless target vertices are given, so every call passes
``VT`` explicitly (all vertices for :meth:`distances`, the targets for
:meth:`distance_matrix`). Cost is seconds to minutes per source on large meshes:
meant for small meshes, tests and reference values. Paths follow the steepest
descent of the exact distance field snapped to edges
(:func:`~polarinterp.backend_kinds.geodesic.descent_path`), so the *path* is a vertex
approximation of the exact geodesic.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from polarinterp.backend_kinds.geodesic import GeodesicSolver, PreparedGeodesic
from polarinterp.errors import SolverError
from polarinterp.options import NoOptions

__all__ = ["ExactGeodesic"]

_EMPTY = np.zeros(0, dtype=np.int64)


class _PreparedExact(PreparedGeodesic):
    def __init__(self, V: NDArray[np.float64], F: NDArray[np.int64], solver: str, igl: object):
        super().__init__(V, F, solver)
        self._igl = igl

    def _query(self, sources: NDArray[np.int64], targets: NDArray[np.int64]) -> NDArray:
        vs = np.ascontiguousarray(sources)
        vt = np.ascontiguousarray(targets)
        d = self._igl.exact_geodesic(self.V, self.F, vs, _EMPTY, vt, _EMPTY)  # type: ignore[attr-defined]
        d = np.asarray(d, dtype=np.float64).ravel()
        if d.shape != targets.shape:
            raise SolverError(
                f"geodesic backend '{self.solver}': igl.exact_geodesic returned {d.size} values "
                f"for {targets.size} targets"
            )
        return d

    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        return self._query(sources, np.arange(self.n_vertices, dtype=np.int64))

    def _distance_matrix(
        self, sources: NDArray[np.int64], targets: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        return np.stack([self._query(np.array([s], dtype=np.int64), targets) for s in sources])


class ExactGeodesic(GeodesicSolver):
    """Exact (MMP) geodesic distances via libigl; slow, for small meshes.

    Capabilities: ``distances``, ``paths``, ``exact``. Options: none.
    """

    name: ClassVar[str] = "exact"
    capabilities: ClassVar[frozenset[str]] = frozenset({"distances", "paths", "exact"})
    requires: ClassVar[tuple[str, ...]] = ("igl",)
    extra: ClassVar[str | None] = "libigl"
    Options: ClassVar[type[BaseModel]] = NoOptions

    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> _PreparedExact:
        return _PreparedExact(V, F, self.name, self._import("igl"))
