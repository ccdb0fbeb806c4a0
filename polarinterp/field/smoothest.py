"""The smoothest unit N-RoSy field (Knöppel et al. 2013) on the power form ``w = u^N``.

The smallest eigenvector of the face connection Laplacian, or its Dirichlet problem
when face directions are prescribed. Singularities fall where the geometry puts them
and the detail part ``ψ_f`` is non-zero.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from polarinterp.errors import InputError, SolverError
from polarinterp.field.nrosy import NRoSyField, check_N
from polarinterp.mesh import TriMesh

DENSE_EIGEN_FACES = 64
"""Meshes with at most this many faces get the smoothest field from a dense eigensolver
(exact; ARPACK cannot take one eigenvector of a 1×1 or 2×2 problem)."""

CAPACITANCE_MAX = 32
"""Constrained designs with at most this many fixed faces reuse the shifted factor
(:meth:`ShiftedSystem.solve_free`: one extra solve per fixed face); more fixed faces get
their own factorisation of the free block."""

FREE_TOL = 1e-13
"""Relative residual ``‖A_FF w_F + A_FP wc‖ / ‖A_FP wc‖`` at which
:meth:`ShiftedSystem.solve_free` stops (a direct solve of the free block reaches
~1e-15)."""

LANCZOS_STEPS = 32
"""Solves :func:`smallest_eigenvector`'s Lanczos takes at most before it hands over to
ARPACK (it holds one vector of ``|F|`` complex numbers per step: 0.5 GB at 1M faces)."""

#: ARPACK (the fallback and ``eigensolver="arpack"``) computes this many of the lowest
#: eigenpairs, doubled up to :data:`ARPACK_CLUSTER_KMAX` while all are within
#: :data:`CLUSTER_RTOL` of the lowest: a multiple eigenvalue's eigenspace, onto which the
#: start vector is projected (what Lanczos returns).
ARPACK_CLUSTER_K = 4
ARPACK_CLUSTER_KMAX = 16
CLUSTER_RTOL = 1e-8

DESIGN_FACTORS = "design."
"""Name prefix of every keyframe-design factorisation in ``mesh.factors`` (the smoothest
fields' and the boundary harmonics' of :mod:`polarinterp.field.design`): a run releases
them once its keyframes exist."""

DESIGN_FACTOR_PREFIX = DESIGN_FACTORS + "smoothest:"
"""Name prefix of the smoothest design's factorisations in ``mesh.factors`` (one per
``N``)."""


def connection_laplacian(mesh: TriMesh, N: int) -> sp.csc_matrix:
    """Face connection Laplacian of the power form ``w = u^N`` ``(|F|, |F|)``, Hermitian PSD.

    ``wᴴ A w = Σ_e c_e |w_R − e^{iNρ_e} w_L|²`` over interior edges, with dimensionless
    weights ``c_e = ℓ_e² / (A_L + A_R)`` (primal over dual edge length, up to a constant).
    """
    t = mesh.topology
    it = np.flatnonzero(t.interior)
    L, R = t.edge_faces[it, 0], t.edge_faces[it, 1]
    ev = mesh.V[t.edges[it, 1]] - mesh.V[t.edges[it, 0]]
    c = np.einsum("ij,ij->i", ev, ev) / (mesh.face_areas[L] + mesh.face_areas[R])
    off = -c * np.exp(1j * N * mesh.transport[it])  # entry (R, L); (L, R) its conjugate
    nF = mesh.n_faces
    diag = np.bincount(R, c, minlength=nF) + np.bincount(L, c, minlength=nF)
    f = np.arange(nF, dtype=R.dtype)
    rows = np.concatenate([f, R, L])
    cols = np.concatenate([f, L, R])
    vals = np.concatenate([diag.astype(complex), off, np.conj(off)])
    return sp.csc_matrix((vals, (rows, cols)), shape=(nF, nF))


class ShiftedSystem:
    """``A``, the face masses ``M``, ``ε`` and one factorisation of ``A + εM`` on one mesh.

    Built once per mesh and ``N`` through the mesh's factor cache (name
    ``design.smoothest:N``, released by the run once its keyframes are designed): the
    unconstrained design's shift-invert Lanczos and every constrained design
    (:meth:`solve_free`) use it, so two smoothest keyframes cost one factorisation.

    Attributes
    ----------
    A : (|F|, |F|) complex csc
        :func:`connection_laplacian`.
    M : (|F|, |F|) diagonal
        Face areas over their mean (dimensionless).
    shift : float
        ``ε = 1e-8 · max(max_f |A_ff|, 1)``.
    lu : PreparedPoisson
        ``A + εM`` through the mesh's Poisson backend.
    """

    def __init__(self, mesh: TriMesh, N: int) -> None:
        self.A = connection_laplacian(mesh, N)
        self.M = sp.diags(mesh.face_areas / mesh.face_areas.mean())
        self.shift = 1e-8 * max(abs(self.A.diagonal()).max(), 1.0)
        self.lu = mesh.poisson.prepare((self.A + self.shift * self.M).tocsc())

    def factor_bytes(self) -> int | None:
        """Bytes of the factorisation (:func:`polarinterp.mesh.factor_cache.factor_bytes`)."""
        from polarinterp.mesh.factor_cache import factor_bytes

        return factor_bytes(self.lu)

    def solve_free(
        self, fixed: np.ndarray, wc: np.ndarray, tol: float = FREE_TOL, max_iter: int = 30
    ) -> np.ndarray | None:
        """``w`` with ``w[fixed] = wc`` and ``(A w)_f = 0`` on the other faces, or ``None``.

        The Dirichlet problem ``A_FF w_F = −A_FP wc`` by iterative refinement
        preconditioned with the shifted factor restricted to the free faces: with
        ``Z = (A + εM)⁻¹ E_P`` (one solve per fixed face) and ``C = Z_P``,
        ``(A_FF + εM_F)⁻¹ r = u_F − Z_F C⁻¹ u_P`` for ``u = (A + εM)⁻¹ [r; 0]`` (the
        capacitance form of the pinned solve). The error contracts by
        ``≈ ε / (λ_min(A_FF) + ε)`` per step; ``None`` (the caller factorises ``A_FF``
        itself) when the relative residual has not reached ``tol`` in ``max_iter`` steps.
        ``Z`` and the first step's ``u`` come from one solve of ``|P| + 1`` columns
        (SuperLU's multi-column solve: 0.047 s against 2 × 0.029 s for one fixed face on
        the 100k-face torus).
        """
        nF = self.A.shape[0]
        free = np.ones(nF, dtype=bool)
        free[fixed] = False
        A = sp.csr_matrix(self.A)
        w = np.zeros(nF, dtype=complex)
        w[fixed] = wc
        b = -(A[:, fixed] @ wc)[free]
        nb = float(np.linalg.norm(b))
        if nb == 0.0:
            return w
        P = fixed.size
        E = np.zeros((nF, P + 1), dtype=complex)
        E[fixed, np.arange(P)] = 1.0
        E[free, P] = b  # the first step's right-hand side [b; 0]
        X = self.lu.solve(E, checked=False)
        Z = X[:, :P]
        C = Z[fixed]

        def correct(u: np.ndarray) -> np.ndarray:  # (A_FF + εM_F)⁻¹ r from u
            return (u - Z @ np.linalg.solve(C, u[fixed]))[free]

        def precond(r_free: np.ndarray) -> np.ndarray:
            r = np.zeros(nF, dtype=complex)
            r[free] = r_free
            return correct(self.lu.solve(r, checked=False))

        x = correct(X[:, P])
        for _ in range(max_iter):
            w[free] = x
            r = -(A @ w)[free]
            if float(np.linalg.norm(r)) <= tol * nb:
                return w
            x = x + precond(r)
        return None


def shifted_system(mesh: TriMesh, N: int) -> ShiftedSystem:
    """The mesh's :class:`ShiftedSystem` for ``N`` (built once, in ``mesh.factors``)."""
    return mesh.factors.get(f"{DESIGN_FACTOR_PREFIX}{N}", lambda: ShiftedSystem(mesh, N))


