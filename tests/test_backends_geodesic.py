"""Geodesic backends agree with exact (MMP) distances within their documented error.

Every test runs on every *available* geodesic backend (the ``geodesic_backend``
fixture). Documented errors (mean relative distance error against exact):
heat ≤ 4%, heat-igl ≤ 4.5%, heat-native ≤ 4% (small meshes with boundary; ~2% on
bumpy.off), Dijkstra never shorter and ≤ 15% longer.
"""

from __future__ import annotations

import itertools

import igl
import numpy as np
import pytest
from polarinterp.backends import backends_of_kind

from polarinterp.backend_kinds.geodesic import GeodesicSolver, PreparedGeodesic
from polarinterp.errors import InputError, PluginError
from tests.conftest import backend_params, shared_file

GEO = backends_of_kind("geodesic")
#: name -> (mean relative error bound, may be shorter than exact)
DOCUMENTED = {
    "exact": (1e-9, False),
    "heat": (0.04, True),
    "heat-igl": (0.045, True),
    "heat-native": (0.04, True),
    "dijkstra": (0.15, False),
}


@pytest.fixture(params=backend_params(GEO))
def geodesic_backend(request) -> type[GeodesicSolver]:
    """Every available geodesic backend class."""
    return request.param


def bumpy_grid(n: int = 16, flat: bool = False, seed: int = 0):
    """A triangulated square (a disk), flat or with a smooth bump.

    Interior vertices are jittered; the boundary stays straight, so the flat one is convex.
    """
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    inner = np.zeros_like(x)
    inner[1:-1, 1:-1] = 1.0
    x = x + inner * rng.uniform(-0.2, 0.2, x.shape) / n
    y = y + inner * rng.uniform(-0.2, 0.2, y.shape) / n
    z = np.zeros_like(x) if flat else 0.5 * np.exp(-2 * (x**2 + y**2))
    V = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    # random diagonal per quad: no preferred direction for edge paths
    flip = rng.random(a.size) < 0.5
    t1 = np.where(flip[:, None], np.column_stack([a, b, d]), np.column_stack([a, b, c]))
    t2 = np.where(flip[:, None], np.column_stack([b, c, d]), np.column_stack([a, c, d]))
    return V, np.concatenate([t1, t2])


@pytest.fixture(scope="module")
def grid():
    V, F = bumpy_grid()
    exact = backends_of_kind("geodesic")
    ex = next(b for b in exact if b.name == "exact")
    if not ex.available():
        pytest.skip(ex.unavailable_message())
    return V, F, ex().prepare(V, F)


def check_path(prep: PreparedGeodesic, path: np.ndarray, s: int, t: int) -> None:
    assert path.dtype.kind == "i"
    assert path[0] == s and path[-1] == t
    assert len(set(path.tolist())) == len(path), "a vertex repeats"
    for a, b in itertools.pairwise(path):
        assert prep.graph[a, b] != 0, f"{a}-{b} is not a mesh edge"


def test_distances_match_exact_within_documented_error(geodesic_backend, grid):
    V, F, ex = grid
    prep = geodesic_backend().prepare(V, F)
    if "distances" not in geodesic_backend.capabilities:
        with pytest.raises(PluginError, match="distances"):
            prep.distances(0)
        return
    bound, may_be_shorter = DOCUMENTED[geodesic_backend.name]
    for s in (0, 137, len(V) - 1):
        d0 = ex.distances(s)
        d = prep.distances(s)
        assert d.shape == (len(V),)
        mask = d0 > 1e-9
        rel = (d[mask] - d0[mask]) / d0[mask]
        assert np.abs(rel).mean() <= bound
        if not may_be_shorter:
            assert rel.min() >= -1e-9
        assert abs(d[s]) < 1e-6 * d0.max() + (0 if not may_be_shorter else 1e-2)


