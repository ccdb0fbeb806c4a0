"""Harmonic dual 1-forms and the period matrix.

Dual 1-forms live on interior edges. We use the inner product
``⟨a, b⟩ = aᵀ ⋆1⁻¹ b`` (the natural metric on dual 1-forms); in it the three Hodge
components ``⋆1 d0 ψ_v``, ``d1ᵀ ψ_f`` (``ψ_f`` constant along each boundary loop) and
``H α`` are mutually orthogonal. The harmonic space is
``{h : d0ᵀ h = 0,  d1_r ⋆1⁻¹ h = 0}`` (``2g``-dimensional), where ``d1_r`` is ``d1``
restricted to interior edges with the rows of faces along each boundary loop summed.

Basis: ``H = Π_harm(⋆1 Gᵀ)``, the harmonic projections of the Riesz representers of the
generator period functionals. Then ``P = G H = Hᵀ ⋆1⁻¹ H`` is symmetric positive
definite (a Gram matrix), hence invertible.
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
    d1r: sp.csr_matrix,
    face_factor_weighted: PinnedFactor | None,
) -> np.ndarray:
    """Harmonic basis ``H`` of shape ``(|E|, 2g)`` (zero on boundary edges).

    Parameters
    ----------
    G : (2g, |E|) sparse
        Generator cycles.
    star1 : (|E|,)
        Diagonal of ``⋆1`` (0 on boundary edges).
    interior : (|E|,) bool
    d0 : (|E|, |V|) sparse
    laplacian_factor : PinnedFactor
        Factorisation of ``Δ0``.
    d1r : (|F_r|, |E|) sparse
        Reduced ``d1`` (boundary-loop rows summed; boundary-edge columns zero).
    face_factor_weighted : PinnedFactor
        Factorisation of ``d1_r ⋆1⁻¹ d1_rᵀ``.
    """
    n_gen = G.shape[0]
    if n_gen == 0:
        return np.zeros((star1.shape[0], 0))
    inv_star = np.zeros_like(star1)
    inv_star[interior] = 1.0 / star1[interior]
    omega = (G.T.toarray()) * star1[:, None]
    psi = laplacian_factor.solve(d0.T @ omega)
    omega = omega - star1[:, None] * (d0 @ psi)
    assert face_factor_weighted is not None
    beta = face_factor_weighted.solve(d1r @ (inv_star[:, None] * omega))
    H = omega - d1r.T @ beta
    H[~interior] = 0.0
    return np.asarray(H)
