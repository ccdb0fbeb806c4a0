"""Continuity in time (docs/continuity.md): crossings, forced generator changes, sub-edge
motion, the temporal metrics, and the spike-ratio and stability properties.

Small meshes and frame counts; the full sweep is ``benchmarks/continuity.py``.
"""

from __future__ import annotations

import functools
import itertools
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import shared_file
from polarinterp.plugins.generator_solver import (
    DPGeneratorSolver,
    FixedGeneratorSolver,
    GreedyGeneratorSolver,
    switch_dp,
    switch_fixed,
    switch_greedy,
)
from polarinterp.plugins.splatter import GeodesicSplatter, stack_infeasible

from polarinterp.config.load import parse_config
from polarinterp.field.design import design_from_indices
from polarinterp.field.matching import field_indices
from polarinterp.mesh import TriMesh
from polarinterp.numerics.connection import exact_connection
from polarinterp.numerics.crossings import forced_changes, generator_crossings, step_chain
from polarinterp.numerics.handle_pairs import conjugate_loop
from polarinterp.numerics.legalize import interior_rotation, legalize_detail
from polarinterp.numerics.subedge import legalize_with_offsets, sub_edge_positions
from polarinterp.run import run_config
from polarinterp.run.metrics import spike_ratio, temporal_metrics
from polarinterp.stages import (
    DetailProblem,
    GeneratorProblem,
    GeneratorSequence,
    SplatProblem,
    to_arrays,
)
from polarinterp.testing import check_pure_result
from polarinterp.testing.keyframes import random_keyframe
from tests.pipeline_helpers import case

ROOT = Path(__file__).resolve().parents[1]
TWO_PI = 2.0 * np.pi
#: The reported torus case: N = 4, smoothest keyframes with these constraints.
ISSUE_TORUS = [
    {"design": {"method": "smoothest", "constraints": [{"face": 0, "angle": 0.0}]}},
    {
        "design": {
            "method": "smoothest",
            "constraints": [{"face": 7, "angle": 1.0}, {"face": 300, "angle": 0.3}],
        }
    },
]


SOLVERS = {"dp": DPGeneratorSolver, "greedy": GreedyGeneratorSolver, "fixed": FixedGeneratorSolver}


def run(data: dict, baseline: bool = False):
    return run_config(parse_config(data), baseline=baseline)


def solve_generators(
    mesh: TriMesh,
    method: str,
    theta_exact: np.ndarray,
    I0: np.ndarray,
    I1: np.ndarray,
    crossings: np.ndarray | None,
    **options: str,
) -> tuple[GeneratorSequence, list[dict[str, int]]]:
    """Eq. 7 by ``method`` with the crossings, and its forced changes (as the runner's)."""
    n = theta_exact.shape[0] - 1
    problem = GeneratorProblem(
        1, np.arange(n + 1) / n, theta_exact, np.asarray(I0), np.asarray(I1), crossings
    )
    r = SOLVERS[method](options).solve(mesh, problem)
    C = np.zeros_like(r.indices) if crossings is None else crossings
    return r, forced_changes(r.indices, C)


def splatter(**options) -> dict:
    return {"splatter": {"name": "geodesic", "options": options}}


def random_pair(spec: str, N: int, n: int, kind: str, seed: int, **extra) -> dict:
    mesh = TriMesh.load(spec)
    rng = np.random.default_rng(seed)
    kfs = [random_keyframe(mesh, N, kind, rng) for _ in range(2)]
    return {"mesh": spec, "N": N, "frames": n, "keyframes": kfs, "seed": seed, **extra}


@pytest.fixture(scope="module")
def torus() -> TriMesh:
    return TriMesh.builtin("torus")


