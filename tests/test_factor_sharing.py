"""Factorisations owned by one per-mesh cache: sizes, budget, release and sharing.

The smoothest design's constrained solve on the unconstrained design's shifted factor,
``heat-native``'s Poisson step on the mesh's ``Δ0`` factor, and what ``report.json``
says about them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from polarinterp.backends.geodesic_heat_native import HeatNativeGeodesic

from polarinterp.field.smoothest import (
    DESIGN_FACTOR_PREFIX,
    _dirichlet_direct,
    connection_laplacian,
    design_smoothest,
    shifted_system,
)
from polarinterp.mesh import TriMesh
from polarinterp.mesh.factor_cache import FactorCache, factor_bytes
from polarinterp.numerics.geodesics import prepared_geodesic
from polarinterp.run import run_config


class _Sized:
    def __init__(self, n: int) -> None:
        self.n = n

    def factor_bytes(self) -> int:
        return self.n


def test_cache_builds_once_releases_and_rebuilds() -> None:
    cache = FactorCache(budget_bytes=1000)
    calls = []
    a = cache.get("x.a", lambda: calls.append("a") or _Sized(100))
    assert cache.get("x.a", lambda: _Sized(1)) is a and calls == ["a"]
    cache.get("y", lambda: _Sized(200))
    assert cache.resident_bytes == 300
    assert cache.release("x.") == ["x.a"] and "x.a" not in cache
    assert cache.resident_bytes == 200
    cache.get("x.a", lambda: _Sized(100))
    rep = {f["name"]: f for f in cache.report()["factors"]}
    assert rep["x.a"]["builds"] == 2 and rep["x.a"]["state"] == "resident"
    assert rep["y"]["bytes"] == 200 and cache.report()["peak_bytes"] == 300


def test_cache_evicts_least_recently_used_over_budget() -> None:
    cache = FactorCache(budget_bytes=500)
    cache.get("a", lambda: _Sized(200))
    cache.get("b", lambda: _Sized(200))
    cache.get("a", lambda: _Sized(0))  # a is now the most recently used
    cache.get("c", lambda: _Sized(200))
    assert "b" not in cache and "a" in cache and "c" in cache
    states = {f["name"]: f["state"] for f in cache.report()["factors"]}
    assert states == {"a": "resident", "b": "evicted", "c": "resident"}
    assert cache.resident_bytes <= 500


def test_release_returns_memory_to_the_system(monkeypatch) -> None:
    import polarinterp.mesh.factor_cache as fc

    calls = []
    monkeypatch.setattr(fc, "return_memory", lambda: calls.append(1) or True)
    cache = FactorCache(budget_bytes=250)
    cache.get("a", lambda: _Sized(200))
    assert cache.release("b") == [] and calls == []  # nothing released: no trim
    cache.get("b", lambda: _Sized(200))  # evicts a
    assert calls == [1]
    cache.release("b")
    assert calls == [1, 1]


def test_budget_from_environment(monkeypatch) -> None:
    monkeypatch.setenv("POLARINTERP_FACTOR_BUDGET_MB", "3")
    assert FactorCache().budget_bytes == 3 << 20


def test_factor_bytes_of_mesh_factors() -> None:
    m = TriMesh.builtin("torus:24")
    lap = factor_bytes(m.laplacian_factor)
    assert lap is not None and lap > 12 * m.laplacian.nnz // 2  # at least A's own entries
    assert factor_bytes(object()) is None


@pytest.mark.parametrize("spec", ["icosphere:3", "torus", "disk", "annulus", "genus2"])
@pytest.mark.parametrize("N", [1, 4])
def test_constrained_design_on_shifted_factor_equals_direct(spec: str, N: int) -> None:
    m = TriMesh.builtin(spec)
    fixed = np.array([0, m.n_faces // 2, m.n_faces - 1])
    wc = np.exp(1j * N * np.array([0.3, 1.0, -2.0]))
    w = shifted_system(m, N).solve_free(fixed, wc)
    w0 = _dirichlet_direct(m, connection_laplacian(m, N), fixed, wc)
    assert w is not None
    assert np.abs(w - w0).max() <= 1e-10 * np.abs(w0).max()
    assert np.array_equal(w[fixed], wc)


def test_two_smoothest_designs_share_one_factor() -> None:
    m = TriMesh.builtin("genus2")  # no symmetry: a simple smallest eigenvalue
    f0 = design_smoothest(m, 2, seed=3)
    f1 = design_smoothest(m, 2, {0: 0.5, 40: 1.0}, seed=3)
    fac = m.factors.report()["factors"]
    builds = [f for f in fac if f["name"].startswith(DESIGN_FACTOR_PREFIX)]
    assert len(builds) == 1 and builds[0]["builds"] == 1 and builds[0]["bytes"] > 0
    # the constrained field is the direct Dirichlet solution's
    A = connection_laplacian(m, 2)
    w = _dirichlet_direct(m, A, np.array([0, 40]), np.exp(2j * np.array([0.5, 1.0])))
    u = w / np.abs(w)
    assert np.abs(f1.power() - u).max() < 1e-9
    # the unconstrained one is the smallest eigenvector's (dense), up to a global phase
    import scipy.linalg as sla
    from threadpoolctl import threadpool_limits

    M = m.face_areas / m.face_areas.mean()
    with threadpool_limits(1, user_api="blas"):  # BLAS threads stall on shared cores
        _, vec = sla.eigh(A.toarray(), np.diag(M), subset_by_index=[0, 0])
    u0 = vec[:, 0] / np.abs(vec[:, 0])
    ph = np.vdot(u0, f0.power())
    assert np.abs(f0.power() - ph / abs(ph) * u0).max() < 1e-6


@pytest.mark.parametrize("spec", ["torus:24", "torus:120"])
def test_heat_native_shares_the_mesh_laplacian_on_a_closed_mesh(spec: str) -> None:
    """At 7k vertices the backward error's floor is above 64 eps: still shared."""
    m = TriMesh.builtin(spec)
    alone = HeatNativeGeodesic().prepare(m.V, m.F)
    shared = prepared_geodesic(m, HeatNativeGeodesic())
    assert shared.shares_laplacian and not alone.shares_laplacian
    names = [f["name"] for f in m.factors.report()["factors"]]
    assert "laplacian" in names and not any(n.endswith(".poisson") for n in names)
    # the torus has right angles: Δ0 clamps their zero cotans, so it preconditions Δ
    assert abs(m.laplacian - alone.L).max() > 1e-7
    for src in ([0], [5, 200]):
        d0, d1 = alone.distances(src), shared.distances(src)
        assert np.abs(d1 - d0).max() <= 1e-9 * d0.max()
    assert shared.shares_laplacian  # the refinement converged


