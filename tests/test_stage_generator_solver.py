"""GeneratorSolver (§7, eq. 7, ``polarinterp/plugins/generator_solver.py``).

``dp`` is never worse than ``greedy`` (the paper) or ``fixed``, and equals brute force on
its candidate box; the banded chain solve equals the dense KKT solve.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from polarinterp.plugins.generator_solver import _chain_solve

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.numerics.connection import exact_connection
from polarinterp.stages import GeneratorProblem
from tests.pipeline_helpers import (
    GENERATORS,
    case,
    generator_problem,
    generators,
    potentials,
    prepare,
    times,
)

TWO_PI = 2 * np.pi


def test_generators_cross_and_dp_not_worse_than_greedy() -> None:
    c = case("torus")
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    psi = potentials(m, 1, sp, p0.psi_v, p1.psi_v).psi_v
    res = {
        meth: generators(m, 1, psi, p0.indices.generator, p1.indices.generator, meth)
        for meth in ("greedy", "dp", "fixed")
    }
    for r in res.values():
        np.testing.assert_array_equal(r.indices[0], p0.indices.generator)
        np.testing.assert_array_equal(r.indices[-1], p1.indices.generator)
        np.testing.assert_allclose(r.alpha[0], p0.alpha, atol=1e-9)
        np.testing.assert_allclose(r.alpha[-1], p1.alpha, atol=1e-9)
        assert r.objective >= r.relaxed_objective - 1e-9
    assert res["dp"].objective <= res["greedy"].objective + 1e-9
    assert res["dp"].objective <= res["fixed"].objective + 1e-9
    # the singularity pair crosses a generator: its index changes in between
    assert len({tuple(x) for x in res["dp"].indices}) > 1


def test_generators_dp_matches_brute_force() -> None:
    """On a tiny chain the DP (eq. 7's free integers) equals exhaustive search over its box."""
    c = prepare(
        "torus:36",
        1,
        [((1.5, 0, 0.4), 1), ((1.5, 0, -0.4), -1)],
        [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)],
        3,
    )
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    psi = potentials(m, 1, sp, p0.psi_v, p1.psi_v).psi_v
    I0, I1 = p0.indices.generator, p1.indices.generator
    dp = generators(m, 1, psi, I0, I1, "dp", radius=1, changes="free")
    best = np.inf
    box = range(-2, 3)
    for a in itertools.product(box, repeat=2):
        for b in itertools.product(box, repeat=2):
            seq = np.array([I0, a, b, I1])
            r = _gen_objective(m, psi, seq)
            best = min(best, r)
    assert dp.objective <= best + 1e-9
    assert dp.objective == pytest.approx(_gen_objective(m, psi, dp.indices), rel=1e-9)


def _gen_objective(m: TriMesh, psi: np.ndarray, seq: np.ndarray) -> float:
    th_ex = (m.star1[:, None] * (m.d0 @ psi.T)).T
    g = m.generator_defect[None, :] + (m.generators @ th_ex.T).T
    alpha = np.linalg.solve(m.period_matrix, (TWO_PI * seq - g).T).T
    theta = th_ex + (m.harmonic @ alpha.T).T
    return 0.5 * float((np.diff(theta, axis=0) ** 2).sum())


@pytest.mark.parametrize(("n", "d"), [(2, 2), (3, 4), (40, 6), (120, 2)])
def test_chain_solve_banded_equals_dense_kkt(n: int, d: int) -> None:
    """The banded eq. 7 chain solve equals the dense solve of ``L_t ⊗ Q`` (free block)."""
    rng = np.random.default_rng(n * d)
    B = rng.standard_normal((d, d))
    Q = B @ B.T + 0.1 * np.eye(d)
    m = rng.standard_normal((n, d))
    x0, xn = rng.integers(-3, 4, d), rng.integers(-3, 4, d)
    fixed = rng.random((n - 1, d)) < 0.4
    vals = np.where(fixed, np.rint(3 * rng.standard_normal((n - 1, d))), 0.0)
    got = _chain_solve(Q, m, x0, xn, fixed, vals)
    # dense reference: minimise Σ_k ½ (x_k − x_{k−1} − m_k)ᵀ Q (…) over the free entries
    seq = lambda z: np.vstack([x0, z.reshape(n - 1, d), xn])  # noqa: E731
    free = ~fixed.ravel()
    M = np.zeros((n * d, (n - 1) * d))  # jumps as a linear map of the interior entries
    for k in range(n):
        if k < n - 1:
            M[k * d : (k + 1) * d, k * d : (k + 1) * d] += np.eye(d)
        if k > 0:
            M[k * d : (k + 1) * d, (k - 1) * d : k * d] -= np.eye(d)
    c = np.diff(seq(np.where(fixed, vals, 0.0).ravel()), axis=0).ravel() - m.ravel()
    W = np.kron(np.eye(n), Q)
    Mf = M[:, free]
    ref = np.where(fixed, vals, 0.0).ravel()
    ref[free] = np.linalg.solve(Mf.T @ W @ Mf, -Mf.T @ W @ c)
    np.testing.assert_allclose(got.ravel(), ref, atol=1e-9)
    np.testing.assert_array_equal(got[fixed], vals[fixed])


def test_generators_genus0_is_empty() -> None:
    c = case("annulus")
    m = c.mesh
    r = generators(m, 1, np.zeros((c.n + 1, m.n_vertices)), [], [])
    assert r.indices.shape == (c.n + 1, 0)


def test_generators_accept_theta_exact() -> None:
    """The solver takes ``θ_exact`` as given: the hand-built ``⋆1 d0 ψ_v`` gives the same
    answer as :func:`~polarinterp.numerics.connection.exact_connection`, and a problem
    without one is a clear input error."""
    c = case("torus")
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    psi = potentials(m, 1, sp, p0.psi_v, p1.psi_v).psi_v
    th = (m.star1[:, None] * (m.d0 @ psi.T)).T
    I0, I1 = p0.indices.generator, p1.indices.generator
    solver = GENERATORS["greedy"]()
    a = solver.solve(m, generator_problem(1, exact_connection(m, psi), I0, I1))
    b = solver.solve(m, generator_problem(1, th, I0, I1))
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_allclose(a.alpha, b.alpha)
    with pytest.raises(InputError):
        solver.solve(m, GeneratorProblem(1, times(c.n), None, I0, I1))  # type: ignore[arg-type]
