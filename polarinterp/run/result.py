"""The result of a run: one :class:`Result` made of :class:`Segment` s (plain data).

A run through keyframes at frames ``keyframe_frames`` has one segment per keyframe interval;
consecutive segments share their keyframe. A :class:`Segment` holds its frames' arrays and
the raw result of every stage call of that interval (the stage contracts' dataclasses);
:class:`Result` holds the segments and exposes the whole sequence (each shared keyframe
once). Both the YAML path (:func:`polarinterp.run.run_config`) and the Python API
(:func:`polarinterp.run.interpolate`) return a :class:`Result`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh

__all__ = ["Result", "Segment"]


@dataclass
class Segment:
    """One keyframe interval, frames ``first..last`` (global frame numbers).

    Attributes
    ----------
    first, last : int
    angles, magnitudes : ndarray or FrameArray, shape (n_s+1, |F|)
        Representative angle per face (face bases, radians) and magnitude: a view of the
        run's frames in memory, or (streamed run) a
        :class:`~polarinterp.stages.frames.FrameArray` reading them back on demand.
    vertex_indices : ndarray of int, shape (n_s+1, |V|)
        Prescribed interior-vertex index numerators per frame (for the linear baseline:
        recomputed), in the smallest signed integer dtype that holds them (int8 unless
        one leaves ``−128..127``; :func:`polarinterp.field.frame_indices.compact_indices`:
        the same integers, an eighth of int64's memory). The splatter's result in
        ``stages`` holds this same array. Cast (``.astype(np.int64)``) before arithmetic
        that could leave the dtype's range.
    boundary_indices : ndarray of int64, shape (n_s+1, |B|)
    generator_indices : ndarray of int64, shape (n_s+1, 2g)
        Prescribed index numerators per frame (for the linear baseline: recomputed).
    statuses : dict
        Per stage kind: solver, status, objective, iterations … (``report.json``).
    reproduction_error : float
        Largest angle error (rad, mod 2π/N) of the pipeline's own end frames.
    stages : dict
        The raw result of every stage call, keyed by stage kind (``"matcher"`` →
        :class:`~polarinterp.stages.Matching`, ``"splatter"`` →
        :class:`~polarinterp.stages.CurvatureSchedule`, …), plus ``"matching_problem"``
        (:class:`~polarinterp.stages.MatchingProblem`: sites and costs) and
        ``"crossings"`` (``(n_s+1, 2g)`` int64: the cumulative crossings of the generator
        cycles by the prescribed singularities,
        :func:`polarinterp.numerics.crossings.generator_crossings`). Empty for the
        linear baseline. In a run that does not keep its frames (streamed), the
        per-frame stages' entries are summaries: ``detail_interpolator.psi_f``,
        ``reconstructor.vectors`` and ``magnitude_interpolator.magnitudes`` are
        ``None`` (their objective, status, residual … are there).
    """

    first: int
    last: int
    angles: np.ndarray
    magnitudes: np.ndarray
    vertex_indices: np.ndarray
    boundary_indices: np.ndarray
    generator_indices: np.ndarray
    statuses: dict[str, Any] = field(default_factory=dict)
    reproduction_error: float = 0.0
    stages: dict[str, Any] = field(default_factory=dict, repr=False)

    def _part(self, stage: str, attr: str, width: int) -> np.ndarray:
        res = self.stages.get(stage)
        if res is None:
            return np.zeros((self.last - self.first + 1, width))
        value = getattr(res, attr)
        if value is None:
            raise InputError(
                f"segment {self.first}-{self.last}: {stage}.{attr} was not kept (the run "
                "streamed its frames); run in memory (run_config without output, or the "
                "Python API) to keep the per-frame stage results"
            )
        return np.asarray(value)

    @property
    def psi_v(self) -> np.ndarray:
        """``(n_s+1, |V|)`` curvature potentials (eq. 6); zeros without stages."""
        return self._part("boundary_optimizer", "psi_v", 0)

    @property
    def alpha(self) -> np.ndarray:
        """``(n_s+1, 2g)`` harmonic coefficients (eq. 7); zeros without stages."""
        return self._part("generator_solver", "alpha", 0)

    @property
    def psi_f(self) -> np.ndarray:
        """``(n_s+1, |F|)`` detail functions (eq. 8); zeros without stages."""
        return self._part("detail_interpolator", "psi_f", 0)

    @property
    def gamma(self) -> np.ndarray:
        """``(n_s+1,)`` power-form rotation of every frame chosen by the synchroniser."""
        sync = self.stages.get("synchronizer")
        if sync is None:
            return np.zeros(self.last - self.first + 1)
        return np.angle(np.asarray(sync.z))

    @property
    def forced_generator_changes(self) -> list[dict[str, int]]:
        """``[{"frame", "cycle", "amount"}]``: generator index changes no crossing explains.

        From ``statuses["generator_solver"]["forced_changes"]`` (global frame numbers;
        empty for the linear baseline).
        """
        gen = self.statuses.get("generator_solver") or {}
        return [dict(fc) for fc in gen.get("forced_changes", [])]

    def transfers(self) -> list[dict[str, Any]]:
        """Nonzero plan entries as ``{"from": {"vertex"|"loop": i}, "to": …, "amount": T}``."""
        problem, matching = self.stages.get("matching_problem"), self.stages.get("matcher")
        if problem is None or matching is None:
            return []
        plan = np.asarray(matching.plan)
        return [
            {
                "from": problem.sources.to_json(int(i)),
                "to": problem.targets.to_json(int(j)),
                "amount": int(plan[i, j]),
            }
            for i, j in zip(*np.nonzero(plan), strict=True)
        ]


@dataclass
class Result:
    """A whole run: the segments, and the sequence they make.

    Attributes
    ----------
    mesh : TriMesh
    N : int
    times : ndarray, shape (n+1,)
        Frame times (for a config run ``k/n``; the API's key times otherwise).
    keyframe_frames : list of int
        Frame numbers of the keyframes.
    keyframes : list of NRoSyField
    segments : list of Segment
    resolved : ResolvedConfig or None
        The config of a :func:`~polarinterp.run.run_config` run (``None`` for the API).
    choices : ResolvedChoices or None
        Every stage and backend choice, explicit (both paths).
    stage_times : dict
        Per stage kind: ``{"name", "seconds", "calls"}`` (summed over segments).
    usage : UsageRecorder or None
        The backend calls of the run by scope (stage kind, ``"matching_problem"``,
        ``"setup"``, ``"metrics"``): ``usage.uses("matcher")`` is
        ``[{"kind", "name", "calls": {method: count}}]`` (:mod:`polarinterp.usage`).
    setup_times : dict
        Seconds of the setup steps (``backends``, ``mesh``, ``keyframes``, ``metrics``,
        ``baseline``).
    metrics : dict
        :func:`polarinterp.run.metrics.evaluate` of the output (config runs).
    baseline : list of dict or None
        :func:`polarinterp.run.metrics.baseline_metrics` per segment.
    run_id : str
    wall_time : float
        Seconds of :func:`~polarinterp.run.run_config` (config to written files).
    frames : FrameStore or None
        Where the frames are (:mod:`polarinterp.run.frames`): in memory, read back from
        the ``field.npz`` a streamed run wrote, or not kept; ``None``: the segments'
        own arrays.
    output : Path or None
        The directory a streamed run wrote its files into.
    step_times : dict
        Seconds of the runner's own steps (``runner.*``), of the output files
        (``output.*``) and of the start-up before the run (``startup.*``, the CLI's):
        :class:`polarinterp.run.timing.Clock` keys.
    memory : dict
        ``report.json``'s ``memory`` section (peak resident memory, the estimate, the
        largest arrays …); other parts of a run may add keys.
    """

    mesh: TriMesh
    N: int
    times: np.ndarray
    keyframe_frames: list[int]
    keyframes: list[NRoSyField]
    segments: list[Segment]
    resolved: Any = None
    choices: Any = None
    stage_times: dict[str, dict[str, Any]] = field(default_factory=dict)
    usage: Any = None
    setup_times: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    baseline: list[dict[str, Any]] | None = None
    run_id: str = ""
    wall_time: float = 0.0
    frames: Any = None
    output: Any = None
    step_times: dict[str, float] = field(default_factory=dict)
    memory: dict[str, Any] = field(default_factory=dict)

    def _cat(self, attr: str) -> np.ndarray:
        parts = [np.asarray(getattr(s, attr)) for s in self.segments]
        return np.concatenate([p if i == 0 else p[1:] for i, p in enumerate(parts)])

    @cached_property
    def angles(self) -> np.ndarray:
        """``(n+1, |F|)`` representative angle per face and frame (radians).

        For a streamed run, read back from its ``field.npz`` (:mod:`polarinterp.run.frames`);
        :meth:`frame_angles` reads a few frames only.
        """
        if self.frames is not None:
            return np.asarray(self.frames.angles(0, self.n_frames))
        return self._cat("angles")

    @cached_property
    def magnitudes(self) -> np.ndarray:
        """``(n+1, |F|)`` magnitudes."""
        if self.frames is not None:
            return np.asarray(self.frames.magnitudes(0, self.n_frames))
        return self._cat("magnitudes")

    def frame_angles(self, k0: int, k1: int) -> np.ndarray:
        """Angles of frames ``k0..k1−1`` ``(k1 − k0, |F|)`` (without loading the others)."""
        if self.frames is not None and "angles" not in self.__dict__:
            return np.asarray(self.frames.angles(k0, k1))
        return self.angles[k0:k1]

    def frame_magnitudes(self, k0: int, k1: int) -> np.ndarray:
        """Magnitudes of frames ``k0..k1−1`` ``(k1 − k0, |F|)``."""
        if self.frames is not None and "magnitudes" not in self.__dict__:
            return np.asarray(self.frames.magnitudes(k0, k1))
        return self.magnitudes[k0:k1]

    @cached_property
    def vertex_indices(self) -> np.ndarray:
        """``(n+1, |V|)`` prescribed interior-vertex index numerators (the segments' compact
        integer dtype, :attr:`Segment.vertex_indices`)."""
        return self._cat("vertex_indices")

    @cached_property
    def boundary_indices(self) -> np.ndarray:
        """``(n+1, |B|)`` prescribed loop index numerators."""
        return self._cat("boundary_indices")

    @cached_property
    def generator_indices(self) -> np.ndarray:
        """``(n+1, 2g)`` prescribed generator index numerators."""
        return self._cat("generator_indices")

    @property
    def psi_v(self) -> np.ndarray:
        """``(n+1, |V|)`` curvature potentials."""
        return self._cat("psi_v")

    @property
    def alpha(self) -> np.ndarray:
        """``(n+1, 2g)`` harmonic coefficients."""
        return self._cat("alpha")

    @property
    def psi_f(self) -> np.ndarray:
        """``(n+1, |F|)`` detail functions."""
        return self._cat("psi_f")

    @property
    def gamma(self) -> np.ndarray:
        """``(n+1,)`` power-form rotations chosen by the synchroniser."""
        return self._cat("gamma")

    @property
    def forced_generator_changes(self) -> list[dict[str, int]]:
        """``[{"frame", "cycle", "amount"}]`` of every segment (``docs/continuity.md``).

        Generator index changes that no singularity crossing explains: the keyframes
        force them, and each turns the whole field in one step.
        """
        return [fc for seg in self.segments for fc in seg.forced_generator_changes]

    @property
    def n_frames(self) -> int:
        """``n + 1``."""
        return int(self.times.shape[0])

    def field(self, k: int) -> NRoSyField:
        """Frame ``k`` as an :class:`NRoSyField`."""
        k = int(k) + (self.n_frames if k < 0 else 0)
        return NRoSyField(
            self.N, self.frame_angles(k, k + 1)[0].copy(), self.frame_magnitudes(k, k + 1)[0].copy()
        )

    def singularities(self, k: int) -> list[dict[str, int]]:
        """Prescribed ``[{"vertex": v, "index": I}]`` of frame ``k``."""
        vi = self.vertex_indices[k]
        return [{"vertex": int(v), "index": int(vi[v])} for v in np.flatnonzero(vi)]

    def frames_dict(self) -> list[dict[str, Any]]:
        """Per frame ``{"t", "singularities", "boundary_indices", "generator_indices"}``."""
        return [
            {
                "t": float(self.times[k]),
                "singularities": self.singularities(k),
                "boundary_indices": [int(x) for x in self.boundary_indices[k]],
                "generator_indices": [int(x) for x in self.generator_indices[k]],
            }
            for k in range(self.n_frames)
        ]

    def matching(self) -> list[dict[str, Any]]:
        """Every segment's transfers, with ``"segment"`` added when there are several."""
        if len(self.segments) == 1:
            return self.segments[0].transfers()
        return [dict(m, segment=s) for s, seg in enumerate(self.segments) for m in seg.transfers()]
