r"""Reconstructors (§9): ``tree`` (dual-tree integration) and ``lsq`` (the paper).

Every frame's connection :math:`θ^k = ⋆_1 d_0 ψ^k_v + Hα^k + d_1^⊤ψ^k_f` is trivial for
the N-RoSy (holonomy :math:`2πI/N` on every cycle), so the face angles follow from
:math:`φ_R = φ_L + ρ_e + θ_e` (mod :math:`2π/N`), up to one global rotation per frame
that §9's synchronisation chooses (the Synchronizer stage). Each frame is rotated so the
representative at the problem's ``anchor_face`` has angle 0. The two agree to 1e-8.

Implementations
---------------
``tree`` (an improvement over the paper)
    Integrate the smooth part :math:`⋆_1 d_0 ψ_v + Hα` with ``ρ`` along the mesh's
    fixed dual spanning tree (O(|F|) per frame, all frames at once) and apply the
    detail as a phase: :math:`φ_f \mathrel{-}= ψ_f(f)` (since
    :math:`(d_1^⊤ψ)_e = ψ(L) - ψ(R)`).
``lsq`` (the paper)
    Per frame, least squares on the power form:
    :math:`\min_w \sum_e |w_{R(e)} - e^{iN(ρ_e + θ_e)} w_{L(e)}|^2` with
    :math:`w_{root} = 1` (a sparse complex Hermitian solve per frame). The minimum is
    zero for a trivial connection; ``residual`` reports it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.stages.reconstructor import FrameVectors, ReconstructionProblem, Reconstructor

__all__ = ["LSQReconstructor", "TreeReconstructor"]


def _checked(mesh: TriMesh, problem: ReconstructionProblem) -> tuple[np.ndarray, np.ndarray, int]:
    """``(connection (n+1, |E|), psi_f (n+1, |F|), anchor face)``, shapes checked."""
    conn = np.asarray(problem.connection, dtype=float)
    psi_f = np.asarray(problem.psi_f, dtype=float)
    if psi_f.shape != (conn.shape[0], mesh.n_faces):
        raise InputError(
            f"reconstructor: psi_f has shape {psi_f.shape}, expected ({conn.shape[0]}, "
            f"{mesh.n_faces})"
        )
    a = int(problem.anchor_face)
    if not 0 <= a < mesh.n_faces:
        raise InputError(f"reconstructor: anchor face {a} out of range")
    return conn, psi_f, a


def _frames(phi: np.ndarray, anchor: int, residual: np.ndarray) -> FrameVectors:
    return FrameVectors(vectors=np.exp(1j * (phi - phi[:, anchor : anchor + 1])), residual=residual)


class TreeReconstructor(Reconstructor):
    """Integrate the connection along a fixed dual spanning tree, detail as a phase."""

    name: ClassVar[str] = "tree"
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame, O(|F|) per frame, all frames at once."""
        g, psi_f, anchor = _checked(mesh, problem)
        tree = mesh.dual_tree
        phi = tree.integrate(mesh.transport[None, :] + g, psi_f[:, tree.root]) - psi_f
        return _frames(phi, anchor, np.zeros(g.shape[0]))


class LSQReconstructor(Reconstructor):
    """Per-frame least squares on the power form (the paper, §9)."""

    name: ClassVar[str] = "lsq"
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame by a sparse solve per frame.

        ``residual`` is, per frame, ``max_e |w_R − e^{iN(ρ+θ)} w_L|`` (0 for an exact
        interpolant).
        """
        g, psi_f, anchor = _checked(mesh, problem)
        N = int(problem.N)
        root = mesh.dual_tree.root
        t = mesh.topology
        it = np.flatnonzero(t.interior)
        L, R = t.edge_faces[it, 0], t.edge_faces[it, 1]
        nF, m = mesh.n_faces, it.size
        free = np.ones(nF, dtype=bool)
        free[root] = False
        detail = (mesh.d1.T @ psi_f.T).T
        phi = np.empty((g.shape[0], nF))
        residual = np.zeros(g.shape[0])
        rows = np.concatenate([np.arange(m), np.arange(m)])
        for k in range(g.shape[0]):
            theta = g[k, it] + detail[k, it]
            rot = np.exp(1j * N * (mesh.transport[it] + theta))
            A = sp.csr_matrix(
                (np.concatenate([np.ones(m), -rot]), (rows, np.concatenate([R, L]))),
                shape=(m, nF),
            ).astype(complex)
            Af = A[:, free]
            rhs = -A[:, root].toarray().ravel()  # w_root = 1
            AhA = (Af.conj().T @ Af).tocsc()
            w = np.empty(nF, dtype=complex)
            w[root] = 1.0
            w[free] = spla.splu(AhA).solve(Af.conj().T @ rhs)
            residual[k] = float(np.abs(A @ w).max(initial=0.0))
            phi[k] = np.angle(w) / N
        return _frames(phi, anchor, residual)
