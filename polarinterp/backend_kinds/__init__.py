"""Abstract solver-backend interfaces and shared result types.

Kinds and their interfaces (each "prepare once, solve many"):

- ``poisson``  — :class:`~polarinterp.backend_kinds.poisson.PoissonSolver`
- ``lp``       — :class:`~polarinterp.backend_kinds.lp.LinearProgram`
- ``sdp``      — :class:`~polarinterp.backend_kinds.sdp.SemidefiniteProgram`
- ``geodesic`` — :class:`~polarinterp.backend_kinds.geodesic.GeodesicSolver`

Results carry a :class:`~polarinterp.status.SolveStatus`; use
:func:`~polarinterp.status.require_optimal` before using one. The concrete
backends live in :mod:`polarinterp.backends` (listed in
:data:`polarinterp.backends.BUILTIN_BACKENDS`). Importing this package imports
only numpy, scipy and pydantic.
"""

from polarinterp.backend_kinds.base import Backend, NoOptions
from polarinterp.status import SolveStatus, require_optimal

__all__ = ["Backend", "NoOptions", "SolveStatus", "require_optimal"]