def design_smoothest(
    mesh: TriMesh,
    N: int,
    align: Mapping[int, float] | None = None,
    *,
    seed: int = 0,
    tol: float = 1e-10,
    max_iter: int = 500,
    eigensolver: Literal["lanczos", "arpack"] = "lanczos",
    label: str = "align",
) -> NRoSyField:
    """Smoothest unit N-RoSy field (Knöppel et al. 2013, power form).

    Without constraints: the eigenvector of ``A w = λ M w`` (``M`` = face areas) with the
    smallest eigenvalue, by shift-invert Lanczos from a random start drawn with ``seed``
    (one factorisation of ``A + εM`` through the mesh's Poisson backend,
    :class:`ShiftedSystem`; :func:`smallest_eigenvector`: ``eigensolver`` ``"lanczos"``,
    the project's, or ``"arpack"``, ``eigsh``, to the same tolerance ``tol``), the
    one nearest the start vector (phase: ``⟨v0, w⟩_M > 0``); on meshes of at most
    :data:`DENSE_EIGEN_FACES` faces by a dense eigensolver (``seed`` unused).
    With ``align = {face: angle}`` (radians, in the face basis ``B1 = x1 − x0``):
    ``w_f = e^{iN·angle}`` on those faces and ``A w = 0`` on the others — solved with the
    same factorisation of ``A + εM`` (:meth:`ShiftedSystem.solve_free`) when at most
    :data:`CAPACITANCE_MAX` faces are fixed, else (or should that not converge) by a
    factorisation of the free block.

    ``label`` names ``align`` in messages (the command line passes ``"--align"``).

    Returns
    -------
    NRoSyField
        Unit field; singularities are wherever the result puts them.
    """
    from polarinterp.limits import check_element_id, check_finite, check_seed

    N = check_N(N)
    seed = check_seed(seed)
    nF = mesh.n_faces
    if align:
        fixed_ids = sorted(check_element_id(f, nF, f"{label} face", "faces") for f in align)
        vals = np.array(
            [check_finite(align[f], f"{label} angle of face {f} (radians)") for f in fixed_ids]
        )
        fixed = np.array(fixed_ids, dtype=np.int64)
    if align:
        wc = np.exp(1j * N * vals)
        w = None
        if nF > DENSE_EIGEN_FACES and fixed.size <= CAPACITANCE_MAX and fixed.size < nF:
            w = shifted_system(mesh, N).solve_free(fixed, wc)
        if w is None:
            w = _dirichlet_direct(mesh, connection_laplacian(mesh, N), fixed, wc)
    elif nF <= DENSE_EIGEN_FACES:
        # tiny meshes: ARPACK needs k < |F| - 1; the dense generalised problem is exact
        import scipy.linalg as sla

        A = connection_laplacian(mesh, N)
        area = mesh.face_areas / mesh.face_areas.mean()
        _, vec = sla.eigh(A.toarray(), np.diag(area), subset_by_index=[0, 0])
        w = vec[:, 0]
    else:
        rng = np.random.default_rng(seed)
        v0 = rng.standard_normal(nF) + 1j * rng.standard_normal(nF)
        w = smallest_eigenvector(shifted_system(mesh, N), v0, tol, max_iter, eigensolver)
    mag = np.abs(w)
    zero = mag < 1e-300
    u = np.where(zero, 1.0 + 0j, w / np.where(zero, 1.0, mag))
    return NRoSyField.from_power(N, u)


