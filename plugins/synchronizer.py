"""Synchronizers (eq. 9): ``chain`` (exact), ``eigen`` (Singer 2011), ``sdp`` (the paper).

``chain`` solves the chain problem with both ends fixed exactly
(:func:`polarinterp.pipeline.sync.chain_sync_angles`); ``eigen`` uses
:class:`polarinterp.backends.sdp_eig.EigenSync`; ``sdp`` solves the relaxation (9)
with the stage's ``sdp`` backend (default ``scs``). Fixed values are returned exactly.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import InputError, SolverError
from polarinterp.stages.synchronizer import (
    Synchronization,
    SynchronizationProblem,
    Synchronizer,
)

__all__ = ["ChainSync", "EigenSynchronizer", "SDPSyncOptions", "SDPSynchronizer", "SyncOptions"]


class SyncOptions(BaseModel):
    """Options of ``chain`` and ``eigen`` (none)."""

    model_config = ConfigDict(extra="forbid")


class SDPSyncOptions(SyncOptions):
    """Options of ``sdp``.

    Attributes
    ----------
    accept_inaccurate : bool
        Use the rounded answer even when the solver stopped inaccurate or at a limit and
        its relaxation bound certifies nothing
        (:func:`polarinterp.solvers.status.check_relaxation`); default ``False``: such a
        result fails the stage. A limited status is reported either way.
    """

    accept_inaccurate: bool = Field(False, strict=True)


def _objective(C: np.ndarray, z: np.ndarray) -> float:
    return float(np.real(np.vdot(z, C @ z)))


def _pin(z: np.ndarray, problem: SynchronizationProblem) -> np.ndarray:
    z = np.asarray(z, dtype=np.complex128).copy()
    z /= np.maximum(np.abs(z), 1e-300)
    idx = np.asarray(problem.fixed_index, dtype=np.int64)
    z[idx] = np.asarray(problem.fixed_value, dtype=np.complex128)
    return z


def _relaxed(
    problem: SynchronizationProblem, backend: Any, accept_inaccurate: bool = False
) -> Synchronization:
    from polarinterp.solvers.status import check_relaxation

    problem.validate()
    C = np.asarray(problem.C, dtype=np.complex128)
    fixed = {
        int(i): complex(v)
        for i, v in zip(
            np.asarray(problem.fixed_index), np.asarray(problem.fixed_value), strict=True
        )
    }
    res = backend.solve(C, fixed=fixed)
    what = "frame synchronisation (eq. 9)"
    if res.rounded is None:
        raise SolverError(f"{what}: solver '{res.solver}' returned status '{res.status}' "
                          f"(raw status: {res.raw_status}) and no solution")
    z = _pin(np.asarray(res.rounded), problem)
    obj = _objective(C, z)
    check_relaxation(res, bound=float(res.objective), value=obj, what=what,
                     accept_inaccurate=accept_inaccurate)
    return Synchronization(
        z=z,
        objective=obj,
        status=str(res.status),
        solver=str(res.solver),
        relaxation_gap=float(res.objective) - obj,
    )


class ChainSync(Synchronizer):
    """Exact solve of the time chain with both ends fixed (DESIGN §4; no SDP)."""

    name: ClassVar[str] = "chain"
    Options: ClassVar[type[BaseModel]] = SyncOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame (see :class:`Synchronizer`).

        Raises
        ------
        InputError
            ``C`` is not a chain (tridiagonal) or the fixed frames are not exactly the
            first and the last.
        """
        from polarinterp.pipeline.sync import chain_sync_angles

        problem.validate()
        C = np.asarray(problem.C, dtype=np.complex128)
        m = C.shape[0]
        idx = [int(i) for i in np.asarray(problem.fixed_index)]
        val = np.asarray(problem.fixed_value, dtype=np.complex128)
        if m < 2 or sorted(idx) != [0, m - 1]:
            raise InputError("synchronizer 'chain' needs exactly the first and last frames fixed")
        off = np.abs(np.triu(C, 2)).max(initial=0.0)
        if off > 0.0 or np.abs(np.diag(C)).max(initial=0.0) > 0.0:
            raise InputError("synchronizer 'chain' needs a tridiagonal C with zero diagonal")
        fixed = dict(zip(idx, val, strict=True))
        c = C[np.arange(1, m), np.arange(m - 1)]
        gamma = chain_sync_angles(c, float(np.angle(fixed[0])), float(np.angle(fixed[m - 1])))
        z = _pin(np.exp(1j * gamma), problem)
        return Synchronization(
            z=z, objective=_objective(C, z), status="optimal", solver="chain-exact"
        )


class EigenSynchronizer(Synchronizer):
    """Top-eigenvector relaxation (Singer 2011), numpy only."""

    name: ClassVar[str] = "eigen"
    Options: ClassVar[type[BaseModel]] = SyncOptions

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame by the spectral relaxation."""
        from polarinterp.backends.sdp_eig import EigenSync

        return _relaxed(problem, EigenSync())


class SDPSynchronizer(Synchronizer):
    """The semidefinite relaxation (9) through an ``sdp`` backend (the paper)."""

    name: ClassVar[str] = "sdp"
    Options: ClassVar[type[BaseModel]] = SDPSyncOptions
    backend_kind: ClassVar[str | None] = "sdp"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"complex_hermitian", "fixed"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame by the SDP relaxation."""
        return _relaxed(problem, self.backend("sdp"), self.options.accept_inaccurate)
