"""Field .npz files: round trip and errors naming file and key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.io.field_npz import FieldNPZ, read_field_npz, write_field_npz
from polarinterp.mesh.generate import icosphere


@pytest.fixture
def mesh() -> tuple[np.ndarray, np.ndarray]:
    return icosphere(0)


def _vectors(n: int) -> np.ndarray:
    return np.random.default_rng(1).normal(size=(n, 3))


def test_round_trip_minimal(tmp_path: Path) -> None:
    X = _vectors(5)
    p = tmp_path / "f.npz"
    write_field_npz(p, 4, X)
    rec = read_field_npz(p)
    assert isinstance(rec, FieldNPZ)
    assert rec.N == 4 and isinstance(rec.N, int)
    np.testing.assert_array_equal(rec.vectors, X)
    assert rec.magnitudes is None and rec.V is None and rec.F is None


def test_round_trip_full(tmp_path: Path, mesh: tuple[np.ndarray, np.ndarray]) -> None:
    V, F = mesh
    X = _vectors(F.shape[0])
    m = np.linspace(0.0, 2.0, F.shape[0])
    p = tmp_path / "field.data"  # no .npz suffix is appended
    write_field_npz(p, 3, X, magnitudes=m, V=V, F=F.astype(np.int32), compress=False)
    assert p.exists() and not (tmp_path / "field.data.npz").exists()
    rec = read_field_npz(p)
    np.testing.assert_array_equal(rec.magnitudes, m)
    np.testing.assert_array_equal(rec.V, V)
    np.testing.assert_array_equal(rec.F, F)
    assert rec.F is not None and rec.F.dtype == np.int64


def _save(tmp_path: Path, **arrays: object) -> Path:
    p = tmp_path / "x.npz"
    np.savez(p, **arrays)  # type: ignore[arg-type]
    return p


@pytest.mark.parametrize(
    ("arrays", "pattern"),
    [
        ({"vectors": np.ones((2, 3))}, r"x\.npz: key 'N' is missing"),
        ({"N": 4}, r"key 'vectors' is missing"),
        ({"N": 0, "vectors": np.ones((2, 3))}, r"key 'N' must be an integer in \[1, 64\], got 0"),
        (
            {"N": 2.5, "vectors": np.ones((2, 3))},
            r"key 'N' must be an integer in \[1, 64\], got 2.5",
        ),
        ({"N": [4, 4], "vectors": np.ones((2, 3))}, r"key 'N' must be one integer"),
        ({"N": 4, "vectors": np.ones((2, 2))}, r"key 'vectors' must be a real \(nF, 3\)"),
        (
            {"N": 4, "vectors": np.array([[1, 0, 0], [np.nan, 0, 0]])},
            r"'vectors' row 1 is not finite",
        ),
        ({"N": 4, "vectors": np.array([[1.0, 0, 0], [0, 0, 0]])}, r"'vectors' row 1 is the zero"),
        (
            {"N": 4, "vectors": np.ones((2, 3)), "magnitudes": np.ones(3)},
            r"'magnitudes' must be a real \(2,\)",
        ),
        (
            {"N": 4, "vectors": np.ones((2, 3)), "magnitudes": np.array([1.0, -1.0])},
            r"'magnitudes' entry 1",
        ),
        ({"N": 4, "vectors": np.ones((2, 3)), "V": np.eye(3)}, r"key 'F' is missing"),
        ({"N": 4, "vectors": np.ones((2, 3)), "magnitude": np.ones(2)}, r"unknown key 'magnitude'"),
        (
            {"N": 4, "vectors": np.ones((2, 3)), "V": np.eye(3), "F": np.array([[0, 1, 2]])},
            r"key 'F' must be an integer \(2, 3\) array",
        ),
        (
            {"N": 4, "vectors": np.ones((1, 3)), "V": np.eye(3), "F": np.array([[0, 1, 3]])},
            r"key 'F' row 0 has a vertex index out of range",
        ),
        (
            {
                "N": 4,
                "vectors": np.ones((1, 3)),
                "V": np.full((3, 3), np.inf),
                "F": np.array([[0, 1, 2]]),
            },
            r"key 'V' row 0 is not finite",
        ),
    ],
)
def test_bad_contents_name_key(tmp_path: Path, arrays: dict[str, object], pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        read_field_npz(_save(tmp_path, **arrays))


def test_not_an_npz(tmp_path: Path) -> None:
    p = tmp_path / "junk.npz"
    p.write_bytes(b"this is not a zip archive")
    with pytest.raises(InputError, match=r"junk\.npz: cannot read as \.npz"):
        read_field_npz(p)
    q = tmp_path / "arr.npy"
    np.save(q, np.ones(3))
    with pytest.raises(InputError, match=r"arr\.npy: not an \.npz archive"):
        read_field_npz(q)
    with pytest.raises(InputError, match=r"missing\.npz: file not found"):
        read_field_npz(tmp_path / "missing.npz")


def test_pickled_objects_refused(tmp_path: Path) -> None:
    p = tmp_path / "obj.npz"
    np.savez(p, N=4, vectors=np.array([object()], dtype=object))
    with pytest.raises(InputError, match=r"obj\.npz: cannot read as \.npz"):
        read_field_npz(p)


def test_write_checks_and_leaves_nothing(tmp_path: Path) -> None:
    p = tmp_path / "w.npz"
    with pytest.raises(InputError, match=r"w\.npz: key 'vectors' row 0 is the zero vector"):
        write_field_npz(p, 4, np.zeros((2, 3)))
    with pytest.raises(InputError, match=r"key 'N'"):
        write_field_npz(p, 0, np.ones((2, 3)))
    assert list(tmp_path.iterdir()) == []
