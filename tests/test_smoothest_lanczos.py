"""The smoothest design's shift-invert Lanczos against ARPACK (the reference), its
fallback, and the eigenpair's residual."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

import polarinterp.field.smoothest as smoothest
from polarinterp.errors import InputError
from polarinterp.field.smoothest import design_smoothest, shifted_system, smallest_eigenvector
from polarinterp.mesh import TriMesh
from polarinterp.numerics.lanczos import shift_invert_lanczos


def _start(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n) + 1j * rng.standard_normal(n)


@pytest.mark.parametrize(
    "spec,N", [("torus", 1), ("icosphere:3", 4), ("genus2", 4), ("annulus", 1)]
)
def test_lanczos_gives_arpacks_eigenvector(spec, N):
    m = TriMesh.builtin(spec)
    system = shifted_system(m, N)
    solves = {"n": 0}
    solve = system.lu.solve

    class Counting:
        def solve(self, b, checked=True):
            solves["n"] += 1
            return solve(b, checked=checked)

    system.lu = Counting()
    v0 = _start(m.n_faces, 3)
    ref = smallest_eigenvector(system, v0, eigensolver="arpack")
    arpack_solves, solves["n"] = solves["n"], 0
    w = smallest_eigenvector(system, v0)
    assert solves["n"] < arpack_solves
    mass = system.M.diagonal()
    assert np.vdot(w, mass * w).real == pytest.approx(1.0, abs=1e-12)
    assert np.vdot(v0, mass * w).real > 0 and abs(np.vdot(v0, mass * w).imag) < 1e-9
    assert np.abs(w - ref).max() <= 1e-7 * np.abs(ref).max()
    # an eigenpair of A w = λ M w with the smallest λ: residual at rounding level of ‖A‖
    lam = np.vdot(w, system.A @ w).real
    res = np.linalg.norm(system.A @ w - lam * (mass * w))
    assert res <= 1e-8 * abs(system.A).max() * np.linalg.norm(w)
    assert lam == pytest.approx(np.vdot(ref, system.A @ ref).real, rel=1e-9, abs=1e-14)
    if m.n_faces <= 1100:  # the smallest eigenvalue, by a dense solver
        dense = sla.eigh(
            system.A.toarray(), np.diag(mass), eigvals_only=True, subset_by_index=[0, 0]
        )
        assert lam == pytest.approx(dense[0], rel=1e-8, abs=1e-12)
    # the field: the same directions
    a = design_smoothest(m, N, seed=3, eigensolver="arpack").angles
    b = design_smoothest(m, N, seed=3).angles
    assert np.abs(np.angle(np.exp(1j * N * (a - b)))).max() < 1e-6


def test_lanczos_hands_over_to_arpack_when_it_does_not_converge(monkeypatch):
    m = TriMesh.builtin("torus")
    system = shifted_system(m, 1)
    v0 = _start(m.n_faces)
    full = smallest_eigenvector(system, v0)
    assert (
        shift_invert_lanczos(
            lambda b: system.lu.solve(b, checked=False), system.M.diagonal(), v0, max_steps=2
        )
        is None
    )
    monkeypatch.setattr(smoothest, "LANCZOS_STEPS", 2)
    handed = smallest_eigenvector(system, v0)
    assert np.abs(handed - full).max() <= 1e-7 * np.abs(full).max()
    with pytest.raises(InputError, match="eigensolver"):
        smallest_eigenvector(system, v0, eigensolver="power")


def test_shift_invert_lanczos_on_a_real_pencil():
    rng = np.random.default_rng(5)
    n = 80
    Q = sp.random(n, n, density=0.1, random_state=rng)
    A = (Q @ Q.T + sp.eye(n) * 1e-3).toarray()
    mass = rng.uniform(0.5, 2.0, n)
    sigma = -1e-6
    inv = np.linalg.inv(A - sigma * np.diag(mass))
    theta, x = shift_invert_lanczos(lambda b: inv @ b, mass, rng.standard_normal(n), tol=1e-12)
    lam, vec = sla.eigh(A, np.diag(mass), subset_by_index=[0, 0])
    assert sigma + 1.0 / theta == pytest.approx(lam[0], rel=1e-9)
    assert x.dtype == np.float64
    assert min(np.abs(x - vec[:, 0]).max(), np.abs(x + vec[:, 0]).max()) < 1e-7


@pytest.mark.parametrize("N", [1, 2])
def test_multiple_smallest_eigenvalue_gives_the_start_vectors_projection(N):
    """The icosphere's smallest eigenvalue is multiple (threefold for N = 1, fivefold for
    N = 2): Lanczos and ARPACK both return the M-projection of v0 onto the eigenspace,
    checked against a dense eigensolver's basis of it."""
    m = TriMesh.builtin("icosphere:3")
    system = shifted_system(m, N)
    mass = system.M.diagonal()
    vals, vecs = sla.eigh(system.A.toarray(), np.diag(mass), subset_by_index=[0, 7])
    mult = int(np.sum(vals - vals[0] <= 1e-8 * abs(vals).max()))
    assert mult >= 3
    basis = vecs[:, :mult]  # M-orthonormal
    v0 = _start(m.n_faces, 5)
    proj = basis @ (basis.conj().T @ (mass * v0))
    proj /= np.sqrt(np.vdot(proj, mass * proj).real)
    for solver in ("lanczos", "arpack"):
        w = smallest_eigenvector(system, v0, eigensolver=solver)
        assert np.abs(w - proj).max() <= 1e-6 * np.abs(proj).max(), solver
