"""Helpers shared by the built-in stage adapters and the runner.

* :func:`prepared_geodesic` / :func:`site_geodesics` — a geodesic backend prepared
  **once per mesh** (cached on the mesh, keyed by backend class and options), wrapped in the
  pipeline's :class:`~polarinterp.pipeline.geodesics.SiteGeodesics` (distance fields per
  site cached too), so the runner's matching costs and the splatter's paths share one
  preparation.
* :func:`split_connection` — recover ``(ψ_v, α)`` from a smooth connection
  ``g = ⋆1 d0 ψ_v + Hα`` (what the stage interfaces pass), so the adapters can call the
  :mod:`polarinterp.pipeline` functions, which take ``(ψ_v, α)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh
    from polarinterp.pipeline.geodesics import SiteGeodesics

__all__ = ["has_capability", "prepared_geodesic", "site_geodesics", "split_connection"]


def has_capability(backend: Any, capability: str) -> bool:
    """Whether a backend instance's class declares ``capability``."""
    return capability in frozenset(getattr(backend, "capabilities", ()) or ())


def _backend_key(backend: Any) -> str:
    """Class and options of a backend: equal choices share one per-mesh preparation."""
    cls = type(backend)
    opts = getattr(backend, "options", None)
    try:
        text = opts.model_dump_json() if opts is not None else ""
    except AttributeError:  # options that are not a pydantic model: this instance only
        text = f"id={id(backend)}"
    return f"{cls.__module__}.{cls.__qualname__}:{getattr(backend, 'name', '')}:{text}"


def prepared_geodesic(mesh: TriMesh, backend: Any) -> Any:
    """``backend.prepare(V, F)`` once per mesh and backend choice (class and options).

    Parameters
    ----------
    mesh : TriMesh
    backend : GeodesicSolver
        An unprepared geodesic backend instance.

    Returns
    -------
    PreparedGeodesic
    """
    return mesh.cached(
        f"polarinterp.geodesic.prepared:{_backend_key(backend)}",
        lambda: backend.prepare(mesh.V, mesh.F),
    )


def site_geodesics(mesh: TriMesh, backend: Any | None) -> SiteGeodesics:
    """Site distances and paths through ``backend`` (cached on the mesh).

    Distances come from ``backend`` when it has the ``"distances"`` capability, else
    from shortest edge paths (:class:`~polarinterp.pipeline.geodesics.EdgeDijkstra`);
    paths always come from ``backend`` when given (e.g. ``edge-flip``).

    Parameters
    ----------
    mesh : TriMesh
    backend : GeodesicSolver or None
        ``None``: edge Dijkstra for both.

    Returns
    -------
    SiteGeodesics
    """
    from polarinterp.pipeline.geodesics import SiteGeodesics, default_geodesics

    def build() -> SiteGeodesics:
        if backend is None:
            return SiteGeodesics(mesh)
        prepared = prepared_geodesic(mesh, backend)
        oracle = prepared if has_capability(backend, "distances") else default_geodesics(mesh)
        return SiteGeodesics(mesh, oracle, prepared)

    key = "none" if backend is None else _backend_key(backend)
    return mesh.cached(f"polarinterp.geodesic.sites:{key}", build)


def split_connection(mesh: TriMesh, connection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""``(ψ_v, α)`` per frame with ``⋆1 d0 ψ_v + Hα = connection`` on interior edges.

    Since :math:`d_0^\top H = 0`, :math:`Δ_0 ψ_v = d_0^\top g`; then
    :math:`α = P^{-1} G (g - ⋆_1 d_0 ψ_v)` (Hodge decomposition of DESIGN.md §2).

    Parameters
    ----------
    mesh : TriMesh
    connection : ndarray, shape (n+1, |E|)

    Returns
    -------
    psi_v : ndarray, shape (n+1, |V|)
        Mean zero over non-ear vertices.
    alpha : ndarray, shape (n+1, 2g)
    """
    g = np.array(connection, dtype=float, copy=True)
    g[:, ~mesh.interior_edges] = 0.0
    psi_v = mesh.solve_laplacian(mesh.d0.T @ g.T).T  # (n+1, |V|)
    if mesh.genus == 0:
        return psi_v, np.zeros((g.shape[0], 0))
    r = g - (mesh.star1[:, None] * (mesh.d0 @ psi_v.T)).T
    r[:, ~mesh.interior_edges] = 0.0
    alpha = np.linalg.solve(mesh.period_matrix, mesh.generators @ r.T).T
    return psi_v, alpha
