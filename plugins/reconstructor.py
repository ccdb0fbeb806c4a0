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

from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import InputError, SolverError
from polarinterp.mesh import TriMesh
from polarinterp.stages.reconstructor import FrameVectors, ReconstructionProblem, Reconstructor

__all__ = ["LSQOptions", "LSQReconstructor", "TreeReconstructor", "unit_vectors"]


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


def unit_vectors(phi: np.ndarray, anchor: int) -> np.ndarray:
    """``exp(i(φ − φ[:, anchor]))`` ``(k, |F|)`` complex from angles ``phi`` ``(k, |F|)`` (rad).

    The cosines and sines written straight into the real and imaginary parts: the same
    numbers as ``np.exp(1j * (phi - phi[:, [anchor]]))`` (whose real part is ``±0``,
    ``exp(±0) = 1``) without its complex temporaries. ``phi`` is overwritten by the
    rotated angles.
    """
    np.subtract(phi, phi[:, anchor : anchor + 1], out=phi)
    out = np.empty(phi.shape, dtype=np.complex128)
    np.cos(phi, out=out.real)
    np.sin(phi, out=out.imag)
    return out


def _frames(phi: np.ndarray, anchor: int, residual: np.ndarray) -> FrameVectors:
    return FrameVectors(vectors=unit_vectors(phi, anchor), residual=residual)


