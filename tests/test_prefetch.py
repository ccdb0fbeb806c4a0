"""Background factorisations: the factor cache across threads, the stages' declared mesh
factors, and runs that build them ahead of the stages (polarinterp.run.prefetch)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import scipy.sparse as sp
from polarinterp.backends.poisson_scipy import ScipyDirect, ScipyMetis, one_blas_thread

from polarinterp.errors import InputError, PluginError, SolverError
from polarinterp.mesh import TriMesh
from polarinterp.mesh.factor_cache import FactorCache
from polarinterp.mesh.generate import torus
from polarinterp.mesh.orderings import OrderingStore, edge_graph
from polarinterp.records import MESH_FACTORS, StageRecord
from polarinterp.registry import get_plugin_manager
from polarinterp.run import run_config
from polarinterp.run.assembly import assemble
from polarinterp.run.prefetch import PREFETCH_MIN_VERTICES, Prefetch, should_prefetch


class _Sized:
    def __init__(self, n: int) -> None:
        self.n = n

    def factor_bytes(self) -> int:
        return self.n


def test_get_waits_for_the_background_build_instead_of_building_twice() -> None:
    cache = FactorCache()
    started, release = threading.Event(), threading.Event()
    calls: list[str] = []

    def slow() -> _Sized:
        calls.append(threading.current_thread().name)
        started.set()
        release.wait(5)
        return _Sized(7)

    thread = cache.prefetch([("a", slow)])
    assert started.wait(5) and cache.building() == ["a"]
    assert {f["name"]: f["state"] for f in cache.report()["factors"]} == {"a": "building"}
    got: list[object] = []
    waiter = threading.Thread(target=lambda: got.append(cache.get("a", lambda: _Sized(0))))
    waiter.start()
    time.sleep(0.05)
    assert not got  # still waiting for the build in flight
    release.set()
    waiter.join(5)
    thread.join(5)
    assert len(calls) == 1 and calls[0].startswith("polarinterp-factors")
    assert got[0] is cache.get("a", lambda: _Sized(0))
    rep = cache.report()["factors"]
    assert rep == [{"name": "a", "bytes": 7, "seconds": rep[0]["seconds"], "builds": 1,
                    "state": "resident", "background": True}]  # fmt: skip


def test_prefetch_skips_resident_keys_and_keeps_order() -> None:
    cache = FactorCache()
    cache.get("a", lambda: _Sized(1))
    order: list[str] = []
    cache.prefetch([("a", lambda: order.append("a") or _Sized(1)),
                    ("b", lambda: order.append("b") or _Sized(2)),
                    ("c", lambda: order.append("c") or _Sized(3))]).join(5)  # fmt: skip
    assert order == ["b", "c"]
    assert [f["name"] for f in cache.report()["factors"]] == ["a", "b", "c"]
    assert "background" not in cache.report()["factors"][0]


def test_a_failed_background_build_is_recorded_and_rebuilt_where_needed() -> None:
    cache = FactorCache()

    def fails() -> _Sized:
        raise SolverError("singular")

    cache.prefetch([("a", fails)]).join(5)
    (entry,) = cache.report()["factors"]
    assert entry["state"] == "failed" and entry["error"] == "SolverError: singular"
    assert "a" not in cache and cache.building() == []
    with pytest.raises(SolverError, match="singular"):  # raised where the factor is needed
        cache.get("a", fails)
    value = cache.get("a", lambda: _Sized(4))
    (entry,) = cache.report()["factors"]
    assert entry["state"] == "resident" and "error" not in entry and value.n == 4


def test_one_blas_thread_is_counted_across_threads() -> None:
    """Blocks entered by two threads at once: the limit is set once and the original
    limits come back only when the last block is left, whichever thread leaves last (a
    plain per-block limit restores on the first exit what the other block then resets)."""
    import polarinterp.backends.poisson_scipy as ps

    threadpoolctl = pytest.importorskip("threadpoolctl")
    ctl = threadpoolctl.ThreadpoolController()
    if not ctl.select(user_api="blas").lib_controllers:
        pytest.skip("no BLAS library that threadpoolctl controls")

    def threads() -> list[int]:
        return [c.num_threads for c in ctl.select(user_api="blas").lib_controllers]

    with ctl.limit(limits=2, user_api="blas"):
        before = threads()
        a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
        depth: dict[str, int] = {}

        def first() -> None:
            with one_blas_thread(10**6):
                a_in.set()
                b_in.wait(5)
            depth["after first"] = ps._DEPTH
            a_out.set()

        def second() -> None:
            a_in.wait(5)
            with one_blas_thread(10**6):
                depth["both"] = ps._DEPTH
                b_in.set()
                a_out.wait(5)

        ts = [threading.Thread(target=first), threading.Thread(target=second)]
        for t in ts:
            t.start()
        for t in ts:
            t.join(5)
        assert depth == {"both": 2, "after first": 1}
        assert ps._DEPTH == 0 and ps._LIMITER is None
        assert threads() == before
        with one_blas_thread(10**6):  # in one thread the limit is what it was
            assert threads() == [1] * len(before)
        assert threads() == before


@pytest.mark.parametrize("backend", [ScipyDirect, ScipyMetis])
def test_two_threads_prepare_with_one_backend(backend) -> None:
    if backend is ScipyMetis:
        pytest.importorskip("pymetis")
    V, F = torus(nu=40, nv=20)
    mesh = TriMesh(V, F)
    L = mesh.laplacian.tocsc()
    A2 = (L + sp.identity(L.shape[0])).tocsc()
    solver = backend()
    rng = np.random.default_rng(0)
    b = rng.standard_normal(L.shape[0])
    b -= b.mean()
    out: dict[str, np.ndarray] = {}
    barrier = threading.Barrier(2)

    def prep(name: str, A: sp.csc_matrix, pin: int | None) -> None:
        barrier.wait(5)
        for _ in range(5):
            out[name] = solver.prepare(A, pin=pin).solve(b)

    ts = [threading.Thread(target=prep, args=("pinned", L, 3)),
          threading.Thread(target=prep, args=("shifted", A2, None))]  # fmt: skip
    for t in ts:
        t.start()
    for t in ts:
        t.join(30)
    x = out["pinned"]
    assert x[3] == 0.0
    free = np.arange(L.shape[0]) != 3
    assert np.abs((L @ x - b)[free]).max() < 1e-9 * np.abs(b).max()
    assert np.abs(A2 @ out["shifted"] - b).max() < 1e-9 * np.abs(b).max()


def test_ordering_store_orders_a_graph_once_across_threads() -> None:
    store = OrderingStore()
    n = 400
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    store.register("path", n, lambda: edge_graph(n, pairs))
    calls: list[int] = []

    def order(G: sp.csr_matrix) -> np.ndarray:
        calls.append(1)
        time.sleep(0.05)
        return np.arange(G.shape[0])

    barrier = threading.Barrier(2)
    got: list[np.ndarray] = []

    def ask() -> None:
        barrier.wait(5)
        got.append(store.ordering(edge_graph(n, pairs), order))

    ts = [threading.Thread(target=ask) for _ in range(2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(5)
    assert len(calls) == 1 and len(got) == 2 and got[0] is got[1]


def test_stage_records_validate_mesh_factors() -> None:
    def factory(options, backends):
        return None

    rec = StageRecord("x", "preprocessor", factory, mesh_factors="laplacian")
    assert rec.mesh_factors == ("laplacian",)
    with pytest.raises(PluginError, match=r"'cotan'.*Choose one of: laplacian, face_laplacian"):
        StageRecord("x", "preprocessor", factory, mesh_factors=("cotan",))


def test_the_built_in_stages_declare_the_mesh_factors_they_use(tmp_path) -> None:
    from polarinterp.config import load_config, resolve

    pm = get_plugin_manager()
    declared = {(r.stage, r.name): r.mesh_factors for r in pm.stages() if r.mesh_factors}
    assert declared == {
        ("preprocessor", "polar"): ("laplacian",),
        ("boundary_optimizer", "exact"): ("laplacian",),
        ("boundary_optimizer", "cg"): ("laplacian",),
        ("splatter", "geodesic"): ("face_laplacian",),
        ("detail_interpolator", "closed"): ("face_laplacian",),
        ("detail_interpolator", "cg"): ("face_laplacian",),
    }
    cfg = tmp_path / "c.yaml"
    cfg.write_text("mesh: torus:8\nN: 1\nframes: 2\nkeyframes:\n  - design: {method: smoothest}\n"
                   "  - design: {method: smoothest}\n")  # fmt: skip
    resolved = resolve(load_config(cfg), pm)
    # in pipeline order, each once
    assert assemble(resolved.choices, pm).mesh_factors == ("laplacian", "face_laplacian")


def test_mesh_factor_builds_cover_the_vocabulary() -> None:
    mesh = TriMesh(*torus(nu=8, nv=4))
    assert [n for n, _ in mesh.factor_builds(MESH_FACTORS)] == list(MESH_FACTORS)
    with pytest.raises(InputError, match="Choose one of"):
        mesh.factor_builds(["cotan"])


def test_should_prefetch_only_when_it_pays(monkeypatch) -> None:
    big = TriMesh(*torus(nu=200, nv=100), poisson=ScipyDirect())
    assert big.n_vertices >= PREFETCH_MIN_VERTICES
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    import polarinterp.run.prefetch as pf

    monkeypatch.setattr(pf, "_cpus", lambda: 2)
    assert should_prefetch(big)
    monkeypatch.setattr(pf, "_cpus", lambda: 1)
    assert not should_prefetch(big)
    monkeypatch.setattr(pf, "_cpus", lambda: 2)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    assert not should_prefetch(big)  # the limit would change the design's BLAS threads
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    assert not should_prefetch(TriMesh(*torus(nu=20, nv=10), poisson=ScipyDirect()))

    class Holds:  # a backend without "concurrent"
        capabilities = frozenset({"spd", "direct"})

    assert not should_prefetch(TriMesh(*torus(nu=200, nv=100), poisson=Holds()))


def test_prefetch_counts_its_backend_calls() -> None:
    from polarinterp.usage import UsageRecorder

    mesh = TriMesh(*torus(nu=30, nv=15), poisson=ScipyDirect())
    job = Prefetch(mesh, ("laplacian", "face_laplacian"))
    usage = UsageRecorder("stage")
    job.join(into=usage)
    (used,) = usage.uses("setup")
    assert used["kind"] == "poisson" and used["name"] == "scipy-direct"
    assert used["calls"]["prepare"] == 2
    assert "laplacian" in mesh.factors and "face_laplacian" in mesh.factors


_RUN = """\
mesh: {name: torus, options: {nu: 30}}
N: 1
frames: 6
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 30, index: 1}, {vertex: 200, index: -1}]}
  - design: {method: smoothest}
