"""Frame-by-frame ``.npz`` writing (``polarinterp.io.npz_stream``) and lazy frame arrays."""

from __future__ import annotations

import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from polarinterp.io.npz_stream import NpzStreamWriter, RowSpool, read_rows
from polarinterp.stages.frames import FrameArray, as_frames, frame_blocks

FIXED = time.struct_time((2024, 1, 2, 3, 4, 5, 1, 2, 0))


@pytest.fixture
def fixed_clock(monkeypatch):
    """zip entries get their timestamp from time.localtime: one fixed value for both files."""
    monkeypatch.setattr(zipfile.time, "localtime", lambda *a: FIXED)


def _arrays() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    return {
        "V": np.asfortranarray(rng.normal(size=(7, 3))),  # savez keeps Fortran order
        "F": np.arange(12, dtype=np.int64).reshape(4, 3),
        "N": np.asarray(4, dtype=np.int64),
        "times": np.linspace(0.0, 1.0, 5),
        "vectors": rng.normal(size=(5, 4, 3)),
        "magnitudes": rng.random((5, 4)),
    }


def _stream(path: Path, a: dict[str, np.ndarray], compress: bool, dtype=np.float64) -> None:
    with NpzStreamWriter(path, compress=compress) as w:
        for k in ("V", "F", "N", "times"):
            w.add(k, a[k])
        spool = RowSpool(path.with_name("spool.tmp"), a["magnitudes"].shape, dtype)
        with w.rows("vectors", a["vectors"].shape, dtype) as rows:
            for k0, k1 in ((0, 1), (1, 3), (3, 5)):  # uneven blocks
                rows.write(a["vectors"][k0:k1])
                spool.write(a["magnitudes"][k0:k1])
        w.add_spool("magnitudes", spool)
    assert not path.with_name("spool.tmp").exists()


@pytest.mark.parametrize("compress", [False, True])
def test_streamed_npz_is_numpys_file_byte_for_byte(tmp_path, fixed_clock, compress) -> None:
    a = _arrays()
    ref, got = tmp_path / "ref.npz", tmp_path / "got.npz"
    (np.savez_compressed if compress else np.savez)(ref, **a)
    _stream(got, a, compress)
    assert got.read_bytes() == ref.read_bytes()


def test_float32_entries_are_the_cast_arrays(tmp_path, fixed_clock) -> None:
    a = _arrays()
    ref, got = tmp_path / "ref.npz", tmp_path / "got.npz"
    b = dict(a, vectors=a["vectors"].astype(np.float32),
             magnitudes=a["magnitudes"].astype(np.float32))  # fmt: skip
    np.savez(ref, **b)
    _stream(got, a, False, np.float32)
    assert got.read_bytes() == ref.read_bytes()


def test_incomplete_entry_is_an_error(tmp_path) -> None:
    w = NpzStreamWriter(tmp_path / "x.npz", compress=False)
    with pytest.raises(ValueError, match="1 of 3 rows"), w.rows("v", (3, 2), np.float64) as r:
        r.write(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="do not fit"), w.rows("u", (1, 2), np.float64) as r:
        r.write(np.zeros((2, 2)))


@pytest.mark.parametrize("compress", [False, True])
def test_read_rows_reads_one_entry_partly(tmp_path, compress) -> None:
    a = _arrays()
    path = tmp_path / "f.npz"
    (np.savez_compressed if compress else np.savez)(path, **a)
    for k0, k1 in ((0, 5), (2, 4), (4, 5), (3, 3)):
        got = read_rows(path, "vectors", k0, k1)
        assert got.shape == (k1 - k0, 4, 3)
        assert got.tobytes() == a["vectors"][k0:k1].tobytes()
    with pytest.raises(ValueError, match="out of range"):
        read_rows(path, "vectors", 4, 6)


def test_frame_array_computes_rows_on_demand() -> None:
    full = np.arange(24.0).reshape(6, 4)
    calls: list[tuple[int, int]] = []

    def rows(k0: int, k1: int) -> np.ndarray:
        calls.append((k0, k1))
        return full[k0:k1] * 1.0

    fa = FrameArray(full.shape, float, rows, block=4)
    assert len(fa) == 6 and fa.shape == (6, 4) and np.shape(fa) == (6, 4) and np.ndim(fa) == 2
    assert calls == []  # shape queries materialise nothing
    assert np.array_equal(fa[2], full[2]) and np.array_equal(fa[1:3], full[1:3])
    assert np.array_equal(fa[-1, 1:], full[-1, 1:])
    assert calls == [(2, 3), (1, 3), (5, 6)]
    assert list(frame_blocks(fa)) == [(0, 4), (4, 6)] and list(frame_blocks(full)) == [(0, 6)]
    # what a third-party stage written for ndarrays does still works (materialising)
    assert np.array_equal(np.asarray(fa), full) and np.array_equal(fa.T, full.T)
    assert np.array_equal(fa + 1, full + 1) and np.array_equal(2 * fa, 2 * full)
    assert np.allclose(np.exp(fa), np.exp(full)) and float(fa.sum()) == float(full.sum())
    assert np.array_equal(np.diff(fa, axis=0), np.diff(full, axis=0))
    with pytest.raises(IndexError):
        fa[6]


def test_frame_array_memo_and_as_frames() -> None:
    n = [0]

    def rows(k0: int, k1: int) -> np.ndarray:
        n[0] += 1
        return np.ones((k1 - k0, 2))

    fa = FrameArray((4, 2), float, rows, block=2, memo=True)
    fa[0:2]
    fa[0:2]
    assert n[0] == 1  # the last block is kept
    fa[2:4]
    assert n[0] == 2
    assert isinstance(as_frames((4, 2), float, rows, block=4), np.ndarray)  # one block: plain
    assert isinstance(as_frames((4, 2), float, rows, block=3), FrameArray)
