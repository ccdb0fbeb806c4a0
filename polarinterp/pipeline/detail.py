r"""Detail function per frame (§8, eq. 8).

.. math::

    \min_{ψ_f^1..ψ_f^{n-1}} \tfrac12 \sum_{k=1}^{n} \|θ^k - θ^{k-1}\|^2,\qquad
    θ^k = g^k + d_1^⊤ ψ^k_f,\quad g^k = ⋆_1 d_0 ψ^k_v + H α^k,            \tag{8}

on interior edges, with :math:`ψ_f^0, ψ_f^n` the keyframes' and ``ψ_f`` constant along
each boundary loop (reduced face unknowns, ``d1_r = mesh.d1_reduced``). Each frame's
``ψ_f`` is returned with mean zero (the constant only rotates the frame globally, which
§9's synchronisation fixes).

Methods
-------
``"closed"`` (DESIGN.md §4)
    Split :math:`g^k = d_1^⊤ β^k + r^k` (least squares, one factorisation of
    :math:`d_{1r} d_{1r}^⊤` for all frames). The objective separates into
    :math:`\|d_1^⊤(φ^k - φ^{k-1})\|^2 + \|r^k - r^{k-1}\|^2` with
    :math:`φ^k = β^k + ψ^k_f`, minimised by the linear path
    :math:`φ^k = (1 - k/n) φ^0 + (k/n) φ^n`:
    :math:`ψ_f^k = \mathrm{lerp}(β^0 + ψ_f^0, β^n + ψ_f^n; k/n) - β^k`.
``"cg"`` (the paper)
    Conjugate gradients on the stacked normal equations
    :math:`(L_t ⊗ d_{1r}d_{1r}^⊤)\,Ψ = -[d_{1r}(2g^k - g^{k-1} - g^{k+1})]_k` (ends
    moved to the right-hand side), optionally preconditioned by the per-frame
    block :math:`(2 d_{1r}d_{1r}^⊤)^{-1}`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse.linalg as spla

from polarinterp.errors import InputError, SolverError
from polarinterp.mesh import TriMesh
from polarinterp.pipeline._linalg import pinned_solve

__all__ = ["DetailResult", "interpolate_detail", "smooth_connections"]


@dataclass
class DetailResult:
    """Detail functions per frame.

    Attributes
    ----------
    psi_f : (n+1, |F|) float
        Mean zero per frame; rows 0 and n are the keyframes'.
    objective : float
        ``½ Σ_k ‖θ^k − θ^{k−1}‖²`` (interior edges) of the returned functions.
    method : str
    iterations : int
    optimum : float
        The same at eq. 8's optimum (``objective`` unless ``offsets`` were added).
    """

    psi_f: np.ndarray
    objective: float
    method: str
    iterations: int
    optimum: float = float("nan")


def smooth_connections(mesh: TriMesh, psi_v: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """``g^k = ⋆1 d0 ψ^k_v + H α^k`` on interior edges, ``(n+1, |E|)``."""
    from polarinterp.pipeline.generators import exact_connections

    g = exact_connections(mesh, psi_v)
    if alpha.shape[1]:
        g = g + (mesh.harmonic @ alpha.T).T
        g[:, ~mesh.interior_edges] = 0.0
    return g


def _reduced(mesh: TriMesh, psi_f: np.ndarray) -> np.ndarray:
    """Reduced face values (mean over each face group) ``(|F_r|,)``."""
    cnt = np.bincount(mesh.face_group, minlength=mesh.n_face_groups)
    return np.bincount(mesh.face_group, weights=psi_f, minlength=mesh.n_face_groups) / cnt


def interpolate_detail(
    mesh: TriMesh,
    psi_v: np.ndarray,
    alpha: np.ndarray,
    psi_f0: np.ndarray,
    psi_f1: np.ndarray,
    *,
    method: Literal["closed", "cg"] = "closed",
    tol: float = 1e-13,
    max_iter: int | None = None,
    preconditioner: bool = True,
    offsets: np.ndarray | None = None,
) -> DetailResult:
    """Detail functions of every frame (§8).

    Parameters
    ----------
    mesh : TriMesh
    psi_v : (n+1, |V|) float
    alpha : (n+1, 2g) float
    psi_f0, psi_f1 : (|F|,) float
        Keyframe detail functions (constant along each boundary loop).
    method : {"closed", "cg"}
    tol : float
        CG relative residual.
    max_iter : int, optional
        CG iteration cap.
    preconditioner : bool
        Block preconditioner for CG.
    offsets : (n+1, |F|) float, optional
        Added to the optimum in the frames ``1..n−1`` (the sub-edge positions of
        travelling singularities, :func:`polarinterp.pipeline.subedge.detail_offsets`);
        the objective is that of the returned functions.

    Returns
    -------
    DetailResult

    Raises
    ------
    SolverError
        CG did not reach ``tol``.
    """
    if method not in ("closed", "cg"):
        raise InputError(f"unknown detail interpolator {method!r} (choose closed, cg)")
    n = psi_v.shape[0] - 1
    g = smooth_connections(mesh, psi_v, alpha)
    d1r = mesh.d1_reduced
    fac = mesh.face_laplacian_factor
    lift = mesh.face_group
    nr = mesh.n_face_groups
    e0, e1 = _reduced(mesh, psi_f0), _reduced(mesh, psi_f1)
    out = np.empty((n + 1, mesh.n_faces))
    out[0], out[n] = psi_f0, psi_f1
    iters = 0
    if n >= 2:
        if method == "closed":
            beta = pinned_solve(fac, d1r @ g.T)  # (|F_r|, n+1)
            k = np.arange(n + 1) / n
            phi = np.outer(beta[:, 0] + e0, 1 - k) + np.outer(beta[:, n] + e1, k)
            red = (phi - beta)[:, 1:n]
        else:
            red, iters = _cg(mesh, g, e0, e1, n, nr, tol, max_iter, preconditioner)
        full = red[lift].T
        out[1:n] = full - full.mean(axis=1, keepdims=True)
    optimum = _objective(mesh, g, out)
    if n >= 2 and offsets is not None:
        full = out[1:n] + np.asarray(offsets, dtype=float)[1:n]
        out[1:n] = full - full.mean(axis=1, keepdims=True)
        return DetailResult(out, _objective(mesh, g, out), method, iters, optimum)
    return DetailResult(out, optimum, method, iters, optimum)


def _objective(mesh: TriMesh, g: np.ndarray, psi_f: np.ndarray) -> float:
    """``½ Σ_k ‖θ^k − θ^{k−1}‖²`` on interior edges for ``θ = g + d1ᵀψ_f``."""
    theta = g + (mesh.d1.T @ psi_f.T).T * mesh.interior_edges[None, :]
    return 0.5 * float((np.diff(theta, axis=0) ** 2).sum())


def _cg(mesh, g, e0, e1, n, nr, tol, max_iter, preconditioner):  # type: ignore[no-untyped-def]
    d1r = mesh.d1_reduced
    A1 = (d1r @ d1r.T).tocsr()
    k = n - 1
    gg = g.T.copy()  # (|E|, n+1); the fixed ends carry their detail part
    gg[:, 0] += d1r.T @ e0
    gg[:, n] += d1r.T @ e1
    Lg = 2.0 * gg[:, 1:n] - gg[:, :-2] - gg[:, 2:]
    b = -(d1r @ Lg)  # (|F_r|, n−1)

    def mv(x: np.ndarray) -> np.ndarray:
        X = x.reshape(nr, k, order="F")
        Y = 2.0 * X
        Y[:, 1:] -= X[:, :-1]
        Y[:, :-1] -= X[:, 1:]
        return (A1 @ Y).ravel(order="F")

    op = spla.LinearOperator((nr * k, nr * k), matvec=mv, dtype=float)
    M = None
    if preconditioner:
        fac = mesh.face_laplacian_factor

        def pc(x: np.ndarray) -> np.ndarray:
            X = x.reshape(nr, k, order="F")
            return (0.5 * pinned_solve(fac, X, refine=0)).ravel(order="F")  # CG preconditioner

        M = spla.LinearOperator((nr * k, nr * k), matvec=pc, dtype=float)
    count = [0]

    def cb(_x: np.ndarray) -> None:
        count[0] += 1

    x, info = spla.cg(
        op,
        b.ravel(order="F"),
        rtol=tol,
        atol=0.0,
        maxiter=max_iter or 20 * nr * k,
        M=M,
        callback=cb,
    )
    if info != 0:
        raise SolverError(f"detail CG (eq. 8) did not converge (info={info}, tol={tol:.1e})")
    return x.reshape(nr, k, order="F"), count[0]
