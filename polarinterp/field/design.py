"""Keyframe design: fields with prescribed indices, and smoothest fields.

Two designers (``design_smoothest`` lives in :mod:`polarinterp.field.smoothest` and is
re-exported here):

* :func:`design_from_indices` — the smoothest field with exactly the prescribed
  integer indices (trivial connection, ``ψ_f = 0``; Crane et al. 2010), corrected where
  an edge would rotate by π/N or more (:mod:`polarinterp.field.correction`). The energy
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

from polarinterp.errors import InputError, TopologyError
from polarinterp.field.correction import DesignCorrection, legalize_design, verify_indices
from polarinterp.field.matching import Indices, connection_indices
from polarinterp.field.nrosy import NRoSyField, check_N
from polarinterp.field.polar import integrate_angles
from polarinterp.field.prescribe import check_prescribed
from polarinterp.field.smoothest import connection_laplacian, design_smoothest
from polarinterp.mesh import TriMesh
from polarinterp.numerics.connection import detail_connection, smooth_connection

TWO_PI = 2 * np.pi

__all__ = [
    "DesignCorrection",
    "DesignResult",
    "connection_laplacian",
    "design_from_indices",
    "design_smoothest",
]


@dataclass(frozen=True, eq=False)
class DesignResult:
    """A designed field with the indices it was built from.

    Attributes
    ----------
    field : NRoSyField
    theta : (|E|,) float
        Its connection: ``⋆1 d0 ψ_v + H α + d1ᵀψ_f`` on interior edges, 0 on boundary
        edges; ``|θ_e| < π/N`` everywhere when the design is verified.
    psi_v : (|V|,) float
        Curvature potential of the smooth design (radians).
    alpha : (2g,) float
        Its harmonic coefficients.
    indices : Indices
        The prescribed (and chosen) indices.
    chosen_boundary : tuple of int
        Loops whose index the tool chose (not given by the user).
    chosen_generators : tuple of int
        Generators whose index the tool chose.
    psi_f : (|F|,) float
        The legalising correction ``β`` (radians; zero where and when none was needed):
        face ``f``'s angle is that of the smooth design minus ``ψ_f[f]`` (up to the
        global rotation). Not normalised like :func:`~polarinterp.field.decompose`'s.
    correction : DesignCorrection
        Its size: faces changed, largest and RMS angle change, edge rotations before and
        after.
    """

    field: NRoSyField
    theta: np.ndarray
    psi_v: np.ndarray
    alpha: np.ndarray
    indices: Indices
    chosen_boundary: tuple[int, ...]
    chosen_generators: tuple[int, ...]
    psi_f: np.ndarray
    correction: DesignCorrection


class _BoundaryHarmonics:
    """Dirichlet data for loop-constant potentials on one mesh (built once per mesh)."""

    def __init__(self, mesh: TriMesh) -> None:
        self.mesh = mesh
        bmask = mesh.topology.boundary_vertex_mask
        self.factor = mesh.factor(mesh.laplacian, np.flatnonzero(bmask))

    def factor_bytes(self) -> int | None:
        """Bytes of its factor (for the mesh's factor cache)."""
        from polarinterp.mesh.factor_cache import factor_bytes

        return factor_bytes(self.factor)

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
    from polarinterp.field.smoothest import DESIGN_FACTORS

    return mesh.factors.get(DESIGN_FACTORS + "boundary_harmonics", lambda: _BoundaryHarmonics(mesh))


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
    legalize: bool = True,
    margin: float = 0.05,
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
        :class:`TopologyError` if they differ.
    legalize : bool
        Where the smooth design rotates by ``≥ π/N`` across an edge (principal matching
        would see other indices), apply the smallest area-weighted correction
        ``d1ᵀψ_f`` that brings those edges under ``(1 − margin) π/N`` and no other edge
        over its rotation or that bound (:mod:`polarinterp.field.correction`); its size is
        ``result.correction``. ``False``: the plain trivial connection (``ψ_f = 0``).
    margin : float
        ``0 < margin < 1``; reduced (down to a hundredth) only if no correction meets it.

    Raises
    ------
    TopologyError
        If the indices break the index theorem ``Σ I_v + Σ I_b = N χ`` (the message gives
        the sum they must have), or ``verify`` fails.
    UnrealisableError
        (a :class:`TopologyError`) When no legal field has these indices on this mesh:
        the message names the vertex (or vertex set) and why (``.vertices``).
    InputError
        For vertices out of range or on the boundary, unknown loops or generators, or a
        margin outside ``(0, 1)``.
    """
    from polarinterp.limits import check_finite

    N = check_N(N)
    if not 0.0 < margin < 1.0:
        raise InputError(f"design margin must be in (0, 1), got {margin!r}")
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
    _check_carries(mesh, theta, prescribed)
    if legalize:
        beta, correction = legalize_design(mesh, theta, prescribed, margin=margin)
        if correction.applied:
            theta = theta + detail_connection(mesh, beta)
            _check_carries(mesh, theta, prescribed)
    else:
        beta = np.zeros(mesh.n_faces)
        ex = float(np.abs(theta[mesh.interior_edges]).max(initial=0.0)) * N / np.pi
        correction = DesignCorrection(max_rotation_before=ex, max_rotation_after=ex)
    phi = integrate_angles(mesh, theta, theta0)
    field = NRoSyField.unit(N, phi)
    if verify:
        verify_indices(mesh, field, prescribed, legalized=legalize)
    return DesignResult(
        field, theta, psi, alpha, prescribed, chosen_b, chosen_g, beta, correction
    )


def _check_carries(mesh: TriMesh, theta: np.ndarray, prescribed: Indices) -> None:
    got = connection_indices(mesh, theta, prescribed.N)
    if not (
        np.array_equal(got.vertex, prescribed.vertex)
        and np.array_equal(got.boundary, prescribed.boundary)
        and np.array_equal(got.generator, prescribed.generator)
    ):
        raise TopologyError(
            "internal error: designed connection does not carry the prescribed indices"
        )
