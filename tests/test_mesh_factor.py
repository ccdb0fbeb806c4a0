"""``PinnedFactor``: one back-substitution per solve, refinement only where it is needed."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from meshes import generated
from polarinterp.backends import get_backend

from polarinterp.mesh.factor import PinnedFactor

EPS = float(np.finfo(np.float64).eps)
DIRECT = ("scipy-direct", "scipy-metis", "cholespy")


def backend(name: str, **options: float):
    cls = get_backend("poisson", name)
    if not cls.available():
        pytest.skip(f"poisson backend {name} not installed")
    return cls(options) if options else cls()


def counted(f: PinnedFactor) -> list[int]:
    """Count the calls of the backend's prepared ``solve`` (one per back-substitution)."""
    calls = [0]
    inner = f._prepared.solve

    def solve(B, **kw):
        calls[0] += 1
        return inner(B, **kw)

    f._prepared.solve = solve
    return calls


def backward_error(A: sp.spmatrix, pinned: np.ndarray, x: np.ndarray, b: np.ndarray) -> float:
    """Componentwise (Oettli–Prager) backward error over the unpinned rows, computed densely."""
    keep = np.setdiff1d(np.arange(A.shape[0]), pinned)
    Ad = A.toarray()[np.ix_(keep, keep)]
    X = x.reshape(A.shape[0], -1)
    B = b.reshape(A.shape[0], -1)
    assert np.all(X[pinned] == 0)
    r = np.abs(B[keep] - Ad @ X[keep])
    den = np.abs(Ad) @ np.abs(X[keep]) + np.abs(B[keep])
    assert np.all(r[den == 0] == 0)
    return float(np.max(r[den > 0] / den[den > 0], initial=0.0))


def mean_zero_rhs(n: int, k: int, seed: int) -> np.ndarray:
    b = np.random.default_rng(seed).standard_normal((n, k))
    return b - b.mean(axis=0)


@pytest.fixture(scope="module")
def sphere_laplacian() -> sp.csc_matrix:
    return generated("icosphere:3").laplacian


@pytest.fixture(scope="module")
def clamped_laplacian() -> tuple[sp.csc_matrix, int]:
    """Annulus ``Δ0`` whose edges crossing ``x = 0`` carry the clamped 1e-5 cotan weight.

    The two halves are joined only by floor-weight edges: a near-constant mode per half
    with a tiny eigenvalue (condition number > 1e6).
    """
    m = generated("annulus")
    xs = m.V[m.topology.edges, 0]
    w = np.abs(m.star1).copy()
    w[(xs[:, 0] > 0) != (xs[:, 1] > 0)] = 1e-5
    L = (m.d0.T @ sp.diags(w) @ m.d0).tocsc()
    return L, int(np.argmax(L.diagonal()))


@pytest.mark.parametrize("name", DIRECT)
def test_well_conditioned_solve_is_one_back_substitution(name, sphere_laplacian) -> None:
    L = sphere_laplacian
    pinned = np.array([0])
    f = PinnedFactor(L, pinned, backend(name), check="always")
    calls = counted(f)
    n = L.shape[0]
    b1 = mean_zero_rhs(n, 1, 0)[:, 0]
    bk = mean_zero_rhs(n, 4, 1)
    bk[:, 2] = 0.0  # a zero column
    bc = mean_zero_rhs(n, 2, 2) @ np.array([1.0, 1j])  # complex right-hand side
    for b in (b1, bk, bc):
        before = calls[0]
        x = f.solve(b)
        assert calls[0] - before == 1
        assert f.refinements == 0
        assert x.shape == b.shape
        assert np.iscomplexobj(x) == np.iscomplexobj(b)
        omega = backward_error(L, pinned, x, b)
        assert omega <= f.omega_tol
        assert f.backward_error.max() <= f.omega_tol  # its own estimate agrees
    np.testing.assert_array_equal(f.solve(bk)[:, 2], 0.0)
    assert f.backward_error[2] == 0.0


