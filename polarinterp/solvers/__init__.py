"""Abstract solver-backend interfaces and shared result types.

Kinds and their interfaces (each "prepare once, solve many"):

- ``poisson``  — :class:`~polarinterp.solvers.poisson.PoissonSolver`
- ``lp``       — :class:`~polarinterp.solvers.lp.LinearProgram`
- ``sdp``      — :class:`~polarinterp.solvers.sdp.SemidefiniteProgram`
- ``geodesic`` — :class:`~polarinterp.solvers.geodesic.GeodesicSolver`

Results carry a :class:`~polarinterp.solvers.status.SolveStatus`; use
:func:`~polarinterp.solvers.status.require_optimal` before using one. The concrete
backends live in :mod:`polarinterp.backends` (listed in
:data:`polarinterp.backends.catalog.BACKENDS`). Importing this package imports
only numpy, scipy and pydantic.
"""

from polarinterp.solvers.base import Backend, NoOptions
from polarinterp.solvers.status import SolveStatus, require_optimal

__all__ = ["Backend", "NoOptions", "SolveStatus", "require_optimal"]
