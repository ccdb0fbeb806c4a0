r"""Angular synchronisation: the complex semidefinite relaxation of §9 (eq. 9).

The problem
-----------
Given a Hermitian :math:`C \in \mathbb{C}^{m\times m}` and optionally prescribed
unit values :math:`z_i = a_i` for :math:`i \in P` ("fixed" nodes), the
synchronisation problem is

.. math::

    \max_{z \in \mathbb{C}^m,\ |z_i| = 1} \; z^* C z
    \quad\text{s.t.}\quad z_i = a_i \ (i\in P),

and its semidefinite relaxation (Singer 2011; the paper's eq. 9 with
:math:`C = -M`) is

.. math::

    \max_{X,\,z} \; \operatorname{Re}\operatorname{tr}(C X) \quad\text{s.t.}\quad
    \begin{pmatrix} 1 & z^* \\ z & X \end{pmatrix} \succeq 0,\;\;
    X_{ii} = 1,\;\; z_i = a_i \ (i \in P).

Without fixed nodes the border is dropped (:math:`X \succeq 0`,
:math:`X_{ii}=1`) and the answer is defined up to a global phase, which is fixed
by making ``rounded[0]`` real positive. Since :math:`X_{ii}=1`, the diagonal of
:math:`C` only shifts the objective by a constant.

Rounding: the top eigenvector :math:`v` of the (bordered, if anything is fixed)
solution matrix, normalised entrywise, :math:`\hat z_i = v_i/|v_i|` — with a
border, :math:`\hat z_i = (v_i/v_0)/|v_i/v_0|`; fixed nodes are then set to
:math:`a_i` exactly.

For the time chain of §9,
:func:`polarinterp.numerics.power_forms.chain_synchronization_matrix` builds ``C`` from
the per-frame fields so that maximising :math:`z^*Cz` minimises
:math:`\sum_k \|z_k v^{k} - z_{k-1} v^{k-1}\|^2`; a Synchronizer stage calls
``backend.solve(C, fixed={0: a_0, n-1: a_n})``.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from polarinterp.backend_kinds.base import Backend, third_party_errors
from polarinterp.errors import InputError
from polarinterp.status import SolveStatus
from polarinterp.usage import note

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "SDPResult",
    "SemidefiniteProgram",
    "SyncProblem",
    "round_to_unit",
]


@dataclass(frozen=True)
class SyncProblem:
    """A validated synchronisation problem.

    Attributes
    ----------
    C : ndarray of complex, shape (m, m)
        Hermitian (symmetrised as :math:`(C + C^*)/2`).
    fixed_index : ndarray of int, shape (p,)
        Fixed nodes, sorted.
    fixed_value : ndarray of complex, shape (p,)
        Their unit values :math:`a_i`.
    """

    C: NDArray[np.complex128]
    fixed_index: NDArray[np.int64]
    fixed_value: NDArray[np.complex128]

    @property
    def m(self) -> int:
        """Number of nodes."""
        return int(self.C.shape[0])

    @classmethod
    def build(cls, C: ArrayLike, fixed: Mapping[int, complex] | None = None) -> SyncProblem:
        """Validate ``C`` (square, finite, Hermitian) and ``fixed`` (indices, unit values)."""
        Cm = np.asarray(C, dtype=np.complex128)
        if Cm.ndim != 2 or Cm.shape[0] != Cm.shape[1]:
            raise InputError(f"synchronisation: C must be square, got shape {Cm.shape}")
        if not np.all(np.isfinite(Cm)):
            raise InputError("synchronisation: C has non-finite entries")
        scale = float(np.abs(Cm).max()) if Cm.size else 0.0
        if Cm.size and np.abs(Cm - Cm.conj().T).max() > 1e-9 * max(scale, 1e-300):
            raise InputError("synchronisation: C is not Hermitian")
        Cm = 0.5 * (Cm + Cm.conj().T)
        m = Cm.shape[0]
        fixed = dict(fixed or {})
        idx = np.array(sorted(fixed), dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= m):
            raise InputError(f"synchronisation: fixed node index out of range [0, {m})")
        val = np.array([complex(fixed[int(i)]) for i in idx], dtype=np.complex128)
        if val.size and np.abs(np.abs(val) - 1).max() > 1e-8:
            raise InputError("synchronisation: fixed values must have modulus 1")
        return cls(Cm, idx, val)


@dataclass
class SDPResult:
    """Outcome of :meth:`SemidefiniteProgram.solve`.

    Attributes
    ----------
    status : SolveStatus
    X : ndarray of complex, shape (m, m) or None
        Relaxed solution (rank one, :math:`\\hat z\\hat z^*`, for the eigenvector backend).
    objective : float
        :math:`\\operatorname{Re}\\operatorname{tr}(CX)` of the relaxation.
    raw_status : str
        The solver's own status.
    rounded : ndarray of complex, shape (m,) or None
        Unit-modulus rounding :math:`\\hat z` (see module notes).
    rounded_objective : float
        :math:`\\hat z^* C \\hat z`, the value of the rounded (feasible) answer.
    solver : str
        Backend name.
    time : float
        Wall time in seconds.
    """

    status: SolveStatus
    X: NDArray[np.complex128] | None
    objective: float
    raw_status: str
    rounded: NDArray[np.complex128] | None
    rounded_objective: float = float("nan")
    solver: str = ""
    time: float = 0.0


def round_to_unit(v: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Entrywise :math:`v_i/|v_i|` (``1`` where :math:`v_i = 0`), shape like ``v``."""
    a = np.abs(v)
    return np.where(a > 1e-300, v / np.where(a > 1e-300, a, 1.0), 1.0 + 0j)