@pytest.mark.parametrize("name", DIRECT)
def test_clamped_laplacian_reaches_rounding_level(name, clamped_laplacian) -> None:
    L, pin = clamped_laplacian
    pinned = np.array([pin])
    keep = np.setdiff1d(np.arange(L.shape[0]), pinned)
    ev = np.linalg.eigvalsh(L.toarray()[np.ix_(keep, keep)])
    assert ev[-1] / ev[0] > 1e6  # really ill-conditioned
    f = PinnedFactor(L, pinned, backend(name))
    calls = counted(f)
    b = mean_zero_rhs(L.shape[0], 4, 3)
    x = f.solve(b)
    assert calls[0] == 1 + f.refinements <= 1 + f.refine
    assert backward_error(L, pinned, x, b) <= 10 * EPS
    # the normwise residual the refinement loop would reach is attained too
    r = np.abs((b - L @ x)[keep])
    assert r.max() <= 10 * EPS * (abs(L)[keep][:, keep] @ np.abs(x[keep]) + np.abs(b[keep])).max()


@pytest.mark.parametrize("name", ["cg", "cg-amg"])
@pytest.mark.parametrize("laplacian", ["sphere_laplacian", "clamped_laplacian"])
def test_inexact_solve_is_refined_to_rounding_level(name, laplacian, request) -> None:
    """An iterative backend at ``tol = 1e-8`` leaves ω ≫ eps: refinement must remove it."""
    L = request.getfixturevalue(laplacian)
    if isinstance(L, tuple):
        L, pin = L
    else:
        pin = 0
    pinned = np.array([pin])
    b = mean_zero_rhs(L.shape[0], 3, 4)
    raw = PinnedFactor(L, pinned, backend(name, tol=1e-8), refine=0)
    raw_calls = counted(raw)
    assert backward_error(L, pinned, raw.solve(b), b) > 1e3 * EPS
    assert raw_calls[0] == 1
    f = PinnedFactor(L, pinned, backend(name, tol=1e-8))
    calls = counted(f)
    x = f.solve(b)
    assert 2 <= calls[0] <= 1 + f.refine
    assert calls[0] == 1 + f.refinements
    assert backward_error(L, pinned, x, b) <= 10 * EPS
    assert f.backward_error.max() <= f.omega_tol


def test_refinement_stops_when_backward_error_stops_decreasing(sphere_laplacian) -> None:
    """With an unattainable target, refinement stops at the rounding level, not at ``refine``."""
    L = sphere_laplacian
    pinned = np.array([0])
    f = PinnedFactor(L, pinned, backend("scipy-direct"), refine=20)
    f.omega_tol = 0.0
    calls = counted(f)
    b = mean_zero_rhs(L.shape[0], 1, 5)[:, 0]
    first = backward_error(L, pinned, f._prepared.solve(b), b)
    calls[0] = 0
    x = f.solve(b)
    assert 2 <= calls[0] <= 8
    assert backward_error(L, pinned, x, b) <= first


@pytest.mark.parametrize("name", ["cg", "scipy-direct"])
def test_refine_zero_is_one_back_substitution_without_residual(name, sphere_laplacian) -> None:
    """``solve(b, refine=0)`` (a preconditioner application): one backend solve, no ω."""
    L = sphere_laplacian
    pinned = np.array([0])
    f = PinnedFactor(L, pinned, backend(name, tol=1e-8) if name == "cg" else backend(name))
    calls = counted(f)
    b = mean_zero_rhs(L.shape[0], 2, 6)
    x0 = f.solve(b, refine=0)
    assert calls[0] == 1 and f.refinements == 0 and f.backward_error is None
    x = f.solve(b)  # the default still refines the inexact backend
    assert f.backward_error is not None
    if name == "cg":
        assert calls[0] >= 3 and f.refinements >= 1
        assert backward_error(L, pinned, x, b) < backward_error(L, pinned, x0, b)
    else:
        np.testing.assert_array_equal(x, x0)


