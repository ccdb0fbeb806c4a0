"""The frame pass's per-frame glue against the code it replaced.

The dual tree's integration level by level and its vectorised depths give the same bits
as the loops they replaced (kept verbatim below); the reconstructor's unit vectors from
cosines and sines are the complex exponential's to an ulp (bit for bit with glibc);
the power forms ``v^N`` are ``e^{iN arg v}`` to rounding, and a run through them gives
the same frames, rotations and singularities to rounding.
"""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.mesh import TriMesh
from polarinterp.mesh.treecotree import DualTree, _bfs_depth, build_dual_tree
from tests.meshes import GENERATED, generated


def _same_bits(a: np.ndarray, b: np.ndarray) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))


def _integrate_ref(tree: DualTree, omega, value_at_root):  # the loop over levels
    omega = np.asarray(omega, dtype=float)
    single = omega.ndim == 1
    om = omega[None, :] if single else omega
    x = np.empty((om.shape[0], tree.order.shape[0]))
    x[:, tree.root] = value_at_root
    for lev in tree.levels[1:]:
        x[:, lev] = x[:, tree.parent[lev]] + tree.sign[lev] * om[:, tree.parent_edge[lev]]
    return x[0] if single else x


def _depth_ref(order: np.ndarray, pred: np.ndarray) -> np.ndarray:  # node by node
    depth = np.zeros(pred.shape[0], dtype=np.int64)
    for f in order[1:]:
        depth[f] = depth[pred[f]] + 1
    return depth


@pytest.mark.parametrize("name", GENERATED)
@pytest.mark.parametrize("k", [0, 1, 5])
def test_level_integration_equals_the_loop_over_levels(name: str, k: int) -> None:
    mesh = generated(name)
    tree = mesh.dual_tree
    rng = np.random.default_rng(k)
    shape = (mesh.n_edges,) if k == 0 else (k, mesh.n_edges)
    omega = rng.standard_normal(shape) * 3.0
    root = rng.standard_normal(shape[:-1]) if k else 0.7
    _same_bits(tree.integrate(omega, root), _integrate_ref(tree, omega, root))
    # with a shift: the same bits as integrating the sum
    rho = mesh.transport
    _same_bits(tree.integrate(omega, root, shift=rho), _integrate_ref(tree, rho + omega, root))
    assert omega.shape == shape  # the input is not modified


def test_level_integration_on_a_single_face() -> None:
    mesh = TriMesh(np.eye(3), np.array([[0, 1, 2]]))
    tree = mesh.dual_tree
    got = tree.integrate(np.zeros((2, mesh.n_edges)), np.array([1.5, -2.0]))
    _same_bits(got, np.array([[1.5], [-2.0]]))


@pytest.mark.parametrize("name", GENERATED)
def test_vectorised_depths_equal_the_node_by_node_depths(name: str) -> None:
    mesh = generated(name)
    topo = mesh.topology
    rng = np.random.default_rng(3)
    for root in (0, int(rng.integers(mesh.n_faces))):
        tree = build_dual_tree(topo, root)
        depth = _depth_ref(tree.order, tree.parent)
        np.testing.assert_array_equal(_bfs_depth(tree.order, tree.parent), depth)
        for j, lev in enumerate(tree.levels):
            np.testing.assert_array_equal(lev, np.flatnonzero(depth == j))


def test_depths_of_an_order_that_is_not_breadth_first() -> None:
    # a path 0 - 1 - 2 - 3 listed depth first from a branching root: 0 -> {1, 3}, 1 -> 2
    order = np.array([0, 1, 2, 3])
    pred = np.array([-1, 0, 1, 0])
    np.testing.assert_array_equal(_bfs_depth(order, pred), [0, 1, 2, 1])
    np.testing.assert_array_equal(_bfs_depth(order, pred), _depth_ref(order, pred))


@pytest.mark.parametrize("name", ["torus", "annulus"])
def test_unit_vectors_equal_the_complex_exponential(name: str) -> None:
    from polarinterp.plugins.reconstructor import unit_vectors

    mesh = generated(name)
    rng = np.random.default_rng(5)
    phi = rng.uniform(-40.0, 40.0, (4, mesh.n_faces))
    ref = np.exp(1j * (phi - phi[:, 3:4]))
    got = unit_vectors(phi.copy(), 3)
    assert got.dtype == np.complex128 and got.shape == ref.shape
    np.testing.assert_allclose(got.view(float), ref.view(float), rtol=0, atol=2.3e-16)
    assert np.all(got[:, 3] == 1.0)


