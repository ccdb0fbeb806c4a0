"""validate_mesh: every check triggered on purpose, with its message checked."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.mesh.generate import disk, icosphere
from polarinterp.mesh.validate import ZERO_AREA_RTOL, ValidMesh, validate_mesh


def _ico() -> tuple[np.ndarray, np.ndarray]:
    return icosphere(0)


def _raises(V: np.ndarray, F: np.ndarray, *patterns: str, **kw: object) -> str:
    with pytest.raises(InputError) as info:
        validate_mesh(V, F, **kw)  # type: ignore[arg-type]
    msg = str(info.value)
    for p in patterns:
        assert re.search(p, msg), f"{p!r} not in {msg!r}"
    return msg


def test_valid_mesh_passes_unchanged() -> None:
    V, F = _ico()
    vm = validate_mesh(V, F)
    assert isinstance(vm, ValidMesh)
    assert vm.vertex_map is None
    assert vm.V.dtype == np.float64 and vm.F.dtype == np.int64
    np.testing.assert_array_equal(vm.F, F)
    np.testing.assert_array_equal(vm.V, V)


def test_int32_faces_and_int_vertices_are_accepted() -> None:
    V, F = disk(2)
    vm = validate_mesh(np.round(V * 1000).astype(np.int64), F.astype(np.int32))
    assert vm.F.dtype == np.int64 and vm.V.dtype == np.float64


@pytest.mark.parametrize(
    ("V", "F", "pattern"),
    [
        (np.zeros((3, 2)), np.array([[0, 1, 2]]), r"vertex array must have shape \(nV, 3\)"),
        (np.eye(3), np.array([[0, 1, 2, 0]]), r"triangles only.*\(1, 4\)"),
        (np.eye(3), np.array([[0.0, 1.0, 2.0]]), r"face indices must be integers.*float64"),
        (np.eye(3).astype(complex), np.array([[0, 1, 2]]), r"must be real numbers.*complex"),
        (np.eye(3), np.zeros((0, 3), dtype=np.int64), r"mesh has no faces"),
    ],
)
def test_shapes_and_dtypes(V: np.ndarray, F: np.ndarray, pattern: str) -> None:
    _raises(V, F, pattern)


def test_non_finite_vertex_named() -> None:
    V, F = _ico()
    V = V.copy()
    V[5, 1] = np.nan
    V[9, 0] = np.inf
    _raises(V, F, r"^bunny\.obj: vertex 5 has a non-finite", r"2 such vertices", source="bunny.obj")


def test_index_out_of_range_named() -> None:
    V, F = _ico()
    F = F.copy()
    F[7, 1] = 99
    _raises(V, F, r"face 7 has vertex index 99 out of range \[0, 11\]")
    F[7, 1] = -1
    _raises(V, F, r"face 7 has vertex index -1")


def test_repeated_vertex_named() -> None:
    V, F = _ico()
    F = F.copy()
    F[3] = [F[3, 0], F[3, 0], F[3, 2]]
    _raises(V, F, r"face 3 repeats a vertex")


def test_zero_area_face_named() -> None:
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]], dtype=float)
    F = np.array([[0, 1, 3], [1, 2, 3], [0, 2, 1]])
    _raises(V, F, r"face 2 \[0, 2, 1\] has zero area")


def test_zero_area_is_relative_to_edge_length() -> None:
    # the same thin-but-valid triangle passes at any scale; a collinear one fails at any scale
    thin = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-6, 0]])
    for scale in (1e-6, 1.0, 1e6):
        validate_mesh(thin * scale, np.array([[0, 1, 2]]))
        flat = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0.1 * ZERO_AREA_RTOL, 0]]) * scale
        _raises(flat, np.array([[0, 1, 2]]), r"face 0 .* zero area")


def test_non_manifold_edge_named() -> None:
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], dtype=float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    _raises(V, F, r"edge \(0, 1\) is shared by 3 faces \[0, 1, 2\]")


def test_inconsistent_orientation_named() -> None:
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)
    F = np.array([[0, 1, 2], [0, 1, 3]])
    _raises(V, F, r"faces 0 and 1 both traverse edge 0->1 in the same direction")


def test_flipped_face_in_closed_mesh() -> None:
    V, F = _ico()
    F = F.copy()
    F[10] = F[10, ::-1]
    msg = _raises(V, F, r"inconsistent orientation")
    faces = [int(x) for x in re.search(r"faces (\d+) and (\d+)", msg).groups()]  # type: ignore[union-attr]
    assert 10 in faces


def test_open_bowtie_vertex_named() -> None:
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], dtype=float)
    F = np.array([[0, 1, 2], [0, 3, 4]])
    _raises(V, F, r"vertex 0 is non-manifold: its faces form 2 separate fans")


def test_closed_fans_bowtie_double_cone() -> None:
    # two tetrahedra glued at vertex 0: two closed fans around it
    V = np.array(
        [[0, 0, 0], [1, 0, 1], [-1, 1, 1], [-1, -1, 1], [1, 0, -1], [-1, 1, -1], [-1, -1, -1]],
        dtype=float,
    )
    top = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    bot = np.array([[0, 5, 4], [0, 6, 5], [0, 4, 6], [4, 5, 6]])
    # the counting test "edges == faces" cannot see this one; the fan test must
    _raises(V, np.concatenate([top, bot]), r"vertex 0 is non-manifold: .* 2 separate fans")


def test_components_counted_and_vertex_of_second_named() -> None:
    V = np.array(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [5, 1, 0], [6, 1, 0]],
        dtype=float,
    )
    # the strip {3,4,5,6} is listed first; components are ordered by smallest vertex
    F = np.array([[3, 4, 5], [4, 6, 5], [0, 1, 2]])
    _raises(V, F, r"mesh has 2 connected components .*vertex 3 is in the second")
    V3 = np.concatenate([V, [[9, 0, 0], [10, 0, 0], [9, 1, 0]]])
    F3 = np.concatenate([[[7, 8, 9]], F])
    _raises(V3, F3, r"mesh has 3 connected components .*vertex 3 is in the second")


def test_unreferenced_refused_by_default() -> None:
    V, F = _ico()
    V = np.concatenate([V, [[9.0, 9.0, 9.0]]])
    _raises(
        V, F, r"^m\.off: vertex 12 is not used by any face", r"drop_unreferenced", source="m.off"
    )
    with pytest.raises(InputError) as err:  # it names only what exists: no such CLI flag
        validate_mesh(V, F, source="m.off")
    assert "--drop-unreferenced" not in str(err.value)
    assert "remove them from the file" in str(err.value)


def test_unreferenced_dropped_on_request_with_warning_and_map() -> None:
    V, F = _ico()
    V2 = np.concatenate([[[7.0, 7.0, 7.0]], V[:4], [[8.0, 8.0, 8.0]], V[4:]])
    F2 = np.where(F < 4, F + 1, F + 2)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        vm = validate_mesh(V2, F2, drop_unreferenced=True)
    assert any("dropped 2 unreferenced vertices" in str(w.message) for w in rec)
    np.testing.assert_array_equal(vm.V, V)
    np.testing.assert_array_equal(vm.F, F)
    assert vm.vertex_map is not None
    assert vm.vertex_map[0] == -1 and vm.vertex_map[5] == -1
    np.testing.assert_array_equal(vm.vertex_map[[1, 2, 3, 4, 6]], [0, 1, 2, 3, 4])


def test_checks_run_in_documented_order() -> None:
    V, F = _ico()
    V = V.copy()
    F = F.copy()
    V[2, 2] = np.nan  # check 2
    F[0, 0] = 50  # check 3
    F[1] = [4, 4, 5]  # check 4
    _raises(V, F, r"non-finite")
    V[2, 2] = 0.0
    _raises(V, F, r"out of range")
    F[0, 0] = 0
    _raises(V, F, r"face 1 repeats")


def test_counts_reported_for_many_offenders() -> None:
    V, F = _ico()
    F = F.copy()
    F[2] = [0, 0, 1]
    F[6] = [3, 4, 3]
    _raises(V, F, r"face 2 repeats", r"\(2 such faces in total\)")


def test_large_mesh_validates() -> None:
    V, F = icosphere(6)  # 82k faces: exercises the vectorised paths
    vm = validate_mesh(V, F)
    assert vm.F.shape == (81920, 3)


def test_extent_counts_only_the_vertices_faces_use() -> None:
    # a mesh of extent ~1e-60 and an unreferenced vertex far away: the extent check looks
    # at the used vertices only (it refuses), whatever the unused one's coordinates
    V, F = icosphere(1)
    tiny = np.vstack([V * 1e-60, [[1.0, 2.0, 3.0]]])
    with pytest.raises(InputError, match="bounding-box diagonal"):
        validate_mesh(tiny, F, drop_unreferenced=True)
    ok = np.vstack([V, [[1e3, 0.0, 0.0]]])
    with pytest.warns(UserWarning, match="dropped 1 unreferenced"):
        vm = validate_mesh(ok, F, drop_unreferenced=True)
    assert np.array_equal(vm.V, V) and np.array_equal(vm.F, F)
