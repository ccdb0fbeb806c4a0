"""The factorisations of one mesh, owned by one cache with a memory budget.

Every sparse factorisation a run builds for a mesh — ``Δ0`` and the face Laplacian
(:class:`~polarinterp.mesh.trimesh.TriMesh`), the smoothest-field design's shifted
connection Laplacian (:mod:`polarinterp.field.smoothest`) and the boundary harmonics'
Dirichlet ``Δ0`` (:mod:`polarinterp.field.design`), the heat method's ``M + tΔ``
(``heat-native``), eq. 6's bi-Laplacian interior block (the ``exact``/``cg`` boundary
optimizers) and the dual Laplacian of the ``lsq`` reconstruction — is built through
:meth:`FactorCache.get` under a name and is held by the cache only. What is no longer
needed is dropped by name (:meth:`FactorCache.release`: the run releases the design's
factor once the keyframes are designed and the geodesic factors after the splatter); a
later :meth:`get` rebuilds it. When a new factor would take the resident total over the budget, the
least recently used others are evicted first (and rebuilt if asked for again). A mesh a
study keeps for later cells (:class:`~polarinterp.study.cache.MeshCache`) has
``retain = True``: its releases keep the factors (the budget still evicts), so the next
cell on the mesh builds none of them again.

The size of a factor is that of its stored triangular factors (SuperLU's ``L + U``:
``nnz · (itemsize + 4)`` bytes; CHOLMOD's when it reports it), not of the Python
object; :meth:`FactorCache.report` gives every factor's name, size, build time, number
of builds and state for ``report.json``'s ``memory.factors``.

The fill-reducing orderings of the mesh's graphs (:attr:`FactorCache.orderings`, an
:class:`~polarinterp.mesh.orderings.OrderingStore`) are kept here too, outside the
budget: they are ``O(n)`` integers, survive :meth:`FactorCache.release` and
eviction, and are reported under ``orderings``.

Threads: the cache may be used from two threads at once. :meth:`FactorCache.prefetch`
builds factors on a background thread (a run's mesh factors while its keyframes are
designed, :mod:`polarinterp.run.prefetch`); a :meth:`~FactorCache.get` of a factor being
built waits for that build instead of starting a second one. The bookkeeping is under
one lock, never held while a factor is built.

Budget: ``POLARINTERP_FACTOR_BUDGET_MB`` (MiB) or :data:`DEFAULT_BUDGET_BYTES`.
"""

from __future__ import annotations

import contextvars
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from polarinterp.errors import InputError
from polarinterp.mesh.orderings import OrderingStore

__all__ = ["DEFAULT_BUDGET_BYTES", "ENV_BUDGET", "FactorCache", "factor_bytes", "return_memory"]

T = TypeVar("T")

#: Default budget of resident factors (bytes): 6 GiB — the 1M-face runs hold about 2.5 GB.
DEFAULT_BUDGET_BYTES = 6 << 30
#: Environment variable overriding the budget (MiB).
ENV_BUDGET = "POLARINTERP_FACTOR_BUDGET_MB"


def factor_bytes(obj: Any) -> int | None:
    """Bytes of the triangular factors held by ``obj`` (``None`` if it cannot tell).

    Understands a :class:`~polarinterp.mesh.factor.PinnedFactor`, a
    :class:`~polarinterp.backend_kinds.poisson.PreparedPoisson`, the SuperLU factors of
    the ``scipy-*`` backends (``nnz`` of ``L + U``) and any object with a
    ``factor_bytes()`` method (summed factors of a composite); a tuple sums the factors
    among its members.
    """
    if obj is None:
        return 0
    if isinstance(obj, tuple):  # a factor with the matrices it serves: its factors' bytes
        sizes = [factor_bytes(x) for x in obj if not isinstance(x, (float, int, np.ndarray))]
        known = [b for b in sizes if b is not None]
        return sum(known) if known else None
    own = getattr(obj, "factor_bytes", None)
    if callable(own):
        return own()
    inner = getattr(obj, "_prepared", None)  # PinnedFactor → PreparedPoisson
    if inner is not None:
        return factor_bytes(inner)
    fac = getattr(obj, "_factor", None)  # PreparedPoisson → backend factor
    if fac is not None:
        dtype = np.dtype(getattr(obj, "dtype", np.float64))
        return _backend_factor_bytes(fac, dtype)
    return None


def _backend_factor_bytes(fac: Any, dtype: np.dtype) -> int | None:
    lu = getattr(fac, "_lu", None)
    lu = getattr(lu, "_lu", lu)  # a METIS-permuted LU wraps the SuperLU object
    nnz = getattr(lu, "nnz", None)
    if nnz is None:
        return None
    return int(nnz) * (dtype.itemsize + 4)


