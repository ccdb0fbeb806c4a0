"""Synchronisation backends (SDP relaxation of eq. 9, eigenvector method) vs known answers.

Every test runs on every *available* SDP backend (the ``sdp_backend`` fixture).
"exact" is a brute-force multi-start optimisation over the free angles (tiny m).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import backend_params
from polarinterp.backends import backends_of_kind
from scipy.optimize import minimize

from polarinterp.backend_kinds.sdp import SDPResult, SemidefiniteProgram
from polarinterp.errors import InputError
from polarinterp.numerics.power_forms import chain_synchronization_matrix
from polarinterp.status import SolveStatus, require_optimal

SDP = backends_of_kind("sdp")


@pytest.fixture(params=backend_params(SDP))
def sdp_backend(request) -> type[SemidefiniteProgram]:
    """Every available synchronisation backend class."""
    return request.param


def checked(res: SDPResult) -> SDPResult:
    """Clarabel may honestly end at optimal_inaccurate on these problems; accept that only."""
    return require_optimal(res, "synchronisation", allow_inaccurate=True)


def exact_sync(C: np.ndarray, fixed: dict[int, complex] | None = None, starts: int = 40):
    """Brute-force max z*Cz over |z_i| = 1 (z_0 = 1 if nothing is fixed)."""
    m = C.shape[0]
    fixed = dict(fixed or {0: 1.0})
    free = [i for i in range(m) if i not in fixed]
    rng = np.random.default_rng(0)

    def build(a):
        z = np.empty(m, dtype=complex)
        for i, v in fixed.items():
            z[i] = v
        z[free] = np.exp(1j * a)
        return z

    def f(a):
        z = build(a)
        return -np.real(z.conj() @ C @ z)

    best = None
    for _ in range(starts):
        r = minimize(f, rng.uniform(-np.pi, np.pi, len(free)), method="BFGS")
        if best is None or r.fun < best.fun:
            best = r
    z = build(best.x)
    return z, -best.fun


def align(z: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``z`` times the global phase that best matches ``ref``."""
    p = np.vdot(z, ref)
    return z * p / abs(p)


