"""Helpers shared by the built-in stage adapters and the runner.

* :func:`prepared_geodesic` / :func:`site_geodesics` (defined in
  :mod:`polarinterp.pipeline.geodesics`, re-exported here) — a geodesic backend prepared
  **once per mesh** (cached on the mesh, keyed by backend class and options), wrapped in the
  pipeline's :class:`~polarinterp.pipeline.geodesics.SiteGeodesics` (distance fields per
  site cached too), so the runner's matching costs and the splatter's paths share one
  preparation.
* :func:`connection_parts` — ``(ψ_v, α)`` of a detail/reconstruction problem: the
  problem's own (the runner passes them) or, for a problem that carries only the smooth
  connection ``g = ⋆1 d0 ψ_v + Hα``, :func:`split_connection` recovers them, so the
  adapters can call the :mod:`polarinterp.pipeline` functions, which take ``(ψ_v, α)``.
* :func:`sites_to_list` — stage sites as the pipeline's site list.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from polarinterp.pipeline.geodesics import has_capability, prepared_geodesic, site_geodesics

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = [
    "connection_parts",
    "has_capability",
    "prepared_geodesic",
    "site_geodesics",
    "sites_to_list",
    "split_connection",
]


def sites_to_list(sites: Any) -> list[tuple[str, int]]:
    """Stage :class:`~polarinterp.stages.matcher.Sites` as ``[("vertex", v) | ("loop", b)]``."""
    return [
        ("loop", int(b)) if b >= 0 else ("vertex", int(v))
        for v, b in zip(np.asarray(sites.vertex), np.asarray(sites.loop), strict=True)
    ]


def connection_parts(mesh: TriMesh, problem: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(ψ_v, α)`` of a detail/reconstruction problem: its own, else :func:`split_connection`."""
    if problem.psi_v is not None and problem.alpha is not None:
        return np.asarray(problem.psi_v, dtype=float), np.asarray(problem.alpha, dtype=float)
    return split_connection(mesh, np.asarray(problem.connection, dtype=float))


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
