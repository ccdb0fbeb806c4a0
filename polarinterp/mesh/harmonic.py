"""Harmonic dual 1-forms and the period matrix.

Dual 1-forms live on interior edges. We use the inner product
``⟨a, b⟩ = aᵀ ⋆1⁻¹ b`` (the natural metric on dual 1-forms); in it the three Hodge
components ``⋆1 d0 ψ_v``, ``d1ᵀ ψ_f`` (``ψ_f`` constant along each boundary loop) and
``H α`` are mutually orthogonal. The harmonic space is
``{h : d0ᵀ h = 0,  d1_r ⋆1⁻¹ h = 0}`` (``2g``-dimensional), where ``d1_r`` is ``d1``
restricted to interior edges with the rows of faces along each boundary loop summed.

Basis: ``H = Π_harm(⋆1 Gᵀ)``, the harmonic projections of the Riesz representers of the
generator period functionals. A generator row ``c`` is itself a closed primal 1-form
(``d1 cᵀ = 0``: a dual cycle enters and leaves every face it visits), so ``⋆1 cᵀ`` has no
co-exact part and the projection only removes the exact part:

.. math::  H = ⋆_1 (G^⊤ + d_0 U), \\qquad Δ_0 U = −d_0^⊤ ⋆_1 G^⊤,

one multi-right-hand-side solve with the (already factorised) ``Δ0``. Then
``P = G H = Hᵀ ⋆1⁻¹ H`` is symmetric positive definite (a Gram matrix), hence invertible.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from polarinterp.mesh.factor import PinnedFactor


def harmonic_basis(
    G: sp.csr_matrix,
    star1: np.ndarray,
    interior: np.ndarray,
    d0: sp.csr_matrix,
    laplacian_factor: PinnedFactor,
) -> np.ndarray:
    """Harmonic basis ``H`` of shape ``(|E|, 2g)`` (zero on boundary edges).

    Parameters
    ----------
    G : (2g, |E|) sparse
        Generator cycles (closed dual cycles through interior edges).
    star1 : (|E|,)
        Diagonal of ``⋆1`` (0 on boundary edges).
    interior : (|E|,) bool
    d0 : (|E|, |V|) sparse
    laplacian_factor : PinnedFactor
        Factorisation of ``Δ0``.
    """
    if G.shape[0] == 0:
        return np.zeros((star1.shape[0], 0))
    gamma = G.T.toarray()
    U = laplacian_factor.solve(-(d0.T @ (star1[:, None] * gamma)))
    H = star1[:, None] * (gamma + d0 @ U)
    H[~interior] = 0.0
    return np.asarray(H)