@pytest.mark.parametrize("name", DIRECT)
def test_direct_factor_is_verified_once(name, sphere_laplacian, clamped_laplacian) -> None:
    """``check="first"``: a direct factor at the target skips the residual afterwards;
    one that needed refinement (the clamped ``Δ0``) keeps checking and refining."""
    L = sphere_laplacian
    f = PinnedFactor(L, np.array([0]), backend(name))
    calls = counted(f)
    b = mean_zero_rhs(L.shape[0], 3, 7)
    x = f.solve(b)
    assert f.verified and f.backward_error.max() <= f.omega_tol
    info = f._prepared.info
    assert info.residuals.shape == (3,) and np.isfinite(info.residuals).all()
    calls[0] = 0
    y = f.solve(b)
    assert calls[0] == 1 and f.backward_error is None and f.refinements == 0
    assert np.isnan(f._prepared.info.residuals).all()  # no residual computed
    np.testing.assert_array_equal(x, y)
    assert backward_error(L, np.array([0]), y, b) <= f.omega_tol
    Lc, pin = clamped_laplacian
    g = PinnedFactor(Lc, np.array([pin]), backend(name))
    xc = g.solve(mean_zero_rhs(Lc.shape[0], 4, 3))
    assert g.verified == (g.refinements == 0)
    for seed in (8, 9):  # other right-hand sides, checked or not, are as accurate
        bc = mean_zero_rhs(Lc.shape[0], 4, seed)
        xc = g.solve(bc)
        assert (g.backward_error is None) == g.verified
        assert backward_error(Lc, np.array([pin]), xc, bc) <= 10 * EPS


def test_wide_first_solve_is_verified_on_probe_columns(sphere_laplacian) -> None:
    L = sphere_laplacian
    f = PinnedFactor(L, np.array([0]), backend("cholespy"))
    b = mean_zero_rhs(L.shape[0], 12, 11)
    x = f.solve(b)
    assert f.verified
    be = f.backward_error
    assert np.isfinite(be[: f.PROBE_COLUMNS]).all() and np.isnan(be[f.PROBE_COLUMNS :]).all()
    for j in range(12):  # every column as accurate as the probed ones
        assert backward_error(L, np.array([0]), x[:, j], b[:, j]) <= f.omega_tol


@pytest.mark.parametrize("name", DIRECT)
def test_factor_at_its_rounding_floor_is_trusted(name, sphere_laplacian) -> None:
    """A first back-substitution above the target but at rounding level (as ω ≈ hundreds
    of eps on 10⁵–10⁶ unknowns): refined once, then trusted — later solves are one
    back-substitution. Above FLOOR_OMEGA (a factor that needs refinement) it keeps
    checking and refining."""
    b = mean_zero_rhs(sphere_laplacian.shape[0], 3, 11)
    f = PinnedFactor(sphere_laplacian, np.array([0]), backend(name))
    f.omega_tol = 1e-3 * EPS  # below what any solve reaches: every solve is "above"
    calls = counted(f)
    x = f.solve(b)
    assert f.refinements >= 1 and f.verified
    calls[0] = 0
    y = f.solve(b)
    assert calls[0] == 1 and f.backward_error is None
    np.testing.assert_allclose(y, x, atol=1e-12 * np.abs(x).max())
    g = PinnedFactor(sphere_laplacian, np.array([0]), backend(name))
    g.omega_tol, g.FLOOR_OMEGA = 1e-3 * EPS, 1e-2 * EPS  # "rounding level" below any ω
    g.solve(b)
    assert g.refinements >= 1 and not g.verified
    calls = counted(g)
    g.solve(b)
    assert calls[0] >= 2 and g.backward_error is not None  # still checked and refined
