"""The mutation fuzzer at its CI budget, and the crashes it found as regression tests.

``POLARINTERP_FUZZ_CASES`` sets the cases per format (default 300, about 10 s in all);
``python -m tests.fuzz --long`` is the long run.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fuzz.harness import FORMATS, fuzz

from polarinterp.errors import InputError
from polarinterp.io.field_npz import read_field_npz
from polarinterp.io.mesh_io import load_mesh

CASES = int(os.environ.get("POLARINTERP_FUZZ_CASES", "300"))


@pytest.mark.parametrize("fmt", FORMATS)
def test_fuzzed_inputs_succeed_or_raise_typed_errors(fmt: str) -> None:
    rep = fuzz(CASES, seed=20240611, formats=(fmt,))
    assert rep.ok[fmt] + rep.refused[fmt] == CASES
    assert rep.ok[fmt] > 0  # the mutations stay near enough to valid to reach the numerics
    assert not rep.crashes, "\n".join(f"#{c.case}: {c.error} at {c.where}" for c in rep.crashes)


def test_regression_ply_float_overflow_is_non_finite(tmp_path: Path) -> None:
    """Found by the fuzzer: 1e308 in a float32 PLY property raised FloatingPointError
    (under the CLI's numerics) inside plyfile."""
    p = tmp_path / "o.ply"
    p.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
        "end_header\n1e308 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    )
    with np.errstate(over="raise", invalid="raise"), pytest.raises(
        InputError, match=r"vertex 0 has a non-finite coordinate"
    ):
        load_mesh(p)


def test_regression_corrupt_deflate_stream(tmp_path: Path) -> None:
    """Found by the fuzzer: a corrupt compressed member raised zlib.error."""
    buf = io.BytesIO()
    np.savez_compressed(buf, N=np.array(4), vectors=np.random.default_rng(0).normal(size=(50, 3)))
    data = bytearray(buf.getvalue())
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as zf:
        info = zf.getinfo("vectors.npy")
    off = info.header_offset  # the local header's own name / extra lengths
    n_name, n_extra = int.from_bytes(data[off + 26 : off + 28], "little"), int.from_bytes(
        data[off + 28 : off + 30], "little"
    )
    start = off + 30 + n_name + n_extra
    seen = set()
    for k in range(start + 4, start + info.compress_size - 4, 7):
        bad = bytearray(data)
        bad[k] ^= 0xFF
        p = tmp_path / "c.npz"
        p.write_bytes(bytes(bad))
        with pytest.raises(InputError) as err:
            read_field_npz(p)
        seen.add(str(err.value).split("(")[0])
    assert any("cannot read as .npz" in s for s in seen)