backends: {poisson: scipy-direct, geodesic: heat-native}
"""


def test_a_run_with_background_factors_gives_the_same_output(tmp_path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN)
    results = {}
    for flag in (False, True):
        out = tmp_path / f"o{flag}"
        out.mkdir()
        results[flag] = (run_config(cfg, output=out, prefetch=flag), out)
    (off, off_dir), (on, on_dir) = results[False], results[True]
    a, b = np.load(off_dir / "field.npz"), np.load(on_dir / "field.npz")
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k
    import json

    rep_off = json.loads((off_dir / "report.json").read_text())
    rep_on = json.loads((on_dir / "report.json").read_text())
    bg = {f["name"]: f.get("background", False) for f in rep_on["memory"]["factors"]["factors"]}
    assert bg["laplacian"] and bg["face_laplacian"]
    assert not any(f.get("background") for f in rep_off["memory"]["factors"]["factors"])

    def prepares(rep: dict) -> int:
        uses = [*rep["plugins"]["other_uses"].values(),
                *(s.get("uses", []) for s in rep["plugins"]["stages"].values())]  # fmt: skip
        return sum(u["calls"].get("prepare", 0) for us in uses for u in us
                   if u["kind"] == "poisson")  # fmt: skip

    assert prepares(rep_on) == prepares(rep_off) > 0
    assert rep_on["timings"]["setup"]["prefetch"] >= 0.0
    assert rep_off["metrics"] == rep_on["metrics"]
    assert off.mesh.factors is not on.mesh.factors