def return_memory() -> bool:
    """Return the C heap's free memory to the system (glibc ``malloc_trim(0)``).

    A released SuperLU factor is freed, but glibc keeps freed heap pages mapped when
    other allocations sit above them, so the resident set need not shrink: two runs of
    the same 1M-face config measured 4.1 GB and 7.3 GB peak. ``False`` where the C
    library has no ``malloc_trim`` (not glibc): nothing to do there.
    """
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):  # musl and others: no malloc_trim
        return False
    trim.argtypes = [ctypes.c_size_t]
    trim(0)
    return True


def _new_history(key: str, size: int | None) -> dict[str, Any]:
    return {"name": key, "bytes": size, "seconds": 0.0, "builds": 0, "state": "resident"}


@dataclass
class _Entry:
    value: Any
    bytes: int | None
    seconds: float
    builds: int


def budget_from_env() -> int:
    """The factor budget in bytes: ``POLARINTERP_FACTOR_BUDGET_MB`` (MiB, a number ≥ 0)
    when set, else :data:`DEFAULT_BUDGET_BYTES`.

    Raises
    ------
    InputError
        The variable is set but is not a finite number ≥ 0 (of at most 2⁴⁰ MiB).
    """
    raw = os.environ.get(ENV_BUDGET)
    if raw is None or not raw.strip():
        return DEFAULT_BUDGET_BYTES
    from polarinterp.limits import is_decimal

    mib = float(raw) if is_decimal(raw) else float("nan")  # no 1_0, no other scripts' digits
    if not (0.0 <= mib <= 2.0**40):  # NaN fails too
        raise InputError(
            f"environment variable {ENV_BUDGET}={raw!r} must be a number of MiB between 0 and "
            "2^40"
        )
    return int(mib * 2**20)


