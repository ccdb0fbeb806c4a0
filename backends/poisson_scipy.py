r"""Direct sparse LU of :math:`A` with scipy's SuperLU (``scipy.sparse.linalg.splu``).

Solves :math:`(A_{FF}+\varepsilon I)X_F = B_F` (see :mod:`polarinterp.backend_kinds.poisson`)
by one LU factorisation in :meth:`~polarinterp.backend_kinds.poisson.PoissonSolver.prepare`
and back-substitution per solve; real and complex Hermitian systems alike.

For symmetric matrices the default ordering ``permc_spec="MMD_AT_PLUS_A"`` (minimum
degree on :math:`A^\top + A`) with ``diag_pivot_thresh=0`` (keep the symmetric
pivot order, no partial pivoting) is faster to factor than SuperLU's default
``COLAMD`` with threshold pivoting — see ``docs/backends.md`` for the measurement.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.poisson import (
    PoissonInfo,
    PoissonSolver,
    PreparedPoisson,
    probe_singular,
    relative_residuals,
)
from polarinterp.errors import SolverError
from polarinterp.mesh.orderings import OrderingStore, matrix_graph
from polarinterp.status import SolveStatus

__all__ = ["ScipyDirect", "ScipyMetis", "metis_ordering"]


class ScipyDirectOptions(BaseModel):
    """Options of :class:`ScipyDirect`.

    Attributes
    ----------
    permc_spec : {"MMD_AT_PLUS_A", "COLAMD", "MMD_ATA", "NATURAL"}
        SuperLU column ordering.
    diag_pivot_thresh : float in [0, 1]
        Threshold for partial pivoting; ``0`` keeps the diagonal pivots (safe for SPD).
    symmetric_mode : bool
        SuperLU's ``SymmetricMode`` option. Needed with ``diag_pivot_thresh=0``:
        without it that combination measured ~70x *slower* to factor here
        (scipy 1.17), with it ~1.5x faster than the default (docs/backends.md).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    permc_spec: Literal["MMD_AT_PLUS_A", "COLAMD", "MMD_ATA", "NATURAL"] = "MMD_AT_PLUS_A"
    diag_pivot_thresh: float = Field(0.0, ge=0.0, le=1.0)
    symmetric_mode: bool = True


#: Systems with at least this many unknowns are factorised and solved with one BLAS
#: thread (:func:`one_blas_thread`).
ONE_BLAS_THREAD_MIN = 20_000
_CONTROLLER: object | None = None
_LIMITER: object | None = None
_DEPTH = 0
_BLAS_LOCK = threading.Lock()
#: Columns per multi-column SuperLU solve (:meth:`_LUFactor.solve_unchecked`).
NATIVE_COLUMNS = 16


@contextmanager
def one_blas_thread(n: int) -> Iterator[None]:
    """Limit BLAS to one thread while SuperLU works on a system of ``n`` unknowns.

    SuperLU's supernodal kernels call BLAS on small blocks; OpenBLAS's threads then
    spin-wait for one another whenever the cores are shared (another process, or the
    other core busy), and the factorisation slows down many times over. Measured on the
    1M-face connection Laplacian (complex, 2 cores, load ≈ 4): factorisation 93 s with
    OpenBLAS's 2 threads vs 14 s with one, a solve 1.8 s vs 0.52 s; the real face
    Laplacian 7.3 s either way. Below :data:`ONE_BLAS_THREAD_MIN` unknowns the limit is
    not set (its ~1 ms per call would show on small solves).

    The limit is process-wide (BLAS has one thread pool), so it is counted: blocks
    entered by several threads at once (a factorisation built in the background,
    :meth:`FactorCache.prefetch <polarinterp.mesh.factor_cache.FactorCache.prefetch>`,
    while another is solved) set it on the first entry and restore the original
    limits on the last exit.
    """
    global _CONTROLLER, _LIMITER, _DEPTH
    if n < ONE_BLAS_THREAD_MIN:
        yield
        return
    from threadpoolctl import ThreadpoolController

    with _BLAS_LOCK:
        if _CONTROLLER is None:
            _CONTROLLER = ThreadpoolController()
        if _DEPTH == 0:
            _LIMITER = _CONTROLLER.limit(limits=1, user_api="blas")  # type: ignore[attr-defined]
        _DEPTH += 1
    try:
        yield
    finally:
        with _BLAS_LOCK:
            _DEPTH -= 1
            if _DEPTH == 0 and _LIMITER is not None:
                _LIMITER.restore_original_limits()
                _LIMITER = None


