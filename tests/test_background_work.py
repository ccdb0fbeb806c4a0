"""Work on a second thread: background factorisations (the factor cache across threads,
the stages' declared mesh factors, runs that build them ahead of the stages:
polarinterp.run.prefetch) and the streamed run's writer thread
(polarinterp.run.background_sink)."""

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
    sec = rep[0]["seconds"]
    assert rep == [{"name": "a", "bytes": 7, "seconds": sec, "builds": 1, "state": "resident",
                    "background_builds": 1, "background_seconds": sec}]  # fmt: skip
    assert sec >= 0.05  # the build waited for the release above


def test_prefetch_skips_resident_keys_and_keeps_order() -> None:
    cache = FactorCache()
    cache.get("a", lambda: _Sized(1))
    order: list[str] = []
    cache.prefetch([("a", lambda: order.append("a") or _Sized(1)),
                    ("b", lambda: order.append("b") or _Sized(2)),
                    ("c", lambda: order.append("c") or _Sized(3))]).join(5)  # fmt: skip
    assert order == ["b", "c"]
    assert [f["name"] for f in cache.report()["factors"]] == ["a", "b", "c"]
    assert "background_builds" not in cache.report()["factors"][0]


def test_a_factor_rebuilt_in_line_keeps_its_background_count_apart() -> None:
    cache = FactorCache()
    cache.prefetch([("a", lambda: _Sized(1))]).join(5)
    cache.release("a")
    cache.get("a", lambda: _Sized(1))
    (entry,) = cache.report()["factors"]
    assert entry["builds"] == 2 and entry["background_builds"] == 1
    assert entry["background_seconds"] <= entry["seconds"]


def test_release_during_a_background_build_drops_it_when_done() -> None:
    cache = FactorCache()
    started, release = threading.Event(), threading.Event()

    def slow() -> _Sized:
        started.set()
        release.wait(5)
        return _Sized(3)

    cache.get("x", lambda: _Sized(1))
    cache.release("x")
    thread = cache.prefetch([("x", slow)])
    assert started.wait(5)
    assert cache.report()["factors"][0]["state"] == "building"  # a rebuild in flight
    assert cache.release("x") == []  # nothing resident yet
    release.set()
    thread.join(5)
    assert "x" not in cache and cache.report()["factors"][0]["state"] == "released"
    again = cache.get("x", lambda: _Sized(2))
    assert again.n == 2  # built again when asked for
    assert "x" in cache and cache.get("x", lambda: _Sized(9)) is again  # and kept this time
    thread = cache.prefetch([("y", lambda: _Sized(4))])  # the drop was for that build only
    thread.join(5)
    assert "y" in cache


def test_a_background_build_evicts_nothing() -> None:
    cache = FactorCache(budget_bytes=100)
    used = cache.get("design", lambda: _Sized(80))
    cache.prefetch([("mesh", lambda: _Sized(50))]).join(5)
    assert "design" in cache and "mesh" not in cache
    assert cache.get("design", lambda: _Sized(0)) is used
    states = {f["name"]: f["state"] for f in cache.report()["factors"]}
    assert states == {"design": "resident", "mesh": "evicted"}
    cache.release("design")
    assert cache.get("mesh", lambda: _Sized(50)).n == 50  # in line, as before


def test_an_interrupted_build_leaves_no_build_in_flight() -> None:
    cache = FactorCache()

    def interrupted() -> _Sized:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cache.get("a", interrupted)
    assert cache.building() == []
    assert cache.get("a", lambda: _Sized(1)).n == 1  # does not wait for a dead build


