r"""Heat-method geodesic distances (Crane et al. 2013): potpourri3d or libigl.

Distances: one short-time heat flow :math:`(M - tL)u = \delta_S`, normalised
gradient :math:`X = -\nabla u/|\nabla u|`, and a Poisson solve :math:`L d = \nabla\cdot X`
— both matrices factored once in ``prepare``; each query is two back-substitutions
(~10 ms per source at 25k vertices). Mean error ~0.7% against exact distances on
the shared meshes (potpourri3d's intrinsic-Delaunay "robust" variant); libigl's
extrinsic variant is less accurate on poorly shaped triangles.

Paths: steepest descent of the source's heat distance field snapped to vertices
and edges (:func:`~polarinterp.backend_kinds.geodesic.descent_path`), with a Dijkstra
fallback at spurious local minima.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.geodesic import GeodesicSolver, PreparedGeodesic

__all__ = ["HeatGeodesic", "HeatGeodesicIGL"]


class HeatOptions(BaseModel):
    """Options of :class:`HeatGeodesic` (potpourri3d).

    Attributes
    ----------
    t_coef : float
        Heat time as a multiple of the squared mean edge length.
    use_robust : bool
        Intrinsic Delaunay (tufted cover) Laplacian: robust on bad meshes.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_coef: float = Field(1.0, gt=0, le=1e6, allow_inf_nan=False)
    use_robust: bool = True


class HeatIGLOptions(BaseModel):
    """Options of :class:`HeatGeodesicIGL` (libigl ``heat_geodesics_*``).

    Attributes
    ----------
    t : float or None
        Heat time; ``None`` uses libigl's default (squared mean edge length).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    t: float | None = Field(None, gt=0, allow_inf_nan=False)


class _PreparedPP3D(PreparedGeodesic):
    def __init__(self, V: NDArray[np.float64], F: NDArray[np.int64], solver: str, impl: object):
        super().__init__(V, F, solver)
        self._impl = impl

    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        if sources.size == 1:
            d = self._impl.compute_distance(int(sources[0]))  # type: ignore[attr-defined]
        else:
            d = self._impl.compute_distance_multisource(  # type: ignore[attr-defined]
                [int(s) for s in sources]
            )
        return np.asarray(d, dtype=np.float64)


class _PreparedIGL(PreparedGeodesic):
    def __init__(
        self, V: NDArray[np.float64], F: NDArray[np.int64], solver: str, igl: object, data: object
    ):
        super().__init__(V, F, solver)
        self._igl = igl
        self._data = data

    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        d = self._igl.heat_geodesics_solve(self._data, np.ascontiguousarray(sources))  # type: ignore[attr-defined]
        d = np.asarray(d, dtype=np.float64).ravel()
        return d - d[sources].min()


class HeatGeodesic(GeodesicSolver):
    """Heat method via potpourri3d ``MeshHeatMethodDistanceSolver`` (robust by default).

    Capabilities: ``distances``, ``paths``.
    """

    name: ClassVar[str] = "heat"
    capabilities: ClassVar[frozenset[str]] = frozenset({"distances", "paths"})
    requires: ClassVar[tuple[str, ...]] = ("potpourri3d",)
    extra: ClassVar[str | None] = "potpourri3d"
    Options: ClassVar[type[BaseModel]] = HeatOptions
    options: HeatOptions

    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> _PreparedPP3D:
        pp3d = self._import("potpourri3d")
        impl = pp3d.MeshHeatMethodDistanceSolver(
            V, F, t_coef=self.options.t_coef, use_robust=self.options.use_robust
        )
        return _PreparedPP3D(V, F, self.name, impl)


class HeatGeodesicIGL(GeodesicSolver):
    """Heat method via libigl ``heat_geodesics_precompute`` / ``heat_geodesics_solve``.

    Capabilities: ``distances``, ``paths``.
    """

    name: ClassVar[str] = "heat-igl"
    capabilities: ClassVar[frozenset[str]] = frozenset({"distances", "paths"})
    requires: ClassVar[tuple[str, ...]] = ("igl",)
    extra: ClassVar[str | None] = "libigl"
    Options: ClassVar[type[BaseModel]] = HeatIGLOptions
    options: HeatIGLOptions

    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> _PreparedIGL:
        igl = self._import("igl")
        data = igl.HeatGeodesicsData()
        if self.options.t is None:
            igl.heat_geodesics_precompute(V, F, data)
        else:
            igl.heat_geodesics_precompute(V, F, float(self.options.t), data)
        return _PreparedIGL(V, F, self.name, igl, data)