def hermitian_noise(m: int, scale: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    N = rng.standard_normal((m, m)) + 1j * rng.standard_normal((m, m))
    return scale * (N + N.conj().T) / 2


@pytest.mark.parametrize("seed", [0, 1])
def test_rank_one_plus_noise_recovers_z0(sdp_backend, seed):
    m = 7
    rng = np.random.default_rng(seed)
    z0 = np.exp(1j * rng.uniform(0, 2 * np.pi, m))
    C = np.outer(z0, z0.conj()) + hermitian_noise(m, 0.01, seed)
    res = checked(sdp_backend().solve(C))
    z = res.rounded
    assert z.shape == (m,)
    np.testing.assert_allclose(np.abs(z), 1.0, atol=1e-12)
    assert abs(z[0].imag) < 1e-12 and z[0].real > 0  # global phase convention
    assert np.abs(align(z, z0) - z0).max() < 0.05
    _, fx = exact_sync(C)
    assert res.rounded_objective == pytest.approx(fx, rel=1e-5)


def test_relaxation_bounds_exact_on_a_hard_instance(sdp_backend):
    """Random C: SDP value >= exact >= rounded value; the eigen backend's rounding is feasible."""
    m = 5
    C = hermitian_noise(m, 1.0, 7)
    res = checked(sdp_backend().solve(C))
    _, fx = exact_sync(C)
    assert res.rounded_objective <= fx + 1e-6
    if "relaxation" in sdp_backend.capabilities:
        assert res.objective >= fx - 1e-4
        X = res.X
        np.testing.assert_allclose(np.diag(X).real, 1.0, atol=1e-4)
        assert np.linalg.eigvalsh((X + X.conj().T) / 2).min() > -1e-4
        assert res.rounded_objective >= 0.8 * fx  # rounding is good here, not exact


def chain_problem(n: int, seed: int, noise: float = 0.0):
    """Frames v^k = conj(z*_k) w (+ noise): the answer is z* given both ends."""
    rng = np.random.default_rng(seed)
    w = np.exp(1j * rng.uniform(0, 2 * np.pi, 40))
    zs = np.exp(1j * np.cumsum(rng.uniform(-1.0, 1.0, n)))
    v = zs.conj()[:, None] * w[None, :]
    v = v * np.exp(1j * noise * rng.standard_normal(v.shape))
    return chain_synchronization_matrix(v), zs, v


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_chain_with_fixed_ends(sdp_backend, noise):
    n = 9
    C, zs, _ = chain_problem(n, seed=3, noise=noise)
    fixed = {0: zs[0], n - 1: zs[-1]}
    res = checked(sdp_backend().solve(C, fixed=fixed))
    z = res.rounded
    assert z[0] == zs[0] and z[-1] == zs[-1]
    assert np.abs(z - zs).max() < (1e-3 if noise == 0 else 0.1)
    if noise:  # compare with the exact optimum on a chain short enough to brute-force
        C5, zs5, _ = chain_problem(5, seed=3, noise=noise)
        fixed5 = {0: zs5[0], 4: zs5[-1]}
        _, fx5 = exact_sync(C5, fixed5)
        r5 = checked(sdp_backend().solve(C5, fixed=fixed5))
        assert r5.rounded_objective == pytest.approx(fx5, rel=1e-4)


def test_backends_agree_with_each_other():
    avail = [b for b in SDP if b.available()]
    C, zs, _ = chain_problem(8, seed=5, noise=0.02)
    fixed = {0: zs[0], 7: zs[-1]}
    zz = [checked(b().solve(C, fixed=fixed)).rounded for b in avail]
    for z in zz[1:]:
        assert np.abs(z - zz[0]).max() < 1e-2


def test_chain_matrix_is_the_energy():
    C, _, v = chain_problem(6, seed=1, noise=0.3)
    rng = np.random.default_rng(2)
    z = np.exp(1j * rng.uniform(0, 2 * np.pi, 6))
    energy = sum(np.linalg.norm(z[k] * v[k] - z[k - 1] * v[k - 1]) ** 2 for k in range(1, 6))
    const = sum(np.linalg.norm(v[k]) ** 2 + np.linalg.norm(v[k - 1]) ** 2 for k in range(1, 6))
    assert energy == pytest.approx(const - np.real(z.conj() @ C @ z))
    np.testing.assert_allclose(C, C.conj().T)


def test_bad_inputs(sdp_backend):
    s = sdp_backend()
    with pytest.raises(InputError, match="square"):
        s.solve(np.ones((2, 3)))
    with pytest.raises(InputError, match="Hermitian"):
        s.solve(np.array([[0, 1j], [1j, 0]]))
    with pytest.raises(InputError, match="modulus"):
        s.solve(np.eye(3), fixed={0: 2.0})
    with pytest.raises(InputError, match="range"):
        s.solve(np.eye(3), fixed={3: 1.0})


def test_eigen_is_rank_one_and_optimal():
    cls = next(b for b in SDP if b.name == "eigen")
    res = cls().solve(hermitian_noise(4, 1.0, 0))
    assert res.status is SolveStatus.OPTIMAL
    np.testing.assert_allclose(res.X, np.outer(res.rounded, res.rounded.conj()))


def test_ipm_matches_scs_on_a_long_chain():
    """The interior point (``configs/paper.yaml``'s) on a 51-frame chain: optimal in a few
    iterations, the relaxation's value as SCS's to its tolerance, rounding as good."""
    from polarinterp.backends.sdp_cvxpy import SCSSDP
    from polarinterp.backends.sdp_ipm import IPMSDP

    C, zs, _ = chain_problem(51, seed=3, noise=0.05)
    fixed = {0: zs[0], 50: zs[-1]}
    ipm = IPMSDP().solve(C, fixed=fixed)
    assert ipm.status is SolveStatus.OPTIMAL
    assert int(ipm.raw_status.split()[2]) <= 30
    np.testing.assert_allclose(np.diag(ipm.X).real, 1.0, atol=1e-8)
    assert ipm.rounded[0] == pytest.approx(zs[0]) and ipm.rounded[50] == pytest.approx(zs[-1])
    if SCSSDP.available():
        scs = SCSSDP().solve(C, fixed=fixed)
        assert ipm.objective == pytest.approx(scs.objective, rel=1e-4)
        assert ipm.rounded_objective >= scs.rounded_objective - 1e-6 * abs(scs.rounded_objective)


@pytest.mark.parametrize("tol", [1e-11, 1e-14, 1e-300])
def test_ipm_below_float64s_reach_stops_with_its_last_iterate(tol):
    """A tol the iterates cannot reach lost their definiteness and raised LinAlgError
    (a traceback from polarinterp run); now the last iterate, 'optimal_inaccurate'."""
    from polarinterp.backends.sdp_ipm import IPMSDP

    C, zs, _ = chain_problem(21, seed=1, noise=0.05)
    fixed = {0: zs[0], 20: zs[-1]}
    res = IPMSDP({"tol": tol, "max_iter": 200}).solve(C, fixed=fixed)
    assert res.status in (SolveStatus.OPTIMAL_INACCURATE, SolveStatus.OPTIMAL), res.raw_status
    if res.status is SolveStatus.OPTIMAL_INACCURATE:
        assert "below what float64 reaches" in res.raw_status
    good = IPMSDP().solve(C, fixed=fixed)
    assert res.objective == pytest.approx(good.objective, rel=1e-6)
    np.testing.assert_allclose(np.abs(res.rounded), 1.0)


def test_ipm_converges_where_the_bordered_constraints_stalled():
    """eq. 9 of lion at n = 50 (paper choices, CHOLMOD Poisson solves; ``data/``): with the
    fixed ends as equality constraints on the bordered matrix the interior point stalled
    at a primal residual of 3e-6 and raised ``LinAlgError`` (no strictly feasible point);
    with the fixed nodes eliminated it is optimal in a few iterations, and its rounding
    is at least as good as SCS's."""
    from pathlib import Path

    from polarinterp.backends.sdp_ipm import IPMSDP

    d = np.load(Path(__file__).parent / "data" / "sync_lion_n50.npz")
    fixed = {int(i): complex(v) for i, v in zip(d["fi"], d["fv"], strict=True)}
    res = IPMSDP().solve(d["C"], fixed=fixed)
    assert res.status is SolveStatus.OPTIMAL
    assert int(res.raw_status.split()[2]) <= 30
    np.testing.assert_allclose(np.diag(res.X).real, 1.0, atol=1e-8)
    assert np.linalg.eigvalsh(res.X).min() > -1e-8 * np.abs(res.X).max()
    for i, a in fixed.items():
        assert res.rounded[i] == pytest.approx(a)
    # the relaxation bounds every unit assignment, the rounding is one
    assert res.objective >= res.rounded_objective - 1e-9 * abs(res.objective)
    from polarinterp.backends.sdp_cvxpy import SCSSDP

    if SCSSDP.available():
        scs = SCSSDP().solve(d["C"], fixed=fixed)
        assert res.rounded_objective >= scs.rounded_objective - 1e-9 * abs(scs.rounded_objective)
        assert res.objective == pytest.approx(scs.objective, rel=1e-5)
