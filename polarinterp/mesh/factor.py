"""Factorise a singular PSD system once, with pinned unknowns, through a Poisson backend.

The mesh core needs a handful of Poisson solves (``Δ0`` and the face Laplacians) that
are factorised once per mesh and reused for every field and frame. They go through the
swappable :class:`polarinterp.backend_kinds.poisson.PoissonSolver` backends
(:func:`poisson_backends`, the built-in ones in preference order); the default is
:func:`default_poisson`, the first available: ``scipy-metis`` when pymetis is installed,
else ``cholespy``, else ``scipy-direct`` — the same rule a run config's default follows
(see ``docs/backends.md`` for the measurements). :func:`solve_poisson` is the one-shot
form of the stateful :class:`PinnedFactor`. Clamped cotan
weights can make ``Δ0`` ill-conditioned and the polar round trip needs residuals near
machine precision, so each solve checks its componentwise backward error and adds
iterative refinement only where that is above the rounding level
(:meth:`PinnedFactor.solve`); a well-conditioned direct solve is one back-substitution.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from polarinterp.backend_kinds.poisson import PoissonSolver
from polarinterp.errors import PluginError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PinnedFactor",
    "default_poisson",
    "poisson_backend",
    "poisson_backends",
    "resolve_poisson",
    "solve_poisson",
]


def poisson_backends() -> tuple[type[PoissonSolver], ...]:
    """The built-in Poisson backend classes, in preference order (direct ones first).

    The order is the default rule everywhere: :func:`default_poisson` takes the first
    available, and :data:`polarinterp.backends.BUILTIN_BACKENDS` lists them so.
    """
    from polarinterp.backends.poisson_amg import AMGRugeStuben, AMGSmoothedAggregation
    from polarinterp.backends.poisson_cg import ConjugateGradient, ConjugateGradientAMG
    from polarinterp.backends.poisson_cholespy import Cholespy
    from polarinterp.backends.poisson_scipy import ScipyDirect, ScipyMetis

    return (
        ScipyMetis,
        Cholespy,
        ScipyDirect,
        AMGSmoothedAggregation,
        AMGRugeStuben,
        ConjugateGradient,
        ConjugateGradientAMG,
    )


def poisson_backend(name: str) -> type[PoissonSolver]:
    """The built-in Poisson backend class ``name`` (a :class:`PluginError` if unknown)."""
    for cls in poisson_backends():
        if cls.name == name:
            return cls
    names = ", ".join(c.name for c in poisson_backends())
    raise PluginError(f"unknown poisson backend {name!r} — choose one of: {names}")


def default_poisson() -> PoissonSolver:
    """The first available direct backend of :func:`poisson_backends`."""
    for cls in poisson_backends():
        if "direct" in cls.capabilities and cls.available():
            return cls()
    raise AssertionError("scipy-direct is always available")  # pragma: no cover


def resolve_poisson(poisson: PoissonSolver | str | None) -> PoissonSolver:
    """A backend instance from an instance, a built-in name, or ``None`` (the default)."""
    if poisson is None:
        return default_poisson()
    if isinstance(poisson, str):
        return poisson_backend(poisson)()
    return poisson


def solve_poisson(
    A: sp.spmatrix | sp.sparray,
    B: ArrayLike,
    backend: str | PoissonSolver | None = None,
    *,
    pin: int | Sequence[int] | None = None,
    regularization: float = 0.0,
    options: dict | None = None,
) -> NDArray:
    r"""One-shot :math:`(A_{FF}+\varepsilon I)X_F = B_F`, :math:`X_P=0`.

    Parameters
    ----------
    A : scipy.sparse matrix, shape (n, n)
        Symmetric / Hermitian PSD.
    B : array_like, shape (n,) or (n, k)
    backend : str or PoissonSolver, optional
        A built-in Poisson backend's name (:func:`poisson_backends`) or an instance;
        default :func:`default_poisson`.
    pin, regularization
        See :meth:`PoissonSolver.prepare`.
    options : dict, optional
        The backend's options.

    Returns
    -------
    X : ndarray, shape like ``B``
    """
    if isinstance(backend, str):
        solver = poisson_backend(backend)(options)
    elif backend is None:
        solver = type(default_poisson())(options)
    else:
        solver = backend
    return solver.prepare(A, pin=pin, regularization=regularization).solve(B)


class PinnedFactor:
    """``A x = b`` with the unknowns in ``pinned`` fixed to zero, factorised once.

    Each :meth:`solve` is one back-substitution plus, only where the residual asks for
    it, iterative refinement (see :meth:`solve` for the criterion); on a direct backend
    the residual is computed until one solve has shown the factorisation at the target
    (``check``).

    Parameters
    ----------
    A : (n, n) sparse, symmetric positive semi-definite
        Its kernel must be spanned by vectors supported on ``pinned`` plus the
        constraint ``x[pinned] = 0`` (e.g. a connected Laplacian with one pin).
    pinned : (k,) int
        Unknowns fixed to zero (their rows of ``b`` are ignored).
    poisson : PoissonSolver, optional
        Backend (default :func:`default_poisson`).
    refine : int
        Maximum steps of iterative refinement per solve (``0``: none).
    check : {"first", "always"}
        When to compute the backward error (and refine): on every solve, or — the
        default — on every solve until one has met :attr:`omega_tol` in every column
        without refinement, for a direct backend only. The componentwise backward error
        of a direct solve is a property of the factorisation (4–50 ``eps`` on 10k–100k
        unknowns, measured), not of the right-hand side; where it is above the target
        (a clamped, ill-conditioned ``Δ0``) every solve keeps checking and refining. An
        iterative backend is always checked. After verification a solve is one
        back-substitution without residuals (``checked=False``,
        :meth:`~polarinterp.backend_kinds.poisson.PreparedPoisson.solve`): the check cost
        as much as the solve itself (two sparse products with ``A`` and ``|A|`` and six
        passes over the right-hand sides).

    Attributes
    ----------
    omega_tol : float
        Refinement target for the componentwise backward error,
        ``OMEGA_TOL_EPS · eps`` (``eps`` the float64 machine epsilon; 64).
    backward_error : ndarray of float or None
        Componentwise backward error per column of the last :meth:`solve`.
    refinements : int
        Refinement steps (back-substitutions beyond the first) of the last :meth:`solve`.
    direct : bool
        The backend is a direct factorisation (capability ``"direct"``): a solve with
        ``refine=0`` is one back-substitution, the same as the first step of a refined
        solve. An iterative backend's solve is only as close as its tolerance (``cg``:
        1e-8 relative), whatever ``refine`` asks.
    verified : bool
        A solve met :attr:`omega_tol` without refinement on a direct backend, or started
        at rounding level (:attr:`FLOOR_OMEGA`); with ``check="first"`` later solves skip
        the check.
    """

    #: Refine while the componentwise backward error exceeds this multiple of ``eps``.
    OMEGA_TOL_EPS: float = 64.0
    #: A direct factor whose first back-substitution leaves a backward error above
    #: :attr:`omega_tol` but below this (≈ 45000 eps: rounding level on 10⁵–10⁶
    #: unknowns) is refined on that solve and trusted afterwards (:attr:`verified`); a
    #: factor that needs refinement (a clamped, ill-conditioned ``Δ0``) starts orders of
    #: magnitude above and keeps checking. Measured first ω (``scipy-metis``, the
    #: ``configs/large.yaml`` runs): ``Δ0`` 1.5e-13 at 50k vertices, 7.4e-13 at 500k;
    #: the face Laplacian on eq. 8's right-hand sides 5e-14 at 100k faces, 1.7–1.9e-12 at
    #: 1M — one refinement step takes either to 3e-16. At 1e-12 the 1M-face face
    #: Laplacian was never trusted: every block of eq. 8 paid two back-substitutions and
    #: two residuals (11 s of the 1M × 50 run).
    FLOOR_OMEGA: float = 1e-11
    #: Columns whose backward error verifies a direct factor on its first wide solve
    #: (``check="first"``; the others of that solve are then not checked: NaN in
    #: :attr:`backward_error`).
    PROBE_COLUMNS: int = 4
    #: Right-hand sides wider than this many bytes of ``complex128`` columns are solved in
    #: chunks of columns (:meth:`_solve_chunked`): a solve's temporaries — the reduced
    #: right-hand side, the solution, the residual and its denominators — are each as
    #: large as ``b``; at 500k vertices × 199 frames (eq. 6) they took gigabytes.
    CHUNK_BYTES: int = 256 << 20

    def __init__(
        self,
        A: sp.spmatrix,
        pinned: np.ndarray,
        poisson: PoissonSolver | None = None,
        refine: int = 3,
        check: str = "first",
    ) -> None:
        if check not in ("first", "always"):
            raise ValueError(f"PinnedFactor check must be 'first' or 'always', got {check!r}")
        self.n = A.shape[0]
        pins = np.unique(np.asarray(pinned, dtype=np.int64))
        keep = np.ones(self.n, dtype=bool)
        keep[pins] = False
        self.keep = np.flatnonzero(keep)
        self._A = sp.csr_matrix(A)
        # x[pinned] = 0, so only the kept block enters the residual of the kept rows
        self._Akk = sp.csr_matrix(self._A[self.keep][:, self.keep])
        self._absAkk = abs(self._Akk)
        backend = poisson or default_poisson()
        self._prepared = backend.prepare(self._A, pin=pins)
        self.refine = refine
        self.check = check
        self._direct = "direct" in getattr(backend, "capabilities", ())
        self.verified = False
        self.solver = self._prepared.solver
        self.omega_tol = self.OMEGA_TOL_EPS * float(np.finfo(np.float64).eps)
        self.backward_error: np.ndarray | None = None
        self.refinements = 0

    @property
    def direct(self) -> bool:
        """Whether the backend is a direct factorisation (see the class notes)."""
        return self._direct

    def _solve_chunked(self, b: np.ndarray, refine: int | None, width: int) -> np.ndarray:
        """:meth:`solve` of a wide ``b`` ``width`` columns at a time (see :data:`CHUNK_BYTES`).

        Every column's solution, refinement and backward error are those of the whole
        solve (they are per column); a probe that verifies the factor on the first chunk
        spares the later chunks their residuals, as it would in one solve.
        """
        first = self.solve(b[:, :width], refine)
        X = np.empty(b.shape, dtype=first.dtype)
        X[:, :width] = first
        omegas = [self.backward_error]
        steps = self.refinements
        for j in range(width, b.shape[1], width):
            X[:, j : j + width] = self.solve(b[:, j : j + width], refine)
            omegas.append(self.backward_error)
            steps = max(steps, self.refinements)
        self.refinements = steps
        known = [o for o in omegas if o is not None]
        self.backward_error = None
        if known:
            self.backward_error = np.full(b.shape[1], np.nan)
            for k, o in enumerate(omegas):
                if o is not None:
                    self.backward_error[k * width : k * width + o.size] = o
        return X

    def _residual(self, xk: np.ndarray, bk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``r = b − A x`` on the kept rows and the backward error ω per column.

        ``ω_j = max_i |r_ij| / (|A| |x| + |b|)_ij`` (Oettli–Prager), with ``0/0 = 0``
        (a row with a zero denominator has an exactly zero residual).
        """
        r = bk - self._Akk @ xk
        den = self._absAkk @ np.abs(xk) + np.abs(bk)
        num = np.abs(r)
        ratio = np.divide(num, den, out=np.zeros(num.shape), where=den > 0)
        # a nonzero residual over a zero denominator cannot happen in exact arithmetic;
        # treat it as not converged rather than dividing by zero
        ratio[(den <= 0) & (num > 0)] = np.inf
        return r, ratio.max(axis=0, initial=0.0)

    def solve(self, b: np.ndarray, refine: int | None = None) -> np.ndarray:
        """Solve for one ``(n,)`` or many ``(n, k)`` right-hand sides.

        ``refine`` overrides the instance's maximum number of refinement steps for this
        call (``0`` for a preconditioner application, where accuracy buys nothing: then
        neither the residual nor ``backward_error`` is computed).

        After the first back-substitution, the componentwise (Oettli–Prager) backward
        error of each column,

        ``ω = max_i |b − A x|_i / (|A| |x| + |b|)_i``  (kept rows and columns only;
        ``|A|`` elementwise, formed once at construction),

        decides whether to refine: while ``ω > omega_tol`` (``64 · eps`` ≈ 1.4e-14) and
        ``ω`` keeps decreasing, up to ``refine`` times, the columns still above the
        target are corrected with one more back-substitution of their residual
        ``x += A⁻¹ r`` (all such columns in one multi-right-hand-side solve). A correction
        that does not decrease ``ω`` is discarded and that column stops. The rounding
        error of ``r`` itself is a few ``eps`` per row, and a sparse direct solve leaves
        ``ω`` at 4–50 ``eps`` on 10k–100k unknowns (measured): refining that to the
        floor cannot improve the forward error much (it stays ``≈ cond · eps`` with the
        same factorisation) but doubled the cost of every solve at 100k faces (eq. 8 on a
        100k-face torus: 10 backend calls instead of 5). What refinement is for — a
        clamped, ill-conditioned ``Δ0`` or an inexact (iterative) backend — leaves ``ω``
        orders of magnitude above the target. Complex ``b`` (``|·|`` is the modulus) and
        zero columns (``ω = 0``)
        are handled alike.
        """
        b = np.asarray(b)
        width = max(self.PROBE_COLUMNS + 1, self.CHUNK_BYTES // (16 * max(self.n, 1)))
        if b.ndim == 2 and b.shape[1] > width:
            return self._solve_chunked(b, refine, width)
        steps = self.refine if refine is None else int(refine)
        trusted = self.verified and self.check == "first"
        probe = (
            not trusted and steps > 0 and self.check == "first" and self._direct
            and b.ndim == 2 and b.shape[1] > self.PROBE_COLUMNS
        )  # fmt: skip
        x = self._prepared.solve(b, checked=not (trusted or probe or steps == 0))
        self.refinements = 0
        if steps == 0 or trusted:  # no refinement asked, or a verified factor: no residual
            self.backward_error = None
            return x
        vector = x.ndim == 1
        X = x.reshape(self.n, -1)
        B2 = b.reshape(self.n, -1)
        if probe:
            # verification: the backward error of a few non-zero columns first
            nz = np.flatnonzero(np.any(B2 != 0, axis=0))[: self.PROBE_COLUMNS]
            _, om = self._residual(X[:, nz][self.keep], B2[:, nz][self.keep])  # 4 columns
            if nz.size and np.all(om <= self.omega_tol):
                self.verified = True
                self.backward_error = np.full(X.shape[1], np.nan)
                self.backward_error[nz] = om
                return X[:, 0] if vector else X
        Bk = B2[self.keep]
        R, omega = self._residual(X[self.keep], Bk)
        active = np.flatnonzero(omega > self.omega_tol)
        if active.size == 0 and self._direct and np.any(omega > 0):
            self.verified = True  # a non-trivial solve at the target: trust the factor
        first_omega = float(omega.max(initial=0.0))
        for _ in range(steps):
            if active.size == 0:
                break
            rhs = np.zeros((self.n, active.size), dtype=R.dtype)
            rhs[self.keep] = R[:, active]
            d = self._prepared.solve(rhs)
            self.refinements += 1
            X_new = X[:, active] + d
            R_new, omega_new = self._residual(X_new[self.keep], Bk[:, active])
            better = omega_new < omega[active]
            cols = active[better]
            if X.dtype != X_new.dtype:
                X = X.astype(X_new.dtype)
            X[:, cols] = X_new[:, better]
            if R.dtype != R_new.dtype:
                R = R.astype(R_new.dtype)
            R[:, cols] = R_new[:, better]
            omega[cols] = omega_new[better]
            active = cols[omega[cols] > self.omega_tol]
        if (
            self._direct and self.check == "first" and self.refinements > 0
            and first_omega <= self.FLOOR_OMEGA
        ):  # fmt: skip
            # Large systems: a direct solve's first ω sits above omega_tol at rounding
            # level (hundreds of eps at 10⁵–10⁶ unknowns) where one refinement step buys
            # no accuracy that matters: trust the factor from now on rather than pay two
            # back-substitutions and two residuals for every later solve.
            self.verified = True
        self.backward_error = omega
        return X[:, 0] if vector else X
