r"""The eigenpair of :math:`A x = \lambda M x` nearest a shift, by shift-invert Lanczos.

For Hermitian :math:`A` and a positive diagonal :math:`M`, Lanczos on
:math:`OP = (A - \sigma M)^{-1} M` in the :math:`M` inner product, with full
reorthogonalisation (twice, classical Gram–Schmidt), one solve per step, and a
convergence test *after every step*: the Ritz pair :math:`(\theta, x)` of the largest
Ritz value is accepted when ARPACK's own criterion holds,
:math:`\beta_j\,|y_j| \le \mathrm{tol}\,|\theta|` (:math:`\beta_j` the last Lanczos
coefficient, :math:`y_j` the last entry of the Ritz vector in the Krylov basis).

Why not ``scipy.sparse.linalg.eigsh`` (ARPACK): for one eigenvector ARPACK builds
``ncv = 20`` Krylov vectors before it looks at convergence, i.e. 20 solves at the
least; the smoothest-field design reaches ARPACK's tolerance in about 10 here (the
100k- and 1M-face tori; ``benchmarks/results/scaling.md``), and a solve with the complex
factor of 1M faces is ~0.6 s. Where Lanczos has not converged in ``max_steps`` the
caller falls back to ARPACK (restarted, so it keeps its memory bounded).

Phase: the Krylov basis is a real polynomial of :math:`OP` applied to the start vector
:math:`v_0`, so the Ritz vector has :math:`\langle v_0, x\rangle_M` real; its sign is
made positive. The result is the unit eigenvector nearest the start vector — on a
multiple eigenvalue, the normalised projection of :math:`v_0` onto its eigenspace.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["shift_invert_lanczos"]


def shift_invert_lanczos(
    solve: Callable[[NDArray], NDArray],
    mass: NDArray[np.float64],
    v0: NDArray,
    *,
    tol: float = 1e-10,
    max_steps: int = 32,
) -> tuple[float, NDArray] | None:
    r"""Largest eigenpair of :math:`OP = (A - \sigma M)^{-1} M`, or ``None``.

    Parameters
    ----------
    solve : callable
        ``b (n,) -> (A - σM)⁻¹ b``.
    mass : ndarray, shape (n,)
        The diagonal of :math:`M`, positive.
    v0 : ndarray, shape (n,)
        Start vector (not zero); real or complex like the solves.
    tol : float
        ARPACK's relative tolerance on the Ritz value (see the module notes).
    max_steps : int
        Solves at most; ``None`` when not converged by then (``max_steps + 1`` vectors
        of length ``n`` are held).

    Returns
    -------
    (theta, x) or None
        :math:`\theta` the Ritz value of :math:`OP` (the eigenvalue of the pencil is
        :math:`\sigma + 1/\theta`) and :math:`x` shape (n,), :math:`\|x\|_M = 1`,
        :math:`\langle v_0, x\rangle_M > 0`.
    """
    n = v0.shape[0]
    dtype = np.result_type(v0.dtype, np.float64)
    m = np.asarray(mass, dtype=np.float64)
    V = np.empty((max_steps + 1, n), dtype=dtype)
    V[0] = v0 / np.sqrt(np.vdot(v0, m * v0).real)
    alpha: list[float] = []
    beta: list[float] = []
    for j in range(max_steps):
        w = solve(m * V[j])
        basis = V[: j + 1]
        for sweep in range(2):  # Gram–Schmidt twice: orthogonal to rounding
            # c_k = ⟨V_k, w⟩_M, conjugating the one vector rather than the basis (a copy
            # of (j+1, n) per sweep)
            c = np.conj(basis @ np.conj(m * w))
            w = w - c @ basis
            if sweep == 0:
                alpha.append(float(c[j].real))
        b = float(np.sqrt(np.vdot(w, m * w).real))
        T = np.diag(alpha) + np.diag(beta, 1) + np.diag(beta, -1)
        theta_all, Y = np.linalg.eigh(T)
        theta, y = float(theta_all[-1]), Y[:, -1]
        if b * abs(y[-1]) <= tol * abs(theta) or b == 0.0:
            x = y.astype(dtype) @ basis
            x /= np.sqrt(np.vdot(x, m * x).real)
            if np.vdot(v0, m * x).real < 0:
                x = -x
            return theta, x
        beta.append(b)
        V[j + 1] = w / b
    return None
