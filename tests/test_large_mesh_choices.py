"""Choices made for large meshes: METIS orderings shared across pinned systems, one BLAS
thread inside SuperLU, frame blocks of several frames at 1M faces."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from polarinterp.mesh import TriMesh
from polarinterp.run.frame_pass import BYTES_PER_FACE_FRAME, FRAME_BLOCK_MAX_BYTES, auto_block

pytest.importorskip("pymetis")

from polarinterp.backends.poisson_scipy import (
    ONE_BLAS_THREAD_MIN,
    ScipyMetis,
    metis_ordering,
    one_blas_thread,
)


def test_ordering_is_cached_and_restricted_to_the_unpinned_vertices() -> None:
    m = TriMesh.builtin("torus:24")
    L = m.laplacian
    p1 = metis_ordering(L)
    assert metis_ordering(L.copy()) is p1  # same graph: the cached ordering
    assert np.array_equal(np.sort(p1), np.arange(L.shape[0]))
    b = np.random.default_rng(1).standard_normal(L.shape[0])
    b -= b.mean()
    pins = [5, 17]
    backend = ScipyMetis()
    x = backend.prepare(L, pin=pins).solve(b)
    assert np.all(x[pins] == 0)
    keep = np.setdiff1d(np.arange(L.shape[0]), pins)
    r = (L @ x - b)[keep]
    assert np.linalg.norm(r) <= 1e-10 * np.linalg.norm(b)
    # the reduced ordering the backend used is the whole graph's without the pins
    keepmask = np.ones(L.shape[0], dtype=bool)
    keepmask[pins] = False
    from polarinterp.backends.poisson_scipy import _WHOLE

    _WHOLE.system = (L, pins)  # what prepare() sets, for this thread
    try:
        perm = backend._ordering(sp.csr_matrix(L[keep][:, keep]))
    finally:
        _WHOLE.system = None
    assert np.array_equal(keep[perm], p1[keepmask[p1]])


def test_one_blas_thread_for_large_systems_only() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def blas_threads() -> set[int]:
        return {i["num_threads"] for i in threadpoolctl.threadpool_info()
                if i["user_api"] == "blas"}  # fmt: skip

    before = blas_threads()
    with one_blas_thread(ONE_BLAS_THREAD_MIN):
        assert blas_threads() <= {1}
    with one_blas_thread(ONE_BLAS_THREAD_MIN - 1):
        assert blas_threads() == before
    assert blas_threads() == before


def test_frame_blocks_hold_several_frames_at_a_million_faces() -> None:
    assert auto_block(10_000) == (256 << 20) // (BYTES_PER_FACE_FRAME * 10_000)
    assert auto_block(1_000_000) == 4
    assert auto_block(4_000_000) == FRAME_BLOCK_MAX_BYTES // (BYTES_PER_FACE_FRAME * 4_000_000)
    assert auto_block(100_000_000) == 1


@pytest.mark.parametrize("backend", ["scipy-direct", "scipy-metis"])
def test_multi_column_solves_equal_column_by_column(backend) -> None:
    """Above ONE_BLAS_THREAD_MIN unknowns SuperLU solves many columns at once; the
    solutions are those of one column at a time."""
    from polarinterp.mesh.factor import poisson_backend

    m = TriMesh.builtin("torus:220")  # 24,200 vertices
    assert m.n_vertices >= ONE_BLAS_THREAD_MIN
    prep = poisson_backend(backend)().prepare(m.laplacian, pin=0)
    B = np.random.default_rng(2).standard_normal((m.n_vertices, 20))
    B -= B.mean(axis=0)
    X = prep.solve(B, checked=False)
    for j in (0, 7, 16, 19):  # both blocks of 16 columns
        np.testing.assert_allclose(X[:, j], prep.solve(B[:, j], checked=False),
                                   rtol=0, atol=1e-12 * np.abs(X[:, j]).max())  # fmt: skip


def test_wide_pinned_solves_are_chunked_with_the_same_result(monkeypatch) -> None:
    """A right-hand side wider than PinnedFactor.CHUNK_BYTES is solved in column chunks:
    the solutions and backward errors are those of one solve."""
    from polarinterp.mesh.factor import PinnedFactor

    m = TriMesh.builtin("torus:24")
    L = m.laplacian
    B = np.random.default_rng(4).standard_normal((m.n_vertices, 23))
    B -= B.mean(axis=0)
    whole = PinnedFactor(L, np.array([0]), check="always")
    X0 = whole.solve(B)
    om0 = whole.backward_error.copy()
    monkeypatch.setattr(PinnedFactor, "CHUNK_BYTES", 16 * m.n_vertices * 6)  # 6 columns
    chunked = PinnedFactor(L, np.array([0]), check="always")
    calls = []
    orig = chunked._prepared.solve

    def counted(b, **kw):
        calls.append(b.shape)
        return orig(b, **kw)

    monkeypatch.setattr(chunked._prepared, "solve", counted)
    X1 = chunked.solve(B)
    assert max(c[1] for c in calls) <= 6 and len(calls) >= 4
    np.testing.assert_allclose(X1, X0, rtol=0, atol=1e-13 * np.abs(X0).max())
    np.testing.assert_allclose(chunked.backward_error, om0, rtol=0, atol=1e-15)


def test_metis_singularity_is_caught_by_the_probe_alone() -> None:
    # scipy-metis skips SuperLU's pivot check (a CSC copy of the factor); an unpinned
    # Laplacian and a flat connection Laplacian are still refused, a shifted one is not
    from polarinterp.errors import SolverError
    from polarinterp.field.smoothest import connection_laplacian

    m = TriMesh.builtin("torus:24")
    with pytest.raises(SolverError, match="singular"):
        ScipyMetis().prepare(m.laplacian)
    L = m.laplacian
    flat = sp.csr_matrix(L, dtype=complex)  # a constant section: the flat connection
    with pytest.raises(SolverError, match="singular"):
        ScipyMetis().prepare(flat)
    A = connection_laplacian(m, 1)
    x = ScipyMetis().prepare(A + 1e-8 * sp.eye(A.shape[0])).solve(np.ones(A.shape[0], complex))
    assert np.all(np.isfinite(x))