class FactorCache:
    """Named factorisations of one mesh with a memory budget (see the module notes).

    Parameters
    ----------
    budget_bytes : int, optional
        Cap on the summed size of resident factors; default ``POLARINTERP_FACTOR_BUDGET_MB``
        or :data:`DEFAULT_BUDGET_BYTES`.
    """

    def __init__(self, budget_bytes: int | None = None) -> None:
        if budget_bytes is None:
            budget_bytes = budget_from_env()
        self.budget_bytes = int(budget_bytes)
        #: Keep released factors resident (a study's cached mesh): see the module notes.
        self.retain = False
        self._live: OrderedDict[str, _Entry] = OrderedDict()
        self._history: dict[str, dict[str, Any]] = {}
        # guards _live, _history, _building and peak_bytes (never held while building)
        self._lock = threading.RLock()
        self._building: dict[str, threading.Event] = {}
        self._drop: set[str] = set()  # released while being built: not kept
        self._waiters: dict[str, int] = {}  # gets waiting for a build in flight, by key
        self.peak_bytes = 0
        #: the mesh's orderings by graph (kept through releases and evictions)
        self.orderings = OrderingStore()

    def __contains__(self, key: str) -> bool:
        return key in self._live

    @property
    def resident_bytes(self) -> int:
        """Summed size of the resident factors (unknown sizes count 0)."""
        return sum(e.bytes or 0 for e in self._live.values())

    def get(self, key: str, build: Callable[[], T]) -> T:
        """The factor named ``key``, built by ``build()`` unless resident.

        Thread-safe: while another thread builds ``key`` (a :meth:`prefetch`), this
        waits for it instead of building it twice; should that build fail, this builds
        it here (and raises here if it fails again).
        """
        done: threading.Event | None = None
        owner = False
        try:
            while True:
                with self._lock:
                    entry = self._live.get(key)
                    if entry is not None:
                        self._live.move_to_end(key)
                        return entry.value
                    waiting = self._building.get(key)
                    if waiting is None:
                        owner = True
                        done = self._building[key] = threading.Event()
                        break
                    self._waiters[key] = self._waiters.get(key, 0) + 1
                try:
                    waiting.wait()
                finally:
                    with self._lock:
                        self._waiters[key] -= 1
                        if not self._waiters[key]:
                            del self._waiters[key]
            return self._build(key, build, background=False)
        finally:
            if owner:
                self._done(key, done)

    def _done(self, key: str, done: threading.Event | None) -> None:
        with self._lock:
            if done is not None and self._building.get(key) is done:
                del self._building[key]
                self._drop.discard(key)
        if done is not None:
            done.set()

    def prefetch(
        self,
        items: Sequence[tuple[str, Callable[[], Any]]],
        cancel: threading.Event | None = None,
    ) -> threading.Thread:
        """Build the factors ``items`` (``(key, build)`` pairs) one after the other on a
        background thread; the thread (a daemon: a process that exits does not wait).

        A key resident, or being built, when the thread reaches it is skipped, and so is
        every key after ``cancel`` is set; a :meth:`get` of a key the thread is building
        waits for it, and one the thread has not reached yet builds it in the caller. A
        background build nobody waits for evicts nothing: one that does not fit in the
        budget with the resident factors is dropped (``state: "evicted"``) and built
        again when asked for; one a :meth:`get` waits for evicts as that get's own
        build would. The thread runs in a copy of the caller's context (so
        ``numpy.errstate`` and other context variables apply to its builds as in
        line). A failed build leaves no factor: its history says ``state: "failed"``
        with the error, and the next :meth:`get` builds the key itself (so the error,
        if it recurs, is raised where the factor is needed). Worth it only when the builds
        release the GIL (a ``concurrent`` Poisson backend); the run decides
        (:mod:`polarinterp.run.prefetch`).
        """
        todo = list(items)

        def work() -> None:
            for key, build in todo:
                if cancel is not None and cancel.is_set():
                    return
                with self._lock:
                    if key in self._live or key in self._building:
                        continue
                    done = self._building[key] = threading.Event()
                try:
                    self._build(key, build, background=True)
                except Exception as exc:  # recorded; get() builds it again and raises there
                    with self._lock:
                        hist = self._history.setdefault(key, _new_history(key, None))
                        hist.update(state="failed", error=f"{type(exc).__name__}: {exc}")
                finally:
                    self._done(key, done)

        names = ",".join(k for k, _ in todo)
        thread = threading.Thread(  # in the caller's context: numpy.errstate applies there
            target=contextvars.copy_context().run, args=(work,),
            name=f"polarinterp-factors:{names}", daemon=True,
        )  # fmt: skip
        thread.start()
        return thread

    def building(self) -> list[str]:
        """Names of the factors being built now (by any thread)."""
        with self._lock:
            return list(self._building)

    def _build(self, key: str, build: Callable[[], T], *, background: bool) -> T:
        t0 = time.perf_counter()
        value = build()
        seconds = time.perf_counter() - t0
        size = factor_bytes(value)
        with self._lock:
            hist = self._history.setdefault(key, _new_history(key, size))
            hist.update(bytes=size)
            hist.pop("error", None)
            hist["seconds"] += seconds
            hist["builds"] += 1
            if background:  # its seconds ran alongside the caller's work
                hist["background_builds"] = hist.get("background_builds", 0) + 1
                hist["background_seconds"] = hist.get("background_seconds", 0.0) + seconds
            if key in self._drop:  # released while it was being built
                hist["state"] = "released"
                return value
            over = self.resident_bytes + (size or 0) > self.budget_bytes
            if background and over and not self._waiters.get(key):
                hist["state"] = "evicted"  # a background build nobody waits for evicts nothing
                return value
            self._evict_for(size or 0)
            hist["state"] = "resident"
            self._live[key] = _Entry(value, size, seconds, hist["builds"])
            self.peak_bytes = max(self.peak_bytes, self.resident_bytes)
        return value

    def _evict_for(self, size: int) -> None:
        evicted = False
        while self._live and self.resident_bytes + size > self.budget_bytes:
            key, _ = self._live.popitem(last=False)
            self._history[key]["state"] = "evicted"
            evicted = True
        if evicted:
            return_memory()

    def release(self, prefix: str) -> list[str]:
        """Drop every resident factor whose name starts with ``prefix``; their names.

        One being built now (on another thread) is dropped when its build ends.

        Then the C heap's free memory goes back to the system (:func:`return_memory`).
        With :attr:`retain` nothing is dropped (and ``[]`` returned).
        """
        if self.retain:
            return []
        with self._lock:
            keys = [k for k in self._live if k.startswith(prefix)]
            for k in keys:
                del self._live[k]
                self._history[k]["state"] = "released"
            # being built now: dropped when done (not waited for)
            self._drop.update(k for k in self._building if k.startswith(prefix))
        if keys:
            return_memory()
        return keys

    def report(self) -> dict[str, Any]:
        """``{budget_bytes, retain, resident_bytes, peak_bytes, factors, orderings}`` (plain data).

        ``factors``: every factor built, in build order: ``name``, ``bytes`` (``None``
        when the backend does not tell), ``seconds`` (summed over builds), ``builds``
        and ``state`` (``resident``, ``released``, ``evicted``, ``building`` while it is
        being built, or ``failed`` with ``error`` when a background build failed);
        ``background_builds`` and ``background_seconds`` when :meth:`prefetch` built it
        (those seconds ran alongside the caller's work, not in its timings; they are
        part of ``seconds``). ``orderings``:
        :meth:`~polarinterp.mesh.orderings.OrderingStore.report` (``name``, ``nodes``,
        ``bytes``, ``seconds``, ``builds``, ``hits``).
        """
        with self._lock:
            factors = [dict(h) for h in self._history.values()]
            for f in factors:
                if f["name"] in self._building:
                    f["state"] = "building"
            for key in self._building:
                if key not in self._history:
                    factors.append(_new_history(key, None) | {"state": "building"})
            return {
                "budget_bytes": self.budget_bytes,
                "retain": self.retain,
                "resident_bytes": self.resident_bytes,
                "peak_bytes": self.peak_bytes,
                "factors": factors,
                "orderings": self.orderings.report(),
            }
