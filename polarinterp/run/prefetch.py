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
<polarinterp.records.StageRecord.mesh_factors>`), in pipeline order, on one thread;
``pipeline: linear`` calls no stage and builds none. When (``prefetch=None``,
:func:`should_prefetch`): the backend is ``concurrent``, the mesh has at least
:data:`PREFETCH_MIN_VERTICES` vertices, the process may use two CPUs, and the loaded BLAS
runs one thread (``polarinterp run``'s default, :mod:`polarinterp.threads`; read from the
libraries themselves with threadpoolctl). ``prefetch=True`` drops the size and CPU
conditions but never the other two: with a multi-threaded BLAS, the one-thread limit
SuperLU sets for its factorisation (process-wide) would change the thread count of the
keyframe design's own BLAS calls while it lasts, and with it their rounding (measured:
frames 4.7e-15 apart) — the results would depend on timing. A study turns it off (its
workers already use every core).

The results are the same bit for bit: each factorisation is deterministic, whichever
thread builds it. The backend calls made on the thread are counted in the run's usage
under ``setup`` (:meth:`Prefetch.join`): which thread builds a factor, and so where its
``prepare`` is counted, depends on which asks first; the total is the same.
``report.json``'s factors built there have ``background_builds`` and
``background_seconds`` (seconds that ran alongside the keyframes' design, not in its
timing). A run that fails stops the thread after the factorisation in progress and
waits for it, so nothing runs on after :func:`~polarinterp.run.run_config` raises —
except on an interrupt (Ctrl-C, a signal in ``polarinterp run``), which is not kept
waiting: the daemon thread ends after its factorisation.
Under a factor budget too small for them all, a background build evicts nothing (it is
dropped, and built again by the stage that needs it, unless that stage is already
waiting for it: then it evicts as the stage's own build would).
Measured on the 100k-face torus (``configs/large.yaml`` at ``nu: 316``, n = 50): the
whole command 4.69–4.90 s → 4.07–4.52 s (benchmarks/results/scaling.md).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from typing import Any

from polarinterp.mesh import TriMesh
from polarinterp.threads import blas_threads
from polarinterp.usage import UsageRecorder, recording

__all__ = ["PREFETCH_MIN_VERTICES", "Prefetch", "blas_single_threaded", "should_prefetch"]

#: Meshes with fewer vertices build their factors in line: a factorisation there takes
#: tens of milliseconds, about what a thread's start and the two cores' contention cost.
PREFETCH_MIN_VERTICES = 20_000


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def blas_single_threaded() -> bool:
    """Whether every BLAS library loaded runs one thread (threadpoolctl's reading; the
    environment's :func:`~polarinterp.threads.blas_threads` when it finds none)."""
    from threadpoolctl import ThreadpoolController

    libs = ThreadpoolController().select(user_api="blas").lib_controllers
    if not libs:
        return blas_threads() == "1"
    return all(lib.num_threads == 1 for lib in libs)


def should_prefetch(mesh: TriMesh, *, forced: bool = False) -> bool:
    """Whether a run on ``mesh`` builds its factors in the background (see the module
    notes): a ``concurrent`` backend and a one-thread BLAS always; unless ``forced``,
    also :data:`PREFETCH_MIN_VERTICES` and two CPUs."""
    if "concurrent" not in getattr(mesh.poisson, "capabilities", ()):
        return False
    if not forced and (mesh.n_vertices < PREFETCH_MIN_VERTICES or _cpus() < 2):
        return False
    return blas_single_threaded()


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

    def __init__(self, mesh: TriMesh, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self.usage = UsageRecorder("setup")
        usage = self.usage
        builds = mesh.factor_builds(self.names)

        def counted(build: Any) -> Any:
            def run() -> Any:
                with recording(usage, "setup"):
                    return build()

            return run

        self._cancel = threading.Event()
        self._merged = False
        self.thread: threading.Thread = mesh.factors.prefetch(
            [(name, counted(build)) for name, build in builds], cancel=self._cancel
        )

    def join(
        self,
        into: UsageRecorder | None = None,
        *,
        cancel: bool = False,
        timeout: float | None = None,
    ) -> None:
        """Wait for the thread (with ``cancel``, after the factorisation in progress
        only; at most ``timeout`` seconds); once it has ended, add its backend calls to
        ``into`` (the run's usage), the first time only."""
        if cancel:
            self._cancel.set()
        self.thread.join(timeout)
        if into is not None and not self._merged and not self.thread.is_alive():
            self._merged = True
            into.merge(self.usage)