def smallest_eigenvector(
    system: ShiftedSystem,
    v0: np.ndarray,
    tol: float = 1e-10,
    max_iter: int = 500,
    eigensolver: Literal["lanczos", "arpack"] = "lanczos",
) -> np.ndarray:
    """The eigenvector of ``A w = λ M w`` with the smallest ``λ``, ``‖w‖_M = 1``,
    ``⟨v0, w⟩_M > 0``, shape ``(|F|,)``.

    Shift-invert about ``−ε`` with ``system``'s factor of ``A + εM``, to ARPACK's
    relative tolerance ``tol`` on the Ritz value either way:
    :func:`~polarinterp.numerics.lanczos.shift_invert_lanczos` (stops at the first step
    that meets it: ~10 solves on the tori measured, against ARPACK's 20 at least;
    falls back to ARPACK after :data:`LANCZOS_STEPS`) or ``eigsh`` (``"arpack"``, at
    most ``max_iter`` restarts). On a multiple smallest eigenvalue (symmetric meshes:
    the icosphere's is threefold for N = 1) both return the normalised M-projection of
    ``v0`` onto its eigenspace — Lanczos's Krylov space holds only that vector of it;
    ARPACK's ``k`` lowest pairs span it (:data:`ARPACK_CLUSTER_K`) — so the design is one
    field, whichever eigensolver ran.
    """
    from polarinterp.numerics.lanczos import shift_invert_lanczos

    def solve(b: np.ndarray) -> np.ndarray:
        return system.lu.solve(b, checked=False)

    mass = system.M.diagonal()
    if eigensolver == "lanczos":
        pair = shift_invert_lanczos(solve, mass, v0, tol=tol, max_steps=LANCZOS_STEPS)
        if pair is not None:
            return pair[1]
    elif eigensolver != "arpack":
        raise InputError(f"eigensolver must be 'lanczos' or 'arpack', not {eigensolver!r}")
    # shift-invert Lanczos, restarted: converges in a few factor solves even when the
    # lowest eigenvalues cluster (plain inverse iteration can need hundreds). ARPACK's
    # vector in a multiple eigenvalue's eigenspace is arbitrary; Lanczos's is the
    # projection of v0 onto it. So ask for k eigenpairs (doubling k while all k are in
    # the cluster) and return that projection too: both eigensolvers give one field.
    op = spla.LinearOperator(system.A.shape, matvec=solve, dtype=complex)
    nF = system.A.shape[0]
    k = min(ARPACK_CLUSTER_K, nF - 2)
    while True:
        try:
            vals, vecs = spla.eigsh(
                system.A, k=k, M=system.M, sigma=-system.shift, which="LM", OPinv=op,
                v0=v0, tol=tol, maxiter=max_iter,
            )  # fmt: skip
        except spla.ArpackNoConvergence as exc:
            raise SolverError(
                f"smoothest field: eigen-solver did not converge in {max_iter} iterations"
            ) from exc
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        gap = CLUSTER_RTOL * max(float(np.abs(vals).max()), np.finfo(float).tiny)
        cluster = vals - vals[0] <= gap
        if not cluster.all() or k >= min(ARPACK_CLUSTER_KMAX, nF - 2):
            break
        k = min(2 * k, ARPACK_CLUSTER_KMAX, nF - 2)
    basis = vecs[:, cluster]
    # M-orthonormalise the cluster's vectors, then project v0 onto their span
    gram = basis.conj().T @ (mass[:, None] * basis)
    chol = np.linalg.cholesky(gram)
    basis = np.linalg.solve(chol.conj(), basis.T).T  # basis · chol⁻ᴴ
    w = basis @ (basis.conj().T @ (mass * v0)) if basis.shape[1] > 1 else basis[:, 0]
    w = w / np.sqrt(np.vdot(w, mass * w).real)
    phase = np.vdot(w, mass * v0)  # conj(⟨v0, w⟩_M)
    return w * (phase / abs(phase)) if abs(phase) > 0 else w


def _dirichlet_direct(
    mesh: TriMesh, A: sp.csc_matrix, fixed: np.ndarray, wc: np.ndarray
) -> np.ndarray:
    """``w`` with ``w[fixed] = wc`` and ``A_FF w_F = −A_FP wc`` by a factorisation of ``A_FF``."""
    nF = A.shape[0]
    free = np.ones(nF, dtype=bool)
    free[fixed] = False
    fi = np.flatnonzero(free)
    w = np.zeros(nF, dtype=complex)
    w[fixed] = wc
    if fi.size:
        Aff = A[fi][:, fi].tocsc()
        rhs = -(A[fi][:, fixed] @ wc)
        w[fi] = mesh.poisson.prepare(Aff).solve(rhs)
    return w
