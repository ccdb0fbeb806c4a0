"""Directional .rawfield: round trip, real files, and errors with line numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from polarinterp.errors import InputError
from polarinterp.io.mesh_io import load_mesh
from polarinterp.io.rawfield import DEFAULT_TOL, RawField, read_rawfield, write_rawfield
from polarinterp.mesh.generate import icosphere


def face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return n / np.linalg.norm(n, axis=1)[:, None]


def nrosy(V: np.ndarray, F: np.ndarray, N: int, seed: int = 0) -> np.ndarray:
    """(nF, N, 3) random tangent N-RoSy, CCW about the face normals."""
    rng = np.random.default_rng(seed)
    n = face_normals(V, F)
    b1 = V[F[:, 1]] - V[F[:, 0]]
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    b2 = np.cross(n, b1)
    phi = rng.uniform(0, 2 * np.pi, F.shape[0])
    mag = rng.uniform(0.5, 2.0, F.shape[0])
    ang = phi[:, None] + 2 * np.pi * np.arange(N)[None, :] / N
    return mag[:, None, None] * (
        np.cos(ang)[..., None] * b1[:, None, :] + np.sin(ang)[..., None] * b2[:, None, :]
    )


@pytest.fixture(scope="module")
def sphere() -> tuple[np.ndarray, np.ndarray]:
    return icosphere(1)


@pytest.mark.parametrize("N", [1, 2, 3, 4, 6])
def test_round_trip_exact(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray], N: int) -> None:
    V, F = sphere
    X = nrosy(V, F, N, seed=N)
    path = tmp_path / "f.rawfield"
    write_rawfield(path, X)
    lines = path.read_text().splitlines()
    assert lines[0] == f"{N} {F.shape[0]}"
    assert len(lines) == F.shape[0] + 1
    assert all(len(ln.split()) == 3 * N for ln in lines[1:])
    rf = read_rawfield(path, normals=face_normals(V, F))
    assert isinstance(rf, RawField)
    assert rf.N == N and rf.n_faces == F.shape[0]
    np.testing.assert_array_equal(rf.vectors, X)  # %.17g round-trips bit for bit
    np.testing.assert_array_equal(rf.representative, X[:, 0])


def test_two_dimensional_input_is_n1(tmp_path: Path) -> None:
    X = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    write_rawfield(tmp_path / "a.rawfield", X)
    rf = read_rawfield(tmp_path / "a.rawfield")
    assert rf.N == 1 and rf.vectors.shape == (2, 1, 3)


def test_write_refuses_bad_input_without_leaving_a_file(tmp_path: Path) -> None:
    p = tmp_path / "b.rawfield"
    with pytest.raises(InputError, match="face 1 has a non-finite"):
        write_rawfield(p, np.array([[[1.0, 0, 0]], [[np.nan, 0, 0]]]))
    with pytest.raises(InputError, match=r"shape \(nF, N, 3\)"):
        write_rawfield(p, np.zeros((3, 2, 2)))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("mesh", "field", "N"),
    [("bumpy.off", "bumpy.rawfield", 4), ("lilium.obj", "lilium.rawfield", 4),
     ("rockerarm.obj", "rockerarm.rawfield", 1)],
)  # fmt: skip
def test_real_directional_files_pass_checks(mesh: str, field: str, N: int) -> None:
    V, F = load_mesh(shared_file(mesh))
    rf = read_rawfield(shared_file(field), normals=face_normals(V, F))
    assert rf.N == N and rf.vectors.shape == (F.shape[0], N, 3)
    # 6 significant digits in the file: the default tolerance has a wide margin ...
    read_rawfield(shared_file(field), normals=face_normals(V, F), tol=DEFAULT_TOL / 20)
    # ... and the check is not vacuous: it fails when made far tighter than the data
    with pytest.raises(InputError, match=r"line \d+ \(face \d+\)"):
        read_rawfield(shared_file(field), normals=face_normals(V, F), tol=1e-8)


def test_sphere_poles_does_not_match_sphere_obj() -> None:
    # Documented data finding: Directional's sphere_poles.rawfield parses (N=4, 1280 rows)
    # but is not tangent to the faces of sphere.obj (a different face order or mesh).
    rf = read_rawfield(shared_file("sphere_poles.rawfield"))
    assert rf.N == 4 and rf.n_faces == 1280
    V, F = load_mesh(shared_file("sphere.obj"))
    with pytest.raises(InputError, match=r"line 2 \(face 0\) is not tangent"):
        read_rawfield(shared_file("sphere_poles.rawfield"), normals=face_normals(V, F))


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "x.rawfield"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"x\.rawfield: empty file"),
        ("\n\n", r"empty file"),
        ("4\n", r"line 1: expected the header 'N nF'"),
        ("4 two\n", r"line 1: expected the header"),
        ("0 1\n1 0 0\n", r"line 1: header needs 1 <= N <= 64"),
        ("1 2\n1 0 0\n0 1 x\n", r"line 3: 'x' is not a number"),
        ("1 2\n1 0 0\n0 1 0 5\n", r"line 3 has 4 numbers, expected 3N = 3"),
        ("2 2\n1 0 0 -1 0 0\n1 0 0\n", r"line 3 has 3 numbers, expected 3N = 6"),
        ("1 3\n1 0 0\n0 1 0\n", r"header says 3 rows but the file has 2"),
        ("1 1\n1 0 0\n0 1 0\n", r"line 3: extra row, header says 1 rows"),
        ("1 2\n1 0 0\n\n0 nan 0\n", r"line 4 has a non-finite number"),
    ],
)
def test_malformed_files(tmp_path: Path, text: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        read_rawfield(_write(tmp_path, text))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.rawfield: file not found"):
        read_rawfield(tmp_path / "nope.rawfield")


def test_face_count_mismatch(tmp_path: Path) -> None:
    p = _write(tmp_path, "1 2\n1 0 0\n0 1 0\n")
    with pytest.raises(InputError, match="line 1: header says 2 faces but the mesh has 3"):
        read_rawfield(p, n_faces=3)
    with pytest.raises(InputError, match="header says 2 faces but the mesh has 5"):
        read_rawfield(p, normals=np.tile([0.0, 0.0, 1.0], (5, 1)))


def _field_file(
    tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray], N: int
) -> tuple[Path, np.ndarray, np.ndarray]:
    V, F = sphere
    X = nrosy(V, F, N, seed=7)
    return tmp_path / "f.rawfield", X, face_normals(V, F)


def _dump(path: Path, X: np.ndarray, blank_lines_before_row: int | None = None) -> None:
    rows = [" ".join(repr(float(x)) for x in r.ravel()) for r in X]
    if blank_lines_before_row is not None:
        rows.insert(blank_lines_before_row, "")
    path.write_text(f"{X.shape[1]} {X.shape[0]}\n" + "\n".join(rows) + "\n")


def test_not_tangent_row_reported(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]) -> None:
    path, X, n = _field_file(tmp_path, sphere, 4)
    X[10] = X[10] + 0.01 * n[10][None, :]
    _dump(path, X)
    with pytest.raises(InputError, match=r"f\.rawfield: line 12 \(face 10\) is not tangent"):
        read_rawfield(path, normals=n)
    read_rawfield(path)  # without normals there is nothing to check against


def test_blank_lines_keep_line_numbers(
    tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]
) -> None:
    path, X, n = _field_file(tmp_path, sphere, 4)
    X[10] = X[10] + 0.01 * n[10][None, :]
    _dump(path, X, blank_lines_before_row=5)  # a blank line at line 7 shifts row 10 to line 13
    with pytest.raises(InputError, match=r"line 13 \(face 10\)"):
        read_rawfield(path, normals=n)


def test_clockwise_order_reported(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]) -> None:
    path, X, n = _field_file(tmp_path, sphere, 4)
    X[3] = X[3, [0, 3, 2, 1]]  # same set, clockwise order
    _dump(path, X)
    with pytest.raises(InputError, match=r"line 5 \(face 3\) is not 4 vectors rotated CCW"):
        read_rawfield(path, normals=n)


def test_wrong_angle_reported(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]) -> None:
    path, X, n = _field_file(tmp_path, sphere, 3)
    X[0, 1] = np.cos(0.1) * X[0, 1] + np.sin(0.1) * np.cross(n[0], X[0, 1])  # 120 + 5.7 deg
    _dump(path, X)
    with pytest.raises(InputError, match=r"line 2 \(face 0\) is not 3 vectors rotated CCW"):
        read_rawfield(path, normals=n)


def test_unequal_lengths_reported(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]) -> None:
    path, X, n = _field_file(tmp_path, sphere, 2)
    X[20, 1] *= 1.01
    _dump(path, X)
    with pytest.raises(InputError, match=r"line 22 \(face 20\) has vectors of unequal length"):
        read_rawfield(path, normals=n)


def test_zero_vector_reported(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]) -> None:
    path, X, n = _field_file(tmp_path, sphere, 1)
    X[4] = 0.0
    _dump(path, X)
    with pytest.raises(InputError, match=r"line 6 \(face 4\) has a zero vector"):
        read_rawfield(path, normals=n)


def test_first_bad_row_wins(tmp_path: Path, sphere: tuple[np.ndarray, np.ndarray]) -> None:
    path, X, n = _field_file(tmp_path, sphere, 4)
    X[30, 1] *= 2.0  # unequal lengths at face 30
    X[8] = X[8, [0, 3, 2, 1]]  # clockwise at face 8 (earlier row)
    _dump(path, X)
    with pytest.raises(InputError, match=r"line 10 \(face 8\)"):
        read_rawfield(path, normals=n)