def test_prefetch_stops_after_the_build_in_progress_when_cancelled() -> None:
    cache = FactorCache()
    cancel = threading.Event()
    built: list[str] = []

    def first() -> _Sized:
        cancel.set()
        built.append("a")
        return _Sized(1)

    cache.prefetch([("a", first), ("b", lambda: built.append("b") or _Sized(1))],
                   cancel=cancel).join(5)  # fmt: skip
    assert built == ["a"] and "a" in cache and "b" not in cache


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
def test_two_threads_prepare_with_one_backend(backend, monkeypatch) -> None:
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
    factor = backend._factor

    def meet_then_factor(self, A, *, check_singular):  # both prepares in flight at once
        barrier.wait(5)
        return factor(self, A, check_singular=check_singular)

    def prep(name: str, A: sp.csc_matrix, pin: int | None) -> None:
        out[name] = solver.prepare(A, pin=pin).solve(b)

    monkeypatch.setattr(backend, "_factor", meet_then_factor)

    ts = [threading.Thread(target=prep, args=("pinned", L, 3)),
          threading.Thread(target=prep, args=("shifted", A2, None))]  # fmt: skip
    for t in ts:
        t.start()
    for t in ts:
        t.join(30)
    monkeypatch.setattr(backend, "_factor", factor)
    # bit for bit as one after the other: each prepare used its own system's ordering
    # (another ordering still solves, but rounds differently)
    assert np.array_equal(out["pinned"], backend().prepare(L, pin=3).solve(b))
    assert np.array_equal(out["shifted"], backend().prepare(A2).solve(b))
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
    import polarinterp.run.prefetch as pf

    big = TriMesh(*torus(nu=200, nv=100), poisson=ScipyDirect())
    small = TriMesh(*torus(nu=20, nv=10), poisson=ScipyDirect())
    assert big.n_vertices >= PREFETCH_MIN_VERTICES > small.n_vertices
    monkeypatch.setattr(pf, "blas_single_threaded", lambda: True)
    monkeypatch.setattr(pf, "_cpus", lambda: 2)
    assert should_prefetch(big) and not should_prefetch(small)
    assert should_prefetch(small, forced=True)
    monkeypatch.setattr(pf, "_cpus", lambda: 1)
    assert not should_prefetch(big) and should_prefetch(big, forced=True)
    monkeypatch.setattr(pf, "_cpus", lambda: 2)
    monkeypatch.setattr(pf, "blas_single_threaded", lambda: False)
    # the limit would change the design's BLAS threads: never, not even forced
    assert not should_prefetch(big) and not should_prefetch(big, forced=True)
    monkeypatch.setattr(pf, "blas_single_threaded", lambda: True)

    class Holds:  # a backend without "concurrent"
        capabilities = frozenset({"spd", "direct"})

    assert not should_prefetch(TriMesh(*torus(nu=200, nv=100), poisson=Holds()), forced=True)


def test_blas_single_threaded_reads_the_libraries() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from polarinterp.run.prefetch import blas_single_threaded

    if not threadpoolctl.ThreadpoolController().select(user_api="blas").lib_controllers:
        pytest.skip("no BLAS library that threadpoolctl controls")
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        assert blas_single_threaded()
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        assert not blas_single_threaded()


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


@pytest.fixture
def one_blas_thread_now():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        yield


def test_a_run_with_background_factors_gives_the_same_output(tmp_path, one_blas_thread_now):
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
    bg = {f["name"]: f.get("background_builds", 0) for f in rep_on["memory"]["factors"]["factors"]}
    assert bg["laplacian"] == 1 and bg["face_laplacian"] == 1
    assert not any(f.get("background_builds") for f in rep_off["memory"]["factors"]["factors"])

    def prepares(rep: dict) -> int:
        uses = [*rep["plugins"]["other_uses"].values(),
                *(s.get("uses", []) for s in rep["plugins"]["stages"].values())]  # fmt: skip
        return sum(u["calls"].get("prepare", 0) for us in uses for u in us
                   if u["kind"] == "poisson")  # fmt: skip

    assert prepares(rep_on) == prepares(rep_off) > 0
    assert rep_on["timings"]["setup"]["prefetch"] >= 0.0
    assert rep_off["metrics"] == rep_on["metrics"]
    assert off.mesh.factors is not on.mesh.factors


# ---------------------------------------------------------------- background sink


class _Sink:
    label = "output.fake"

    def __init__(self, fail_at: int | None = None, delay: float = 0.0) -> None:
        self.got: list[tuple[int, str]] = []
        self.fail_at, self.delay = fail_at, delay
        self.closed = self.aborted = False

    def put(self, k, angles, magnitudes) -> None:
        time.sleep(self.delay)
        if k == self.fail_at:
            raise OSError(f"disk full at frame {k}")
        self.got.append((k, threading.current_thread().name))

    def close(self) -> None:
        self.closed = True

    def abort(self) -> None:
        self.aborted = True


