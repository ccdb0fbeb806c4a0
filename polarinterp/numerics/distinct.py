"""Frames that repeat: solve a linear system once per distinct right-hand side.

Between keyframes a singularity often rests on one vertex for several frames (and on a
mesh whose keyframes have no singularity, every frame's indices are the same), so the
per-frame right-hand sides of eq. 6's Poisson solves repeat. :func:`distinct_rows` finds
the distinct rows exactly (byte equality, no tolerance), in the order of first
appearance, and how to expand a per-distinct-row result back to every row.
"""

from __future__ import annotations

import numpy as np

__all__ = ["distinct_rows"]


def distinct_rows(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``X`` and the map back: ``X[first][inverse] == X``.

    Parameters
    ----------
    X : ndarray, shape (k, m)
        Rows to compare exactly (bytes; ``-0.0`` and ``0.0`` differ, as do NaN
        payloads: rows that are not bit-identical are kept apart).

    Returns
    -------
    first : ndarray of int64, shape (u,)
        Index of each distinct row's first occurrence, increasing.
    inverse : ndarray of int64, shape (k,)
        ``inverse[i]`` is the position in ``first`` of row ``i``'s distinct row.

    Notes
    -----
    A row equal to the one before it costs one comparison; any other row one hash of
    its bytes (``O(k m)`` in all, small beside one sparse solve per row).
    """
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"distinct_rows: expected a 2-D array, got shape {X.shape}")
    k = X.shape[0]
    inverse = np.empty(k, dtype=np.int64)
    first: list[int] = []
    seen: dict[bytes, int] = {}
    for i in range(k):
        if i and np.array_equal(X[i], X[i - 1]) and X.dtype.kind in "biu":
            inverse[i] = inverse[i - 1]
            continue
        key = np.ascontiguousarray(X[i]).tobytes()
        j = seen.get(key)
        if j is None:
            j = seen[key] = len(first)
            first.append(i)
        inverse[i] = j
    return np.asarray(first, dtype=np.int64), inverse
