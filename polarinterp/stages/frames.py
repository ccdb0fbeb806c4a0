r"""Frames-first arrays computed block by block: how long runs stay within memory.

A stage problem's per-frame inputs (``DetailProblem.connection`` ``(n+1, |E|)``,
``GeneratorProblem.theta_exact`` …) are, for a run of many frames on a large mesh, far
larger than what they are computed from (the potentials :math:`ψ_v` ``(n+1, |V|)`` and
the harmonic coefficients ``(n+1, 2g)``). When a segment does not fit one block of
frames, the runner hands such inputs as a :class:`FrameArray`: an array-like of the same
shape whose rows are computed on demand, a block at a time.

A :class:`FrameArray` behaves as a read-only numpy array wherever an implementation
treats it as one: ``np.asarray(a)`` (and every numpy function or ufunc, every ndarray
attribute such as ``.T`` or ``.sum``) materialises it — correct, but it then costs the
whole ``(n+1, m)`` array. ``a[k]`` and ``a[k0:k1]`` compute only those rows. An
implementation that wants to stay within memory iterates :func:`frame_blocks`:

>>> for k0, k1 in frame_blocks(problem.connection):             # doctest: +SKIP
...     g = np.asarray(problem.connection[k0:k1])              # (k1 − k0, |E|)

(for a plain ndarray :func:`frame_blocks` yields one block: every frame).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

__all__ = ["FrameArray", "as_frames", "frame_blocks"]


class FrameArray:
    """A read-only ``(n_frames, *row_shape)`` array whose rows are computed on demand.

    Parameters
    ----------
    shape : tuple of int
        Frames first.
    dtype : numpy dtype
    compute : callable
        ``compute(k0, k1) -> ndarray`` of shape ``(k1 − k0, *shape[1:])``: rows
        ``k0..k1−1``. Called with ``0 <= k0 < k1 <= shape[0]``.
    block : int
        Frames per block that :func:`frame_blocks` suggests (>= 1).
    memo : bool
        Keep the last block computed and return it again for the same rows (two
        consumers of one block compute it once). Its rows must not be modified.

    Notes
    -----
    Rows are otherwise recomputed on every access: iterate blocks once.
    """

    __array_priority__ = 20.0

    def __init__(
        self,
        shape: tuple[int, ...],
        dtype: Any,
        compute: Callable[[int, int], np.ndarray],
        block: int,
        memo: bool = False,
    ) -> None:
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(dtype)
        self._compute = compute
        self.block = max(1, int(block))
        self._memo: tuple[int, int, np.ndarray] | None = None
        self._use_memo = bool(memo)

    @property
    def ndim(self) -> int:
        """Number of dimensions."""
        return len(self.shape)

    @property
    def size(self) -> int:
        """Number of elements."""
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def nbytes(self) -> int:
        """Bytes the materialised array would take."""
        return self.size * self.dtype.itemsize

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        return f"FrameArray(shape={self.shape}, dtype={self.dtype}, block={self.block})"

    def rows(self, k0: int, k1: int) -> np.ndarray:
        """Rows ``k0..k1−1`` as an ndarray ``(k1 − k0, *row_shape)``."""
        n = self.shape[0]
        k0, k1 = max(0, int(k0)), min(n, int(k1))
        if k1 <= k0:
            return np.empty((0, *self.shape[1:]), dtype=self.dtype)
        if self._use_memo and self._memo is not None and self._memo[:2] == (k0, k1):
            return self._memo[2]
        out = np.asarray(self._compute(k0, k1), dtype=self.dtype)
        want = (k1 - k0, *self.shape[1:])
        if out.shape != want:  # a bug of the producer, never of the caller
            raise ValueError(f"FrameArray rows {k0}:{k1} have shape {out.shape}, expected {want}")
        if self._use_memo:
            self._memo = (k0, k1, out)
        return out

    def __getitem__(self, key: Any) -> np.ndarray:
        first, rest = (key[0], key[1:]) if isinstance(key, tuple) and key else (key, ())
        n = self.shape[0]
        if isinstance(first, (int, np.integer)) and not isinstance(first, bool):
            k = int(first) + (n if first < 0 else 0)
            if not 0 <= k < n:
                raise IndexError(f"frame {int(first)} out of range ({n} frames)")
            row = self.rows(k, k + 1)[0]
            return row[rest] if rest else row
        if isinstance(first, slice) and first.step in (None, 1):
            k0, k1, _ = first.indices(n)
            block = self.rows(k0, k1)
            return block[(slice(None), *rest)] if rest else block
        return np.asarray(self)[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = np.empty(self.shape, dtype=self.dtype)
        for k0, k1 in frame_blocks(self):
            out[k0:k1] = self.rows(k0, k1)
        return out if dtype is None else out.astype(dtype, copy=False)

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        args = [np.asarray(x) if isinstance(x, FrameArray) else x for x in inputs]
        return getattr(ufunc, method)(*args, **kwargs)

    def __array_function__(self, func: Any, types: Any, args: Any, kwargs: Any) -> Any:
        if func is np.shape:
            return self.shape
        if func is np.ndim:
            return self.ndim

        def plain(x: Any) -> Any:
            if isinstance(x, FrameArray):
                return np.asarray(x)
            if isinstance(x, (list, tuple)):
                return type(x)(plain(v) for v in x)
            return x

        return func(*plain(args), **{k: plain(v) for k, v in kwargs.items()})

    def __getattr__(self, name: str) -> Any:
        # ndarray attributes and methods (.T, .sum, .copy, .astype …) on the whole array
        if name.startswith("_") or not hasattr(np.ndarray, name):
            raise AttributeError(name)
        return getattr(np.asarray(self), name)

    # arithmetic operators materialise (a third-party stage written for ndarrays works)
    def _binary(self, other: Any, op: Callable[[Any, Any], Any], reflected: bool) -> Any:
        a = np.asarray(self)
        b = np.asarray(other) if isinstance(other, FrameArray) else other
        return op(b, a) if reflected else op(a, b)

    def __add__(self, o: Any) -> Any:
        return self._binary(o, np.add, False)

    def __radd__(self, o: Any) -> Any:
        return self._binary(o, np.add, True)

    def __sub__(self, o: Any) -> Any:
        return self._binary(o, np.subtract, False)

    def __rsub__(self, o: Any) -> Any:
        return self._binary(o, np.subtract, True)

    def __mul__(self, o: Any) -> Any:
        return self._binary(o, np.multiply, False)

    def __rmul__(self, o: Any) -> Any:
        return self._binary(o, np.multiply, True)

    def __truediv__(self, o: Any) -> Any:
        return self._binary(o, np.true_divide, False)

    def __matmul__(self, o: Any) -> Any:
        return self._binary(o, np.matmul, False)

    def __rmatmul__(self, o: Any) -> Any:
        return self._binary(o, np.matmul, True)

    def __neg__(self) -> Any:
        return -np.asarray(self)


def frame_blocks(array: Any, block: int | None = None) -> Iterator[tuple[int, int]]:
    """``(k0, k1)`` pairs covering the frames of ``array`` in order.

    Parameters
    ----------
    array : ndarray or FrameArray
        Frames first.
    block : int, optional
        Frames per block (default: the :class:`FrameArray`'s own ``block``; every frame
        at once for an ndarray).

    Yields
    ------
    (int, int)
    """
    n = len(array)
    if block is None:
        block = array.block if isinstance(array, FrameArray) else max(n, 1)
    block = max(1, int(block))
    for k0 in range(0, n, block):
        yield k0, min(n, k0 + block)


def as_frames(
    shape: tuple[int, ...],
    dtype: Any,
    compute: Callable[[int, int], np.ndarray],
    block: int,
    memo: bool = False,
) -> np.ndarray | FrameArray:
    """``compute(0, n)`` when one block holds every frame, else a lazy :class:`FrameArray`.

    Small runs (the whole segment in one block) get a plain ndarray computed exactly as
    before; only runs that need several blocks get the lazy form.
    """
    if block >= shape[0]:
        return np.asarray(compute(0, shape[0]), dtype=dtype)
    return FrameArray(shape, dtype, compute, block, memo)