class _LUFactor:
    def __init__(self, A: sp.csr_matrix, lu: object, name: str) -> None:
        self._A = A
        self._lu = lu
        self._name = name

    def solve_unchecked(self, B: NDArray) -> NDArray:
        """The solutions without residuals (:meth:`PreparedPoisson.solve`, ``checked=False``).

        From :data:`ONE_BLAS_THREAD_MIN` unknowns on, SuperLU's own multi-column solve,
        :data:`NATIVE_COLUMNS` columns at a time (with one BLAS thread: per column 0.08 s
        vs 0.2 s one by one on the 1M-face face Laplacian at 8 columns, 0.005–0.008 s vs
        0.011–0.016 s at 100k faces); below, column by column (with BLAS's threads the
        multi-column solve measured 2–4× slower: 25k-vertex Laplacian, 50 columns:
        1.48 s vs 0.34 s).
        """
        X = np.empty_like(B)
        n, k = B.shape
        with one_blas_thread(n):
            if n >= ONE_BLAS_THREAD_MIN and k > 1:
                for j in range(0, k, NATIVE_COLUMNS):
                    blk = np.asfortranarray(B[:, j : j + NATIVE_COLUMNS])
                    X[:, j : j + NATIVE_COLUMNS] = self._lu.solve(blk)  # type: ignore[attr-defined]
                return X
            for j in range(k):
                X[:, j] = self._lu.solve(np.ascontiguousarray(B[:, j]))  # type: ignore[attr-defined]
        return X

    def solve(self, B: NDArray) -> tuple[NDArray, PoissonInfo]:
        t0 = time.perf_counter()
        X = self.solve_unchecked(B)
        res = relative_residuals(self._A, X, B)
        ok = bool(np.all(np.isfinite(res)))
        return X, PoissonInfo(
            status=SolveStatus.OPTIMAL if ok else SolveStatus.ERROR,
            raw_status="superlu" if ok else "superlu: non-finite solution",
            solver=self._name,
            residuals=res,
            iterations=np.zeros(B.shape[1], dtype=np.int64),
            time=time.perf_counter() - t0,
        )


class ScipyDirect(PoissonSolver):
    """Sparse LU (SuperLU via ``scipy.sparse.linalg.splu``); always available.

    Capabilities: ``spd``, ``complex``, ``multi_rhs``, ``direct``, ``concurrent`` (scipy's
    SuperLU factorises without holding the GIL: measured two 160k-unknown factorisations
    in two threads 1.35 s against 2.04 s one after the other). No optional module.
    """

    name: ClassVar[str] = "scipy-direct"
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {"spd", "complex", "multi_rhs", "direct", "concurrent"}
    )
    requires: ClassVar[tuple[str, ...]] = ("scipy",)
    extra: ClassVar[str | None] = "scipy"
    Options: ClassVar[type[BaseModel]] = ScipyDirectOptions
    options: ScipyDirectOptions

    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> _LUFactor:
        lu = self._splu(A, self.options.permc_spec, self.options.symmetric_mode, check_singular)
        if check_singular and A.shape[0]:
            probe_singular(A, lu.solve, self.name)
        return _LUFactor(A, lu, self.name)

    def _splu(self, A: sp.spmatrix, permc_spec: str, symmetric: bool, check: bool) -> object:
        """SuperLU of ``A``; :class:`SolverError` when it fails or (``check``) a pivot is ~0."""
        from scipy.sparse.linalg import splu

        try:
            with one_blas_thread(A.shape[0]):
                lu = splu(
                    sp.csc_matrix(A),
                    permc_spec=permc_spec,
                    diag_pivot_thresh=self.options.diag_pivot_thresh,
                    options={"SymmetricMode": symmetric},
                )
        except RuntimeError as err:  # "Factor is exactly singular"
            raise SolverError(
                f"poisson backend '{self.name}': LU factorisation failed: {err}; if A is an "
                "unpinned Laplacian pass pin=<index> or regularization=<eps>"
            ) from err
        if check and A.shape[0]:
            d = np.abs(lu.U.diagonal())
            if d.min() <= 1e-13 * d.max():
                raise SolverError(
                    f"poisson backend '{self.name}': A is singular (smallest LU pivot "
                    f"{d.min():.2g} vs largest {d.max():.2g}); pass pin=<index> or "
                    "regularization=<eps>"
                )
        return lu


class _PermutedLU:
    """``A = P_ᵀ (LU) P``: SuperLU of the symmetrically permuted matrix, natural order."""

    def __init__(self, lu: object, perm: NDArray[np.int64]) -> None:
        self._lu = lu
        self.perm = perm
        # no reference to ``lu.U``: scipy builds that CSC copy of the factor on every
        # access, and keeping it doubled the resident size of every METIS factor

    def solve(self, b: NDArray) -> NDArray:
        x = np.empty_like(b)
        bp = b[self.perm]
        bp = np.asfortranarray(bp) if bp.ndim == 2 else np.ascontiguousarray(bp)
        with one_blas_thread(b.shape[0]):
            x[self.perm] = self._lu.solve(bp)  # type: ignore[attr-defined]
        return x


#: The whole system :meth:`ScipyMetis.prepare` is preparing, per thread.
_WHOLE = threading.local()


