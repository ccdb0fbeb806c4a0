"""What uses what: the backend calls made while a run is recorded, by who made them.

The backend-kind base classes (:mod:`polarinterp.backend_kinds`) call :func:`note` in
their public entry points — every backend goes through them, whatever its family:

=========  ==========================================================================
kind       counted calls
=========  ==========================================================================
poisson    ``prepare`` (a factorisation or hierarchy: :meth:`PoissonSolver.prepare
           <polarinterp.backend_kinds.poisson.PoissonSolver.prepare>`, including the
           mesh's own through :class:`~polarinterp.mesh.factor.PinnedFactor`),
           ``solve`` (one :meth:`PreparedPoisson.solve
           <polarinterp.backend_kinds.poisson.PreparedPoisson.solve>` call) and
           ``columns`` (right-hand sides solved by those calls)
lp         ``solve`` (:meth:`LinearProgram.solve_problem
           <polarinterp.backend_kinds.lp.LinearProgram.solve_problem>`)
sdp        ``solve`` (:meth:`SemidefiniteProgram.solve
           <polarinterp.backend_kinds.sdp.SemidefiniteProgram.solve>`)
geodesic   ``prepare``, ``distances`` (distance fields, batched ones counted per field),
           ``distance_matrix``, ``path``
=========  ==========================================================================

A :class:`UsageRecorder` collects them while it is active (:func:`recording`); each call
is attributed to the recorder's current *scope*: the stage kind being called (the runner
scopes every stage call), ``"matching_problem"`` (the runner's own geodesic queries for
the matcher's costs), or ``"setup"`` / ``"metrics"`` around the rest of a run. A backend
used inside another backend (``heat-native``'s Poisson solves) counts too, under its own
kind and name. Outside :func:`recording` (scripts, tests) :func:`note` does nothing; its
cost is one context-variable lookup per backend call.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from contextvars import ContextVar
from typing import Any

__all__ = ["UsageRecorder", "active", "note", "recording", "scope"]

_KIND_ORDER = ("poisson", "lp", "sdp", "geodesic")
_ACTIVE: ContextVar[UsageRecorder | None] = ContextVar("polarinterp_usage", default=None)


class UsageRecorder:
    """Counts of backend calls per scope (a stage kind, ``"setup"``, …), backend and method.

    Attributes
    ----------
    scope : str
        Where calls are attributed now (set with :meth:`scoped` or :func:`scope`).
    counts : dict
        ``{scope: {(kind, name): {method: count}}}``.
    """

    def __init__(self, scope: str = "setup") -> None:
        self.scope = scope
        self.counts: dict[str, dict[tuple[str, str], dict[str, int]]] = {}

    def add(self, kind: str, name: str, method: str, n: int = 1) -> None:
        """Count ``n`` calls of ``method`` of backend ``name`` of ``kind`` in the scope."""
        per = self.counts.setdefault(self.scope, {}).setdefault((kind, str(name)), {})
        per[method] = per.get(method, 0) + int(n)

    @contextlib.contextmanager
    def scoped(self, label: str) -> Iterator[UsageRecorder]:
        """Attribute the calls made inside the block to ``label`` (restored on exit)."""
        previous, self.scope = self.scope, label
        try:
            yield self
        finally:
            self.scope = previous

    def merge(self, other: UsageRecorder) -> None:
        """Add ``other``'s counts to these, scope by scope (e.g. a background thread's
        recorder, :mod:`polarinterp.run.prefetch`)."""
        for label, per in other.counts.items():
            mine = self.counts.setdefault(label, {})
            for key, calls in per.items():
                dst = mine.setdefault(key, {})
                for method, n in calls.items():
                    dst[method] = dst.get(method, 0) + n

    def uses(self, label: str) -> list[dict[str, Any]]:
        """What ``label`` called: ``[{"kind", "name", "calls": {method: count}}]``.

        Sorted by backend kind (poisson, lp, sdp, geodesic), then name; empty when it
        called no backend.
        """
        def order(key: tuple[str, str]) -> tuple[int, str]:
            kind, name = key
            return (_KIND_ORDER.index(kind) if kind in _KIND_ORDER else len(_KIND_ORDER), name)

        found = self.counts.get(label, {})
        return [
            {"kind": k, "name": n, "calls": dict(sorted(found[(k, n)].items()))}
            for k, n in sorted(found, key=order)
        ]

    def as_dict(self) -> dict[str, list[dict[str, Any]]]:
        """Every scope's :meth:`uses` (plain data)."""
        return {label: self.uses(label) for label in self.counts}


def active() -> UsageRecorder | None:
    """The recorder of the current context, if one is recording."""
    return _ACTIVE.get()


def note(kind: str, name: str, method: str, n: int = 1) -> None:
    """Count a backend call in the active recorder (no-op when none is active)."""
    rec = _ACTIVE.get()
    if rec is not None:
        rec.add(kind, name, method, n)


@contextlib.contextmanager
def recording(recorder: UsageRecorder, label: str | None = None) -> Iterator[UsageRecorder]:
    """Make ``recorder`` the active one inside the block (optionally in scope ``label``)."""
    token = _ACTIVE.set(recorder)
    try:
        if label is None:
            yield recorder
        else:
            with recorder.scoped(label):
                yield recorder
    finally:
        _ACTIVE.reset(token)


@contextlib.contextmanager
def scope(label: str) -> Iterator[None]:
    """Attribute calls inside the block to ``label`` in the active recorder, if any."""
    rec = _ACTIVE.get()
    if rec is None:
        yield
        return
    with rec.scoped(label):
        yield
