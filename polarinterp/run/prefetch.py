"""The mesh's factorisations built on a second thread while the keyframes are designed.

A run's first costly steps are the keyframes' design (the smoothest field's complex
factorisation and its Lanczos solves) and then, stage by stage, the mesh's own
factorisations: ``Δ0`` (the preprocessor, eq. 6) and the face Laplacian (the
splatter's pace, eq. 8). They depend on the mesh only, so they can be built while the
keyframes are designed: on a second core, when the Poisson backend factorises without
holding the GIL (capability ``concurrent``: scipy's SuperLU, ``scipy-direct`` and
``scipy-metis``; not cholespy). The stages then find them built or wait for the build
in flight (:meth:`FactorCache.get <polarinterp.mesh.factor_cache.FactorCache.get>`).

Which factors: those the run's stages declare (:attr:`StageRecord.mesh_factors
<polarinterp.records.StageRecord.mesh_factors>`), in pipeline order, on one thread.
When (``prefetch=None``, :func:`should_prefetch`): the backend is ``concurrent``, the
mesh has at least :data:`PREFETCH_MIN_VERTICES` vertices, the process may use two
CPUs, and BLAS is pinned to one thread (``polarinterp run``'s default,
:mod:`polarinterp.threads`) — with a multi-threaded BLAS the limit SuperLU sets for
its factorisation (process-wide) would change the thread count of the design's own
BLAS calls, and with it their rounding. A study turns it off (its workers already use
every core).

The results are the same bit for bit: each factorisation is deterministic, whichever
thread builds it. The backend calls made on the thread are counted in the run's usage
under ``setup`` (:meth:`Prefetch.join`); ``report.json``'s factors say ``background:
true``, and their ``seconds`` ran alongside the keyframes' design, not in its timing.
Measured on the 100k-face torus (``configs/large.yaml`` at ``nu: 316``, n = 50): the
whole command 4.69-4.90 s → 4.07-4.25 s (benchmarks/results/scaling.md).
"""

from __future__ import annotations

import os
import threading
from typing import Any

from polarinterp.mesh import TriMesh
from polarinterp.threads import blas_threads
from polarinterp.usage import UsageRecorder, recording

__all__ = ["PREFETCH_MIN_VERTICES", "Prefetch", "should_prefetch"]

#: Meshes with fewer vertices build their factors in line: a factorisation there takes
#: tens of milliseconds, about what a thread's start and the two cores' contention cost.
PREFETCH_MIN_VERTICES = 20_000


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def should_prefetch(mesh: TriMesh) -> bool:
    """Whether a run on ``mesh`` builds its factors in the background by default (see
    the module notes: a ``concurrent`` backend, :data:`PREFETCH_MIN_VERTICES`, two CPUs,
    BLAS pinned to one thread)."""
    return (
        "concurrent" in getattr(mesh.poisson, "capabilities", ())
        and mesh.n_vertices >= PREFETCH_MIN_VERTICES
        and _cpus() >= 2
        and blas_threads() == "1"
    )


class Prefetch:
    """The background build of a run's declared mesh factors (started on construction).

    Parameters
    ----------
    mesh : TriMesh
    names : sequence of str
        Mesh factor names (:data:`polarinterp.records.MESH_FACTORS`), built in order.

    Attributes
    ----------
    usage : UsageRecorder
        The backend calls made on the thread (scope ``setup``).
    thread : threading.Thread
    """

    def __init__(self, mesh: TriMesh, names: tuple[str, ...]) -> None:
        self.names = tuple(names)
        self.usage = UsageRecorder("setup")
        usage = self.usage
        builds = mesh.factor_builds(self.names)

        def counted(build: Any) -> Any:
            def run() -> Any:
                with recording(usage, "setup"):
                    return build()

            return run

        self.thread: threading.Thread = mesh.factors.prefetch(
            [(name, counted(build)) for name, build in builds]
        )

    def join(self, into: UsageRecorder | None = None) -> None:
        """Wait for the thread; add its backend calls to ``into`` (the run's usage)."""
        self.thread.join()
        if into is not None:
            into.merge(self.usage)