def test_background_sink_writes_in_order_on_its_thread() -> None:
    from polarinterp.run.background_sink import BackgroundSink

    inner = _Sink(delay=0.002)
    sink = BackgroundSink(inner)
    assert sink.label == "output.fake"
    for k in range(0, 40, 4):
        sink.put(k, np.zeros((4, 3)), np.ones((4, 3)))
    sink.close()
    assert [k for k, _ in inner.got] == list(range(0, 40, 4))
    assert {name for _, name in inner.got} == {"polarinterp-writer:output.fake"}
    assert inner.closed and not inner.aborted


def test_background_sink_holds_few_blocks() -> None:
    from polarinterp.run.background_sink import QUEUE_BLOCKS, BackgroundSink

    inner = _Sink(delay=0.2)
    sink = BackgroundSink(inner)
    t0 = time.perf_counter()
    for k in range(QUEUE_BLOCKS + 2):  # one being written, QUEUE_BLOCKS waiting: then wait
        sink.put(k, np.zeros((1, 3)), np.ones((1, 3)))
    assert time.perf_counter() - t0 >= 0.15  # the last put waited for the slow writer
    sink.close()
    assert [k for k, _ in inner.got] == list(range(QUEUE_BLOCKS + 2))


def test_background_sink_raises_the_writers_error_in_the_caller() -> None:
    from polarinterp.run.background_sink import BackgroundSink

    inner = _Sink(fail_at=2)
    sink = BackgroundSink(inner)
    with pytest.raises(OSError, match="disk full at frame 2"):
        for k in range(50):
            sink.put(k, np.zeros((1, 3)), np.ones((1, 3)))
            time.sleep(0.002)
        sink.close()
    assert [k for k, _ in inner.got] == [0, 1]  # nothing written after the error
    sink.abort()
    assert inner.aborted and not inner.closed


def test_write_in_background_from_the_size_on() -> None:
    from polarinterp.run.background_sink import BACKGROUND_MIN_BYTES, write_in_background

    assert not write_in_background(51, 99856, 8)  # 100k faces × 50 frames: 122 MB
    assert write_in_background(201, 99856, 8) and write_in_background(51, 10**6, 4)
    assert write_in_background(-(-BACKGROUND_MIN_BYTES // 24), 1, 8)
    assert not write_in_background(BACKGROUND_MIN_BYTES // 24 - 1, 1, 8)


def test_streamed_field_npz_is_the_same_written_in_line(tmp_path, monkeypatch) -> None:
    import polarinterp.run.background_sink as bs

    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN.replace("frames: 6", "frames: 9") + "output: {rawfield: true}\n")
    out_bg, out_inline = tmp_path / "bg", tmp_path / "inline"
    out_bg.mkdir()
    out_inline.mkdir()
    wrapped: list[str] = []

    class Counted(bs.BackgroundSink):
        def __init__(self, sink) -> None:
            wrapped.append(sink.label)
            super().__init__(sink)

    monkeypatch.setattr(bs, "BackgroundSink", Counted)
    monkeypatch.setattr(bs, "BACKGROUND_MIN_BYTES", 0)
    run_config(cfg, output=out_bg, frame_block=2)
    assert wrapped == ["output.field.npz"]  # rawfields: text under the GIL, in line
    monkeypatch.setattr(bs, "BACKGROUND_MIN_BYTES", 1 << 62)
    run_config(cfg, output=out_inline, frame_block=2)
    assert len(wrapped) == 1  # in line: below the size
    assert (out_bg / "field.npz").read_bytes() == (out_inline / "field.npz").read_bytes()
    frames = sorted(p.name for p in (out_bg / "frames").iterdir())
    assert len(frames) == 10
    for name in frames:
        a, b = out_bg / "frames" / name, out_inline / "frames" / name
        assert a.read_bytes() == b.read_bytes()
    assert sorted(p.name for p in out_bg.iterdir()) == sorted(p.name for p in out_inline.iterdir())


def _background_builds(res) -> int:
    return sum(f.get("background_builds", 0) for f in res.mesh.factors.report()["factors"])


def test_no_background_factors_with_a_multithreaded_blas(tmp_path) -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    if not threadpoolctl.ThreadpoolController().select(user_api="blas").lib_controllers:
        pytest.skip("no BLAS library that threadpoolctl controls")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN)
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        res = run_config(cfg, prefetch=True)
    assert _background_builds(res) == 0 and res.setup_times["prefetch"] >= 0.0


def test_no_background_factors_for_the_linear_pipeline(tmp_path, one_blas_thread_now) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN + "pipeline: linear\n")
    res = run_config(cfg, prefetch=True)
    assert _background_builds(res) == 0
    assert "face_laplacian" not in res.mesh.factors  # no stage ran (Δ0: the design's)