def test_shared_mesh_distances(geodesic_backend):
    V, F = igl.read_triangle_mesh(str(shared_file("bumpy.off")))
    if "distances" not in geodesic_backend.capabilities:
        pytest.skip("no distance fields")
    ex = next(b for b in GEO if b.name == "exact")
    d0 = ex().prepare(V, F).distances(3)
    d = geodesic_backend().prepare(V, F).distances(3)
    bound, _ = DOCUMENTED[geodesic_backend.name]
    mask = d0 > 0
    assert np.abs((d[mask] - d0[mask]) / d0[mask]).mean() <= bound


def test_multi_source_is_min_of_single_sources(geodesic_backend, grid):
    if "distances" not in geodesic_backend.capabilities:
        pytest.skip("no distance fields")
    V, F, _ = grid
    prep = geodesic_backend().prepare(V, F)
    both = prep.distances([10, 200])
    single = np.minimum(prep.distances(10), prep.distances(200))
    bound, _ = DOCUMENTED[geodesic_backend.name]
    # exact and Dijkstra: the minimum exactly; heat: a smooth field close to it
    assert np.abs(both - single).mean() <= max(bound, 1e-12) * single.max()


def test_distance_matrix(geodesic_backend, grid):
    V, F, ex = grid
    prep = geodesic_backend().prepare(V, F)
    src, tgt = [0, 50, 100], [7, 99, 180, 255]
    D = prep.distance_matrix(src, tgt)
    D0 = ex.distance_matrix(src, tgt)
    assert D.shape == (3, 4)
    bound, _ = DOCUMENTED.get(geodesic_backend.name, (0.01, True))  # edge-flip: ~exact
    assert np.abs(D - D0).mean() / D0.mean() <= bound
    if "distances" in geodesic_backend.capabilities:
        np.testing.assert_allclose(D[1], prep.distances(50)[tgt])


def test_paths_are_edge_connected_and_reasonably_short(geodesic_backend, grid):
    V, F, ex = grid
    prep = geodesic_backend().prepare(V, F)
    for s, t in [(0, 255), (17, 200), (120, 121), (5, 5)]:
        p = prep.path(s, t)
        check_path(prep, p, s, t)
        if s != t:
            d0 = ex.distance_matrix([s], [t])[0, 0]
            L = float(np.linalg.norm(np.diff(V[p], axis=0), axis=1).sum())  # path length
            assert L >= d0 - 1e-9  # a vertex path is never shorter than the geodesic
            assert L <= 1.25 * d0


def test_path_from_a_cached_field_is_the_path(geodesic_backend, grid):
    """``path_from_field`` (the splatter reuses the matching's fields) equals ``path``."""
    V, F, _ = grid
    prep = geodesic_backend().prepare(V, F)
    for s, t in [(10, 200), (0, len(V) - 1), (57, 57)]:
        d = prep.distances(s) if "distances" in geodesic_backend.capabilities else None
        via = prep.path_from_field(d, s, t)
        np.testing.assert_array_equal(via, prep.path(s, t))
    if not prep.paths_from_fields:  # own path tracing: the field is not used
        np.testing.assert_array_equal(prep.path_from_field(None, 10, 200), prep.path(10, 200))


def test_paths_on_shared_mesh(geodesic_backend):
    V, F = igl.read_triangle_mesh(str(shared_file("moomoo.off")))
    prep = geodesic_backend().prepare(V, F)
    for t in (100, 500, 1000):
        check_path(prep, prep.path(0, t), 0, t)


def test_exact_equals_euclidean_on_a_flat_plane():
    ex = next(b for b in GEO if b.name == "exact")
    if not ex.available():
        pytest.skip(ex.unavailable_message())
    V, F = bumpy_grid(12, flat=True)
    prep = ex().prepare(V, F)
    for s in (0, 70):
        np.testing.assert_allclose(
            prep.distances(s), np.linalg.norm(V - V[s], axis=1), rtol=1e-9, atol=1e-12
        )


def test_edge_flip_polyline_is_a_straight_line_on_a_plane():
    ef = next(b for b in GEO if b.name == "edge-flip")
    if not ef.available():
        pytest.skip(ef.unavailable_message())
    V, F = bumpy_grid(12, flat=True)
    prep = ef().prepare(V, F)
    pts = prep.path_points(0, 143)
    np.testing.assert_allclose(pts[0], V[0])
    np.testing.assert_allclose(pts[-1], V[143])
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert length == pytest.approx(np.linalg.norm(V[143] - V[0]), rel=1e-9)


