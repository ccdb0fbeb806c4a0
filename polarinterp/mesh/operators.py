"""Discrete exterior calculus operators (``docs/conventions.md``).

``d0`` (|E|×|V|): ``d0[e, a] = −1``, ``d0[e, b] = +1``.
``d1`` (|F|×|E|): ``+1`` where the face traverses the edge ``a → b`` (it is ``L(e)``),
``−1`` where it is ``R(e)``; hence ``d1 @ d0 = 0``.
``⋆1``: cotan weights on interior edges, clamped below at :data:`STAR1_FLOOR`, 0 on
boundary edges. ``Δ0 = d0ᵀ ⋆1 d0`` (positive semi-definite).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from polarinterp.mesh.topology import Topology

#: Lower clamp of interior cotan weights (dimensionless). Every identity of the polar
#: decomposition is algebraic and holds for any positive diagonal ``⋆1``; the clamp
#: keeps ``Δ0`` positive definite on the complement of constants on meshes with
#: obtuse (Delaunay-violating) edges.
STAR1_FLOOR = 1e-5


def build_d0(topo: Topology) -> sp.csr_matrix:
    """``d0`` of shape ``(|E|, |V|)``."""
    nE = topo.n_edges
    rows = np.repeat(np.arange(nE), 2)
    cols = topo.edges.reshape(-1)
    vals = np.tile([-1.0, 1.0], nE)
    return sp.csr_matrix((vals, (rows, cols)), shape=(nE, topo.n_vertices))


def build_d1(topo: Topology) -> sp.csr_matrix:
    """``d1`` of shape ``(|F|, |E|)``."""
    nF = topo.n_faces
    rows = np.repeat(np.arange(nF), 3)
    cols = topo.face_edges.reshape(-1)
    vals = topo.face_edge_signs.reshape(-1).astype(float)
    return sp.csr_matrix((vals, (rows, cols)), shape=(nF, topo.n_edges))


def build_star1(topo: Topology, cot: np.ndarray, floor: float = STAR1_FLOOR) -> np.ndarray:
    """Diagonal of ``⋆1`` ``(|E|,)``: clamped cotan weights inside, 0 on the boundary."""
    return np.where(topo.interior, np.maximum(cot, floor), 0.0)


def build_laplacian(d0: sp.csr_matrix, star1: np.ndarray) -> sp.csc_matrix:
    """``Δ0 = d0ᵀ ⋆1 d0`` of shape ``(|V|, |V|)``, PSD."""
    return (d0.T @ sp.diags(star1) @ d0).tocsc()
