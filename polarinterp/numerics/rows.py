"""Frames stored as rows: a sparse operator applied per row, transposed operands in blocks.

``X`` ``(k, n)`` holds ``k`` frames as C-ordered rows; ``(A @ Xᵀ)ᵀ`` computed by scipy
on all frames at once copies ``Xᵀ`` into C order and the ``(m, k)`` result back. One
sparse matrix-vector product per row, written into its row of the result, does the same
sums in the same order (a CSR/CSC row's entries, from the first) without those copies:
bit for bit the same (``tests/test_hot_path_equivalence.py``,
``tests/test_vectorised_equivalence.py``), 2-3x faster on 100k-element frames.

An elementwise operation between frames as rows ``(k, m)`` and an operand laid out the
other way, ``(m, k)`` C order (a dense product's result, a gather by face), reads that
operand with a stride of ``k`` doubles: on 150k edges × 16 frames every cache line is
fetched once per frame. :func:`column_blocks` cuts the columns into blocks whose part of
both operands stays in cache (the same elementwise operations, so the same bits; 3x
faster there).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

__all__ = ["BLOCK_BYTES", "column_blocks", "rows_product"]

#: Bytes of one operand's part in a block of :func:`column_blocks` (512 KiB: two operands
#: and the result stay in a core's L2 cache).
BLOCK_BYTES = 1 << 19


def rows_product(A: Any, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``(A @ Xᵀ)ᵀ``, shape ``(k, m)``, for a sparse ``A`` ``(m, n)`` and ``X`` ``(k, n)``
    (written into ``out`` ``(k, m)`` when given)."""
    if out is None:
        out = np.empty((X.shape[0], A.shape[0]))
    for k in range(X.shape[0]):
        out[k] = A @ X[k]
    return out


def column_blocks(m: int, k: int) -> Iterator[slice]:
    """Slices covering ``m`` columns of ``k`` rows in blocks of about :data:`BLOCK_BYTES`
    per float64 operand (at least 512 columns)."""
    width = max(512, BLOCK_BYTES // (8 * max(int(k), 1)))
    for j in range(0, m, width):
        yield slice(j, min(m, j + width))