def test_heat_native_shares_exactly_without_clamping() -> None:
    m = TriMesh.builtin("icosphere:3")
    alone = HeatNativeGeodesic().prepare(m.V, m.F)
    shared = prepared_geodesic(m, HeatNativeGeodesic())
    assert shared.shares_laplacian
    d0, d1 = alone.distances([3]), shared.distances([3])
    assert np.abs(d1 - d0).max() <= 1e-10 * d0.max()


def test_heat_native_keeps_its_own_laplacian_with_boundary() -> None:
    m = TriMesh.builtin("disk")
    prep = prepared_geodesic(m, HeatNativeGeodesic())
    assert not prep.shares_laplacian
    names = [f["name"] for f in m.factors.report()["factors"]]
    assert any(n.endswith(".poisson") for n in names)
    assert any(n.endswith(".heat_dirichlet") for n in names)


def test_released_geodesic_factors_are_rebuilt_on_demand() -> None:
    m = TriMesh.builtin("torus:24")
    prep = prepared_geodesic(m, HeatNativeGeodesic())
    d = prep.distances([7])
    assert m.factors.release("geodesic.")
    assert np.array_equal(prep.distances([7]), d)
    heat = [f for f in m.factors.report()["factors"] if f["name"].endswith(".heat")]
    assert heat[0]["builds"] == 2


def test_report_lists_factors_and_releases(tmp_path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "mesh: torus:24\nN: 1\nframes: 4\nkeyframes:\n"
        "  - design: {method: smoothest}\n"
        "  - design: {method: smoothest, constraints: [{face: 0, angle: 1.0}]}\n"
        "backends: {geodesic: heat-native}\n"
    )
    out = tmp_path / "o"
    out.mkdir()
    run_config(cfg, output=out)
    fac = json.loads((out / "report.json").read_text())["memory"]["factors"]
    by = {f["name"].split(":")[0]: f for f in fac["factors"]}
    assert by["design.smoothest"]["state"] == "released"
    assert by["design.smoothest"]["builds"] == 1
    assert by["laplacian"]["state"] == "resident" and by["laplacian"]["bytes"] > 0
    assert by["face_laplacian"]["state"] == "resident"
    # the smoothest fields of this torus have no singularity: no distance is needed, so
    # the geodesic backend is never prepared
    assert [f for f in fac["factors"] if f["name"].startswith("geodesic.")] == []
    assert fac["peak_bytes"] >= fac["resident_bytes"] > 0