def test_a_failing_run_stops_its_background_thread(tmp_path, one_blas_thread_now) -> None:
    from polarinterp.run.assembly import build_mesh

    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN.replace("{vertex: 200, index: -1}", "{vertex: 99999, index: -1}"))
    meshes: list[TriMesh] = []

    def factory(*args):
        mesh = build_mesh(*args)
        build = mesh._build_laplacian_factor

        def slow():  # still building when the keyframe's error is raised
            time.sleep(1.0)
            return build()

        mesh._build_laplacian_factor = slow
        meshes.append(mesh)
        return mesh

    with pytest.raises(InputError, match="99999"):
        run_config(cfg, prefetch=True, mesh_factory=factory)
    alive = [t.name for t in threading.enumerate() if t.name.startswith("polarinterp-factors")]
    assert alive == [] and meshes[0].factors.building() == []
    # the build in progress finished; the next one was not started
    assert "laplacian" in meshes[0].factors and "face_laplacian" not in meshes[0].factors


def test_scipy_metis_restores_an_outer_prepares_system() -> None:
    pytest.importorskip("pymetis")
    from polarinterp.backends.poisson_scipy import _WHOLE

    mesh = TriMesh(*torus(nu=12, nv=6))
    outer = object()
    _WHOLE.system = outer
    try:
        ScipyMetis().prepare(mesh.laplacian, pin=0)
        assert _WHOLE.system is outer
    finally:
        _WHOLE.system = None


def test_background_sink_abort_waits_for_the_block_in_hand() -> None:
    from polarinterp.run.background_sink import BackgroundSink

    events: list[str] = []

    class Slow(_Sink):
        def put(self, k, angles, magnitudes) -> None:
            events.append(f"put {k}")
            time.sleep(0.2)
            events.append(f"done {k}")

        def abort(self) -> None:
            events.append("abort")

    sink = BackgroundSink(Slow())
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    time.sleep(0.05)  # the worker has block 0 in hand
    sink.put(1, np.zeros((1, 3)), np.ones((1, 3)))  # queued
    sink.abort()
    assert events == ["put 0", "done 0", "abort"]  # block 1 dropped; no abort mid-write
    assert not sink._thread.is_alive()
    sink.abort()  # again: nothing more
    assert events == ["put 0", "done 0", "abort"]


def test_a_cancelled_writer_aborts_its_sink_itself() -> None:
    """The worker aborts the sink once done with its block, even when the caller stops
    waiting (an interrupt while abort() joins)."""
    from polarinterp.run.background_sink import BackgroundSink

    done = threading.Event()

    class Slow(_Sink):
        def put(self, k, angles, magnitudes) -> None:
            time.sleep(0.2)

        def abort(self) -> None:
            self.aborted = True
            done.set()

    inner = Slow()
    sink = BackgroundSink(inner)
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    time.sleep(0.05)
    import polarinterp.run.background_sink as bs

    sink._cancelled = True  # what abort() does before it waits, then the stop
    sink._queue.put(bs._STOP)
    assert done.wait(5) and inner.aborted  # no join by the caller needed


# the faked abort leaves its zip open on purpose: its finaliser complains when collected
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_writer_whose_abort_fails_still_leaves_no_output(tmp_path, monkeypatch) -> None:
    import polarinterp.run.background_sink as bs
    from polarinterp.cli import main
    from polarinterp.run.outputs import FrameNpzWriter

    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN + "output: {rawfield: true}\n")
    monkeypatch.setattr(bs, "BACKGROUND_MIN_BYTES", 0)
    put = FrameNpzWriter.put

    def fails(self, k, angles, magnitudes):
        put(self, k, angles[:1], magnitudes[:1])  # a part written, then the disk is full
        raise OSError(28, "No space left on device")

    def abort_fails(self):
        raise OSError(27, "File too large")

    monkeypatch.setattr(FrameNpzWriter, "put", fails)
    monkeypatch.setattr(FrameNpzWriter, "abort", abort_fails)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "-o", str(out), "-q"]) != 0
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]  # no temporary dir
    assert not [t for t in threading.enumerate() if t.name.startswith("polarinterp-writer")]
    import gc

    gc.collect()  # the open zip's finaliser runs here, under this test's filter


