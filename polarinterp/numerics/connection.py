r"""The connection of the polar representation and its parts (§3.1).

On interior edges a field's principal-matching connection is

.. math::  θ = \underbrace{⋆_1 d_0 ψ_v}_{\text{exact}} + \underbrace{Hα}_{\text{harmonic}}
           + \underbrace{d_1^⊤ ψ_f}_{\text{detail}},

0 on boundary edges (``docs/conventions.md``). The pipeline interpolates the *smooth*
part :math:`g = ⋆_1 d_0 ψ_v + Hα` (§6–§7) and the detail part (§8) separately; every
stage and the runner build these forms here, one place for the formula.

Every function takes one frame (``psi_v`` of shape ``(|V|,)``) or many, frames first
(``(k, |V|)``), and returns ``(|E|,)`` or ``(k, |E|)`` in radians, frames as C-ordered
rows (what every consumer reads row by row: the legalisation's rotations, eq. 8's
right-hand sides, eq. 7's chain terms; a Fortran-ordered block, as scipy's product of
all frames at once leaves it, made each of them read with a stride of ``k`` doubles, up
to 2x slower at 100k faces). The products are one sparse product per frame
(:func:`~polarinterp.numerics.rows.rows_product`): the same sums, the same bits.
"""

from __future__ import annotations

import numpy as np

from polarinterp.mesh import TriMesh
from polarinterp.numerics.rows import column_blocks, rows_product

__all__ = [
    "detail_connection",
    "exact_connection",
    "smooth_connection",
]


def exact_connection(mesh: TriMesh, psi_v: np.ndarray) -> np.ndarray:
    """``⋆1 d0 ψ_v`` on interior edges, 0 on boundary edges.

    Parameters
    ----------
    mesh : TriMesh
    psi_v : ndarray, shape (|V|,) or (k, |V|)
        Curvature potentials (radians).

    Returns
    -------
    ndarray, shape (|E|,) or (k, |E|)
    """
    psi = np.asarray(psi_v, dtype=float)
    theta = rows_product(mesh.d0, np.atleast_2d(psi))  # (k, |E|), C order
    theta *= mesh.star1[None, :]
    if not mesh.interior_edges.all():
        theta[:, ~mesh.interior_edges] = 0.0
    return theta[0] if psi.ndim == 1 else theta


def smooth_connection(mesh: TriMesh, psi_v: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """``g = ⋆1 d0 ψ_v + Hα`` on interior edges, 0 on boundary edges.

    Parameters
    ----------
    mesh : TriMesh
    psi_v : ndarray, shape (|V|,) or (k, |V|)
    alpha : ndarray, shape (2g,) or (k, 2g)
        Harmonic coefficients in the basis ``mesh.harmonic``.

    Returns
    -------
    ndarray, shape (|E|,) or (k, |E|)
    """
    g = np.atleast_2d(exact_connection(mesh, psi_v))
    a = np.atleast_2d(np.asarray(alpha, dtype=float))
    if a.shape[1]:
        h = mesh.harmonic @ a.T  # (|E|, k): added to g's rows in blocks of columns
        for c in column_blocks(g.shape[1], g.shape[0]):
            g[:, c] += h[c].T
        if not mesh.interior_edges.all():
            g[:, ~mesh.interior_edges] = 0.0
    return g[0] if np.ndim(psi_v) == 1 else g


def detail_connection(mesh: TriMesh, psi_f: np.ndarray) -> np.ndarray:
    """``d1ᵀ ψ_f`` on interior edges (``(d1ᵀψ)_e = ψ(L) − ψ(R)``), 0 on boundary edges.

    Parameters
    ----------
    mesh : TriMesh
    psi_f : ndarray, shape (|F|,) or (k, |F|)

    Returns
    -------
    ndarray, shape (|E|,) or (k, |E|)
    """
    psi = np.asarray(psi_f, dtype=float)
    out = np.atleast_2d((mesh.d1.T @ np.atleast_2d(psi).T).T)
    out[:, ~mesh.interior_edges] = 0.0
    return out[0] if psi.ndim == 1 else out