def test_heat_factor_is_released_after_the_splatter(tmp_path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "mesh: torus:24\nN: 1\nframes: 4\nkeyframes:\n"
        "  - design: {method: prescribed, singularities: "
        "[{vertex: 30, index: 1}, {vertex: 200, index: -1}]}\n"
        "  - design: {method: prescribed, singularities: "
        "[{vertex: 40, index: 1}, {vertex: 210, index: -1}]}\n"
        "backends: {geodesic: heat-native}\n"
    )
    out = tmp_path / "o"
    out.mkdir()
    run_config(cfg, output=out)
    fac = json.loads((out / "report.json").read_text())["memory"]["factors"]
    heat = [f for f in fac["factors"] if f["name"].startswith("geodesic.")]
    assert heat and all(f["state"] == "released" for f in heat)


def test_every_factorisation_of_a_run_is_in_the_cache(tmp_path) -> None:
    """With boundary: the design's boundary harmonics (released with the design), eq. 6's
    bi-Laplacian block and the lsq reconstruction's dual Laplacian are owned by
    ``mesh.factors`` and reported with their sizes."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "mesh: annulus:8\nN: 1\nframes: 4\nkeyframes:\n"
        "  - design: {method: prescribed, singularities: [{vertex: 300, index: 1}], "
        "boundary_indices: [-1, 0]}\n"
        "  - design: {method: prescribed, singularities: [], boundary_indices: [0, 0]}\n"
        "stages: {boundary_optimizer: {name: exact, options: {gram: schur}}, reconstructor: lsq}\n"
    )
    out = tmp_path / "o"
    out.mkdir()
    run_config(cfg, output=out)
    fac = json.loads((out / "report.json").read_text())["memory"]["factors"]["factors"]
    by = {f["name"].split(":")[0]: f for f in fac}
    assert by["design.boundary_harmonics"]["state"] == "released"
    for name in ("design.boundary_harmonics", "eq6.bilaplacian_schur", "lsq.dual_laplacian"):
        assert by[name]["bytes"] > 0 and by[name]["builds"] == 1, name
    assert by["lsq.dual_laplacian"]["state"] == "resident"


def _solve_free_one_solve_per_step(system, fixed, wc, tol=1e-13, max_iter=30):
    """The refinement of ``ShiftedSystem.solve_free`` with ``Z`` and every step's solve
    apart (what it did before it took ``Z`` and the first step in one solve)."""
    import scipy.sparse as sp

    nF = system.A.shape[0]
    free = np.ones(nF, dtype=bool)
    free[fixed] = False
    A = sp.csr_matrix(system.A)
    E = np.zeros((nF, fixed.size), dtype=complex)
    E[fixed, np.arange(fixed.size)] = 1.0
    Z = system.lu.solve(E, checked=False)
    C = Z[fixed]

    def precond(r_free):
        r = np.zeros(nF, dtype=complex)
        r[free] = r_free
        u = system.lu.solve(r, checked=False)
        return (u - Z @ np.linalg.solve(C, u[fixed]))[free]

    w = np.zeros(nF, dtype=complex)
    w[fixed] = wc
    b = -(A[:, fixed] @ wc)[free]
    nb = float(np.linalg.norm(b))
    x = precond(b)
    for _ in range(max_iter):
        w[free] = x
        if float(np.linalg.norm(-(A @ w)[free])) <= tol * nb:
            return w
        x = x + precond(-(A @ w)[free])
    return None


@pytest.mark.parametrize("spec", ["torus:60", "genus2", "annulus"])
@pytest.mark.parametrize("n_fixed", [1, 3])
def test_solve_free_equals_the_solve_per_step_refinement(spec: str, n_fixed: int) -> None:
    m = TriMesh.builtin(spec)
    fixed = np.array([0, m.n_faces // 2, m.n_faces - 1][:n_fixed])
    wc = np.exp(1j * np.array([0.3, 1.0, -2.0][:n_fixed]))
    system = shifted_system(m, 1)
    calls: list[int] = []
    solve = system.lu.solve

    def counted(B, **kw):
        calls.append(1)
        return solve(B, **kw)

    system.lu.solve = counted
    try:
        w = system.solve_free(fixed, wc)
        n_new = len(calls)
        calls.clear()
        ref = _solve_free_one_solve_per_step(system, fixed, wc)
    finally:
        del system.lu.solve
    assert w is not None and ref is not None
    assert n_new == len(calls) - 1  # one solve fewer, the same steps
    assert np.abs(w - ref).max() <= 1e-14 * np.abs(ref).max()
    assert np.array_equal(w[fixed], wc)