@pytest.mark.parametrize("N", [1, 2, 3, 4, 6, 7])
@pytest.mark.parametrize("weights", ["uniform", "area"])
def test_vector_power_forms_equal_the_exponential_forms(N: int, weights: str) -> None:
    from polarinterp.numerics.power_forms import (
        face_weights,
        unit_power_forms,
        vector_power_forms,
    )

    mesh = generated("genus2")
    wf = face_weights(mesh, weights)
    rng = np.random.default_rng(N)
    v = np.exp(1j * rng.uniform(-np.pi, np.pi, (3, mesh.n_faces)))
    before = v.copy()
    got = vector_power_forms(wf, N, v)
    ref = unit_power_forms(wf, N, np.angle(v))
    scale = 1.0 if wf is None else wf.max()
    assert np.abs(got - ref).max() <= 1e-15 * N * scale
    _same_bits(v, before)  # not modified
    assert got is not v


def test_vector_power_forms_rejects_a_bad_order() -> None:
    from polarinterp.errors import InputError
    from polarinterp.numerics.power_forms import vector_power_forms

    with pytest.raises(InputError):
        vector_power_forms(None, 0, np.ones((1, 3), dtype=complex))


def test_unit_check_of_the_frame_pass() -> None:
    from polarinterp.run.frame_pass import _unit

    v = np.exp(1j * np.linspace(-3, 3, 50))
    assert _unit(v)
    assert not _unit(1.01 * v)
    assert not _unit(np.concatenate([v, [0.5 + 0j]]))


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_runs_through_the_power_of_vectors_match_the_exponential_forms(
    scale: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run with ``v^N`` against one with ``e^{iN arg v}`` (``scale ≠ 1``: vectors that
    are not of modulus 1 take the angles' power forms, the same bits as the exponential
    form)."""
    import polarinterp.plugins.reconstructor as rec

    import polarinterp.run.frame_pass as fp
    from polarinterp.field.frame_indices import frame_indices
    from tests.pipeline_helpers import interp, smoothest_pair

    mesh, k0, k1 = smoothest_pair("torus", 4)
    unit = rec.unit_vectors
    monkeypatch.setattr(rec, "unit_vectors", lambda phi, a: scale * unit(phi, a))
    new = interp(mesh, k0, k1, 6)
    monkeypatch.setattr(fp, "_unit", lambda v: False)
    old = interp(mesh, k0, k1, 6)
    z_new = np.asarray(new.segments[0].stages["synchronizer"].z)
    z_old = np.asarray(old.segments[0].stages["synchronizer"].z)
    a_new, a_old = np.asarray(new.angles), np.asarray(old.angles)
    if scale == 1.0:
        assert np.abs(z_new - z_old).max() <= 1e-14
        assert np.abs(a_new - a_old).max() <= 1e-14
    else:
        _same_bits(z_new, z_old)
        _same_bits(a_new, a_old)
    i_new, i_old = frame_indices(mesh, 4, a_new), frame_indices(mesh, 4, a_old)
    np.testing.assert_array_equal(i_new.vertex, i_old.vertex)
    np.testing.assert_array_equal(i_new.generator, i_old.generator)


@pytest.mark.parametrize("nF", [500, 20000])
@pytest.mark.parametrize("k", [1, 2, 3, 5, 6, 9])
def test_chain_links_equal_the_all_frames_sums(k: int, nF: int) -> None:
    # chain_links sums a few links at a time through buffers (5 and 9 links leave one
    # over); 20000 faces: more than one einsum buffer of 8192 elements per row
    from polarinterp.numerics.power_forms import chain_links

    rng = np.random.default_rng(k)
    W = np.exp(1j * rng.uniform(-np.pi, np.pi, (k, nF))) * rng.uniform(0.5, 2.0, nF)
    prev = np.exp(1j * rng.uniform(-np.pi, np.pi, nF))
    V = np.concatenate([prev[None, :], W])
    # the sums written out (one link more, einsum's loop over two rows or more: a single
    # row's contiguous loop sums in another order)
    A, B = V[1:].conj(), V[:-1]
    ref = np.einsum("kf,kf->k", np.concatenate([A, A[:1]]), np.concatenate([B, B[:1]]))[:-1]
    _same_bits(chain_links(W, prev).view(float), ref.view(float))
    np.testing.assert_allclose(chain_links(W), ref[1:], rtol=1e-13)
    assert chain_links(W).shape == (k - 1,) and chain_links(W, prev).shape == (k,)
    # blocks of a sequence, concatenated: the whole sequence's links, the same bits
    whole = chain_links(V)
    parts = np.concatenate([chain_links(V[:2]), chain_links(V[2:], V[1])])
    _same_bits(whole.view(float), parts.view(float))
    ones = np.concatenate([chain_links(V[j : j + 1], V[j - 1]) for j in range(1, k + 1)])
    _same_bits(whole.view(float), ones.view(float))


def test_unit_check_reads_every_frame_of_a_block() -> None:
    """A block whose first frame is of modulus 1 but a later one is not (a plugin's
    reconstructor) is not taken as unit vectors: its power forms come from the angles."""
    from polarinterp.run.frame_pass import _unit

    v = np.exp(1j * np.linspace(-3, 3, 50))
    block = np.stack([v, v, v])
    assert _unit(block)
    block[2, 7] = 0.0
    assert not _unit(block)
