"""The ``heat-native`` geodesic backend: batching, accuracy against exact, options.

Measured mean relative errors against ``exact`` (3 random sources, seed 0):
icosphere:3 1.44 %, disk:16 1.43 % (Neumann only: 2.30 %), annulus:12 3.43 %
(Neumann only: 5.09 %); the bounds below leave a margin. ``heat`` (potpourri3d):
1.44 %, 2.31 %, 5.19 % on the same meshes and sources.
"""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.backends import get_backend
from polarinterp.backends.geodesic_heat_native import HeatNativeGeodesic, heat_operators

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.mesh.generate import builtin_mesh
from polarinterp.numerics.geodesics import SiteGeodesics

EXACT = get_backend("geodesic", "exact")


def mean_rel_error(d: np.ndarray, d0: np.ndarray) -> float:
    m = d0 > 1e-9
    return float(np.abs((d[m] - d0[m]) / d0[m]).mean())


def exact_error(spec: str, sources: list[int], options: dict | None = None) -> float:
    if not EXACT.available():
        pytest.skip(EXACT.unavailable_message())
    V, F = builtin_mesh(spec)
    ex = EXACT().prepare(V, F)
    prep = HeatNativeGeodesic(options).prepare(V, F)
    return float(np.mean([mean_rel_error(prep.distances(s), ex.distances(s)) for s in sources]))


@pytest.mark.parametrize("spec", ["disk:8", "torus:24"])
def test_batched_fields_equal_one_by_one(spec):
    V, F = builtin_mesh(spec)
    prep = HeatNativeGeodesic().prepare(V, F)
    boundary = int(prep.boundary[0]) if prep.boundary.size else 1
    sets = [3, [10, 40], boundary, len(V) - 1, [boundary, 7]]
    D = prep.distance_fields(sets)
    assert D.shape == (len(sets), len(V))
    for row, s in zip(D, sets, strict=True):
        np.testing.assert_allclose(row, prep.distances(s), rtol=0, atol=1e-10)
    # one wide batch, and several batches (tiny memory cap), give the same fields
    for opts in ({"columns": 64}, {"columns": 64, "batch_mb": 1e-3}, {"columns": 2}):
        other = HeatNativeGeodesic(opts).prepare(V, F).distance_fields(sets)
        np.testing.assert_allclose(other, D, rtol=0, atol=1e-10)
    # distance_matrix goes through the batch too
    M = prep.distance_matrix([3, 50], [0, 9, 60])
    ref = np.vstack([D[0, [0, 9, 60]], prep.distances(50)[[0, 9, 60]]])
    np.testing.assert_allclose(M, ref, rtol=0, atol=1e-10)


def test_error_vs_exact_icosphere():
    assert exact_error("icosphere:3", [0, 100, 500]) < 0.02


def test_error_vs_exact_disk_and_average_beats_neumann():
    avg = exact_error("disk:16", [5, 200, 600])
    neu = exact_error("disk:16", [5, 200, 600], {"boundary": "neumann"})
    assert avg < 0.02
    assert neu < 0.035
    assert avg < neu  # Crane et al. §3.3: the average is better near the boundary


def test_multi_source_with_a_boundary_source():
    # the Dirichlet part keeps the Neumann value at a boundary source (measured: 5.1 %
    # against exact, Neumann only 8.0 %, potpourri3d's heat 6.2 %)
    if not EXACT.available():
        pytest.skip(EXACT.unavailable_message())
    V, F = builtin_mesh("disk:16")
    prep = HeatNativeGeodesic().prepare(V, F)
    srcs = [int(prep.boundary[0]), 200]
    d0 = EXACT().prepare(V, F).distances(srcs)
    err = mean_rel_error(prep.distances(srcs), d0)
    neu = HeatNativeGeodesic({"boundary": "neumann"}).prepare(V, F).distances(srcs)
    assert err < 0.065
    assert err < mean_rel_error(neu, d0)


def test_error_vs_exact_annulus():
    # interior sources (4.5 %, 3.7 %; Neumann only 5.6 %, 5.4 %); a source on the
    # boundary is Neumann-only and ~8 % for every heat variant here, ``heat`` included
    avg = exact_error("annulus:12", [300, 500])
    assert avg < 0.05
    assert avg < exact_error("annulus:12", [300, 500], {"boundary": "neumann"})
    assert exact_error("annulus:12", [0, 831]) < 0.07


def test_symmetry_and_zero_at_source():
    V, F = builtin_mesh("icosphere:3")
    prep = HeatNativeGeodesic().prepare(V, F)
    s = [0, 41, 222, 400, 641]
    D = prep.distance_matrix(s, s)
    np.testing.assert_array_equal(np.diag(D), 0.0)
    off = ~np.eye(len(s), dtype=bool)
    asym = np.abs(D - D.T)[off] / (0.5 * (D + D.T))[off]
    assert asym.max() < 0.03
    d = prep.distances(41)
    assert d[41] == 0.0
    assert d.min() > -1e-3 * d.max()
    # the unit sphere: the largest distance is about π
    assert abs(d.max() - np.pi) < 0.05 * np.pi


