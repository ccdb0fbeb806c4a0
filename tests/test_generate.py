"""Built-in mesh generators: topology, orientation, validity, determinism."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from polarinterp.errors import InputError
from polarinterp.mesh.generate import (
    annulus,
    builtin_mesh,
    disk,
    genus_surface,
    icosphere,
    subdivide,
    torus,
)
from polarinterp.mesh.validate import validate_mesh

Mesh = tuple[np.ndarray, np.ndarray]


def topology(V: np.ndarray, F: np.ndarray) -> tuple[int, int, int]:
    """(chi, boundary loops, genus), loops counted from boundary edges by hand."""
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    und = np.sort(he, axis=1)
    edges, counts = np.unique(und, axis=0, return_counts=True)
    chi = V.shape[0] - edges.shape[0] + F.shape[0]
    bnd = edges[counts == 1]
    if bnd.size == 0:
        loops = 0
    else:
        n = V.shape[0]
        g = sp.coo_matrix((np.ones(len(bnd)), (bnd[:, 0], bnd[:, 1])), shape=(n, n))
        _, lab = connected_components(g, directed=False)
        loops = np.unique(lab[np.unique(bnd)]).size
        # every boundary vertex has exactly two boundary edges: loops are simple cycles
        assert (np.bincount(bnd.ravel(), minlength=n)[np.unique(bnd)] == 2).all()
    genus = (2 - chi - loops) // 2
    assert 2 * genus == 2 - chi - loops
    return chi, loops, genus


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6)


def normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


CASES: list[tuple[str, Callable[[], Mesh], int, int]] = [
    ("icosphere", lambda: icosphere(2), 0, 0),
    ("icosphere0", lambda: icosphere(0), 0, 0),
    ("torus", lambda: torus(), 1, 0),
    ("disk", lambda: disk(), 0, 1),
    ("annulus", lambda: annulus(), 0, 2),
    ("genus2", lambda: genus_surface(2), 2, 0),
    ("genus3", lambda: genus_surface(3), 3, 0),
    ("genus5", lambda: genus_surface(5, resolution=3), 5, 0),
]


@pytest.mark.parametrize(("name", "make", "genus", "loops"), CASES, ids=[c[0] for c in CASES])
def test_generator_topology_validity_orientation(
    name: str, make: Callable[[], Mesh], genus: int, loops: int
) -> None:
    V, F = make()
    assert V.dtype == np.float64 and F.dtype == np.int64
    assert V.shape[1] == 3 and F.shape[1] == 3
    validate_mesh(V, F, source=name)  # manifold, oriented, connected, no degenerate faces
    chi, n_loops, g = topology(V, F)
    assert (g, n_loops) == (genus, loops)
    assert chi == 2 - 2 * genus - loops
    if loops == 0:
        assert signed_volume(V, F) > 0  # outward normals
    else:
        assert np.all(V[:, 2] == 0)
        assert np.all(normals(V, F)[:, 2] > 0)  # CCW seen from +z
    assert F.shape[0] <= 5000
    V2, F2 = make()
    np.testing.assert_array_equal(V, V2)
    np.testing.assert_array_equal(F, F2)


def test_icosphere_on_sphere_and_counts() -> None:
    V, F = icosphere(3, radius=2.5)
    assert V.shape == (642, 3) and F.shape == (1280, 3)
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), 2.5, rtol=1e-14)
    # every face normal points away from the centre
    c = V[F].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals(V, F), c) > 0)


def test_torus_shape() -> None:
    V, F = torus(R=2.0, r=0.5, nu=30, nv=12)
    assert V.shape == (360, 3) and F.shape == (720, 3)
    rho = np.hypot(V[:, 0], V[:, 1])
    np.testing.assert_allclose(np.hypot(rho - 2.0, V[:, 2]), 0.5, rtol=1e-12)
    c = V[F].mean(axis=1)
    tube = c - 2.0 * np.concatenate(
        [c[:, :2] / np.hypot(c[:, 0], c[:, 1])[:, None], 0 * c[:, :1]], 1
    )
    assert np.all(np.einsum("ij,ij->i", normals(V, F), tube) > 0)


def test_disk_layout_and_quality() -> None:
    V, F = disk(rings=5, radius=2.0)
    assert V.shape[0] == 1 + 3 * 5 * 6
    assert F.shape[0] == 6 * 25
    np.testing.assert_array_equal(V[0], [0.0, 0.0, 0.0])
    r = np.linalg.norm(V, axis=1)
    np.testing.assert_allclose(r[-30:], 2.0)  # the last ring is the boundary, 6*5 vertices
    e = [np.linalg.norm(V[F[:, (i + 1) % 3]] - V[F[:, i]], axis=1) for i in range(3)]
    ratio = np.max(e, axis=0) / np.min(e, axis=0)
    assert ratio.max() < 1.7  # near-equilateral


def test_annulus_radii() -> None:
    V, F = annulus(r_in=0.3, r_out=1.2, rings=4, segments=20)
    r = np.linalg.norm(V, axis=1)
    np.testing.assert_allclose(r[:20], 0.3)
    np.testing.assert_allclose(r[-20:], 1.2)
    assert F.shape[0] == 2 * 4 * 20


def test_genus_surface_is_centred_and_smoothed() -> None:
    V, _ = genus_surface(2)
    np.testing.assert_allclose(V.max(axis=0) + V.min(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(V[:, 0].max(), 1.0)
    # not a raw voxel surface: coordinates are not all on a lattice
    assert np.unique(np.round(V[:, 2], 9)).size > 10


def test_subdivide_planar_preserves_shape_and_orientation() -> None:
    V, F = disk(3)
    V2, F2 = subdivide(V, F, levels=2)
    assert F2.shape[0] == 16 * F.shape[0]
    np.testing.assert_array_equal(V2[: V.shape[0]], V)  # old vertices keep their ids
    a1 = 0.5 * np.linalg.norm(normals(V, F), axis=1).sum()
    a2 = 0.5 * np.linalg.norm(normals(V2, F2), axis=1).sum()
    np.testing.assert_allclose(a2, a1, rtol=1e-13)
    assert np.all(normals(V2, F2)[:, 2] > 0)
    validate_mesh(V2, F2)
    assert topology(V2, F2) == topology(V, F)


def test_subdivide_sphere_projection() -> None:
    V, F = icosphere(1)
    V2, F2 = subdivide(V, F, 1, sphere_radius=1.0)
    np.testing.assert_allclose(np.linalg.norm(V2, axis=1), 1.0, rtol=1e-14)
    V3, F3 = icosphere(2)
    np.testing.assert_allclose(V2, V3)
    np.testing.assert_array_equal(F2, F3)
    Vt, Ft = subdivide(*torus(nu=12, nv=6), levels=1)
    assert topology(Vt, Ft)[2] == 1


@pytest.mark.parametrize(
    ("spec", "nf", "genus"),
    [
        ("icosphere", 320, 0),
        ("icosphere:3", 1280, 0),
        ("ICOSPHERE:1", 80, 0),
        ("torus", 2 * 48 * 24, 1),
        ("torus:20", 2 * 20 * 10, 1),
        ("disk", 600, 0),
        ("disk:4", 96, 0),
        ("annulus", 1024, 0),
        ("annulus:2", 256, 0),
        ("genus2", None, 2),
        ("genus3", None, 3),
        ("genus4:3", None, 4),
    ],
)
def test_builtin_mesh_specs(spec: str, nf: int | None, genus: int) -> None:
    V, F = builtin_mesh(spec)
    if nf is not None:
        assert F.shape[0] == nf
    validate_mesh(V, F, source=spec)
    assert topology(V, F)[2] == genus


@pytest.mark.parametrize("spec", ["bunny", "sphere", "icosphere:x", "genus1", "genus", "torus2"])
def test_builtin_mesh_unknown_lists_choices(spec: str) -> None:
    with pytest.raises(InputError, match=r"Choose one of: icosphere.*genus2"):
        builtin_mesh(spec)


@pytest.mark.parametrize(
    "call",
    [
        lambda: icosphere(-1),
        lambda: torus(R=0.3, r=0.4),
        lambda: disk(0),
        lambda: annulus(r_in=1.0, r_out=0.5),
        lambda: genus_surface(0),
        lambda: subdivide(*icosphere(0), levels=-1),
    ],
)
def test_bad_parameters_raise_input_error(call: Callable[[], object]) -> None:
    with pytest.raises(InputError):
        call()
