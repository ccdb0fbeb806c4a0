r"""Field reconstruction from the interpolated polar components (§9).

Every frame's connection :math:`θ^k = ⋆_1 d_0 ψ^k_v + Hα^k + d_1^⊤ψ^k_f` is trivial for
the N-RoSy (holonomy :math:`2πI/N` on every cycle), so the face angles follow from
:math:`φ_R = φ_L + ρ_e + θ_e` (mod :math:`2π/N`), up to one global rotation per frame
that §9's synchronisation (:mod:`polarinterp.pipeline.sync`) chooses. Both methods put
the representative's angle 0 in the reference face ``mesh.dual_tree.root``.

Methods
-------
``"tree"`` (DESIGN.md §4)
    Integrate the smooth part :math:`⋆_1 d_0 ψ_v + Hα` with ``ρ`` along the mesh's
    fixed dual spanning tree (O(|F|) per frame, all frames at once) and apply the
    detail as a phase: :math:`φ_f \mathrel{-}= ψ_f(f)` (since
    :math:`(d_1^⊤ψ)_e = ψ(L) - ψ(R)`).
``"lsq"`` (the paper)
    Per frame, least squares on the power form:
    :math:`\min_w \sum_e |w_{R(e)} - e^{iN(ρ_e + θ_e)} w_{L(e)}|^2` with
    :math:`w_{root} = 1` (a sparse complex Hermitian solve per frame). The minimum is
    zero for a trivial connection; ``residual`` reports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.detail import smooth_connections

__all__ = ["ReconstructResult", "reconstruct_frames"]


@dataclass
class ReconstructResult:
    """Per-frame face angles before synchronisation.

    Attributes
    ----------
    angles : (n+1, |F|) float
        Representative angle per face in the face bases (0 at the reference face).
    method : str
    residual : float
        ``lsq``: largest per-frame ``max_e |w_R − e^{iN(ρ+θ)} w_L|``; ``tree``: 0.
    """

    angles: np.ndarray
    method: str
    residual: float


def reconstruct_frames(
    mesh: TriMesh,
    N: int,
    psi_v: np.ndarray,
    alpha: np.ndarray,
    psi_f: np.ndarray,
    *,
    method: Literal["tree", "lsq"] = "tree",
) -> ReconstructResult:
    """Face angles of every frame (§9), reference face at angle 0.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    psi_v : (n+1, |V|) float
    alpha : (n+1, 2g) float
    psi_f : (n+1, |F|) float
    method : {"tree", "lsq"}

    Returns
    -------
    ReconstructResult
    """
    g = smooth_connections(mesh, psi_v, alpha)  # (n+1, |E|)
    tree = mesh.dual_tree
    root = tree.root
    if method == "tree":
        phi = tree.integrate(mesh.transport[None, :] + g, psi_f[:, root]) - psi_f
        return ReconstructResult(phi, "tree", 0.0)
    if method != "lsq":
        raise InputError(f"unknown reconstructor {method!r} (choose tree, lsq)")
    t = mesh.topology
    it = np.flatnonzero(t.interior)
    L, R = t.edge_faces[it, 0], t.edge_faces[it, 1]
    nF, m = mesh.n_faces, it.size
    free = np.ones(nF, dtype=bool)
    free[root] = False
    detail = (mesh.d1.T @ psi_f.T).T
    out = np.empty((psi_v.shape[0], nF))
    worst = 0.0
    rows = np.concatenate([np.arange(m), np.arange(m)])
    for k in range(psi_v.shape[0]):
        theta = g[k, it] + detail[k, it]
        rot = np.exp(1j * N * (mesh.transport[it] + theta))
        A = sp.csr_matrix(
            (np.concatenate([np.ones(m), -rot]), (rows, np.concatenate([R, L]))), shape=(m, nF)
        ).astype(complex)
        Af = A[:, free]
        rhs = -A[:, root].toarray().ravel()  # w_root = 1
        AhA = (Af.conj().T @ Af).tocsc()
        w = np.empty(nF, dtype=complex)
        w[root] = 1.0
        w[free] = spla.splu(AhA).solve(Af.conj().T @ rhs)
        worst = max(worst, float(np.abs(A @ w).max(initial=0.0)))
        out[k] = np.angle(w) / N
    return ReconstructResult(out, "lsq", worst)
