"""Small linear-algebra helpers shared by the pipeline stages."""

from __future__ import annotations

import numpy as np

from polarinterp.mesh.factor import PinnedFactor


def pinned_solve(factor: PinnedFactor, b: np.ndarray, refine: int | None = None) -> np.ndarray:
    """``factor.solve(b, refine)`` for ``(n,)`` or ``(n, k)``, Fortran-ordered for many columns.

    SuperLU solves Fortran-ordered right-hand sides about ten times faster than the
    C-ordered copy :meth:`PinnedFactor.solve` makes; the result is identical.
    """
    lu = getattr(factor, "_lu", None)
    keep = getattr(factor, "keep", None)
    if lu is None or keep is None or np.ndim(b) == 1:
        return factor.solve(b, refine=refine)
    out = np.zeros(b.shape, dtype=np.result_type(b.dtype, float))
    out[keep] = lu.solve(np.asfortranarray(b[keep]))
    return out