def _slowed_mesh_factory(factor: str, seconds: float, *, built: list[str] | None = None,
                         meshes: list[TriMesh] | None = None):  # fmt: skip
    """A ``mesh_factory`` whose meshes build the mesh factor ``factor`` ``seconds`` late
    (each build appended to ``built``, each mesh to ``meshes``)."""
    from polarinterp.run.assembly import build_mesh

    def factory(*args):
        mesh = build_mesh(*args)
        attr = f"_build_{factor}_factor"
        build = getattr(mesh, attr)

        def slow():
            time.sleep(seconds)
            if built is not None:
                built.append(factor)
            return build()

        setattr(mesh, attr, slow)
        if meshes is not None:
            meshes.append(mesh)
        return mesh

    return factory


def test_a_failing_stage_stops_the_background_thread(tmp_path, one_blas_thread_now,
                                                     monkeypatch) -> None:  # fmt: skip
    import polarinterp.plugins.matcher as matcher

    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN)
    built: list[str] = []
    factory = _slowed_mesh_factory("face_laplacian", 0.5, built=built)

    def fails(self, problem):
        raise SolverError("matcher failed on purpose")

    monkeypatch.setattr(matcher.LPMatcher, "match", fails)
    with pytest.raises(SolverError, match="on purpose"):
        run_config(cfg, prefetch=True, mesh_factory=factory)
    assert not [t for t in threading.enumerate() if t.name.startswith("polarinterp-factors")]
    assert built == ["face_laplacian"]  # the build in progress was waited for


def test_an_interrupt_is_not_kept_waiting_for_the_background_thread(
    tmp_path, one_blas_thread_now, monkeypatch
) -> None:
    import polarinterp.run.keyframes as keyframes

    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN)
    meshes: list[TriMesh] = []
    factory = _slowed_mesh_factory("laplacian", 1.5, meshes=meshes)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(keyframes, "load_keyframe", interrupted)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_config(cfg, prefetch=True, mesh_factory=factory)
    assert time.perf_counter() - t0 < 1.0  # not the 1.5 s factorisation
    threads = [t for t in threading.enumerate() if t.name.startswith("polarinterp-factors")]
    assert threads  # still finishing its factorisation, as a daemon
    for t in threads:
        t.join(10)
    assert "laplacian" in meshes[0].factors and "face_laplacian" not in meshes[0].factors


def test_prefetch_join_merges_its_usage_once() -> None:
    from polarinterp.usage import UsageRecorder

    mesh = TriMesh(*torus(nu=20, nv=10), poisson=ScipyDirect())
    job = Prefetch(mesh, ("laplacian",))
    usage = UsageRecorder("stage")
    job.join(into=usage)
    job.join(into=usage)
    assert usage.uses("setup")[0]["calls"]["prepare"] == 1


def test_a_waited_for_background_build_is_kept_over_budget() -> None:
    cache = FactorCache(budget_bytes=100)
    cache.get("design", lambda: _Sized(80))
    started, release = threading.Event(), threading.Event()

    def slow() -> _Sized:
        started.set()
        release.wait(5)
        return _Sized(50)

    builds: list[int] = []
    thread = cache.prefetch([("mesh", slow)])
    assert started.wait(5)
    got: list[object] = []
    waiter = threading.Thread(target=lambda: got.append(
        cache.get("mesh", lambda: builds.append(1) or _Sized(50))))  # fmt: skip
    waiter.start()
    time.sleep(0.05)
    release.set()
    waiter.join(5)
    thread.join(5)
    assert builds == [] and got[0].n == 50  # handed over, not built a second time
    assert "mesh" in cache and "design" not in cache  # it evicted as the get's own would
    # the wait is over: a later background build of it nobody waits for evicts nothing
    cache.get("design", lambda: _Sized(80))  # evicts mesh (in line)
    assert "mesh" not in cache
    cache.prefetch([("mesh", lambda: _Sized(50))]).join(5)
    assert "design" in cache and "mesh" not in cache


