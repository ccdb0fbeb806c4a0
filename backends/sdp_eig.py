r"""Eigenvector synchronisation (Singer 2011): numpy only, no SDP solve.

Maximises :math:`z^* C z` over :math:`\|z\|^2 = m` instead of :math:`|z_i| = 1`
(the spectral relaxation of :mod:`polarinterp.backend_kinds.sdp`), then rounds
entrywise: :math:`\hat z = v/|v|` for the top eigenvector :math:`v` of :math:`C`.

With fixed nodes :math:`z_P = a` the free nodes :math:`F` are solved with an
anchor :math:`w_0` (:math:`z_F = w_{1:}/w_0`): the top eigenvector of

.. math::

    \begin{pmatrix} 0 & b^* \\ b & C_{FF} \end{pmatrix}, \qquad b = C_{FP}\, a,

which is the spectral relaxation of
:math:`\max z_F^* C_{FF} z_F + 2\operatorname{Re} z_F^* b`. The returned ``X`` is
the rank-one :math:`\hat z\hat z^*` and ``objective`` its value
:math:`\hat z^* C \hat z`; the status is always ``optimal`` (of this relaxation).
By default the diagonal of ``C`` is removed first: the SDP ignores it
(:math:`X_{ii}=1`) but the spectrum does not.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from polarinterp.backend_kinds.sdp import (
    SDPResult,
    SemidefiniteProgram,
    SyncProblem,
    round_to_unit,
    top_eigenvector,
)
from polarinterp.status import SolveStatus

__all__ = ["EigenSync"]


class EigenOptions(BaseModel):
    """Options of :class:`EigenSync`.

    Attributes
    ----------
    zero_diagonal : bool
        Remove the diagonal of ``C`` before the eigen-decomposition.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    zero_diagonal: bool = True


class EigenSync(SemidefiniteProgram):
    """Top-eigenvector synchronisation (Singer 2011), numpy ``eigh``.

    Capabilities: ``complex_hermitian``, ``fixed``.
    """

    name: ClassVar[str] = "eigen"
    capabilities: ClassVar[frozenset[str]] = frozenset({"complex_hermitian", "fixed"})
    requires: ClassVar[tuple[str, ...]] = ("numpy",)
    extra: ClassVar[str | None] = "numpy"
    Options: ClassVar[type[BaseModel]] = EigenOptions
    options: EigenOptions

    def _solve(self, prob: SyncProblem) -> SDPResult:
        C = prob.C.copy()
        if self.options.zero_diagonal:
            np.fill_diagonal(C, 0.0)
        m = prob.m
        if prob.fixed_index.size == 0:
            z = round_to_unit(top_eigenvector(C)) if m else np.zeros(0, dtype=np.complex128)
            if z.size:
                z = z * np.conj(z[0])
        else:
            free = np.setdiff1d(np.arange(m), prob.fixed_index)
            b = C[np.ix_(free, prob.fixed_index)] @ prob.fixed_value
            H = np.zeros((free.size + 1, free.size + 1), dtype=np.complex128)
            H[1:, 1:] = C[np.ix_(free, free)]
            H[1:, 0] = b
            H[0, 1:] = b.conj()
            v = top_eigenvector(H)
            z = np.empty(m, dtype=np.complex128)
            z[prob.fixed_index] = prob.fixed_value
            if free.size:
                z[free] = round_to_unit(v[1:] / v[0]) if abs(v[0]) > 1e-12 else round_to_unit(v[1:])
        X = np.outer(z, z.conj())
        obj = float(np.real(z.conj() @ prob.C @ z))
        return SDPResult(
            status=SolveStatus.OPTIMAL,
            X=X,
            objective=obj,
            raw_status="eigh",
            rounded=z,
            solver=self.name,
        )