def _chain_boundary(mesh: TriMesh, edges: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """Per-node boundary of a chain on the loop-contracted vertex graph."""
    t = mesh.topology
    node = np.arange(mesh.n_vertices)
    b = t.vertex_loop >= 0
    node[b] = mesh.n_vertices + t.vertex_loop[b]
    out = np.zeros(mesh.n_vertices + t.n_boundary_loops, dtype=np.int64)
    np.add.at(out, node[t.edges[edges, 1]], flow)
    np.add.at(out, node[t.edges[edges, 0]], -flow)
    return out


# ---------------------------------------------------------------- crossings
@pytest.mark.parametrize("spec", ["torus", "annulus"])
def test_step_chain_moves_exactly_the_change(spec: str) -> None:
    m = TriMesh.builtin(spec)
    rng = np.random.default_rng(3)
    inner = np.flatnonzero(m.interior_vertices)
    dv = np.zeros(m.n_vertices, dtype=np.int64)
    a, b, c = rng.choice(inner, 3, replace=False)
    dv[a], dv[b], dv[c] = -2, 1, 1
    db = np.zeros(m.n_boundary_loops, dtype=np.int64)
    if m.n_boundary_loops:
        dv[c], db[0] = 0, 1  # one unit goes into a loop
    edges, flow = step_chain(m, dv, db)
    want = np.concatenate([np.where(m.interior_vertices, dv, 0), db])
    np.testing.assert_array_equal(_chain_boundary(m, edges, flow), want)


def test_crossings_sign_keeps_the_field_continuous() -> None:
    """A singularity moved across a generator cycle: the integers I^0 + C give a field
    next to the one before, the unchanged integers one that has turned everywhere."""
    m = TriMesh.builtin("torus:36")
    G = m.generators.tocsc()
    E = m.topology.edges
    far = int(np.argmax(np.linalg.norm(m.V - m.V[0], axis=1)))
    inner = m.interior_vertices
    for e in np.flatnonzero(np.asarray(abs(G).sum(axis=0)).ravel() == 1):
        p, q = (int(v) for v in E[e])
        if inner[p] and inner[q] and min(np.linalg.norm(m.V[[p, q]] - m.V[far], axis=1)) > 1.0:
            break
    f0 = design_from_indices(m, 1, {p: 1, far: -1})
    vi = np.zeros((2, m.n_vertices), dtype=np.int64)
    vi[0, [p, far]], vi[1, [q, far]] = (1, -1), (1, -1)
    C = generator_crossings(m, vi, np.zeros((2, 0), dtype=np.int64))
    assert np.abs(C[1]).sum() == 1  # one crossing of one cycle
    I0 = f0.indices.generator

    def change(gen: np.ndarray) -> float:
        f1 = design_from_indices(m, 1, {q: 1, far: -1}, generators=gen)
        d = np.angle(np.exp(1j * (f1.field.angles - f0.field.angles)))
        d = np.angle(np.exp(1j * (d - np.angle(np.exp(1j * d).mean()))))
        return float(np.abs(d).mean())

    assert change(I0 + C[1]) < 0.25 * change(I0)


def test_forced_changes_are_the_unexplained_jumps() -> None:
    C = np.array([[0, 0], [1, 0], [1, 0], [1, 0]])
    I = np.array([[2, 0], [3, 0], [3, -1], [3, -1]])
    assert forced_changes(I, C, first_frame=10) == [{"frame": 12, "cycle": 1, "amount": -1}]


# ---------------------------------------------------------------- eq. 7 with crossings
@pytest.fixture(scope="module")
def chain_problem():
    """A real eq. 7 chain: a ±1 pair on the torus moves across a generator cycle."""
    res = run(
        {
            "mesh": "torus",
            "N": 1,
            "frames": 8,
            "keyframes": [
                {
                    "design": {
                        "method": "prescribed",
                        "singularities": [
                            {"vertex": 100, "index": 1},
                            {"vertex": 700, "index": -1},
                        ],
                    }
                },
                {
                    "design": {
                        "method": "prescribed",
                        "singularities": [
                            {"vertex": 460, "index": 1},
                            {"vertex": 1000, "index": -1},
                        ],
                    }
                },
            ],
        }
    )
    seg = res.segments[0]
    return res.mesh, exact_connection(res.mesh, seg.psi_v), seg.stages["crossings"]


@pytest.mark.parametrize("forced_at", ["middle", "objective"])
@pytest.mark.parametrize("method", ["dp", "greedy", "fixed"])
def test_every_solver_follows_crossings_and_changes_forced_cycles_once(
    chain_problem, method: str, forced_at: str
) -> None:
    m, th, C = chain_problem
    I0 = np.array([1, -2])
    F = np.array([2, -1])
    I1 = I0 + C[-1] + F
    if method == "fixed":  # fixed always uses the middle: it has no forced_at option
        opts = {}
        if forced_at == "objective":
            with pytest.raises(ValueError, match="forced_at"):
                FixedGeneratorSolver({"forced_at": forced_at})
    else:
        opts = {"forced_at": forced_at}
    r, forced = solve_generators(m, method, th, I0, I1, C, **opts)
    np.testing.assert_array_equal(r.indices[[0, -1]], [I0, I1])
    J = r.indices - C
    for c in range(2):
        jumps = np.flatnonzero(np.diff(J[:, c]))
        assert jumps.size == 1 and np.diff(J[:, c])[jumps[0]] == F[c]
    assert sorted((f["cycle"], f["amount"]) for f in forced) == [(0, 2), (1, -1)]
    if method == "fixed" or forced_at == "middle":
        assert {f["frame"] for f in forced} == {4}  # t = 1/2
    # without forced change the harmonic part only follows the crossings
    q, qforced = solve_generators(m, method, th, I0, I0 + C[-1], C)
    np.testing.assert_array_equal(q.indices, I0 + C)
    assert qforced == []


def test_dp_never_worse_than_greedy_and_fixed(chain_problem) -> None:
    m, th, C = chain_problem
    I0, F = np.array([0, 0]), np.array([1, 1])
    obj = {
        meth: solve_generators(
            m,
            meth,
            th,
            I0,
            I0 + C[-1] + F,
            C,
            **({} if meth == "fixed" else {"forced_at": "objective"}),
        )[0].objective
        for meth in ("dp", "greedy", "fixed")
    }
    assert obj["dp"] <= obj["greedy"] + 1e-9 and obj["dp"] <= obj["fixed"] + 1e-9


def test_switch_dp_is_exact_over_all_switch_frames() -> None:
    rng = np.random.default_rng(0)
    n, d = 5, 3
    B = rng.standard_normal((d, d))
    Q = B @ B.T + 0.2 * np.eye(d)
    m = 0.3 * rng.standard_normal((n, d))
    F = np.array([1, -2, 0])
    s = switch_dp(Q, m, F)

    def cost(s: np.ndarray) -> float:
        r = np.diff(s, axis=0) * F - m
        return 0.5 * float(np.einsum("kd,de,ke->", r, Q, r))

    best = np.inf
    for a, b in itertools.product(range(1, n + 1), repeat=2):
        t = np.zeros((n + 1, d))
        t[a:, 0], t[b:, 1] = 1, 1
        best = min(best, cost(t))
    assert cost(s) <= best + 1e-9
    for sw in (s, switch_greedy(Q, m, F), switch_fixed(np.arange(n + 1) / n, F)):
        assert np.all(np.diff(sw, axis=0) >= 0) and np.all(sw[0] == 0)
        np.testing.assert_array_equal(sw[-1], [1, 1, 0])


# ---------------------------------------------------------------- pairs, spreading
@pytest.mark.parametrize("spec", ["torus", "genus2"])
def test_conjugate_loops_cross_only_their_cycle_once(spec: str) -> None:
    m = TriMesh.builtin(spec)
    G = m.generators
    E = m.topology.edges
    for c, sign in itertools.product(range(G.shape[0]), (1, -1)):
        loop, length = conjugate_loop(m, c, sign)
        assert loop[0] == loop[-1] and length > 0
        x = np.zeros(m.n_edges)
        for a, b in itertools.pairwise(loop):
            e = int(np.flatnonzero((E[:, 0] == min(a, b)) & (E[:, 1] == max(a, b)))[0])
            x[e] += 1.0 if b > a else -1.0
        want = np.zeros(G.shape[0])
        want[c] = sign
        np.testing.assert_array_equal(G @ x, want)


def test_stack_infeasible_only_where_no_legal_connection_exists(torus) -> None:
    v = int(np.flatnonzero(torus.interior_vertices)[10])
    I = np.zeros(torus.n_vertices, dtype=np.int64)
    I[v] = 2
    assert not stack_infeasible(torus, 4, I).any()  # index 2/4: π around ~6 edges
    I[v] = 8
    assert stack_infeasible(torus, 1, I)[v]  # 16π cannot be 6 rotations below π


def test_stack_a_keyframe_holds_in_the_same_neighbourhood_is_kept() -> None:
    # +3/6 at a vertex of degree 6: every edge at ~0.98 π/N, over the margin's 0.95, but
    # the keyframes' designer places it legally and the legalisation allows their rotations
    m = TriMesh.builtin("icosphere:3")
    I = np.zeros(m.n_vertices, dtype=np.int64)
    I[40] = 3
    assert stack_infeasible(m, 6, I)[40]
    assert not stack_infeasible(m, 6, I, held=(I,)).any()
    J = I.copy()
    J[40] = 4  # more than the keyframe holds: still infeasible
    assert stack_infeasible(m, 6, J, held=(I,))[40]
    A = m.vertex_adjacency
    near = int(A.indices[A.indptr[40]])
    K = I.copy()
    K[near] = 1  # another unit beside it: the patch QPs may find no legal field, spread
    assert stack_infeasible(m, 6, K, held=(I,))[40]


def test_held_stacks_with_units_arriving_beside_them_match_in_every_frame() -> None:
    # keeping every held +3/6 stack made frame 1 illegal here (pairs created next to two
    # of them): those two are spread, the others kept
    stacks = [{"vertex": v, "index": 3} for v in (40, 41, 12, 21)]
    data = {
        "mesh": "icosphere:3", "N": 6, "frames": 8,
        "keyframes": [
            {"design": {"method": "prescribed", "singularities": stacks}},
            {"design": {"method": "prescribed", "singularities": [
                {"vertex": 40, "index": 1}, *stacks[1:], {"vertex": 100, "index": 1},
                {"vertex": 300, "index": 1}]}},
        ],
    }  # fmt: skip
    res = run(data)
    assert res.metrics["singularities_match"], res.metrics["mismatched_frames"]


def test_stacks_both_keyframes_hold_stay_stacks_in_every_frame() -> None:
    sings = [{"vertex": v, "index": 3} for v in (40, 41, 12, 21)]
    data = {
        "mesh": "icosphere:3", "N": 6, "frames": 6,
        "keyframes": [
            {"design": {"method": "prescribed", "singularities": sings}},
            {"design": {"method": "prescribed", "singularities": sings, "theta0": 0.5}},
        ],
    }  # fmt: skip
    res = run(data)
    want = {(s["vertex"], s["index"]) for s in sings}
    for k in range(res.n_frames):  # the field's own indices, not the prescription
        _, got = field_indices(res.mesh, res.field(k))
        assert {(s["vertex"], s["index"]) for s in got.singularities()} == want, k
    assert res.metrics["spike_ratio"] < 1.5  # was 12 units popping in at step 0


# ---------------------------------------------------------------- metrics
def test_temporal_metrics_of_known_sequences() -> None:
    n, nF = 10, 7
    ang = np.outer(np.arange(n + 1) * 0.01, np.ones(nF))
    t = temporal_metrics(2, ang)
    assert t["spike_ratio"] == pytest.approx(1.0) and t["total_variation"] == pytest.approx(0.1)
    assert t["total_variation_lower_bound"] == pytest.approx(0.1)
    ang[6:] += 0.5  # one step turns everything by 0.5 rad
    t = temporal_metrics(2, ang)
    assert t["spike_step"] == 5 and t["spike_ratio"] == pytest.approx(51.0)
    assert t["total_variation"] >= t["total_variation_lower_bound"] - 1e-12
    e = temporal_metrics(2, ang, excluded_steps=[5])
    assert e["spike_ratio"] == pytest.approx(1.0) and e["spike_ratio_all"] == t["spike_ratio"]
    assert e["excluded_steps"] == [5]
    # the bound is summed over keyframe intervals (here: there and back)
    back = np.vstack([ang, ang[::-1][1:]])
    assert temporal_metrics(2, back)["total_variation_lower_bound"] == pytest.approx(0.0)
    assert temporal_metrics(2, back, key_frames=[0, n, 2 * n])[
        "total_variation_lower_bound"
    ] == pytest.approx(1.2)
    assert spike_ratio([]) == (1.0, None) and spike_ratio([0.0, 0.0, 1.0])[0] == np.inf
    assert spike_ratio([1e-16, 4e-15, 2e-16]) == (1.0, 1)  # rounding over rounding: constant


@pytest.mark.parametrize("mesh", ["icosphere:3", "torus", "annulus"])
def test_identical_keyframes_are_a_constant_sequence_without_a_warning(mesh) -> None:
    """The same smoothest field twice: steps of 1e-16 to 1e-15 rad had given spike ratios
    of ~2000 (and inf on the annulus) and the warning 'not continuous in time'."""
    from polarinterp.run import build_report, run_config

    design = {"design": {"method": "smoothest"}}
    cfg = parse_config({"mesh": mesh, "N": 4, "frames": 8, "keyframes": [design] * 2},
                       source="t")  # fmt: skip
    rep = build_report(run_config(cfg, baseline=False))
    m = rep["metrics"]
    assert m["total_variation"] < 1e-11 and m["spike_ratio"] == 1.0
    assert not any("continuous" in w for w in rep["warnings"])


# ---------------------------------------------------------------- the reported cases
def test_reported_torus_case_is_continuous_but_for_its_forced_change() -> None:
    data = {"mesh": "torus", "N": 4, "frames": 40, "keyframes": ISSUE_TORUS}
    m = run(data).metrics  # before: one step 27× the median
    assert m["singularities_match"]
    assert [(f["cycle"], f["amount"]) for f in m["forced_generator_changes"]] == [(0, -1)]
    assert m["spike_ratio"] <= 3.0
    assert m["spike_step"] != m["excluded_steps"][0] and m["spike_ratio_all"] > 10
    p = run(dict(data, stages=splatter(generator_changes="pair"))).metrics
    assert p["forced_generator_changes"] == [] and p["spike_ratio_all"] <= 3.0
    assert p["singularities_match"]


def test_reported_hole3_case_is_continuous_but_for_its_forced_changes() -> None:
    import yaml

    data = yaml.safe_load((ROOT / "configs" / "hole3.yaml").read_text())
    data.update(mesh=str(shared_file("hole3.off")), frames=40)
    m = run(data).metrics  # before: one step 22× the median
    assert m["singularities_match"] and m["spike_ratio"] <= 3.0
    forced = m["forced_generator_changes"]
    assert len({f["cycle"] for f in forced}) == len(forced) > 0  # once per cycle
    p = run(dict(data, stages=splatter(generator_changes="pair"))).metrics
    assert p["forced_generator_changes"] == [] and p["spike_ratio_all"] <= 3.0


#: Genus 2, N = 1: two −1 singularities that hop over a few edges each (a
#: ``random_keyframe`` draw, written out so the case does not depend on the drawing).
HOPPING_GENUS2 = [
    {
        "design": {
            "method": "prescribed",
            "singularities": [{"vertex": 443, "index": -1}, {"vertex": 181, "index": -1}],
        }
    },
    {
        "design": {
            "method": "prescribed",
            "singularities": [{"vertex": 496, "index": -1}, {"vertex": 577, "index": -1}],
        }
    },
]


def test_sub_edge_motion_removes_the_snapping_stutter() -> None:
    """Genus 2, a vector field whose singularities hop over a few edges in 40 frames."""
    data = {"mesh": "genus2", "N": 1, "frames": 40, "keyframes": HOPPING_GENUS2}
    old = run(dict(data, stages=splatter(sub_edge=False, spread=True))).metrics
    new = run(data).metrics
    assert old["forced_generator_changes"] == new["forced_generator_changes"] == []
    assert old["spike_ratio"] > 5.0 and new["spike_ratio"] <= 2.0
    assert new["singularities_match"]


def _next_to_loop(mesh: TriMesh, loop: int) -> int:
    """The first interior vertex joined to a vertex of boundary loop ``loop``."""
    A, vl = mesh.vertex_adjacency, mesh.topology.vertex_loop
    return next(int(v) for v in np.flatnonzero(mesh.interior_vertices)
                if (vl[A.indices[A.indptr[v] : A.indptr[v + 1]]] == loop).any())  # fmt: skip


def test_units_entering_and_leaving_loops_move_continuously() -> None:
    """+1 next to one loop is absorbed into it; −1 leaves the other next to it: each unit
    crosses one edge to a loop, which carried no sub-edge flow (a jump of 1.5× the median
    step at each exchange, 3.6× on the real annulus)."""
    m = TriMesh.builtin("annulus:8")
    a, b = _next_to_loop(m, 0), _next_to_loop(m, 1)
    keys = [{"design": {"method": "prescribed", "singularities": [{"vertex": a, "index": 1}]}},
            {"design": {"method": "prescribed", "singularities": [{"vertex": b, "index": -1}]}}]
    data = {"mesh": "annulus:8", "N": 4, "frames": 20, "keyframes": keys}
    snapped = run(dict(data, stages=splatter(sub_edge=False)))
    res = run(data)
    assert snapped.metrics["spike_ratio"] > 1.4
    assert res.metrics["spike_ratio"] < 1.1 and res.metrics["singularities_match"]
    st = res.segments[0].statuses["boundary_optimizer"]
    assert st["residual"] < 1e-10  # the potentials keep the snapped, integral budgets


def test_flow_runs_on_edges_to_a_loop_not_along_one() -> None:
    m = TriMesh.builtin("annulus:8")
    v = _next_to_loop(m, 0)
    A, vl = m.vertex_adjacency, m.topology.vertex_loop
    ring = A.indices[A.indptr[v] : A.indptr[v + 1]]
    b = int(ring[vl[ring] == 0][0])
    path, arc = np.array([b, v]), np.array([0.0, 1.0])
    vert, edge, flow = sub_edge_positions(m, path, arc, np.array([0.3, 0.7]))
    assert vert.tolist() == [b, v] and (edge >= 0).all()
    np.testing.assert_allclose(np.abs(flow), [0.3, 0.3])
    ring_b = A.indices[A.indptr[b] : A.indptr[b + 1]]
    along = int(ring_b[vl[ring_b] == 0][0])  # the next vertex of the same loop
    _, e2, f2 = sub_edge_positions(m, np.array([b, along]), arc, np.array([0.3]))
    assert e2[0] == -1 and f2[0] == 0.0  # in the loop's budget at both ends


# ---------------------------------------------------------------- sub-edge offsets: plumbing
def test_splatter_result_with_sub_edge_flow_is_plain_data() -> None:
    """The schedule's sparse sub-edge flow serialises (``to_arrays``) and is pure."""
    c = case("torus")
    prob = SplatProblem(
        1,
        np.arange(c.n + 1) / c.n,
        c.problem.sources,
        c.problem.targets,
        np.asarray(c.matching.plan),
        c.p0.indices.generator,
        c.p1.indices.generator,
    )
    stage = GeodesicSplatter()
    sched = check_pure_result(lambda pr: stage.splat(c.mesh, pr), prob)
    assert sched.sub_edge is not None and sched.sub_edge.nnz > 0
    flow = to_arrays(sched)
    W = sp.csr_matrix(
        (flow["sub_edge.data"], flow["sub_edge.indices"], flow["sub_edge.indptr"]),
        shape=tuple(flow["sub_edge.shape"]),
    )
    assert (W != sched.sub_edge).nnz == 0
    assert np.abs(W.toarray()).max() <= 0.5 + 1e-12  # one unit, at most half an edge away
    off = GeodesicSplatter({"sub_edge": False}).splat(c.mesh, prob)
    assert off.sub_edge is None
    np.testing.assert_array_equal(off.vertex_indices, sched.vertex_indices)


def _offset_case() -> tuple[TriMesh, np.ndarray, np.ndarray]:
    """Zero connection on a torus; frame 1 gets a small detail offset, frame 2 one that is
    a 10 rad step across two loops: no patch of one vertex ring can make it legal."""
    m = TriMesh.builtin("torus:24")
    n = 4
    centre = m.V[m.F].mean(axis=1)
    off = np.zeros((n + 1, m.n_faces))
    off[1] = 0.02 * centre[:, 2]
    off[2, centre[:, 0] > 0] = 10.0
    off -= off.mean(axis=1, keepdims=True)
    return m, np.zeros((n + 1, m.n_edges)), off


def test_a_frame_illegal_with_its_offset_is_legalised_without_it() -> None:
    m, g, off = _offset_case()
    assert legalize_detail(m, 4, g, off, rings=(1,)).failed == [2]  # no fallback: not legal
    lr, dropped = legalize_with_offsets(m, 4, g, off, off, rings=(1,))
    assert dropped == [2] and lr.failed == []
    np.testing.assert_allclose(lr.psi_f[2], 0.0, atol=1e-12)  # the snapped field
    np.testing.assert_array_equal(lr.psi_f[1], off[1])  # the other frames keep theirs
    lr, dropped = legalize_with_offsets(m, 4, g, off, None, rings=(1,))
    assert dropped == [] and lr.failed == [2]  # nothing to drop: reported as failed


@pytest.mark.parametrize("upfront", [True, False])
def test_a_frame_illegal_with_and_without_its_offset_is_handed_back_as_dropped(upfront) -> None:
    """Frame 2 is illegal whatever its offset (the 10 rad step is in its detail itself).
    Its offset makes it a little worse (dropped up front, before the first attempt) or a
    little better (dropped on the retry): either way the frame comes back without its
    offset — removed once — as the snapped field's attempt, reported as dropped and
    failed, with the rotations of the field handed back."""
    m, g, psi = _offset_case()
    centre = m.V[m.F].mean(axis=1)
    off = np.zeros_like(psi)
    off[2] = 0.01 * centre[:, 1] if upfront else -0.001 * psi[2]
    off[2] -= off[2].mean()
    lr, dropped = legalize_with_offsets(m, 4, g, psi + off, off, rings=(1,))
    assert lr.failed == [2] and dropped == [2]
    snapped = legalize_detail(m, 4, g, psi, rings=(1,))  # frame 2 without its offset
    assert snapped.failed == [2]
    np.testing.assert_allclose(lr.psi_f[2], snapped.psi_f[2], atol=1e-9)
    np.testing.assert_array_equal(lr.psi_f[1], psi[1])
    assert lr.theta_in is not None
    np.testing.assert_allclose(lr.theta_in, interior_rotation(m, g, lr.psi_f), atol=1e-12)


def test_detail_interpolator_reports_the_dropped_offset(monkeypatch) -> None:
    """Through the stage (patches of one ring, so that a small mesh shows the fallback):
    the returned detail, its objective and the report, in run frame numbers."""
    import polarinterp.plugins.detail_interpolator as di

    from polarinterp.numerics import subedge
    from polarinterp.run.report import stage_statuses

    m, g, off = _offset_case()
    monkeypatch.setattr(
        di, "legalize_with_offsets", functools.partial(subedge.legalize_with_offsets, rings=(1,))
    )
    n = g.shape[0] - 1
    prob = DetailProblem(np.arange(n + 1) / n, off[0], off[n], g, 4, off)
    det = di.ClosedDetailInterpolator().interpolate(m, prob)
    legal = det.legalization
    assert legal["sub_edge_dropped"] == [2] and legal["failed_frames"] == []
    assert legal["objective_before"] == pytest.approx(0.0)  # eq. 8's optimum: no detail
    np.testing.assert_allclose(det.psi_f[1], off[1], atol=1e-12)
    np.testing.assert_allclose(det.psi_f[2], 0.0, atol=1e-12)
    theta = (m.d1.T @ det.psi_f.T).T[:, m.interior_edges]
    assert det.objective == pytest.approx(0.5 * float((np.diff(theta, axis=0) ** 2).sum()))
    stub = SimpleNamespace(
        solver="s",
        status="optimal",
        objective=0.0,
        max_fractionality=0.0,
        plan=np.eye(1),
        paths=(),
        iterations=0,
        residual=0.0,
        relaxed_objective=0.0,
        indices=np.zeros((n + 1, 2), dtype=np.int64),
        relaxation_gap=0.0,
    )
    st = stage_statuses(stub, stub, stub, stub, det, stub, stub, 10)
    assert st["detail_interpolator"]["legalization"]["sub_edge_dropped"] == [12]


# ---------------------------------------------------------------- random pairs
#: (mesh, N, n, kind, seed).
RANDOM = [
    (spec, N, 10, kind, 1)
    for spec, N, kind in itertools.product(
        ["torus", "genus2", "genus3"], [1, 2, 4], ["smoothest", "prescribed"]
    )
] + [(spec, 2, 40, "smoothest", 1) for spec in ["torus", "genus2", "genus3"]]


@pytest.mark.parametrize(("spec", "N", "n", "kind", "seed"), RANDOM)
def test_random_pairs_have_no_spike(spec: str, N: int, n: int, kind: str, seed: int) -> None:
    m = run(random_pair(spec, N, n, kind, seed)).metrics
    assert m["singularities_match"], m["mismatched_frames"]
    assert m["spike_ratio"] <= 3.0, m["per_step_mean"]
    assert m["total_variation"] >= m["total_variation_lower_bound"] - 1e-9


@pytest.mark.parametrize("name", ["hole3.off", "torus.obj", "rockerarm.obj"])
def test_random_pairs_on_shared_meshes_have_no_spike(name: str) -> None:
    m = run(random_pair(str(shared_file(name)), 2, 10, "prescribed", 0)).metrics
    assert m["singularities_match"] and m["spike_ratio"] <= 3.0


# ---------------------------------------------------------------- stability (Fig. 10)
def test_total_variation_converges_and_frames_agree_across_n() -> None:
    base = random_pair("genus2", 2, 10, "smoothest", 1)
    tv, frames = [], []
    for n in (10, 20, 40, 80):
        res = run(dict(base, frames=n))
        tv.append(res.metrics["total_variation"])
        frames.append({t: res.angles[round(t * n)] for t in (0.2, 0.4, 0.6, 0.8)})
    assert all(abs(b / a - 1.0) < 0.10 for a, b in itertools.pairwise(tv)), tv
    for a, b in itertools.pairwise(frames):
        d = [np.mean(np.abs(np.angle(np.exp(2j * (a[t] - b[t]))))) / 2 for t in a]
        assert np.mean(d) < 0.05, d


# ---------------------------------------------------------------- report and CLI
def test_report_and_cli_warn_once_about_a_spike(tmp_path: Path, capsys) -> None:
    from polarinterp.cli import main

    cfg = tmp_path / "pop.yaml"
    cfg.write_text(json.dumps({"mesh": "torus", "N": 4, "frames": 12, "keyframes": ISSUE_TORUS}))
    assert main(["run", str(cfg), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert not any("warning" in line for line in err)
    notes = [line for line in err if line.startswith("polarinterp: note:")]
    assert len(notes) == 1 and "forced generator change" in notes[0]
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["forced_generator_changes"] == rep["metrics"]["forced_generator_changes"] != []
    for key in ("spike_ratio", "total_variation", "total_variation_lower_bound"):
        assert set(rep["comparison"][key]) == {"polar", "linear"}
    assert rep["baseline"][0]["spike_ratio"] >= 1.0
    assert (
        rep["statuses"][0]["generator_solver"]["forced_changes"] == rep["forced_generator_changes"]
    )
    lin = tmp_path / "lin.yaml"
    lin.write_text((ROOT / "configs" / "linear.yaml").read_text())
    assert main(["run", str(lin), "-o", str(tmp_path / "lin")]) == 0
    warn = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warn) == 1 and warn[0].startswith("polarinterp: warning:")
    assert "spike ratio > 3" in warn[0]


def test_field_of_a_frame_has_the_prescribed_generator_indices(torus) -> None:
    """Principal matching sees I^0 + C^k (the crossing-consistent integers) in every frame."""
    res = run({"mesh": "torus", "N": 4, "frames": 20, "keyframes": ISSUE_TORUS})
    seg = res.segments[0]
    for k in range(res.n_frames):
        _, got = field_indices(res.mesh, res.field(k))
        np.testing.assert_array_equal(got.generator, res.generator_indices[k])
    J = res.generator_indices - seg.stages["crossings"]
    assert np.count_nonzero(np.diff(J, axis=0)) == len(res.metrics["forced_generator_changes"])


# ------------------------------------------------- index between loops: lanes, chords
def _between_loops(mesh, N, b0, b1, n, **options):
    from polarinterp.run import evaluate, interpolate

    f0 = design_from_indices(mesh, N, {}, boundary=b0).field
    f1 = design_from_indices(mesh, N, {}, boundary=b1).field
    res = interpolate(mesh, f0, f1, n, stages={"splatter": {"name": "geodesic",
                                                            "options": options}})  # fmt: skip
    return res, evaluate(res)


def test_a_stack_leaving_a_loop_travels_in_lanes() -> None:
    """A −4/4 (index −1) from an annulus's inner loop to its outer one: no vertex holds
    it, so it was spread anew every frame and hopped (spike ratio 26 at n = 20, 30 at 40,
    55 at 80); in lanes each unit moves on its own path, between vertices too."""
    from polarinterp.mesh.generate import annulus

    mesh = TriMesh(*annulus())
    runs = {n: _between_loops(mesh, 4, [4, -4], [0, 0], n) for n in (20, 40)}
    for _, m in runs.values():
        assert m["singularities_match"] and m["index_theorem"]
    r20, r40 = runs[20][1], runs[40][1]
    assert r40["spike_ratio"] < 1.1 * r20["spike_ratio"]  # bounded as n grows
    assert abs(r40["total_variation"] - r20["total_variation"]) < 0.03 * r20["total_variation"]
    # the 4 units go from 4 distinct vertices of one loop to 4 of the other
    res = runs[40][0]
    paths = [p for p in res.segments[0].stages["splatter"].paths if len(p)]
    assert len(paths) == 4
    loops = mesh.topology.vertex_loop
    assert len({int(p[0]) for p in paths}) == 4 and len({int(p[-1]) for p in paths}) == 4
    assert {int(loops[p[0]]) for p in paths} | {int(loops[p[-1]]) for p in paths} == {0, 1}
    from polarinterp.run import build_report

    splat = build_report(res)["statuses"][0]["splatter"]
    assert (splat["paths"], splat["lane_paths"], splat["pair_paths"]) == (5, 3, 0)  # +1 empty:
    # the loop keeping the rest of its index (a loop → same loop entry)
    # the spike left is the paper's loop timing (the units wait in the budgets for a
    # quarter of the time each way): travelling all the time, the pace is even
    _, even = _between_loops(mesh, 4, [4, -4], [0, 0], 40, loop_times=None)
    assert even["spike_ratio"] < 1.5
    # one path per plan entry (the paper), the stack spread every frame: the hops
    _, old = _between_loops(mesh, 4, [4, -4], [0, 0], 40, lanes=False)
    assert old["spike_ratio"] > 3 * r40["spike_ratio"]


def test_lanes_find_room_where_spreading_found_none() -> None:
    """A two-ring annulus: every interior vertex touches a loop, so a spread −4/4 found no
    free vertex and stayed a stack principal matching cannot see (frames mismatched)."""
    from polarinterp.mesh.generate import annulus

    mesh = TriMesh(*annulus(rings=2, segments=32))
    assert not _between_loops(mesh, 4, [4, -4], [0, 0], 20, lanes=False)[1][
        "singularities_match"]  # fmt: skip
    assert _between_loops(mesh, 4, [4, -4], [0, 0], 20)[1]["singularities_match"]


def _two_holes_one_edge_apart():
    from polarinterp.testing.problems import flat_grid_mesh

    V, F = flat_grid_mesh(11)
    c = V[F].mean(axis=1) * 10
    cell = np.floor(c[:, 0]).astype(int), np.floor(c[:, 1]).astype(int)
    keep = ~(((cell[0] == 3) | (cell[0] == 5)) & (cell[1] == 5))
    F = F[keep]
    used = np.unique(F)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(used.size)
    return TriMesh(V[used], remap[F])


def test_index_crossing_a_chord_between_two_loops_moves_continuously() -> None:
    """Two holes one cell apart: edges joining them (chords) carry the unit's sub-edge
    flow too, so eq. 6 moves the index between the two budgets continuously (it moved in
    one frame: spike ratio 6 at n = 10, 24 at 40)."""
    mesh = _two_holes_one_edge_apart()
    loops = mesh.topology.vertex_loop
    E = mesh.topology.edges
    chord = (loops[E[:, 0]] >= 0) & (loops[E[:, 1]] >= 0) & (loops[E[:, 0]] != loops[E[:, 1]])
    assert chord.any() and mesh.n_boundary_loops == 3
    for n in (10, 40):
        _, m = _between_loops(mesh, 1, {1: 1, 2: 0}, {1: 0, 2: 1}, n)
        assert m["singularities_match"] and m["spike_ratio"] < 2.0, (n, m["spike_ratio"])
        assert abs(m["total_variation"] - 0.57) < 0.03


def test_eq9_leaves_the_forced_step_out_so_the_total_variation_converges() -> None:
    """A genus-1 surface with two holes, N = 2, keyframes whose generator indices differ
    by more than the crossings explain: the chain synchroniser spread the rotation the
    forced jump leaves over every other step, more of it the more frames (total
    variation 1.56, 1.69, 1.88, 2.29 at n = 10, 40, 160, 640). Cut at the forced step,
    it converges (1.57, 1.69, 1.72, 1.73)."""
    from polarinterp.mesh.generate import torus
    from polarinterp.run import evaluate, interpolate

    V, F = torus(nu=32, nv=16)
    drop = np.zeros(len(F), dtype=bool)
    for i, j in ((0, 0), (16, 8)):  # one quad (two triangles) each
        drop[[i * 16 + j, 32 * 16 + i * 16 + j]] = True
    F = F[~drop]
    used = np.unique(F)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(used.size)
    mesh = TriMesh(V[used], remap[F])
    assert mesh.genus == 1 and mesh.n_boundary_loops == 2
    f0 = design_from_indices(mesh, 2, {436: 1, 305: 1, 223: 1, 110: 1}).field
    f1 = design_from_indices(mesh, 2, {399: 1, 491: -1, 126: 1, 104: 1}).field
    tv = {}
    for n in (40, 160, 640):
        m = evaluate(interpolate(mesh, f0, f1, n))
        assert m["singularities_match"] and m["forced_generator_changes"]
        tv[n] = m["total_variation"]
    # the differences shrink (they grew: +0.19, +0.41) and the last is under 1 %
    assert abs(tv[640] - tv[160]) < 0.5 * abs(tv[160] - tv[40]), tv
    assert abs(tv[640] - tv[160]) < 0.01 * tv[160], tv


def test_forced_changes_at_two_steps_cut_one_link_so_every_synchroniser_agrees(tmp_path) -> None:
    """With changes: free the forced changes land in two steps (5 and 9); cutting both
    links left frames 6..9 without a fixed end: eigen flipped them by π (total variation
    12.8, spike ratio 31), each SDP backend gave them another rotation, and a streamed run
    differed from the in-memory one by up to 2.8 rad. One cut (the weakest link) anchors
    every piece."""
    from polarinterp.run import evaluate, run_config
    from polarinterp.testing.keyframes import random_keyframe

    mesh = TriMesh.load("genus2")
    rng = np.random.default_rng(7)
    kf = [random_keyframe(mesh, 1, "smoothest", rng) for _ in range(2)]
    tv, frames = {}, {}
    for name, sync, backends in (("chain", "chain", {}), ("eigen", "eigen", {}),
                                 ("ipm", "sdp", {"sdp": "ipm"})):  # fmt: skip
        data = {"mesh": "genus2", "N": 1, "frames": 20, "keyframes": kf, "backends": backends,
                "stages": {"generator_solver": {"name": "dp", "options": {"changes": "free"}},
                           "synchronizer": sync}}  # fmt: skip
        res = run_config(parse_config(data, source="t"), baseline=False, keep_frames=True)
        m = evaluate(res)
        assert len({f["frame"] for f in m["forced_generator_changes"]}) == 2
        tv[name], frames[name] = m["total_variation"], res.angles
    assert max(tv.values()) - min(tv.values()) < 1e-6, tv
    for name in ("eigen", "ipm"):
        d = np.angle(np.exp(1j * (frames[name] - frames["chain"])))
        assert np.abs(d).max() < 1e-6, name
    streamed = run_config(parse_config(data, source="t"), baseline=False, output=tmp_path,
                          frame_block=3)  # fmt: skip
    d = np.angle(np.exp(1j * (streamed.angles - frames["ipm"])))
    assert np.abs(d).max() < 1e-6