def test_abort_after_a_successful_close_keeps_the_archive(tmp_path) -> None:
    """A failure after the writer closed (e.g. in the run's last steps) aborts it again:
    the closed archive stays readable and nothing raises."""
    from polarinterp.run.background_sink import BackgroundSink
    from polarinterp.run.outputs import FrameNpzWriter

    mesh = TriMesh(*torus(12, 6))
    times = np.linspace(0.0, 1.0, 4)
    path = tmp_path / "field.npz"
    sink = BackgroundSink(FrameNpzWriter(path, mesh, 2, times))
    rng = np.random.default_rng(0)
    angles = rng.uniform(-np.pi, np.pi, (4, mesh.n_faces))
    sink.put(0, angles[:2], np.ones((2, mesh.n_faces)))
    sink.put(2, angles[2:], np.ones((2, mesh.n_faces)))
    sink.close()
    sink.abort()
    assert not sink._thread.is_alive()
    with np.load(path) as z:
        assert z["vectors"].shape == (4, mesh.n_faces, 3)
        np.testing.assert_array_equal(z["magnitudes"], 1.0)
    assert not list(tmp_path.glob(".*.tmp"))  # the magnitudes spool is gone


def test_prefetch_skips_a_key_a_get_is_building() -> None:
    cache = FactorCache()
    started, release = threading.Event(), threading.Event()
    builds: list[str] = []

    def slow() -> _Sized:
        builds.append("get")
        started.set()
        release.wait(5)
        return _Sized(1)

    getter = threading.Thread(target=lambda: cache.get("a", slow))
    getter.start()
    assert started.wait(5)
    thread = cache.prefetch([("a", lambda: builds.append("prefetch") or _Sized(1)),
                             ("b", lambda: builds.append("b") or _Sized(2))])  # fmt: skip
    thread.join(5)  # does not wait for "a": it skips it
    assert not thread.is_alive() and builds == ["get", "b"]
    release.set()
    getter.join(5)
    assert cache.report()["factors"][0]["builds"] == 1


def test_background_builds_run_under_the_callers_errstate() -> None:
    """numpy.errstate is a context variable: the thread runs in a copy of the caller's
    context, so a floating-point fault is the error it would be in line."""
    cache = FactorCache()

    def faulty() -> _Sized:
        np.float64(1.0) / np.float64(0.0)
        return _Sized(1)

    with np.errstate(divide="raise"):
        cache.prefetch([("a", faulty)]).join(5)
    (entry,) = cache.report()["factors"]
    assert entry["state"] == "failed" and entry["error"].startswith("FloatingPointError")


def test_the_writer_thread_writes_under_the_callers_errstate() -> None:
    from polarinterp.run.background_sink import BackgroundSink

    class Faulty(_Sink):
        def put(self, k, angles, magnitudes) -> None:
            np.float64(1.0) / np.float64(0.0)

    with np.errstate(divide="raise"):
        sink = BackgroundSink(Faulty())
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(FloatingPointError):
        sink.close()


def test_put_raises_the_writers_error_before_close() -> None:
    from polarinterp.run.background_sink import BackgroundSink

    inner = _Sink(fail_at=0)
    sink = BackgroundSink(inner)
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    deadline = time.monotonic() + 5
    while sink._error is None and time.monotonic() < deadline:
        time.sleep(0.005)
    with pytest.raises(OSError, match="disk full at frame 0"):
        sink.put(1, np.zeros((1, 3)), np.ones((1, 3)))
    sink.abort()
    assert inner.aborted


