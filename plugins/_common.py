"""Helpers shared by the built-in stage adapters and the runner.

* :func:`prepared_geodesic` / :func:`site_geodesics` (defined in
  :mod:`polarinterp.pipeline.geodesics`, re-exported here) — a geodesic backend prepared
  **once per mesh** (cached on the mesh, keyed by backend class and options), wrapped in the
  pipeline's :class:`~polarinterp.pipeline.geodesics.SiteGeodesics` (distance fields per
  site cached too), so the runner's matching costs and the splatter's paths share one
  preparation.
* :func:`split_connection` — recover ``(ψ_v, α)`` from a smooth connection
  ``g = ⋆1 d0 ψ_v + Hα`` (what the stage interfaces pass), so the adapters can call the
  :mod:`polarinterp.pipeline` functions, which take ``(ψ_v, α)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from polarinterp.pipeline.geodesics import has_capability, prepared_geodesic, site_geodesics

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["has_capability", "prepared_geodesic", "site_geodesics", "split_connection"]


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
