"""The smoothest unit N-RoSy field (Knöppel et al. 2013) on the power form ``w = u^N``.

The smallest eigenvector of the face connection Laplacian, or its Dirichlet problem
when face directions are prescribed. Singularities fall where the geometry puts them
and the detail part ``ψ_f`` is non-zero.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from polarinterp.errors import SolverError
from polarinterp.field.nrosy import NRoSyField, check_N
from polarinterp.mesh import TriMesh

DENSE_EIGEN_FACES = 64
"""Meshes with at most this many faces get the smoothest field from a dense eigensolver
(exact; ARPACK cannot take one eigenvector of a 1×1 or 2×2 problem)."""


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
    r = np.exp(1j * N * mesh.transport[it])
    nF = mesh.n_faces
    rows = np.concatenate([R, L, R, L])
    cols = np.concatenate([R, L, L, R])
    vals = np.concatenate([c, c, -c * r, -c * np.conj(r)])
    return sp.csc_matrix((vals.astype(complex), (rows, cols)), shape=(nF, nF))


def design_smoothest(
    mesh: TriMesh,
    N: int,
    align: Mapping[int, float] | None = None,
    *,
    seed: int = 0,
    tol: float = 1e-10,
    max_iter: int = 500,
) -> NRoSyField:
    """Smoothest unit N-RoSy field (Knöppel et al. 2013, power form).

    Without constraints: the eigenvector of ``A w = λ M w`` (``M`` = face areas) with the
    smallest eigenvalue, by shift-invert Lanczos from a random start drawn with ``seed``
    (one factorisation of ``A + εM`` through the mesh's Poisson backend); on meshes of at
    most :data:`DENSE_EIGEN_FACES` faces by a dense eigensolver (``seed`` unused).
    With ``align = {face: angle}`` (radians, in the face basis ``B1 = x1 − x0``):
    ``w_f = e^{iN·angle}`` on those faces and ``A w = 0`` on the others.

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
        fixed_ids = sorted(check_element_id(f, nF, "--align face", "faces") for f in align)
        vals = np.array(
            [check_finite(align[f], f"--align angle of face {f} (radians)") for f in fixed_ids]
        )
        fixed = np.array(fixed_ids, dtype=np.int64)
    A = connection_laplacian(mesh, N)
    if align:
        wc = np.exp(1j * N * vals)
        free = np.ones(nF, dtype=bool)
        free[fixed] = False
        fi = np.flatnonzero(free)
        w = np.zeros(nF, dtype=complex)
        w[fixed] = wc
        if fi.size:
            Aff = A[fi][:, fi].tocsc()
            rhs = -(A[fi][:, fixed] @ wc)
            w[fi] = mesh.poisson.prepare(Aff).solve(rhs)
    elif nF <= DENSE_EIGEN_FACES:
        # tiny meshes: ARPACK needs k < |F| - 1; the dense generalised problem is exact
        import scipy.linalg as sla

        area = mesh.face_areas / mesh.face_areas.mean()
        _, vec = sla.eigh(A.toarray(), np.diag(area), subset_by_index=[0, 0])
        w = vec[:, 0]
    else:
        M = sp.diags(mesh.face_areas / mesh.face_areas.mean())
        shift = 1e-8 * max(abs(A.diagonal()).max(), 1.0)
        lu = mesh.poisson.prepare((A + shift * M).tocsc())
        rng = np.random.default_rng(seed)
        v0 = rng.standard_normal(nF) + 1j * rng.standard_normal(nF)
        # shift-invert Lanczos: converges in a few factor solves even when the lowest
        # eigenvalues cluster (plain inverse iteration can need hundreds)
        op = spla.LinearOperator(A.shape, matvec=lu.solve, dtype=complex)
        try:
            _, vec = spla.eigsh(
                A, k=1, M=M, sigma=-shift, which="LM", OPinv=op, v0=v0, tol=tol, maxiter=max_iter
            )
        except spla.ArpackNoConvergence as exc:
            raise SolverError(
                f"smoothest field: eigen-solver did not converge in {max_iter} iterations"
            ) from exc
        w = vec[:, 0]
    mag = np.abs(w)
    zero = mag < 1e-300
    u = np.where(zero, 1.0 + 0j, w / np.where(zero, 1.0, mag))
    return NRoSyField.from_power(N, u)
