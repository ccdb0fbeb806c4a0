"""Poisson backends agree with each other (and with scipy-direct) on PSD systems.

Every test runs on every *available* Poisson backend (the ``poisson_backend``
fixture); unavailable ones are skipped with the reason.
"""

from __future__ import annotations

import importlib.util

import igl
import numpy as np
import pytest
import scipy.sparse as sp
from polarinterp.backends import BUILTIN_BACKENDS, backends_of_kind

from polarinterp.backend_kinds.poisson import PoissonSolver, real_embedding
from polarinterp.errors import BackendUnavailableError, InputError, SolverError
from polarinterp.mesh.factor import solve_poisson
from polarinterp.status import SolveStatus
from tests.conftest import backend_params, shared_file

POISSON = backends_of_kind("poisson")


@pytest.fixture(params=backend_params(POISSON))
def poisson_backend(request) -> type[PoissonSolver]:
    """Every available Poisson backend class."""
    return request.param


def make(cls: type[PoissonSolver], tol: float = 1e-11) -> PoissonSolver:
    """An instance with a tight tolerance for iterative backends."""
    if "iterative" in cls.capabilities:
        return cls({"tol": tol})
    return cls()


# -- problem factories -------------------------------------------------------------------
def grid_mesh(n: int = 12, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A jittered, gently curved triangulated n x n grid (a disk: has boundary)."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    x = x + rng.uniform(-0.15, 0.15, x.shape) / n
    y = y + rng.uniform(-0.15, 0.15, y.shape) / n
    V = np.column_stack([x.ravel(), y.ravel(), 0.2 * np.sin(3 * x.ravel()) * y.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return V, F


def laplacian(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """PSD cotan Laplacian ``-cotmatrix``."""
    return sp.csr_matrix(-igl.cotmatrix(V, F))


def connection_laplacian(L: sp.csr_matrix, seed: int = 1, flat: bool = False) -> sp.csr_matrix:
    r"""Hermitian PSD :math:`D - W\circ e^{i\theta}` with a random U(1) connection on ``L``'s edges.

    ``flat=True`` uses a gauge-trivial connection :math:`\theta_{ij} = \phi_j - \phi_i`,
    whose Laplacian is singular with null vector :math:`e^{i\phi}` (not constant).
    """
    rng = np.random.default_rng(seed)
    U = sp.triu(L, k=1).tocoo()
    w = np.abs(U.data)
    if flat:
        phi = rng.uniform(0, 2 * np.pi, L.shape[0])
        theta = phi[U.col] - phi[U.row]
    else:
        theta = rng.uniform(-np.pi, np.pi, w.size)
    W = sp.coo_matrix((w * np.exp(1j * theta), (U.row, U.col)), shape=L.shape)
    W = W + W.conj().T
    deg = np.asarray(abs(W).sum(axis=1)).ravel()
    return sp.csr_matrix(sp.diags(deg) - W)


def rhs(n: int, k: int, seed: int = 2, complex_: bool = False) -> np.ndarray:
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((n, k))
    if complex_:
        B = B + 1j * rng.standard_normal((n, k))
    return B - B.mean(axis=0)


def rel_err(X: np.ndarray, Y: np.ndarray) -> float:
    return float(np.linalg.norm(X - Y) / np.linalg.norm(Y))


# -- agreement with the direct solver ------------------------------------------------------
def test_grid_laplacian_matches_direct(poisson_backend):
    V, F = grid_mesh(14)
    L = laplacian(V, F)
    B = rhs(L.shape[0], 3)
    X0 = solve_poisson(L, B, pin=0)
    prep = make(poisson_backend).prepare(L, pin=0)
    X = prep.solve(B)
    assert X.shape == B.shape
    assert prep.info is not None and prep.info.status is SolveStatus.OPTIMAL
    assert prep.info.residuals.shape == (3,)
    assert np.all(prep.info.residuals <= 1e-9)
    assert rel_err(X, X0) < 1e-7
    # B sums to zero, so pinning one vertex solves the full system
    np.testing.assert_allclose(L @ X, B, atol=1e-7 * np.abs(B).max())


@pytest.mark.parametrize("mesh", ["bumpy.off", "moomoo.off"])
def test_shared_mesh_laplacian_matches_direct(poisson_backend, mesh):
    V, F = igl.read_triangle_mesh(str(shared_file(mesh)))
    L = laplacian(V, F)
    B = rhs(L.shape[0], 2, seed=5)
    X0 = solve_poisson(L, B, pin=[0])
    solver = make(poisson_backend, tol=1e-10)
    prep = solver.prepare(L, pin=[0])
    X = prep.solve(B)
    assert rel_err(X, X0) < 1e-6
    if "iterative" in poisson_backend.capabilities:
        assert np.all(prep.info.residuals <= 10 * solver.options.tol)


def test_multiple_rhs_equal_single_solves(poisson_backend):
    V, F = grid_mesh(10, seed=3)
    L = laplacian(V, F)
    B = rhs(L.shape[0], 4, seed=7)
    prep = make(poisson_backend).prepare(L, pin=5)
    X = prep.solve(B)
    for j in range(B.shape[1]):
        x = prep.solve(B[:, j])
        assert x.shape == (L.shape[0],)
        np.testing.assert_allclose(x, X[:, j], rtol=1e-8, atol=1e-10)


def test_complex_hermitian_connection_laplacian(poisson_backend):
    V, F = grid_mesh(10, seed=4)
    A = connection_laplacian(laplacian(V, F))
    assert abs(A - A.conj().T).max() < 1e-14
    B = rhs(A.shape[0], 2, complex_=True)
    X0 = solve_poisson(A, B)  # a random connection has no parallel section: nonsingular
    prep = make(poisson_backend).prepare(A)
    X = prep.solve(B)
    assert np.iscomplexobj(X)
    assert rel_err(X, X0) < 1e-7
    np.testing.assert_allclose(A @ X, B, atol=1e-7 * np.abs(B).max())


def test_complex_rhs_with_real_matrix(poisson_backend):
    V, F = grid_mesh(8)
    L = laplacian(V, F)
    B = rhs(L.shape[0], 2, complex_=True)
    prep = make(poisson_backend).prepare(L, pin=0)
    X = prep.solve(B)
    np.testing.assert_allclose(X.real, prep.solve(B.real), atol=1e-10)
    np.testing.assert_allclose(X.imag, prep.solve(B.imag), atol=1e-10)


def test_pinned_singular_system(poisson_backend):
    V, F = grid_mesh(9)
    L = laplacian(V, F)
    n = L.shape[0]
    B = rhs(n, 1)[:, 0]
    pins = [0, n - 1]
    x = make(poisson_backend).prepare(L, pin=pins).solve(B)
    assert x[0] == 0 and x[-1] == 0
    free = np.setdiff1d(np.arange(n), pins)
    np.testing.assert_allclose((L @ x)[free], B[free], atol=1e-8 * np.abs(B).max())


@pytest.mark.parametrize("pins", [[0], [0, 1], "last", [5]])
@pytest.mark.parametrize("checked", [True, False])
def test_pinned_span_equals_pinned_by_index(poisson_backend, pins, checked):
    """Free unknowns forming one range (pins at the start or the end: solved by slices,
    not by index) give the same bits as the solve by index; F-order, complex and
    one-column right-hand sides too."""
    from polarinterp.backend_kinds.poisson import PreparedPoisson

    V, F = grid_mesh(9)
    L = laplacian(V, F)
    n = L.shape[0]
    pins = [n - 1] if pins == "last" else pins
    prep = make(poisson_backend).prepare(L, pin=pins)
    assert (prep._span is not None) == (pins != [5])
    by_index = PreparedPoisson(prep._factor, n=prep.n, dtype=prep.dtype, free=prep.free,
                               solver=prep.solver, setup_time=0.0)  # fmt: skip
    by_index._span = None
    B = rhs(n, 3)
    for b in (B, np.asfortranarray(B), B[:, 0], rhs(n, 2, complex_=True)):
        x, y = prep.solve(b, checked=checked), by_index.solve(b, checked=checked)
        assert x.shape == b.shape and x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)
        assert np.all(x[pins] == 0)


@pytest.mark.parametrize("pins", [[0], [5], None])
@pytest.mark.parametrize("checked", [True, False])
def test_solve_leaves_the_right_hand_side_alone(poisson_backend, pins, checked):
    """The Factor protocol: a backend must not write to ``B`` (with free unknowns in one
    range, ``PreparedPoisson.solve`` hands the backend a view of the caller's array)."""
    V, F = grid_mesh(9)
    L = laplacian(V, F)
    n = L.shape[0]
    A = L if pins is not None else (L + 1e-3 * sp.identity(n)).tocsr()
    prep = make(poisson_backend).prepare(A, pin=pins)
    for b in (rhs(n, 3), rhs(n, 1)[:, 0], rhs(n, 2, complex_=True)):
        before = b.copy()
        prep.solve(b, checked=checked)
        np.testing.assert_array_equal(b, before)


def test_regularized_system(poisson_backend):
    V, F = grid_mesh(9)
    L = laplacian(V, F)
    B = rhs(L.shape[0], 2)
    eps = 1e-3
    X = make(poisson_backend).prepare(L, regularization=eps).solve(B)
    np.testing.assert_allclose(L @ X + eps * X, B, atol=1e-8 * np.abs(B).max())


def test_unpinned_singular_laplacian_raises(poisson_backend):
    V, F = grid_mesh(8)
    with pytest.raises(SolverError, match="singular"):
        make(poisson_backend).prepare(laplacian(V, F))


def test_flat_connection_singular_raises_for_direct(poisson_backend):
    """A non-constant null vector is caught by the direct backends' pivot/probe check."""
    if "direct" not in poisson_backend.capabilities:
        pytest.skip("iterative backends only detect the constant null vector")
    V, F = grid_mesh(8)
    A = connection_laplacian(laplacian(V, F), flat=True)
    with pytest.raises(SolverError, match="singular"):
        make(poisson_backend).prepare(A)
    # pinning one face removes the null space
    B = rhs(A.shape[0], 1, complex_=True)
    x = make(poisson_backend).prepare(A, pin=0).solve(B)
    np.testing.assert_allclose((A @ x)[1:], B[1:], atol=1e-8 * np.abs(B).max())


def test_iteration_limit_raises(poisson_backend):
    if "iterative" not in poisson_backend.capabilities:
        pytest.skip("direct backend")
    V, F = grid_mesh(14)
    L = laplacian(V, F)
    prep = poisson_backend({"tol": 1e-12, "maxiter": 1}).prepare(L, pin=0)
    with pytest.raises(SolverError, match="iteration_limit"):
        prep.solve(rhs(L.shape[0], 1))
    assert prep.info.status is SolveStatus.ITERATION_LIMIT
    assert prep.info.residuals[0] > 1e-12


def test_bad_inputs(poisson_backend):
    V, F = grid_mesh(6)
    L = laplacian(V, F)
    s = make(poisson_backend)
    with pytest.raises(InputError):
        s.prepare(L.toarray())  # dense
    with pytest.raises(InputError):
        s.prepare(sp.csr_matrix(np.ones((3, 4))))
    with pytest.raises(InputError, match="symmetric"):
        s.prepare(L + sp.triu(L, k=1))
    with pytest.raises(InputError):
        s.prepare(L, pin=L.shape[0])
    prep = s.prepare(L, pin=0)
    with pytest.raises(InputError, match="shape"):
        prep.solve(np.ones(L.shape[0] + 1))
    with pytest.raises(InputError):
        prep.solve(np.full(L.shape[0], np.nan))


def test_options_forbid_unknown_keys():
    for cls in POISSON:
        with pytest.raises((InputError, BackendUnavailableError)):
            cls({"no_such_option": 1})


def test_real_embedding_is_symmetric_and_equivalent():
    V, F = grid_mesh(6)
    A = connection_laplacian(laplacian(V, F))
    E = real_embedding(A)
    assert abs(E - E.T).max() < 1e-14
    b = rhs(A.shape[0], 1, complex_=True)[:, 0]
    x = solve_poisson(A, b)
    xr = np.concatenate([x.real, x.imag])
    np.testing.assert_allclose(E @ xr, np.concatenate([b.real, b.imag]), atol=1e-10)


def test_solve_poisson_unknown_backend():
    from polarinterp.errors import PluginError

    with pytest.raises(PluginError, match="scipy-direct"):
        solve_poisson(sp.identity(3, format="csr"), np.ones(3), backend="scipy-direkt")


# -- availability ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "cls", [pytest.param(b, id=f"{b.kind}:{b.name}") for b in BUILTIN_BACKENDS if b.requires]
)
def test_unavailable_backend_names_module_and_extra(monkeypatch, cls):
    missing = cls.requires[-1]
    real = importlib.util.find_spec

    def fake(name, *args, **kwargs):
        if name == missing:
            return None
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", fake)
    assert not cls.available()
    assert cls.missing_modules() == (missing,)
    with pytest.raises(BackendUnavailableError) as info:
        cls()
    msg = str(info.value)
    assert repr(missing) in msg and cls.name in msg
    assert (cls.extra or missing) in msg


def test_catalog_metadata_is_consistent():
    seen = set()
    for b in BUILTIN_BACKENDS:
        assert b.kind in {"poisson", "lp", "sdp", "geodesic"}
        assert (b.kind, b.name) not in seen
        seen.add((b.kind, b.name))
        assert isinstance(b.capabilities, frozenset)
        assert isinstance(b.requires, tuple)
        assert b.Options.model_config.get("extra") == "forbid"
        b.Options()  # every option has a default


def test_catalog_import_does_not_import_optional_modules():
    import subprocess
    import sys

    optional = ["cholespy", "pyamg", "highspy", "cvxpy", "scs", "clarabel", "potpourri3d", "igl"]
    code = (
        "import sys, polarinterp.backends as c\n"
        "[b.available() for b in c.BUILTIN_BACKENDS]\n"
        f"print([m for m in {optional!r} if m in sys.modules])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_backend_of_real_systems_solves_hermitian_ones_through_the_embedding() -> None:
    """Without "complex", prepare factorises the real embedding (the factor sees only
    real matrices) and the solutions are the complex system's; a run-wide backend of
    real systems serves a smoothest keyframe (it was refused there, after validate)."""
    import scipy.sparse.linalg as spla

    from polarinterp import hookimpl
    from polarinterp.backend_kinds.poisson import PoissonInfo
    from polarinterp.config.load import parse_config
    from polarinterp.records import BackendRecord
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run import run_config
    from polarinterp.testing.problems import poisson_case

    seen: list[bool] = []

    class _LU:
        def __init__(self, A):
            self.lu = spla.splu(A.tocsc())

        def solve(self, B):
            X = self.lu.solve(B)
            res = np.linalg.norm(B - self.A @ X, axis=0) / np.linalg.norm(B, axis=0)
            return X, PoissonInfo(SolveStatus.OPTIMAL, "ok", "real-only", res,
                                  np.zeros(B.shape[1], dtype=np.int64), 0.0)  # fmt: skip

    class RealOnly(PoissonSolver):
        name = "real-only"
        capabilities = frozenset({"spd", "direct"})

        def _factor(self, A, *, check_singular):
            seen.append(bool(np.iscomplexobj(A.data)))
            f = _LU(A)
            f.A = A
            return f

    case = poisson_case(seed=2, complex_=True)
    X = RealOnly().prepare(case.A, pin=case.pin).solve(case.B)
    assert np.iscomplexobj(X) and np.abs(X - case.X).max() < 1e-10
    assert seen == [False]  # the factor saw the real embedding

    class P:
        @hookimpl
        def polarinterp_register_backends(self):
            return [BackendRecord.from_class(RealOnly)]

    pm = get_plugin_manager(autoload=False, plugins=[("real-only", P())])
    cfg = parse_config({
        "mesh": "icosphere:2", "N": 4, "frames": 2,
        "keyframes": [{"design": {"method": "smoothest"}},
                      {"design": {"method": "smoothest", "constraints": [{"face": 0,
                                                                          "angle": 0.5}]}}],
        "backends": {"poisson": "real-only"},
    }, source="test")  # fmt: skip
    res = run_config(cfg, pm=pm, baseline=False)
    assert res.metrics["singularities_match"] and len(seen) > 1 and not any(seen)