def top_eigenvector(H: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Eigenvector of the largest eigenvalue of Hermitian ``H``, shape (m,)."""
    _, vecs = np.linalg.eigh(0.5 * (H + H.conj().T))
    return vecs[:, -1]


def round_solution(
    prob: SyncProblem, Y: NDArray[np.complex128], bordered: bool
) -> NDArray[np.complex128]:
    """Round a relaxed solution to unit values (see module notes).

    ``Y`` is ``(m+1, m+1)`` with the anchor first when ``bordered``, else ``(m, m)``.
    """
    v = top_eigenvector(Y)
    if bordered:
        if abs(v[0]) < 1e-12:
            z = round_to_unit(Y[1:, 0])  # degenerate: use the border column
        else:
            z = round_to_unit(v[1:] / v[0])
        z[prob.fixed_index] = prob.fixed_value
        return z
    z = round_to_unit(v)
    if z.size:
        z = z * np.conj(z[0])
    return z


class SemidefiniteProgram(Backend):
    """Abstract synchronisation backend (``kind = "sdp"``).

    Capabilities: ``"complex_hermitian"`` (complex Hermitian ``C``), ``"fixed"``
    (prescribed nodes), ``"relaxation"`` (returns a genuine SDP solution ``X``;
    the eigenvector backend lacks it).
    """

    kind: ClassVar[str] = "sdp"

    def solve(self, C: ArrayLike, *, fixed: Mapping[int, complex] | None = None) -> SDPResult:
        r"""Solve the synchronisation relaxation.

        Parameters
        ----------
        C : array_like of complex, shape (m, m)
            Hermitian objective matrix (maximised, :math:`z^*Cz`).
        fixed : mapping int -> complex, optional
            Prescribed unit values :math:`z_i = a_i` (e.g. ``{0: a0, m-1: a1}`` for
            the first and last frames in eq. 9).

        Returns
        -------
        SDPResult
            Check it with :func:`~polarinterp.status.require_optimal`.

        Raises
        ------
        InputError
            ``C`` not square / finite / Hermitian, or bad ``fixed``.
        """
        prob = SyncProblem.build(C, fixed)
        note("sdp", self.name, "solve")
        t0 = time.perf_counter()
        with third_party_errors(self, f"sdp backend '{self.name}'", "solve"):
            res = self._solve(prob)
        res.time = time.perf_counter() - t0
        res.solver = res.solver or self.name
        if res.rounded is not None:
            res.rounded_objective = float(np.real(res.rounded.conj() @ prob.C @ res.rounded))
        return res

    @abstractmethod
    def _solve(self, prob: SyncProblem) -> SDPResult:
        """Backend hook: solve a validated synchronisation problem.

        Parameters
        ----------
        prob : SyncProblem
            Hermitian complex ``C`` ``(m, m)`` (symmetrised), sorted ``fixed_index`` and
            unit ``fixed_value`` (only given to backends with ``"fixed"``).

        Returns
        -------
        SDPResult
            ``status`` mapped to :class:`~polarinterp.status.SolveStatus`, the relaxed
            ``X`` and its ``objective``, the unit ``rounded`` ``z`` ``(m,)`` (fixed nodes
            exact: :func:`round_solution`), ``raw_status``; ``solver``, ``time`` and
            ``rounded_objective`` may be left for :meth:`solve` to fill in.
        """