def test_operators_are_the_cotan_laplacian():
    V, F = builtin_mesh("disk:6")
    G, area3, L, mass = heat_operators(V, F)
    np.testing.assert_allclose(L @ np.ones(len(V)), 0, atol=1e-12)
    np.testing.assert_allclose(G @ V[:, 0], np.tile([1.0, 0.0, 0.0], F.shape[0]), atol=1e-12)
    assert mass.sum() == pytest.approx(area3.sum() / 3)
    # a linear function is harmonic inside a flat disk: L x vanishes off the boundary
    prep = HeatNativeGeodesic().prepare(V, F)
    loops = TriMesh(V, F).boundary_loops
    np.testing.assert_array_equal(prep.boundary, np.unique(np.concatenate(loops)))
    inner = np.setdiff1d(np.arange(len(V)), prep.boundary)
    np.testing.assert_allclose((L @ V[:, 0])[inner], 0, atol=1e-12)


def test_poisson_backends_agree():
    V, F = builtin_mesh("annulus:6")
    ref = HeatNativeGeodesic({"poisson": "scipy-direct"}).prepare(V, F).distance_fields([0, 50])
    for name in ("cholespy", "scipy-metis"):
        if not get_backend("poisson", name).available():
            continue
        prep = HeatNativeGeodesic({"poisson": name}).prepare(V, F)
        assert prep.poisson == name
        np.testing.assert_allclose(prep.distance_fields([0, 50]), ref, atol=1e-8)


def test_disconnected_components_are_unreachable():
    V1, F1 = builtin_mesh("icosphere:1")
    V = np.vstack([V1, V1 + np.array([3.0, 0.0, 0.0])])
    F = np.vstack([F1, F1 + len(V1)])
    prep = HeatNativeGeodesic().prepare(V, F)
    d = prep.distances(0)
    assert np.all(np.isfinite(d[: len(V1)])) and np.all(np.isinf(d[len(V1) :]))
    both = prep.distances([0, len(V1)])
    np.testing.assert_allclose(both[: len(V1)], d[: len(V1)], atol=1e-12)
    np.testing.assert_allclose(both[len(V1) :], d[: len(V1)], atol=1e-9)
    with pytest.raises(InputError, match="reachable"):
        prep.path(0, len(V1) + 2)


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"t_coef": 0.0}, "t_coef"),
        ({"boundary": "dirichlet"}, "boundary"),
        ({"poisson": "no-such-solver"}, "poisson"),
        ({"batch_mb": -1}, "batch_mb"),
        ({"columns": 0}, "columns"),
        ({"tcoef": 1.0}, "tcoef"),
    ],
)
def test_options_validation_names_the_option(options, name):
    with pytest.raises(InputError, match=name):
        HeatNativeGeodesic(options)


class _CountingOracle:
    """A prepared heat-native oracle counting its calls (batched or not)."""

    def __init__(self, prep, batched: bool) -> None:
        self._prep = prep
        self.calls = {"distances": 0, "distance_fields": 0}
        if batched:
            self.distance_fields = self._fields

    def distances(self, sources):
        self.calls["distances"] += 1
        return self._prep.distances(sources)

    def _fields(self, sets):
        self.calls["distance_fields"] += 1
        return self._prep.distance_fields(sets)

    def path(self, s, t):
        self.calls["path"] = self.calls.get("path", 0) + 1
        return self._prep.path(s, t)


def test_site_geodesics_uses_the_batched_fields():
    mesh = TriMesh(*builtin_mesh("annulus:6"))
    prep = HeatNativeGeodesic().prepare(mesh.V, mesh.F)
    fast, slow = _CountingOracle(prep, True), _CountingOracle(prep, False)
    src = [("vertex", 3), ("vertex", 40), ("loop", 0), ("vertex", 40)]
    tgt = [("vertex", 7), ("loop", 1), ("loop", 0)]
    Df = SiteGeodesics(mesh, fast).distance_matrix(src, tgt)
    Ds = SiteGeodesics(mesh, slow).distance_matrix(src, tgt)
    assert fast.calls == {"distances": 0, "distance_fields": 1}
    assert slow.calls == {"distances": 3, "distance_fields": 0}
    np.testing.assert_allclose(Df, Ds, rtol=0, atol=1e-10)
    assert Df[2, 2] == 0.0


def test_site_geodesics_paths_from_cached_fields():
    mesh = TriMesh(*builtin_mesh("annulus:6"))
    prep = HeatNativeGeodesic().prepare(mesh.V, mesh.F)
    sg = SiteGeodesics(mesh, prep)
    src = [("vertex", 3), ("loop", 0)]
    tgt = [("vertex", 60), ("loop", 1)]
    sg.distance_matrix(src, tgt)
    for a in src:
        for b in tgt:
            p = sg.path(a, b)
            ref = SiteGeodesics(mesh, _CountingOracle(prep, False)).path(a, b)
            np.testing.assert_array_equal(p, ref)
            assert p[0] in sg._vertices(a) and p[-1] in sg._vertices(b)
    assert prep.path_from_field(prep.distances(5), 5, 5).tolist() == [5]
