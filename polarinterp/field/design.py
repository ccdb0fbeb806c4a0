"""Keyframe design: fields with prescribed indices, and smoothest fields.

Two designers:

* :func:`design_from_indices` — the smoothest field with exactly the prescribed
  integer indices (trivial connection, ``ψ_f = 0``; Crane et al. 2010). The energy
  minimised is ``‖θ‖²_{⋆1⁻¹} = ψ_vᵀ Δ0 ψ_v + αᵀ P α`` (the metric of
  :mod:`polarinterp.mesh.harmonic`, in which the two parts are orthogonal). Its
  minimiser over the boundary curvature distribution makes ``ψ_v`` constant along every
  boundary loop; boundary-loop and generator indices the user leaves open are chosen
  as the integers minimising the same energy (subject to the index theorem).
* :func:`design_smoothest` — Knöppel et al. 2013 on the power form ``w = u^N``:
  the smallest eigenvector of the face connection Laplacian, or its Dirichlet problem
  when face directions are prescribed. Singularities fall where the geometry puts them
  and the detail part ``ψ_f`` is non-zero.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from polarinterp.errors import SolverError, TopologyError
from polarinterp.field.matching import Indices, connection_indices, field_indices
from polarinterp.field.nrosy import NRoSyField, check_N
from polarinterp.field.polar import integrate_angles, smooth_connection
from polarinterp.field.prescribe import check_prescribed
from polarinterp.mesh import TriMesh

TWO_PI = 2 * np.pi

DENSE_EIGEN_FACES = 64
"""Meshes with at most this many faces get the smoothest field from a dense eigensolver
(exact; ARPACK cannot take one eigenvector of a 1×1 or 2×2 problem)."""


@dataclass(frozen=True, eq=False)
class DesignResult:
    """A designed field with the indices it was built from.

    Attributes
    ----------
    field : NRoSyField
    theta : (|E|,) float
        Its connection ``⋆1 d0 ψ_v + H α``.
    psi_v : (|V|,) float
    alpha : (2g,) float
    indices : Indices
        The prescribed (and chosen) indices.
    chosen_boundary : tuple of int
        Loops whose index the tool chose (not given by the user).
    chosen_generators : tuple of int
        Generators whose index the tool chose.
    """

    field: NRoSyField
    theta: np.ndarray
    psi_v: np.ndarray
    alpha: np.ndarray
    indices: Indices
    chosen_boundary: tuple[int, ...]
    chosen_generators: tuple[int, ...]


class _BoundaryHarmonics:
    """Dirichlet data for loop-constant potentials on one mesh (built once per mesh)."""

    def __init__(self, mesh: TriMesh) -> None:
        self.mesh = mesh
        bmask = mesh.topology.boundary_vertex_mask
        self.factor = mesh.factor(mesh.laplacian, np.flatnonzero(bmask))

    @cached_property
    def lifts(self) -> np.ndarray:
        """``U`` (|V|, |B|): harmonic inside, 1 on loop b, 0 on the other loops."""
        mesh = self.mesh
        L = mesh.laplacian
        U = np.zeros((mesh.n_vertices, mesh.n_boundary_loops))
        for b, lp in enumerate(mesh.boundary_loops):
            U[lp, b] = 1.0
        return U - self.factor.solve(L @ U)

    @cached_property
    def capacitance(self) -> np.ndarray:
        """``A[b, b'] = Σ_{v∈b} (Δ0 u_b')_v`` (|B|, |B|), symmetric PSD, kernel = constants."""
        LU = self.mesh.laplacian @ self.lifts
        return np.stack([LU[lp].sum(axis=0) for lp in self.mesh.boundary_loops])


def _boundary_harmonics(mesh: TriMesh) -> _BoundaryHarmonics:
    return mesh.cached("design.boundary_harmonics", lambda: _BoundaryHarmonics(mesh))


def _best_integers(
    Q: np.ndarray, target: np.ndarray, free: np.ndarray, fixed_values: np.ndarray, total: int | None
) -> np.ndarray:
    """Integers ``I`` minimising ``(I − target)ᵀ Q (I − target)`` with ``I[~free]`` fixed.

    If ``total`` is given, ``Σ I = total``. Continuous optimum, rounding that keeps the
    sum, then coordinate / pairwise ±1 moves until no move improves.
    """
    n = target.shape[0]
    I = fixed_values.astype(float).copy()
    fi = np.flatnonzero(free)
    if fi.size == 0:
        return I.astype(np.int64)

    def energy(x: np.ndarray) -> float:
        d = x - target
        return float(d @ Q @ d)

    # continuous optimum over the free coordinates (+ sum constraint) by KKT / lstsq
    Qff = Q[np.ix_(fi, fi)]
    rhs = (
        Qff @ target[fi]
        - Q[np.ix_(fi, np.flatnonzero(~free))] @ (fixed_values[~free] - target[~free]) * 1.0
    )
    if total is not None:
        m = fi.size
        K = np.zeros((m + 1, m + 1))
        K[:m, :m] = Qff
        K[:m, m] = 1.0
        K[m, :m] = 1.0
        r = np.append(rhs, total - fixed_values[~free].sum())
        x = np.linalg.lstsq(K, r, rcond=None)[0][:m]
        flo = np.floor(x)
        need = round(total - fixed_values[~free].sum() - flo.sum())
        order = np.argsort(-(x - flo))
        flo[order[: max(need, 0)]] += 1
        I[fi] = flo
    else:
        I[fi] = np.rint(np.linalg.lstsq(Qff, rhs, rcond=None)[0])
    best = energy(I)
    improved = True
    while improved:
        improved = False
        moves = (
            [(i, j) for i in fi for j in fi if i != j]
            if total is not None
            else [(i, -1) for i in fi]
        )
        for i, j in moves:
            for s in (1.0, -1.0):
                cand = I.copy()
                cand[i] += s
                if j >= 0:
                    cand[j] -= s
                e = energy(cand)
                if e < best - 1e-12 * max(1.0, abs(best)):
                    I, best, improved = cand, e, True
    assert n == I.shape[0]
    return I.astype(np.int64)


def design_from_indices(
    mesh: TriMesh,
    N: int,
    singularities: Mapping[int, int],
    *,
    boundary: Mapping[int, int] | Sequence[int] | None = None,
    generators: Mapping[int, int] | Sequence[int] | None = None,
    theta0: float = 0.0,
    verify: bool = True,
) -> DesignResult:
    """Smoothest unit N-RoSy field with prescribed integer indices.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    singularities : {vertex: I}
        Interior vertices and index numerators (index ``I/N``).
    boundary : {loop: I} or sequence, optional
        Boundary-loop index numerators; loops not listed are chosen (smoothest
        admissible integers summing to what the index theorem requires).
    generators : {cycle: I} or sequence, optional
        Generator index numerators; cycles not listed are chosen (smoothest integers).
    theta0 : float
        Angle of the field in the reference face (radians).
    verify : bool
        Recompute the indices from the field by principal matching and raise
        :class:`TopologyError` if they differ (the mesh is too coarse for the indices).

    Raises
    ------
    TopologyError
        If the indices break the index theorem ``Σ I_v + Σ I_b = N χ`` (the message gives
        the sum they must have), or ``verify`` fails.
    InputError
        For vertices out of range or on the boundary, unknown loops or generators.
    """
    from polarinterp.limits import check_finite

    N = check_N(N)
    theta0 = check_finite(theta0, "theta0 (radians)")
    Iv, given_b, given_g = check_prescribed(mesh, N, singularities, boundary, generators)
    nb = mesh.n_boundary_loops
    ng = 2 * mesh.genus
    required = N * mesh.chi
    Kbar = mesh.angle_defect
    inner = mesh.interior_vertices
    K = np.zeros(mesh.n_vertices)
    K[inner] = TWO_PI * Iv[inner] / N
    chosen_b: tuple[int, ...] = ()
    if nb == 0:
        psi = mesh.solve_laplacian(K - Kbar)
        Ib = np.zeros(0, dtype=np.int64)
    else:
        bh = _boundary_harmonics(mesh)
        rhs = np.where(inner, K - Kbar, 0.0)
        psi0 = bh.factor.solve(rhs)
        L = mesh.laplacian
        Lpsi0 = L @ psi0
        s0 = np.array([Lpsi0[lp].sum() for lp in mesh.boundary_loops])
        A = bh.capacitance
        Ap = np.linalg.pinv(A, rcond=1e-10, hermitian=True)
        # t_b = 2π I_b / N − K̄_b;  energy = (t − s0)ᵀ A⁺ (t − s0) = c² (I − I*)ᵀ A⁺ (I − I*)
        free = np.array([b not in given_b for b in range(nb)])
        fixed = np.array([given_b.get(b, 0) for b in range(nb)], dtype=np.int64)
        target = (s0 + mesh.loop_defect) * N / TWO_PI
        Ib = _best_integers(Ap, target, free, fixed, required - int(Iv.sum()))
        chosen_b = tuple(int(b) for b in np.flatnonzero(free))
        t = TWO_PI * Ib / N - mesh.loop_defect
        c = Ap @ (t - s0)
        psi = psi0 + bh.lifts @ c
        if not mesh.ears.all():  # a lone triangle: every vertex is an ear, ψ is 0
            psi -= psi[~mesh.ears].mean()
    chosen_g: tuple[int, ...] = ()
    if ng:
        P = mesh.period_matrix
        base = -(mesh.generator_defect + mesh.generators @ (mesh.star1 * (mesh.d0 @ psi)))
        Pinv = np.linalg.inv(P)
        free = np.array([c not in given_g for c in range(ng)])
        fixed = np.array([given_g.get(c, 0) for c in range(ng)], dtype=np.int64)
        Ic = _best_integers(Pinv, -base * N / TWO_PI, free, fixed, None)
        chosen_g = tuple(int(c) for c in np.flatnonzero(free))
        alpha = np.linalg.solve(P, TWO_PI * Ic / N + base)
    else:
        alpha = np.zeros(0)
        Ic = np.zeros(0, dtype=np.int64)
    theta = smooth_connection(mesh, psi, alpha)
    theta[~mesh.interior_edges] = 0.0
    prescribed = Indices(N, np.where(inner, Iv, 0), np.asarray(Ib), np.asarray(Ic), mesh.chi)
    got = connection_indices(mesh, theta, N)
    if not (
        np.array_equal(got.vertex, prescribed.vertex)
        and np.array_equal(got.boundary, prescribed.boundary)
        and np.array_equal(got.generator, prescribed.generator)
    ):
        raise TopologyError(
            "internal error: designed connection does not carry the prescribed indices"
        )
    phi = integrate_angles(mesh, theta, theta0)
    field = NRoSyField.unit(N, phi)
    if verify:
        _verify(mesh, field, prescribed)
    return DesignResult(field, theta, psi, alpha, prescribed, chosen_b, chosen_g)


def _verify(mesh: TriMesh, field: NRoSyField, prescribed: Indices) -> None:
    _, got = field_indices(mesh, field)
    diff = np.flatnonzero(got.vertex != prescribed.vertex)
    if diff.size:
        v = int(diff[0])
        raise TopologyError(
            f"the mesh is too coarse for these indices at N={prescribed.N}: principal matching "
            f"finds index {int(got.vertex[v])} at vertex {v} instead of "
            f"{int(prescribed.vertex[v])} "
            f"(the connection rotates by ≥ π/N across an edge there); subdivide the mesh or "
            "spread the singularity"
        )
    if not np.array_equal(got.boundary, prescribed.boundary) or not np.array_equal(
        got.generator, prescribed.generator
    ):
        raise TopologyError(
            "the mesh is too coarse for these indices: principal matching finds boundary "
            f"indices {got.boundary.tolist()} / generator indices {got.generator.tolist()} instead "
            f"of {prescribed.boundary.tolist()} / {prescribed.generator.tolist()}"
        )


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
