"""Peak-memory estimate of a run, and the refusal when the machine cannot meet it.

:func:`estimate_run_memory` is a pure function of the run's sizes; :func:`check_run_memory`
compares it with the memory the machine has available (``MemAvailable`` of
``/proc/meminfo``, else ``psutil``, else no check) and raises
:class:`~polarinterp.errors.ResourceError` *before* anything large is allocated, so
``frames: 10000000`` is one line naming the estimate instead of a 93 GiB allocation
failure.

Model (bytes), with :math:`n` frames (``n + 1`` output frames), :math:`|V|`, :math:`|F|`,
:math:`2g` generators and symmetry order :math:`N`:

.. math::

    \\text{peak} \\approx B + c_F |F| + (n + 1)\\,(a_F |F| + a_V |V| + a_G\\, 2g)
        + s \\sum_j (n_j + 1)^2

- :math:`B` — fixed overhead of the solvers and plugins once loaded (measured);
- :math:`c_F |F|` — the mesh, its operators and factorisations, the keyframes and the
  per-mesh caches (geodesic solver, design factorisations); per face because every
  operator is :math:`O(|F|)` on a manifold triangle mesh (:math:`|V| \\approx |F|/2`);
- :math:`a_0` per frame — per-frame Python objects (statuses, metrics rows, paths);
- :math:`a_F |F|` per frame — only when the frames are kept in memory (the Python API,
  ``run_config`` without ``output``): angles, magnitudes, detail :math:`ψ_f` and the
  reconstructed vectors of every frame. A streamed run (``polarinterp run``,
  :mod:`polarinterp.run.streamed`) holds none of these: instead one block of frames,
  :math:`b\\,β_F |F|` with ``b`` frames per block
  (:func:`polarinterp.run.frame_pass.auto_block`, ~256 MiB) and
  :math:`β_F` = :data:`~polarinterp.run.frame_pass.BYTES_PER_FACE_FRAME` (with the
  writer thread, :mod:`polarinterp.run.background_sink`, up to two more blocks' angles
  and magnitudes — about a fifth of a block's working memory — not in the estimate);
- :math:`a_V |V|` per frame — ``vertex_indices`` (int64 in the stages, kept as int8
  after them), :math:`ψ_v`, the curvature
  and eq. 6's and the splatter's work arrays of ``(n+1, |V|)`` (the peak holds about
  eight of them: ~65 B per vertex and frame measured, streamed);
- :math:`a_G\\, 2g` per frame — the generator chain of eq. 7 (negligible except on
  high-genus meshes with many frames);
- :math:`s \\sum_j (n_j + 1)^2` — the synchronisation problem's dense Hermitian ``C`` of
  eq. 9, one per keyframe segment of :math:`n_j` frame intervals (complex128, the stage
  interface's contract), and its transients: 1.6 GB measured at 8000 frames of a 20-face
  mesh, where nothing else is large. The linear pipeline has none.

The coefficients were fitted to the peak RSS above the import baseline of real runs
(``benchmarks/memory_model.py``; results in ``benchmarks/results/memory_model.md``) and
rounded up, so the estimate is an upper bound on every measured run, by a factor of
1.1–1.6 (12 runs of 320–5120 faces and 10–1000 frames, and the 10k–1M-face runs of
``benchmarks/results/scaling.md``); :data:`SAFETY` is a further factor (1: none). ``N`` enters
only through the integer index arrays' sizes and is not a term of its own.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from polarinterp.errors import ResourceError

__all__ = [
    "MemoryEstimate",
    "available_memory",
    "check_run_memory",
    "estimate_run_memory",
    "memory_report",
    "peak_rss_bytes",
]

B_FIXED = 48 << 20
"""Bytes: solvers, plugins and Python objects once loaded (40 MiB measured)."""
C_FACE = 8 << 10
"""Bytes per face: mesh, operators, factorisations, caches (4.4–4.8 KiB measured with
the default backends, ~6.5 KiB with ``cholespy``/``scipy-metis`` at 1M faces)."""
A_FRAME = 48 << 10
"""Bytes per frame independent of the mesh (per-frame Python objects; 35 KiB measured)."""
A_FACE = 160
"""Bytes per face and frame when the frames are kept in memory (in-memory runs)."""
A_VERTEX = 80
"""Bytes per vertex and frame (every run; 63 traced and ~68 of peak RSS measured per
vertex and frame on streamed 16k–100k-face runs: ``tests/test_stream_memory.py``,
``benchmarks/results/scaling-run.md``)."""
A_GEN = 64
"""Bytes per generator and frame (eq. 7's chain)."""
A_SYNC = 32
"""Bytes per entry of eq. 9's ``(n+1) × (n+1)`` matrix (16 for ``C`` itself, the rest its
transients; ~24 measured at 4000–8000 frames)."""
SAFETY = 1.0
"""Factor applied to the estimate before comparing with the available memory."""

ENV_SKIP = "POLARINTERP_NO_MEMORY_CHECK"
"""Set to ``1`` to skip the check (the estimate is still computed and reported)."""


@dataclass(frozen=True)
class MemoryEstimate:
    """Estimated peak memory of a run, in bytes, with its parts.

    Attributes
    ----------
    fixed, mesh, frames : int
        :math:`B`, :math:`c_F|F|`, and the per-frame part times ``n + 1``.
    sync : int
        :math:`s \\sum_j (n_j + 1)^2`: eq. 9's dense matrix of each keyframe segment.
    total : int
    """

    fixed: int
    mesh: int
    frames: int
    sync: int = 0

    @property
    def total(self) -> int:
        """The estimate (bytes)."""
        return self.fixed + self.mesh + self.frames + self.sync


def estimate_run_memory(
    n_vertices: int,
    n_faces: int,
    n_generators: int,
    frames: int,
    N: int,
    *,
    streamed: bool = False,
    block: int | None = None,
    segments: Sequence[int] | None = None,
) -> MemoryEstimate:
    """Estimate the peak memory of a run (see the module docstring).

    Parameters
    ----------
    n_vertices, n_faces : int
        :math:`|V|`, :math:`|F|`.
    n_generators : int
        :math:`2g`.
    frames : int
        :math:`n` (the output has ``n + 1`` frames).
    N : int
        Symmetry order (not a term of the model; kept for the signature's stability).
    streamed : bool
        The frames are not kept (``polarinterp run``, a study cell): no
        :math:`a_F |F|` per frame, one block of frames instead.
    block : int, optional
        Frames per block (default :func:`~polarinterp.run.frame_pass.auto_block`).
    segments : sequence of int, optional
        Frame intervals of each keyframe segment, each synchronised on its own by eq. 9
        (default: one segment of ``frames``; empty: no synchronisation, the linear
        pipeline).

    Returns
    -------
    MemoryEstimate
    """
    from polarinterp.run.frame_pass import BYTES_PER_FACE_FRAME, auto_block

    del N
    a_face = 0 if streamed else A_FACE
    per_frame = A_FRAME + a_face * n_faces + A_VERTEX * n_vertices + A_GEN * n_generators
    b = auto_block(n_faces) if block is None else max(1, int(block))
    working = BYTES_PER_FACE_FRAME * min(b, int(frames) + 1) * n_faces if streamed else 0
    seg = [int(frames)] if segments is None else [int(x) for x in segments]
    return MemoryEstimate(
        fixed=B_FIXED, mesh=C_FACE * n_faces, frames=(int(frames) + 1) * per_frame + working,
        sync=A_SYNC * sum((x + 1) ** 2 for x in seg),
    )  # fmt: skip


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation, or ``None`` if unknown.

    ``MemAvailable`` from ``/proc/meminfo`` (Linux), else ``psutil`` when installed; the
    smaller of that and a cgroup v2 limit (``/sys/fs/cgroup/memory.max`` minus
    ``memory.current``) when one is set.
    """
    avail: int | None = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        avail = None
    if avail is None:
        try:
            import psutil  # type: ignore[import-not-found]
        except ImportError:
            psutil = None
        if psutil is not None:
            avail = int(psutil.virtual_memory().available)
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as fh:
            raw = fh.read().strip()
        if raw != "max":
            with open("/sys/fs/cgroup/memory.current", encoding="ascii") as fh:
                cur = int(fh.read().strip())
            room = max(int(raw) - cur, 0)
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass  # no cgroup v2 limit visible: MemAvailable stands
    return avail


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def check_run_memory(
    n_vertices: int,
    n_faces: int,
    n_generators: int,
    frames: int,
    N: int,
    *,
    available: int | None = None,
    streamed: bool = False,
    block: int | None = None,
    segments: Sequence[int] | None = None,
) -> MemoryEstimate:
    """Refuse a run whose estimated peak memory exceeds what the machine has available.

    Parameters
    ----------
    n_vertices, n_faces, n_generators, frames, N : int
        As :func:`estimate_run_memory`.
    streamed, block, segments
        As :func:`estimate_run_memory`.
    available : int, optional
        Bytes available (default: :func:`available_memory`); ``None`` there skips the check.

    Returns
    -------
    MemoryEstimate

    Raises
    ------
    ResourceError
        With the estimate, its largest part and the available memory, unless the
        environment variable ``POLARINTERP_NO_MEMORY_CHECK=1`` is set.
    """
    est = estimate_run_memory(
        n_vertices, n_faces, n_generators, frames, N, streamed=streamed, block=block,
        segments=segments,
    )  # fmt: skip
    if os.environ.get(ENV_SKIP) == "1":
        return est
    avail = available_memory() if available is None else available
    if avail is not None and est.total * SAFETY > avail:
        if est.sync > est.frames:
            part = (f"{_gib(est.sync)} for eq. 9's dense synchronisation matrix, which grows "
                    "with the square of a keyframe segment's frames")  # fmt: skip
            advice = "use fewer frames per keyframe segment (or more keyframes)"
        else:
            part = f"{_gib(est.frames)} for the frames"
            advice = "use fewer frames or a coarser mesh"
        raise ResourceError(
            f"this run needs about {_gib(est.total)} of memory ({frames} frames x "
            f"{n_faces} faces: {part}) but the machine has {_gib(avail)} available; "
            f"{advice} (set {ENV_SKIP}=1 to try anyway)"
        )
    return est


def peak_rss_bytes() -> int | None:
    """Peak resident memory of this process, bytes (``VmHWM``; else ``ru_maxrss``).

    ``VmHWM`` (Linux) is the high-water mark since the process started or since the last
    reset through ``/proc/self/clear_refs`` (a study resets it per cell); ``ru_maxrss``
    (KiB on Linux, bytes on macOS) is the process's.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource
        import sys

        rss = int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    except (ImportError, OSError):
        return None
    return rss if sys.platform == "darwin" else rss * 1024


def _largest_arrays(res: Any, top: int = 8) -> list[dict[str, Any]]:
    """The largest arrays a result holds (its segments' stage results), by size."""
    import dataclasses

    import numpy as np

    found: dict[str, tuple[tuple[int, ...], str, int]] = {}

    def visit(name: str, value: Any) -> None:
        if isinstance(value, np.ndarray):
            old = found.get(name)
            nbytes = int(value.nbytes) + (old[2] if old else 0)  # summed over segments
            found[name] = (tuple(value.shape), str(value.dtype), nbytes)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            for f in dataclasses.fields(value):
                visit(f"{name}.{f.name}", getattr(value, f.name))

    for seg in res.segments:
        for kind, value in seg.stages.items():
            visit(kind, value)
        for attr in ("vertex_indices", "boundary_indices", "generator_indices"):
            visit(f"segment.{attr}", getattr(seg, attr))
        for attr in ("angles", "magnitudes"):
            value = getattr(seg, attr)
            if isinstance(value, np.ndarray) and value.base is None:
                visit(f"segment.{attr}", value)
    frames = getattr(res, "frames", None)
    for attr in ("all_angles", "all_magnitudes"):
        if frames is not None and isinstance(getattr(frames, attr, None), np.ndarray):
            visit(f"frames.{attr[4:]}", getattr(frames, attr))
    rows = sorted(found.items(), key=lambda kv: -kv[1][2])[:top]
    return [
        {"name": k, "shape": list(shape), "dtype": dt, "bytes": nb}
        for k, (shape, dt, nb) in rows
    ]


def memory_report(res: Any, estimate: MemoryEstimate | None, fs: Any = None) -> dict[str, Any]:
    """``report.json``'s ``memory`` (without what other parts add).

    Returns
    -------
    dict
        ``peak_rss_bytes`` (:func:`peak_rss_bytes`; of the process), ``estimate_bytes``
        (:func:`estimate_run_memory`, the figure the pre-flight check used), ``frames``
        (``memory``, ``streamed`` or ``none``), ``frame_block`` (frames per block) and
        ``largest_arrays`` (``[{name, shape, dtype, bytes}]``: what the result holds, by
        stage result field, summed over segments) and ``factors`` (the mesh's
        factorisations: :meth:`polarinterp.mesh.factor_cache.FactorCache.report`).
    """
    out: dict[str, Any] = {
        "peak_rss_bytes": peak_rss_bytes(),
        "estimate_bytes": None if estimate is None else int(estimate.total),
    }
    if fs is not None:
        out["frames"] = fs.mode
        out["frame_block"] = int(fs.plan.block)
    out["largest_arrays"] = _largest_arrays(res)
    factors = getattr(getattr(res, "mesh", None), "factors", None)
    if factors is not None:
        out["factors"] = factors.report()
    return out