class ScipyMetis(ScipyDirect):
    """SuperLU after a METIS nested-dissection ordering (pymetis); fastest direct here.

    The symmetric permutation comes from ``pymetis.nested_dissection`` on the matrix
    graph; SuperLU then factors the permuted matrix in natural order with
    ``SymmetricMode`` and no pivoting. Measured on a 655k-vertex sphere Laplacian:
    ordering 5.1 s + factor 5.8 s, against 34 s for cholespy (AMD) and more for
    ``MMD_AT_PLUS_A`` (``docs/backends.md``). Options as :class:`ScipyDirect`
    (``permc_spec`` is ignored: the ordering is METIS's).
    """

    name: ClassVar[str] = "scipy-metis"
    requires: ClassVar[tuple[str, ...]] = ("scipy", "pymetis")
    extra: ClassVar[str | None] = "fast"

    def prepare(
        self,
        A: sp.spmatrix | sp.sparray,
        *,
        pin: int | Sequence[int] | None = None,
        regularization: float = 0.0,
    ) -> PreparedPoisson:
        """As :meth:`PoissonSolver.prepare`; the METIS ordering is that of ``A``'s whole
        graph (cached, :func:`metis_ordering`) with the pinned vertices taken out."""
        outer = getattr(_WHOLE, "system", None)
        _WHOLE.system = (A, pin)  # per thread: two threads may prepare at once
        try:
            return super().prepare(A, pin=pin, regularization=regularization)
        finally:
            _WHOLE.system = outer

    #: where orderings are looked up (:meth:`use_orderings`); ``None``: the process's
    orderings: OrderingStore | None = None

    def use_orderings(self, store: OrderingStore) -> None:
        """Order by ``store`` (a mesh's :class:`~polarinterp.mesh.orderings.OrderingStore`,
        bound by :attr:`TriMesh.poisson <polarinterp.mesh.trimesh.TriMesh.poisson>` and
        ``heat-native``) instead of the process-wide store of :func:`metis_ordering`."""
        self.orderings = store

    def _ordering(self, A: sp.csr_matrix) -> NDArray[np.int64]:
        """Nested-dissection ordering of the reduced ``A`` (see :meth:`prepare`)."""
        whole = getattr(_WHOLE, "system", None)
        if whole is not None:
            W, pin = whole
            pins = np.unique(np.atleast_1d(np.asarray([] if pin is None else pin, np.int64)))
            n = W.shape[0]
            if n - pins.size == A.shape[0]:
                perm = metis_ordering(W, self.orderings)
                if pins.size == 0:
                    return perm
                keep = np.ones(n, dtype=bool)
                keep[pins] = False
                pos = np.cumsum(keep) - 1  # index of a kept vertex in the reduced system
                return pos[perm[keep[perm]]]
        return metis_ordering(A, self.orderings)

    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> _LUFactor:
        n = A.shape[0]
        if n < 64:  # METIS needs a graph; tiny systems gain nothing from it
            return super()._factor(A, check_singular=check_singular)
        perm = self._ordering(A)
        # singularity by the probe solve only: SuperLU's pivots (``lu.U.diagonal()``)
        # cost a CSC copy of the whole factor — 0.23 s after a 0.49 s factorisation of
        # the 100k-face connection Laplacian — and a (near-)zero pivot makes the probe's
        # solution explode past its condition bound all the same (tested)
        lu = self._splu(A[perm][:, perm], "NATURAL", True, False)
        plu = _PermutedLU(lu, perm)
        if check_singular:
            probe_singular(A, plu.solve, self.name)
        return _LUFactor(A, plu, self.name)


#: Orderings of graphs met outside any mesh (:func:`metis_ordering` without a store).
_ORDERINGS = OrderingStore(max_other=4)


def nested_dissection(G: sp.csr_matrix) -> NDArray[np.int64]:
    """``pymetis.nested_dissection`` of the graph ``G`` (symmetric, no diagonal), shape
    (n,): ``perm[i]`` is the vertex eliminated ``i``-th."""
    import pymetis

    order, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(G.indptr, G.indices))
    return np.asarray(order, dtype=np.int64)


def metis_ordering(
    A: sp.spmatrix | sp.sparray, store: OrderingStore | None = None
) -> NDArray[np.int64]:
    """METIS nested-dissection ordering for ``A``, shape (n,): ``perm[i]`` is the vertex
    eliminated ``i``-th.

    Looked up in ``store`` (a mesh's orderings; default: this process's, which keeps
    the last few graphs) by the graph of ``A`` (:func:`~polarinterp.mesh.orderings.matrix_graph`):
    the ordering of a stored graph containing it, else computed
    (:meth:`~polarinterp.mesh.orderings.OrderingStore.ordering`). The matrices of one
    mesh share two graphs (vertices: ``Δ0``, the heat method's ``M + tΔ``; faces: the
    smoothest design's connection Laplacian, the face Laplacian of a closed mesh), so
    each is ordered once.
    """
    return (_ORDERINGS if store is None else store).ordering(matrix_graph(A), nested_dissection)