def test_bad_inputs(geodesic_backend, grid):
    V, F, _ = grid
    s = geodesic_backend()
    with pytest.raises(InputError):
        s.prepare(V[:, :2], F)
    with pytest.raises(InputError, match="face"):
        s.prepare(V, np.vstack([F, [0, 1, len(V)]]))
    with pytest.raises(InputError):
        s.prepare(V, F.astype(float))
    prep = s.prepare(V, F)
    with pytest.raises(InputError, match="range"):
        prep.path(0, len(V))
    with pytest.raises(InputError):
        prep.distance_matrix([], [1])


class _Faulty(PreparedGeodesic):
    """A third-party backend (this module is not polarinterp's) returning ``fault``."""

    fault = ""

    def _distances(self, sources):
        from scipy.sparse.csgraph import dijkstra

        d = dijkstra(self.graph, directed=False, indices=sources, min_only=True)
        if self.fault == "shape":
            return d[:3]
        if self.fault == "nan":
            d[5] = np.nan
        if self.fault == "complex":
            return d + 0j
        return d

    def _path(self, source, target):
        from polarinterp.backend_kinds.geodesic import dijkstra_path

        p = dijkstra_path(self.graph, source, target)
        return {"none": None, "jump": np.array([source, target]),
                "float": p.astype(float), "reversed": p[::-1],
                "repeat": np.r_[p[:2], p[:1], p[1:]]}.get(self.fault, p)  # fmt: skip


@pytest.mark.parametrize(
    "fault, call, needle",
    [
        ("shape", "distances", "its distances returned shape (3,), expected shape (162,)"),
        ("nan", "distances", "its distances returned nan at (5,)"),
        ("complex", "distances", "its distances returned dtype complex128, expected real numbers"),
        ("shape", "matrix", "its distance matrix returned shape (2, 3), expected shape (2, 2)"),
        ("none", "path", "its path 0 -> 40 is None, expected vertex indices"),
        ("jump", "path", "its path 0 -> 40 steps from 0 to 40, which share no edge"),
        ("float", "path", "its path 0 -> 40 has dtype float64"),
        ("reversed", "path", "its path 0 -> 40 runs from 40 to 0"),
        ("repeat", "path", "its path 0 -> 40 visits a vertex twice"),
    ],
)
def test_a_third_party_backends_results_are_checked(fault, call, needle) -> None:
    from polarinterp.mesh import TriMesh

    m = TriMesh.load("icosphere:2")
    g = _Faulty(m.V, m.F, "faulty")
    g.fault = fault
    if fault == "shape" and call == "matrix":  # the default matrix from faulty fields
        g.fault = ""
        g._distance_matrix = lambda s, t: np.zeros((2, 3))
    with pytest.raises(PluginError) as info:
        if call == "distances":
            g.distances([0])
        elif call == "matrix":
            g.distance_matrix([0, 1], [2, 3])
        else:
            g.path(0, 40)
    assert f"geodesic backend 'faulty': {needle}" in str(info.value)
    g.fault = ""
    assert np.isfinite(g.distances([0])).all() and g.path(0, 40)[0] == 0  # sound otherwise


def test_a_third_party_backends_batched_fields_are_checked() -> None:
    """``distance_fields`` (the batched form the matching's prefetch uses) of a plugin's
    prepared backend: a wrong shape is named, not zipped silently."""
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics.geodesics import SiteGeodesics

    m = TriMesh.load("icosphere:2")
    g = _Faulty(m.V, m.F, "faulty")
    g.distance_fields = lambda sets: np.zeros((1, m.n_vertices))  # one row for two sites
    sg = SiteGeodesics(m, g)
    with pytest.raises(PluginError, match=r"geodesic backend 'faulty': its distance fields "
                                          r"returned shape \(1, 162\), expected shape \(2, 162\)"):
        sg.prefetch([("vertex", 0), ("vertex", 7)])
