r"""Sparse symmetric positive (semi)definite solves: "prepare once, solve many".

The problem
-----------
Given a sparse :math:`A \in \mathbb{K}^{n\times n}` (:math:`\mathbb{K}=\mathbb{R}`
symmetric, or :math:`\mathbb{C}` Hermitian) that is positive semidefinite, and
right-hand sides :math:`B \in \mathbb{K}^{n\times k}`, find :math:`X` with

.. math::

    (A_{FF} + \varepsilon I)\, X_F = B_F, \qquad X_P = 0,

where :math:`P` is the set of pinned indices (``pin``), :math:`F` the others and
:math:`\varepsilon \ge 0` the ``regularization``. Pinning fixes rows/columns of
:math:`X` to zero and ignores :math:`B_P`; for a connected cotan Laplacian, pinning
one vertex removes the constant null space (the solution then differs from the
mean-zero one by a constant, and is exact when :math:`\sum_i B_i = 0`).

An unpinned, unregularised singular :math:`A` is an error
(:class:`~polarinterp.errors.SolverError`): several solvers silently return one
arbitrary member of the affine solution space. :meth:`PoissonSolver.prepare`
detects a constant null vector (:math:`\|A\mathbf{1}\| \le 10^{-10}\|A\|\sqrt n`,
every Laplacian); direct backends also check their pivots / a probe solve, which
catches any other null space (e.g. a flat connection Laplacian).

A backend implements :meth:`PoissonSolver._factor` only; shapes, dtypes, pinning,
regularisation and singularity checks are done here once for all. One concept — the
``poisson`` backend kind: its problem, the prepared system, the outcome type and the
helpers every Poisson backend shares — hence one module.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np
import scipy.sparse as sp

from polarinterp.backend_kinds.base import Backend, is_builtin_code, third_party_errors
from polarinterp.errors import InputError, PluginError, SolverError
from polarinterp.status import SolveStatus
from polarinterp.usage import note

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Factor",
    "PoissonInfo",
    "PoissonSolver",
    "PreparedPoisson",
    "real_embedding",
]

#: Relative size of :math:`\|A\mathbf 1\|` below which ``A`` has the constant null vector.
CONSTANT_NULL_TOL = 1e-10


@dataclass
class PoissonInfo:
    r"""Outcome of one :meth:`PreparedPoisson.solve` call.

    Attributes
    ----------
    status : SolveStatus
        ``optimal`` when every column met the tolerance.
    raw_status : str
        The solver's own code(s), e.g. ``"info=0"`` per column.
    solver : str
        Backend name.
    residuals : ndarray, shape (k,)
        Relative residuals :math:`\|B_F - (A_{FF}+\varepsilon I)X_F\| / \|B_F\|` per column.
    iterations : ndarray of int, shape (k,)
        Iterations per column (``0`` for direct solvers).
    time : float
        Wall time of the solve in seconds.
    """

    status: SolveStatus
    raw_status: str
    solver: str
    residuals: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    iterations: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    time: float = 0.0


class Factor(Protocol):
    """What a backend's :meth:`PoissonSolver._factor` returns: one ``solve`` method.

    A direct factor may also have ``solve_unchecked(B) -> X`` (the same solutions without
    the residuals): :meth:`PreparedPoisson.solve` uses it for ``checked=False``.
    """

    def solve(self, B: NDArray) -> tuple[NDArray, PoissonInfo]:  # pragma: no cover - protocol
        """Solve the reduced system for a block of right-hand sides.

        Parameters
        ----------
        B : ndarray, shape (m, k)
            C-contiguous, in the dtype of the matrix the factor was built from (``m``
            free unknowns). A complex right-hand side of a real system arrives as
            ``2k`` real columns (real parts first). Read only: it may be a view of the
            caller's array (free unknowns in one range), so a backend must not write
            to it (tested for every backend).

        Returns
        -------
        X : ndarray, shape (m, k)
            The solutions.
        info : PoissonInfo
            ``status`` (``optimal`` only when every column met the backend's
            tolerance), ``raw_status``, ``solver``, ``residuals`` and ``iterations``
            of shape ``(k,)``, ``time``.
        """
        ...


def real_embedding(A: sp.spmatrix | sp.sparray) -> sp.csr_matrix:
    r"""Real symmetric :math:`2n\times 2n` embedding of a Hermitian matrix.

    .. math::

        A = A_r + i A_i \mapsto \begin{pmatrix} A_r & -A_i \\ A_i & A_r \end{pmatrix},

    so :math:`A x = b` with :math:`x = x_r + i x_i` becomes a real system in
    :math:`(x_r, x_i)`. The embedding is symmetric (:math:`A_i^\top = -A_i`) and
    PSD with every eigenvalue of :math:`A` doubled.
    """
    Ar = sp.csr_matrix(A.real)
    Ai = sp.csr_matrix(A.imag)
    return sp.bmat([[Ar, -Ai], [Ai, Ar]], format="csr")


class _EmbeddedFactor:
    """A real factor of :func:`real_embedding` ``(A)`` solving the Hermitian ``A``.

    ``solve(B)`` with complex ``B (m, k)`` solves the embedding for ``[B_r; B_i]`` and
    returns ``X_r + i X_i``; the residuals are the embedded system's per column (the
    same relative residual as the complex system's: the embedding is an isometry).
    """

    def __init__(self, inner: Factor, m: int, label: str = "poisson backend") -> None:
        self.inner, self.m, self.label = inner, m, label
        if hasattr(inner, "solve_unchecked"):
            self.solve_unchecked = self._solve_unchecked

    def _stack(self, B: NDArray) -> NDArray:
        return np.ascontiguousarray(np.vstack([B.real, B.imag]), dtype=np.float64)

    def _unstack(self, X2: NDArray, k: int) -> NDArray:
        if np.shape(X2) != (2 * self.m, k):  # the inner factor is a plugin's: named
            raise PluginError(
                f"{self.label}: its factor's solve returned shape {np.shape(X2)} for "
                f"right-hand sides of shape {(2 * self.m, k)} (the real embedding of a "
                "complex system)"
            )
        return X2[: self.m] + 1j * X2[self.m :]

    def solve(self, B: NDArray) -> tuple[NDArray, PoissonInfo]:
        X2, info = self.inner.solve(self._stack(B))
        return self._unstack(X2, B.shape[1]), info

    def _solve_unchecked(self, B: NDArray) -> NDArray:
        X2 = self.inner.solve_unchecked(self._stack(B))  # type: ignore[attr-defined]
        return self._unstack(X2, B.shape[1])


def _check_plugin_solution(solver: str, X: NDArray) -> None:
    """A third-party factor's solution is floating point (real or complex) and finite,
    or a :class:`PluginError` naming the backend (an integer or NaN solution was blamed on
    the keyframes or "the numerics" further on)."""
    label = f"poisson backend '{solver}': its factor's solve returned"
    if not np.issubdtype(X.dtype, np.inexact):
        raise PluginError(f"{label} dtype {X.dtype}, expected float64 (or complex128)")
    if not np.isfinite(X).all():
        at = np.unravel_index(int(np.argmin(np.isfinite(X))), X.shape)
        col = int(at[-1]) if X.ndim > 1 else 0
        raise PluginError(f"{label} {X[at]} in row {int(at[0])} (of the free unknowns), "
                          f"column {col}")  # fmt: skip


class PreparedPoisson:
    """A system prepared by :meth:`PoissonSolver.prepare`; call :meth:`solve` many times.

    Attributes
    ----------
    n : int
        Size of the full system.
    dtype : numpy dtype
        ``float64`` or ``complex128`` (of ``A``).
    free : ndarray of int, shape (m,)
        Unpinned indices.
    solver : str
        Backend name.
    setup_time : float
        Seconds spent in :meth:`PoissonSolver.prepare`.
    info : PoissonInfo or None
        Outcome of the last :meth:`solve`.
    """

    def __init__(
        self,
        factor: Factor,
        *,
        n: int,
        dtype: np.dtype,
        free: NDArray[np.int64],
        solver: str,
        setup_time: float,
        verify: sp.csr_matrix | None = None,
    ) -> None:
        self._factor = factor
        #: the reduced matrix, kept until the first solve is checked against it (a
        #: third-party backend's: its claimed residuals are verified once)
        self._verify = verify
        #: a third-party backend's factor: each solution is checked to be finite floats
        self._plugin = not is_builtin_code(getattr(factor, "inner", factor))
        self.n = n
        self.dtype = dtype
        self.free = free
        self.solver = solver
        self.setup_time = setup_time
        self.info: PoissonInfo | None = None
        # the free unknowns as one range [lo, hi) when they are (a pinned first or last
        # unknown, as the face Laplacian's): the reduced right-hand side is then a view,
        # and the solution is written back by slices, not gathered and scattered by index
        self._span: tuple[int, int] | None = None
        if 0 < free.size < n and bool(np.all(np.diff(free) == 1)):
            self._span = (int(free[0]), int(free[-1]) + 1)

    def solve(self, B: ArrayLike, *, checked: bool = True) -> NDArray:
        """Solve for one or many right-hand sides.

        Parameters
        ----------
        B : array_like, shape (n,) or (n, k)
            Real or complex right-hand side(s). A complex ``B`` with a real ``A``
            is solved as real and imaginary parts.
        checked : bool, default True
            ``False`` skips the residuals of a direct backend (its factor's
            ``solve_unchecked``; ``info.residuals`` are then NaN and only a non-finite
            solution is an error). The residual costs a quarter to a half of a
            back-substitution; callers that verify the factor once
            (:class:`polarinterp.mesh.factor.PinnedFactor`) or cannot use it (the heat
            method) skip it. Iterative backends always check.

        Returns
        -------
        X : ndarray, shape like ``B``
            Solutions; pinned entries are exactly 0. Complex if ``A`` or ``B`` is.

        Raises
        ------
        InputError
            Wrong shape or non-finite entries.
        SolverError
            An iterative backend did not converge (status ``iteration_limit``)
            or broke down; the message gives the worst residual.
        """
        Bn = np.asarray(B)
        if Bn.ndim not in (1, 2) or Bn.shape[0] != self.n:
            raise InputError(
                f"poisson backend '{self.solver}': right-hand side has shape {Bn.shape}, "
                f"expected ({self.n},) or ({self.n}, k)"
            )
        if not np.all(np.isfinite(Bn)):
            raise InputError(f"poisson backend '{self.solver}': right-hand side is not finite")
        vector = Bn.ndim == 1
        B2 = Bn.reshape(self.n, -1)
        note("poisson", self.solver, "solve")
        note("poisson", self.solver, "columns", B2.shape[1])
        span = self._span
        if self.free.size == self.n:
            Bf = B2
        elif span is not None:
            Bf = B2[span[0] : span[1]]  # a view (free is increasing: the same rows)
        else:
            Bf = B2[self.free]
        out_complex = np.iscomplexobj(Bn) or np.issubdtype(self.dtype, np.complexfloating)
        unchecked = None if checked else getattr(self._factor, "solve_unchecked", None)
        owner = getattr(self._factor, "inner", self._factor)  # an embedding's: the backend's
        with third_party_errors(owner, f"poisson backend '{self.solver}'", "solve"):
            if unchecked is not None:
                t0 = time.perf_counter()
                if np.iscomplexobj(Bf) and not np.issubdtype(self.dtype, np.complexfloating):
                    k = Bf.shape[1]
                    Br = np.ascontiguousarray(np.hstack([Bf.real, Bf.imag]), dtype=np.float64)
                    Xr = unchecked(Br)
                    Xf = Xr[:, :k] + 1j * Xr[:, k:]
                else:
                    Xf = unchecked(np.ascontiguousarray(Bf, dtype=self.dtype))
                ok = bool(np.isfinite(Xf).all())
                info = PoissonInfo(
                    status=SolveStatus.OPTIMAL if ok else SolveStatus.ERROR,
                    raw_status="unchecked" if ok else "unchecked: non-finite solution",
                    solver=self.solver,
                    residuals=np.full(B2.shape[1], np.nan),
                    iterations=np.zeros(B2.shape[1], dtype=np.int64),
                    time=time.perf_counter() - t0,
                )
            elif np.iscomplexobj(Bf) and not np.issubdtype(self.dtype, np.complexfloating):
                k = Bf.shape[1]
                Xr, info = self._factor.solve(
                    np.ascontiguousarray(np.hstack([Bf.real, Bf.imag]), dtype=np.float64)
                )
                Xf = Xr[:, :k] + 1j * Xr[:, k:]
                info.residuals = np.maximum(info.residuals[:k], info.residuals[k:])
                info.iterations = np.maximum(info.iterations[:k], info.iterations[k:])
            else:
                Xf, info = self._factor.solve(np.ascontiguousarray(Bf, dtype=self.dtype))
        if np.shape(Xf) != Bf.shape:  # a plugin's factor: named, not a broadcast error
            raise PluginError(
                f"poisson backend '{self.solver}': its factor's solve returned shape "
                f"{np.shape(Xf)} for right-hand sides of shape {Bf.shape}"
            )
        if self._plugin:  # a third-party factor's every solution: numbers, finite
            _check_plugin_solution(self.solver, Xf)
        if self._verify is not None and info.status is SolveStatus.OPTIMAL:
            self._check_first(Xf, Bf, info)
        self.info = info
        if info.status is not SolveStatus.OPTIMAL:
            worst = float(np.max(info.residuals)) if info.residuals.size else float("nan")
            raise SolverError(
                f"poisson backend '{self.solver}': solve returned status "
                f"'{info.status.value}' (raw: {info.raw_status}); worst relative "
                f"residual {worst:.3g}"
            )
        dtype = np.complex128 if out_complex else np.float64
        if self.free.size == self.n and Xf.dtype == dtype:
            X = Xf
        elif span is not None:  # the pinned rows 0, the others copied by slices
            X = np.empty((self.n, B2.shape[1]), dtype=dtype)
            X[: span[0]] = 0
            X[span[1] :] = 0
            X[span[0] : span[1]] = Xf
        else:
            X = np.zeros((self.n, B2.shape[1]), dtype=dtype)
            X[self.free] = Xf
        return X[:, 0] if vector else X


    def _check_first(self, Xf: NDArray, Bf: NDArray, info: PoissonInfo) -> None:
        """A third-party backend's first solve against the matrix: a solution that does
        not solve the system while its status says ``optimal`` is that backend's error,
        named here, not a wrong field further on."""
        A, self._verify = self._verify, None
        true = relative_residuals(A, Xf, Bf)
        claimed = np.nan_to_num(np.asarray(info.residuals, dtype=float), nan=0.0)
        if claimed.shape != true.shape:
            claimed = np.zeros_like(true)
        bad = np.flatnonzero(true > np.maximum(10.0 * claimed, 1e-6))
        if bad.size:
            c = int(bad[0])
            raise SolverError(
                f"poisson backend '{self.solver}': its solve returned status 'optimal' but its "
                f"solution's relative residual is {float(true[c]):.3g} (column {c}); the "
                "backend's solve is wrong"
            )


class PoissonSolver(Backend):
    """Abstract Poisson backend (``kind = "poisson"``).

    Capabilities used by this kind: ``"spd"`` (symmetric positive definite
    systems), ``"complex"`` (Hermitian systems natively; without it :meth:`prepare`
    solves them through the real embedding), ``"multi_rhs"`` (many columns at
    once, natively), ``"direct"`` (a factorisation), ``"iterative"``, ``"concurrent"``
    (:meth:`prepare` releases the GIL while it factorises, so a factorisation on a
    second thread overlaps Python work: a run then builds the mesh's factors in the
    background, :meth:`FactorCache.prefetch
    <polarinterp.mesh.factor_cache.FactorCache.prefetch>`; a backend that sets it must
    be safe to call from two threads at once — a subclass of a ``concurrent`` backend
    inherits the flag, so one that keeps per-call state on ``self`` must drop it).
    """

    kind: ClassVar[str] = "poisson"

    def prepare(
        self,
        A: sp.spmatrix | sp.sparray,
        *,
        pin: int | Sequence[int] | None = None,
        regularization: float = 0.0,
    ) -> PreparedPoisson:
        r"""Factor (or build the hierarchy of) ``A`` once.

        Parameters
        ----------
        A : scipy.sparse matrix, shape (n, n)
            Symmetric PSD real, or Hermitian PSD complex.
        pin : int or sequence of int, optional
            Indices whose unknowns are fixed to 0 (their rows and columns removed).
        regularization : float, default 0.0
            :math:`\varepsilon \ge 0` added to the diagonal: solves
            :math:`(A + \varepsilon I)X = B`.

        Returns
        -------
        PreparedPoisson

        Raises
        ------
        InputError
            ``A`` not square, not sparse, not finite, not symmetric/Hermitian, a
            bad pin index or a negative regularization.
        SolverError
            ``A`` is singular and neither ``pin`` nor ``regularization`` is given,
            or the factorisation failed.

        Notes
        -----
        A complex ``A`` for a backend without the ``"complex"`` capability is factorised
        as its real symmetric embedding (:func:`real_embedding`, twice the unknowns) and
        solved through it: every backend solves every system a stage asks for.
        """
        t0 = time.perf_counter()
        note("poisson", self.name, "prepare")
        if not sp.issparse(A):
            raise InputError(f"poisson backend '{self.name}': A must be a scipy.sparse matrix")
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise InputError(
                f"poisson backend '{self.name}': A must be square, got shape {A.shape}"
            )
        n = int(A.shape[0])
        is_complex = np.iscomplexobj(A.data) if hasattr(A, "data") else False
        A = sp.csr_matrix(A, dtype=np.complex128 if is_complex else np.float64)
        # a Hermitian system for a backend of real systems only: solved through its real
        # symmetric embedding (real_embedding), so every Poisson backend serves every stage
        embedded = is_complex and "complex" not in self.capabilities
        if not np.all(np.isfinite(A.data)):
            raise InputError(f"poisson backend '{self.name}': A has non-finite entries")
        scale = float(abs(A).max()) if A.nnz else 0.0
        if A.nnz and abs(A - A.conj().T).max() > 1e-10 * scale:
            raise InputError(
                f"poisson backend '{self.name}': A is not "
                f"{'Hermitian' if is_complex else 'symmetric'}"
            )
        if regularization < 0 or not np.isfinite(regularization):
            raise InputError(f"poisson backend '{self.name}': regularization must be >= 0")
        pins = np.unique(np.atleast_1d(np.asarray([] if pin is None else pin, dtype=np.int64)))
        if pins.size and (pins.min() < 0 or pins.max() >= n):
            raise InputError(f"poisson backend '{self.name}': pin index out of range [0, {n})")
        # a mask, not ``np.setdiff1d`` (which sorts: 0.29 s at 1M unknowns); the same
        # sorted indices
        keep = np.ones(n, dtype=bool)
        keep[pins] = False
        free = np.flatnonzero(keep).astype(np.int64, copy=False)
        Aff = A[free][:, free] if pins.size else A
        if regularization > 0:
            Aff = Aff + regularization * sp.identity(free.size, format="csr")
        Aff = sp.csr_matrix(Aff)
        guarded = pins.size == 0 and regularization == 0
        if guarded and n > 0:
            r = np.linalg.norm(A @ np.ones(n))
            if r <= CONSTANT_NULL_TOL * max(scale, 1e-300) * np.sqrt(n):
                raise SolverError(
                    f"poisson backend '{self.name}': A is singular (the constant vector is in its "
                    "null space, e.g. an unpinned Laplacian); pass pin=<vertex> or "
                    "regularization=<eps>"
                )
        with third_party_errors(self, f"poisson backend '{self.name}'", "factorisation"):
            if embedded:
                factor = _EmbeddedFactor(self._factor(real_embedding(Aff),
                                                      check_singular=guarded), Aff.shape[0],
                                         f"poisson backend '{self.name}'")  # fmt: skip
            else:
                factor = self._factor(Aff, check_singular=guarded)
        return PreparedPoisson(
            factor,
            n=n,
            dtype=np.dtype(np.complex128 if is_complex else np.float64),
            free=free,
            solver=self.name,
            setup_time=time.perf_counter() - t0,
            verify=None if is_builtin_code(self) else Aff,  # a plugin's first solve is checked
        )

    @abstractmethod
    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> Factor:
        """Backend hook: factorise (or build the hierarchy of) the reduced matrix.

        Parameters
        ----------
        A : csr_matrix, shape (m, m)
            The validated system with the pinned rows and columns removed and the
            regularisation added: symmetric PSD float64, or Hermitian complex128 (only
            for backends with ``"complex"``).
        check_singular : bool
            ``True`` when neither a pin nor a regularisation guards against a null
            space: raise :class:`SolverError` when the backend can tell ``A`` is
            singular (a zero pivot, an exploding probe solve: :func:`probe_singular`).

        Returns
        -------
        Factor
            An object whose ``solve(B) -> (X, PoissonInfo)`` solves for ``(m, k)``
            blocks (:class:`Factor`); :class:`PreparedPoisson` wraps it.
        """


def relative_residuals(A: sp.csr_matrix, X: NDArray, B: NDArray) -> NDArray[np.float64]:
    """Column-wise :math:`\\|B - AX\\| / \\|B\\|` (``0`` for zero columns), shape (k,)."""
    R = B - A @ X
    nb = np.linalg.norm(B, axis=0)
    nr = np.linalg.norm(R, axis=0)
    return np.where(nb > 0, nr / np.where(nb > 0, nb, 1.0), nr)


def probe_singular(A: sp.csr_matrix, solve: object, name: str) -> None:
    """Raise :class:`SolverError` if a probe solve shows ``A`` is (numerically) singular.

    Solves :math:`Ax=b` for a fixed random ``b`` and flags singularity when the
    residual is large or the lower bound :math:`\\kappa \\ge \\|A\\|\\|x\\|/\\|b\\|`
    on the condition number exceeds :math:`10^{12}`.
    """
    m = A.shape[0]
    if m == 0:
        return
    rng = np.random.default_rng(12345)
    b = rng.standard_normal((m, 1))
    if np.iscomplexobj(A.data):
        b = b + 1j * rng.standard_normal((m, 1))
    x = solve(b)  # type: ignore[operator]
    normA = float(abs(A).sum(axis=1).max())
    nb = float(np.linalg.norm(b))
    nx = float(np.linalg.norm(x))
    res = float(np.linalg.norm(b - A @ x)) / nb
    if not np.isfinite(nx) or res > 1e-6 or normA * nx / nb > 1e12:
        raise SolverError(
            f"poisson backend '{name}': A is singular or numerically singular (probe solve: "
            f"relative residual {res:.2g}, condition estimate {normA * nx / nb:.2g}); "
            "pass pin=<index> or regularization=<eps>"
        )


class IterativeFactor:
    """Column-by-column iterative solve shared by the CG and AMG backends.

    Parameters
    ----------
    A : csr_matrix, shape (m, m)
        The reduced system, used for true residuals.
    solve_one : callable ``(b, x0) -> (x, info, iterations)``
        One right-hand side (1-D, real or complex as the backend needs).
    name : str
        Backend name.
    tol : float
        Requested relative residual :math:`\\|b - Ax\\|/\\|b\\|`.
    embed : bool
        Solve complex ``A`` through :func:`real_embedding` (``solve_one`` sees
        real vectors of length ``2m``).

    Notes
    -----
    A column counts as converged when the solver's ``info`` is 0 *and* its true
    relative residual is at most ``10 * tol`` (recursive residuals drift).
    """

    def __init__(
        self,
        A: sp.csr_matrix,
        solve_one: object,
        *,
        name: str,
        tol: float,
        embed: bool = False,
    ) -> None:
        self._A = A
        self._solve_one = solve_one
        self._name = name
        self._tol = tol
        self._embed = embed

    def solve(self, B: NDArray) -> tuple[NDArray, PoissonInfo]:
        from polarinterp.status import from_iterative_info

        t0 = time.perf_counter()
        m, k = B.shape
        X = np.zeros_like(B)
        infos: list[int] = []
        iters = np.zeros(k, dtype=np.int64)
        for j in range(k):
            b = B[:, j]
            if not np.any(b):
                infos.append(0)
                continue
            if self._embed:
                br = np.concatenate([b.real, b.imag])
                xr, info, it = self._solve_one(br)  # type: ignore[operator]
                X[:, j] = xr[:m] + 1j * xr[m:]
            else:
                X[:, j], info, it = self._solve_one(b)  # type: ignore[operator]
            infos.append(int(info))
            iters[j] = it
        res = relative_residuals(self._A, X, B)
        status = SolveStatus.OPTIMAL
        for info, r in zip(infos, res, strict=True):
            st = from_iterative_info(info)
            if st is SolveStatus.OPTIMAL and not (r <= 10 * self._tol):
                st = SolveStatus.ITERATION_LIMIT if np.isfinite(r) else SolveStatus.ERROR
            if st is not SolveStatus.OPTIMAL:
                status = st
                if st is SolveStatus.ERROR:
                    break
        raw = ",".join(f"info={i}" for i in sorted(set(infos)))
        return X, PoissonInfo(
            status=status,
            raw_status=raw,
            solver=self._name,
            residuals=res,
            iterations=iters,
            time=time.perf_counter() - t0,
        )
