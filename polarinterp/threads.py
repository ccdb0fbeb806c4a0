"""BLAS / OpenMP thread counts: one thread for the numerical commands unless the user sets them.

The method's work is sparse factorisations and back-substitutions, sparse products and
small dense blocks; multi-threaded BLAS gains nothing there, and on a machine whose cores
are busy OpenBLAS's spinning threads cost 2-3x on small meshes. So ``polarinterp run``,
``design``, ``analyze`` and ``validate`` (and every study executor) set the variables below
to ``1`` before numpy is imported — unless any of them is already set, in which case the
user's setting is kept as it is (``OPENBLAS_NUM_THREADS=2 polarinterp run …``).
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

__all__ = ["BLAS_VARIABLES", "PINNED_THREADS", "blas_threads", "pin_threads"]

#: The variables, and their pinned value, that BLAS / OpenMP libraries read at load.
PINNED_THREADS = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}
#: Variables by which a user sets the BLAS / OpenMP thread count: any of them set, and
#: nothing is pinned.
BLAS_VARIABLES = (
    "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "MKL_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)  # fmt: skip


def pin_threads(environ: MutableMapping[str, str] | None = None) -> bool:
    """Set the :data:`PINNED_THREADS` variables in ``environ`` unless a BLAS / OpenMP
    thread variable (:data:`BLAS_VARIABLES`) is already set (others already set are kept).

    Returns whether it pinned. Effective only before numpy (its BLAS) is loaded.
    """
    env = os.environ if environ is None else environ
    if any(var in env for var in BLAS_VARIABLES):
        return False
    for var, value in PINNED_THREADS.items():
        env.setdefault(var, value)
    return True


def blas_threads(environ: MutableMapping[str, str] | None = None) -> str | None:
    """The BLAS thread count the environment asks for (OpenBLAS's order), or ``None``.

    What the variables say, not a reading of the loaded library (which may cap it at the
    number of CPUs, or be MKL reading only its own variable).
    """
    env = os.environ if environ is None else environ
    for var in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        if var in env:
            return env[var]
    return None