def test_an_error_seen_at_close_is_aborted_by_the_caller() -> None:
    """The worker has ended (close's stop) before anybody cancelled it: abort() aborts
    the sink itself."""
    from polarinterp.run.background_sink import BackgroundSink

    inner = _Sink(fail_at=1)
    sink = BackgroundSink(inner)
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    sink.put(1, np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(OSError, match="disk full at frame 1"):
        sink.close()
    assert not sink._thread.is_alive() and not inner.aborted and not inner.closed
    sink.abort()
    assert inner.aborted and not inner.closed


def test_a_cancelled_worker_writes_no_queued_block() -> None:
    import polarinterp.run.background_sink as bs

    inner = _Sink()
    sink = bs.BackgroundSink(inner)
    sink._cancelled = True  # a block that reaches the worker after the cancel
    sink._queue.put((0, np.zeros((1, 3)), np.ones((1, 3))))
    sink._queue.put(bs._STOP)
    sink._thread.join(5)
    assert inner.got == [] and inner.aborted


def test_an_abort_interrupted_before_its_stop_still_ends_the_worker() -> None:
    """An interrupt in abort() after the cancel but before the stop is queued: the idle
    worker sees the cancel by itself, aborts the sink and ends."""
    from polarinterp.run.background_sink import BackgroundSink

    inner = _Sink(delay=0.1)
    sink = BackgroundSink(inner)
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    sink.put(1, np.zeros((1, 3)), np.ones((1, 3)))  # queued
    real = sink._queue.get_nowait

    def interrupted() -> object:
        sink._queue.get_nowait = real
        raise KeyboardInterrupt

    sink._queue.get_nowait = interrupted
    with pytest.raises(KeyboardInterrupt):
        sink.abort()
    sink._thread.join(5)
    assert not sink._thread.is_alive() and inner.aborted
    assert [k for k, _ in inner.got] == [0]  # the queued block is not written


def test_abort_all_aborts_every_writer_and_notes_the_failures() -> None:
    from polarinterp.run.streamed import _abort_all

    class Failing(_Sink):
        label = "output.first"

        def abort(self) -> None:
            raise OSError("cannot remove the spool")

    first, second = Failing(), _Sink()
    exc = RuntimeError("the run's own error")
    _abort_all([first, second], exc)
    assert second.aborted
    assert exc.__notes__ == ["while aborting output.first: OSError: cannot remove the spool"]


def test_a_failure_setting_up_the_writers_aborts_those_made(tmp_path, monkeypatch) -> None:
    """A writer made after the writer thread started fails: the thread is stopped and
    the field.npz writer aborted (no thread left, no scratch file)."""
    import polarinterp.run.background_sink as bs

    monkeypatch.setattr(bs, "BACKGROUND_MIN_BYTES", 0)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(_RUN + "output: {rawfield: true}\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "frames").write_text("not a directory")  # the rawfield writer's mkdir fails
    before = {t for t in threading.enumerate() if t.name.startswith("polarinterp-writer")}
    with pytest.raises(OSError):
        run_config(cfg, output=out)
    time.sleep(0.3)  # an idle worker looks for its cancel every _POLL seconds
    left = {t for t in threading.enumerate() if t.name.startswith("polarinterp-writer")}
    assert left - before == set()
    assert not list(out.rglob(".*magnitudes.tmp"))


def test_background_sink_abort_raises_the_sinks_abort_error() -> None:
    from polarinterp.run.background_sink import BackgroundSink

    class Failing(_Sink):
        def abort(self) -> None:
            raise OSError("cannot remove the spool")

    sink = BackgroundSink(Failing())
    sink.put(0, np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(OSError, match="cannot remove the spool"):
        sink.abort()
    assert not sink._thread.is_alive()


def test_a_field_npz_writer_that_fails_to_start_closes_its_file(tmp_path) -> None:
    import os

    from polarinterp.run.outputs import FrameNpzWriter

    if not os.path.isdir("/proc/self/fd"):
        pytest.skip("needs /proc/self/fd to list open files")
    mesh = TriMesh(*torus(12, 6))
    (tmp_path / ".field.npz.magnitudes.tmp").mkdir()  # the spool cannot be opened
    with pytest.raises(OSError) as info:
        FrameNpzWriter(tmp_path / "field.npz", mesh, 1, np.linspace(0, 1, 3))
    assert info.traceback  # the writer is still referenced from it: not collected yet

    def open_archives() -> list[str]:
        fds = os.listdir("/proc/self/fd")
        targets = [os.path.realpath(f"/proc/self/fd/{fd}") for fd in fds]
        return [t for t in targets if t.endswith("field.npz")]

    assert open_archives() == []