class TreeReconstructor(Reconstructor):
    """Integrate the connection along a fixed dual spanning tree, detail as a phase."""

    name: ClassVar[str] = "tree"
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame, O(|F|) per frame, all frames at once."""
        g, psi_f, anchor = _checked(mesh, problem)
        tree = mesh.dual_tree
        phi = tree.integrate(g, psi_f[:, tree.root], shift=mesh.transport)
        phi -= psi_f
        return _frames(phi, anchor, np.zeros(g.shape[0]))


class LSQOptions(BaseModel):
    """Options of ``lsq``.

    Attributes
    ----------
    tol : float, default 1e-13
        Relative residual of CG in the frames after the first (the first is direct).
    max_iter : int, default 500
        CG iteration cap per frame.
    direct : bool, default False
        Factorise every frame's normal equations (SuperLU) instead.
    """

    model_config = ConfigDict(extra="forbid")

    tol: float = Field(default=1e-13, gt=0)
    max_iter: int = Field(default=500, ge=1)
    direct: bool = False


class LSQReconstructor(Reconstructor):
    r"""Per-frame least squares on the power form (the paper, §9).

    Frame ``k``'s normal equations :math:`A_k^H A_k w = b_k` are the connection
    Laplacian :math:`D - S_k` of the dual graph (:math:`S_k` carries the edge rotations
    :math:`e^{iN(ρ+θ)}`). They are solved by conjugate gradients started from the
    power form integrated along the dual tree, :math:`u = e^{iNφ_{tree}}`, and
    preconditioned by the *gauged scalar Laplacian* :math:`U L_0^{-1} U^H`,
    :math:`U = \mathrm{diag}(u)`, :math:`L_0 = D - |S|` (the dual graph Laplacian,
    factorised once per mesh through the mesh's Poisson backend). For a trivial
    connection :math:`A^H A = U L_0 U^H` exactly and ``u`` is the minimiser, so CG
    stops at once (the stopping test is the true residual of the normal equations);
    otherwise the preconditioner is exact up to the non-trivial part. One factorisation
    per mesh instead of one per frame. Options ``tol`` (CG's relative residual) and
    ``max_iter``; ``direct: true`` factorises every frame (SuperLU), as before.
    """

    name: ClassVar[str] = "lsq"
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})
    Options: ClassVar[type[BaseModel]] = LSQOptions
    options: LSQOptions

    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame by a sparse solve per frame.

        ``residual`` is, per frame, ``max_e |w_R − e^{iN(ρ+θ)} w_L|`` (0 for an exact
        interpolant).

        Raises
        ------
        SolverError
            CG did not reach ``tol`` in ``max_iter`` iterations.
        """
        g, psi_f, anchor = _checked(mesh, problem)
        N = int(problem.N)
        root = mesh.dual_tree.root
        t = mesh.topology
        it = np.flatnonzero(t.interior)
        L, R = t.edge_faces[it, 0], t.edge_faces[it, 1]
        nF = mesh.n_faces
        free = np.ones(nF, dtype=bool)
        free[root] = False
        fidx = np.flatnonzero(free)
        deg = np.bincount(np.concatenate([L, R]), minlength=nF).astype(float)
        # the normal equations on the free faces, one fixed pattern for every frame:
        # (A^H A)_RL = −rot, (A^H A)_LR = −conj(rot); entries in the root's column go
        # to the right-hand side (w_root = 1)
        pos = np.cumsum(free) - 1
        both = free[L] & free[R]
        rows = np.concatenate([pos[fidx], pos[R[both]], pos[L[both]]])
        cols = np.concatenate([pos[fidx], pos[L[both]], pos[R[both]]])
        r_root, l_root = R == root, L == root  # edges from / to the root face
        m = fidx.size
        pattern = sp.csr_matrix(
            (np.arange(1, rows.size + 1, dtype=np.float64), (rows, cols)), shape=(m, m)
        )
        perm = (pattern.data - 1).astype(np.int64) if pattern.nnz == rows.size else None
        detail = np.asarray(mesh.d1.T.tocsr()[it] @ psi_f.T).T  # (n+1, |E_int|)
        direct = self.options.direct
        if not direct:
            L0 = mesh.factors.get("lsq.dual_laplacian", lambda: _dual_laplacian_factor(mesh))
            tree = mesh.dual_tree
        phi = np.empty((g.shape[0], nF))
        residual = np.zeros(g.shape[0])
        iterations = np.zeros(g.shape[0], dtype=np.int64)
        if not direct:  # the tree-integrated power forms: CG's start and gauge
            ang = tree.integrate(g, 0.0, shift=mesh.transport)
            ang -= psi_f
            ang -= ang[:, root : root + 1]
        diag = deg[fidx] + 0j  # the same in every frame
        tr = mesh.transport[it]
        for k in range(g.shape[0]):
            rot = np.exp(1j * N * (tr + g[k, it] + detail[k]))
            rb = rot[both]
            vals = np.concatenate([diag, -rb, -rb.conj()])
            if perm is None:  # two faces sharing two edges: let scipy sum the duplicates
                Aff = sp.csr_matrix((vals, (rows, cols)), shape=(m, m))
            else:
                Aff = sp.csr_matrix(
                    (vals[perm], pattern.indices, pattern.indptr), shape=(m, m), copy=False
                )
            rhs = np.zeros(m, dtype=complex)
            np.add.at(rhs, pos[R[l_root]], rot[l_root])  # −(A^H A)_{R,root} = rot
            np.add.at(rhs, pos[L[r_root]], rot[r_root].conj())  # −(A^H A)_{L,root}
            w = np.empty(nF, dtype=complex)
            w[root] = 1.0
            if direct:
                w[free] = spla.splu(Aff.tocsc()).solve(rhs)
            else:
                u = np.exp(1j * N * ang[k, free])
                w[free], iterations[k] = _gauged_cg(Aff, rhs, u, L0, self.options)
            # max_e |w_R − rot w_L|
            residual[k] = float(np.abs(w[R] - rot * w[L]).max(initial=0.0))
            phi[k] = np.angle(w) / N
        return _frames(phi, anchor, residual)


def _dual_laplacian_factor(mesh: TriMesh) -> Any:
    """The dual graph Laplacian on interior edges, root face pinned, factorised once."""
    t = mesh.topology
    it = np.flatnonzero(t.interior)
    L, R = t.edge_faces[it, 0], t.edge_faces[it, 1]
    nF = mesh.n_faces
    ones = np.ones(it.size)
    W = sp.csr_matrix((ones, (L, R)), shape=(nF, nF))
    W = W + W.T
    Lap = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
    return mesh.factor(sp.csc_matrix(Lap), np.array([mesh.dual_tree.root]))


def _norm(x: np.ndarray) -> float:
    """2-norm of a complex vector without BLAS (``np.linalg.norm`` of a complex array goes
    through strided BLAS dots: milliseconds per call on a loaded machine)."""
    return float(np.sqrt(np.square(x.real).sum() + np.square(x.imag).sum()))


def _gauged_cg(
    A: sp.csr_matrix, b: np.ndarray, u: np.ndarray, L0: Any, o: LSQOptions
) -> tuple[np.ndarray, int]:
    """CG on ``A x = b`` from ``u``, preconditioned by ``diag(u) L0⁻¹ diag(u)ᴴ`` (class notes).

    Stops when the true residual ``‖b − A x‖ ≤ tol ‖b‖`` (checked at the start: a trivial
    connection's ``u`` is the solution).
    """
    keep = L0.keep
    full = np.zeros(L0.n, dtype=complex)

    def pc(y: np.ndarray) -> np.ndarray:
        full[keep] = u.conj() * y
        return u * L0.solve(full, refine=0)[keep]

    x = u.copy()
    r = b - A @ x
    target = o.tol * _norm(b)
    if _norm(r) <= target:
        return x, 0
    z = pc(r)
    p = z.copy()
    rz = complex(np.vdot(r, z))
    for it in range(1, o.max_iter + 1):
        Ap = A @ p
        alpha = rz / complex(np.vdot(p, Ap))
        x += alpha * p
        r -= alpha * Ap
        if _norm(r) <= target:
            r_true = b - A @ x  # the recursive residual drifts: stop on the true one
            if _norm(r_true) <= 10 * target:
                return x, it
            r = r_true
        z = pc(r)
        rz_new = complex(np.vdot(r, z))
        p = z + (rz_new / rz) * p
        rz = rz_new
    raise SolverError(
        f"reconstructor 'lsq': CG did not reach tol {o.tol:.1e} in {o.max_iter} iterations"
    )
