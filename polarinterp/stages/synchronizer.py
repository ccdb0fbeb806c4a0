r"""Synchronizer (§9, eq. 9): one global rotation per frame.

With :math:`z_k = e^{i\theta_0^{t_k}}` and frames :math:`v^k` from the Reconstructor,
minimise :math:`\sum_k \|z_k v^k - z_{k-1}v^{k-1}\|^2 = \text{const} - z^* C z`, i.e.
maximise :math:`z^* C z` with :math:`C_{k,k-1} = \langle v^k, v^{k-1}\rangle =
\sum_f \overline{v^k_f} v^{k-1}_f` (Hermitian, tridiagonal;
:func:`polarinterp.numerics.power_forms.chain_synchronization_matrix`, :math:`C = -M` in the
paper's notation), subject to :math:`|z_k| = 1` and :math:`z_0, z_n` prescribed by
the keyframes. Singer's relaxation (2011), the paper's form:

.. math::

    \min_{z, Z}\ \langle Z, M\rangle
    \quad\text{s.t.}\quad z_0, z_n \text{ prescribed},\ \operatorname{diag}(Z) = 1,\
    \begin{pmatrix} 1 & z^* \\ z & Z \end{pmatrix} \succeq 0, \tag{9}

then :math:`z_k \leftarrow z_k/|z_k|`. Alternatives: the eigenvector method (Singer
2011) and an exact solve for a chain with both ends fixed. For an
N-RoSy the pipeline builds :math:`C` from the N-th powers, so :math:`z_k` are
rotations of the power form; it takes the continuous N-th root.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.errors import InputError
from polarinterp.stages.base import Stage

__all__ = ["Synchronization", "SynchronizationProblem", "Synchronizer"]


@dataclass(frozen=True)
class SynchronizationProblem:
    """Input of :meth:`Synchronizer.synchronize` (same convention as the sdp backends).

    Attributes
    ----------
    C : ndarray of complex128, shape (m, m)
        Hermitian objective matrix, maximised (tridiagonal for a chain of frames).
    fixed_index : ndarray of int64, shape (p,)
        Frames whose rotation is prescribed (``[0, m-1]`` for two keyframes).
    fixed_value : ndarray of complex128, shape (p,)
        Their unit rotations.
    """

    C: NDArray[np.complex128]
    fixed_index: NDArray[np.int64]
    fixed_value: NDArray[np.complex128]

    def validate(self) -> None:
        """Check shapes, hermiticity and unit fixed values.

        Raises
        ------
        InputError
        """
        C = np.asarray(self.C)
        if C.ndim != 2 or C.shape[0] != C.shape[1]:
            raise InputError(f"synchronization: C must be square, got {C.shape}")
        # by blocks of rows: C is (n+1)² and a whole-matrix difference would be two more
        m = C.shape[0]
        step = max(1, (1 << 20) // max(m, 1))
        scale = asym = 0.0
        for i in range(0, m, step):
            rows = C[i : i + step]
            scale = max(scale, float(np.abs(rows).max(initial=0.0)))
            asym = max(asym, float(np.abs(rows - C[:, i : i + step].conj().T).max(initial=0.0)))
        if asym > 1e-9 * max(scale, 1e-300):
            raise InputError("synchronization: C must be Hermitian")
        idx = np.asarray(self.fixed_index)
        val = np.asarray(self.fixed_value)
        if idx.shape != val.shape or idx.ndim != 1:
            raise InputError("synchronization: fixed_index and fixed_value differ in shape")
        if idx.size and (idx.min() < 0 or idx.max() >= C.shape[0]):
            raise InputError("synchronization: fixed index out of range")
        if val.size and np.abs(np.abs(val) - 1).max() > 1e-9:
            raise InputError("synchronization: fixed values must have modulus 1")


@dataclass(frozen=True)
class Synchronization:
    """Output of :meth:`Synchronizer.synchronize`.

    Attributes
    ----------
    z : ndarray of complex128, shape (m,)
        Unit rotations, equal to the fixed values at the fixed indices.
    objective : float
        :math:`z^* C z` at the returned (normalised) ``z`` (maximised).
    status : str
        A :class:`~polarinterp.status.SolveStatus` value.
    solver : str
        Backend or algorithm.
    relaxation_gap : float
        For relaxations, relaxed optimum minus ``objective`` (``nan`` otherwise).
    """

    z: NDArray[np.complex128]
    objective: float
    status: str
    solver: str
    relaxation_gap: float = float("nan")


class Synchronizer(Stage):
    """Interface: solve (9) or an exact/spectral alternative.

    SDP implementations set ``backend_kind = "sdp"``.
    """

    stage: ClassVar[str] = "synchronizer"

    @abstractmethod
    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame.

        Parameters
        ----------
        problem : SynchronizationProblem
            Implementations call ``problem.validate()`` first.

        Returns
        -------
        Synchronization
        """
