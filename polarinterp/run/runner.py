r"""The stage-driven runner: config → resolved config → mesh → keyframes → frames.

:func:`run_config` is what ``polarinterp run`` executes:

1. resolve the config against the plugin manager (every name, option and default);
2. instantiate every distinct backend **once** (:func:`polarinterp.config.build_backends`)
   and build the mesh with the run-wide Poisson backend, so ``Δ0`` and the face
   Laplacian are factorised once per run; the geodesic backend is prepared once per
   mesh (:func:`polarinterp.plugins._common.site_geodesics`);
3. load or design the keyframes (``rawfield`` / ``npz`` / ``design``);
4. for every segment between consecutive keyframes call **each stage through its
   interface**, via :meth:`~polarinterp.registry.PolarInterpPluginManager.call_stage`
   (so observer hooks see every call and its wall time): preprocessor (once per
   keyframe), matcher, splatter, boundary optimizer, generator solver, detail
   interpolator, reconstructor, synchronizer, magnitude interpolator;
5. quality metrics (:func:`polarinterp.pipeline.metrics.evaluate`) and the linear
   baseline's (:func:`polarinterp.pipeline.metrics.baseline_metrics`).

``pipeline: linear`` replaces step 4 by the Fig. 18 baseline
:math:`(1-t)w^0 + t w^1` on the power form.

:func:`run_stages` is the one implementation of the glue between stages (sites and
costs of §5, :math:`θ_{exact} = ⋆_1 d_0ψ_v`, the smooth connection, the power-form
chain of §9); :func:`polarinterp.pipeline.interpolate.interpolate_keyframes` is a thin
wrapper over it.
"""

from __future__ import annotations

import itertools
import json
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from polarinterp.errors import InputError, SolverError
from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.records import StageContext

__all__ = [
    "NullProgress",
    "Progress",
    "RunResult",
    "SegmentResult",
    "load_keyframe",
    "matching_sites",
    "run_config",
    "run_stages",
]


class Progress(Protocol):
    """What the runner reports while it works (a rich display in the CLI)."""

    def start(self, total_stage_calls: int, n_frames: int) -> None:
        """Called once the run's size is known."""

    def stage(self, stage: str, name: str, segment: int) -> None:
        """A stage call is about to start."""

    def stage_done(self, stage: str, name: str, segment: int, seconds: float) -> None:
        """A stage call finished."""

    def frame(self, what: str, k: int, total: int) -> None:
        """Per-frame work (``what``: "metrics", "baseline", "writing") reached frame ``k``."""

    def message(self, text: str) -> None:
        """A setup step (mesh, keyframes, backends)."""


class NullProgress:
    """A :class:`Progress` that shows nothing."""

    def start(self, total_stage_calls: int, n_frames: int) -> None:
        """Nothing."""

    def stage(self, stage: str, name: str, segment: int) -> None:
        """Nothing."""

    def stage_done(self, stage: str, name: str, segment: int, seconds: float) -> None:
        """Nothing."""

    def frame(self, what: str, k: int, total: int) -> None:
        """Nothing."""

    def message(self, text: str) -> None:
        """Nothing."""


@dataclass
class SegmentResult:
    """One keyframe interval, frames ``first..last`` (global numbers).

    Attributes
    ----------
    first, last : int
    angles, magnitudes : ndarray, shape (n_s+1, |F|)
    vertex_indices : ndarray of int64, shape (n_s+1, |V|)
    boundary_indices : ndarray of int64, shape (n_s+1, |B|)
    generator_indices : ndarray of int64, shape (n_s+1, 2g)
    psi_v, alpha, psi_f, gamma : ndarray
    matching : list of dict
        ``[{"from": {...}, "to": {...}, "amount": T}]`` (nonzero plan entries).
    statuses : dict
        Per stage kind: solver, status, objective, iterations …
    reproduction_error : float
        Largest angle error (rad, mod 2π/N) of the pipeline's own end frames.
    results : dict
        The raw stage results of the segment (keyed by stage kind) and the matching's
        ``sources``, ``targets``, ``cost``, ``site_geodesics`` and the synchroniser's
        ``power_forms``; not part of the written outputs.
    """

    first: int
    last: int
    angles: np.ndarray
    magnitudes: np.ndarray
    vertex_indices: np.ndarray
    boundary_indices: np.ndarray
    generator_indices: np.ndarray
    psi_v: np.ndarray
    alpha: np.ndarray
    psi_f: np.ndarray
    gamma: np.ndarray
    matching: list[dict[str, Any]]
    statuses: dict[str, Any]
    reproduction_error: float = 0.0
    results: dict[str, Any] = field(default_factory=dict, repr=False)


@dataclass
class RunResult:
    """Everything ``polarinterp run`` writes.

    Attributes
    ----------
    resolved : ResolvedConfig
    mesh : TriMesh
    N : int
    times : ndarray, shape (n+1,)
    angles, magnitudes : ndarray, shape (n+1, |F|)
    vertex_indices, boundary_indices, generator_indices : ndarray of int64
        Prescribed index numerators per frame (for ``pipeline: linear``: recomputed).
    key_frames : list of int
    keyframes : list of NRoSyField
    segments : list of SegmentResult
    stage_times : dict
        Per stage kind: ``{"name", "seconds", "calls"}``.
    setup_times : dict
        Seconds for ``mesh``, ``keyframes``, ``backends``, ``metrics``, ``baseline``.
    metrics : dict
        :func:`polarinterp.pipeline.metrics.evaluate` of the output.
    baseline : list of dict or None
        :func:`polarinterp.pipeline.metrics.baseline_metrics` per segment.
    run_id : str
    wall_time : float
    """

    resolved: Any
    mesh: TriMesh
    N: int
    times: np.ndarray
    angles: np.ndarray
    magnitudes: np.ndarray
    vertex_indices: np.ndarray
    boundary_indices: np.ndarray
    generator_indices: np.ndarray
    key_frames: list[int]
    keyframes: list[NRoSyField]
    segments: list[SegmentResult]
    stage_times: dict[str, dict[str, Any]] = field(default_factory=dict)
    setup_times: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    baseline: list[dict[str, Any]] | None = None
    run_id: str = ""
    wall_time: float = 0.0

    @property
    def n_frames(self) -> int:
        """``n + 1``."""
        return int(self.times.shape[0])

    def field(self, k: int) -> NRoSyField:
        """Frame ``k`` as an :class:`NRoSyField`."""
        return NRoSyField(self.N, self.angles[k].copy(), self.magnitudes[k].copy())

    def frames_dict(self) -> list[dict[str, Any]]:
        """Per frame ``{"t", "singularities", "boundary_indices", "generator_indices"}``."""
        from polarinterp.pipeline.interpolate import frames_dict

        return frames_dict(
            self.times, self.vertex_indices, self.boundary_indices, self.generator_indices
        )

    def matching(self) -> list[dict[str, Any]]:
        """Every segment's transfers, with ``"segment"`` added when there are several."""
        if len(self.segments) == 1:
            return list(self.segments[0].matching)
        return [dict(m, segment=s) for s, seg in enumerate(self.segments) for m in seg.matching]


# -- keyframes -----------------------------------------------------------------------------
def load_keyframe(mesh: TriMesh, spec: Any, N: int, seed: int, where: str) -> NRoSyField:
    """One keyframe of a resolved config as an :class:`NRoSyField`.

    Parameters
    ----------
    mesh : TriMesh
    spec : ResolvedKeyframe
    N : int
        The run's symmetry order; a file with another N is an :class:`InputError`.
    seed : int
        Random start of ``smoothest`` designs.
    where : str
        ``keyframes[i]``, for messages.

    Returns
    -------
    NRoSyField

    Raises
    ------
    InputError
        Unreadable file, wrong N, a field of another mesh, a bad design spec.
    """
    from polarinterp.io.fields import load_field

    if spec.source == "rawfield":
        f = load_field(mesh, spec.rawfield)
    elif spec.source == "npz":
        f = _load_npz_keyframe(mesh, Path(spec.npz), spec.frame)
    else:
        f = _design_keyframe(mesh, spec.design, N, seed, where)
    if f.N != N:
        raise InputError(f"{where}: keyframe has N={f.N} but the config says N={N}")
    return f


def _load_npz_keyframe(mesh: TriMesh, path: Path, frame: int | None) -> NRoSyField:
    """An ``.npz`` field file, or one frame of a ``polarinterp run`` ``field.npz``."""
    import zipfile

    from polarinterp.io.fields import load_field

    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{path}: cannot read as .npz ({exc})") from None
    vec = arrays.get("vectors")
    if vec is None or vec.ndim != 3:
        return load_field(mesh, path)
    k = -1 if frame is None else int(frame)
    if not -vec.shape[0] <= k < vec.shape[0]:
        raise InputError(f"{path}: frame {k} out of range ({vec.shape[0]} frames)")
    if "N" not in arrays:
        raise InputError(f"{path}: key 'N' is missing")
    N = int(np.asarray(arrays["N"]).reshape(()))
    if vec.shape[1] != mesh.n_faces:
        raise InputError(
            f"{path}: key 'vectors' has {vec.shape[1]} faces but the mesh has {mesh.n_faces}"
        )
    f = NRoSyField.from_vectors(mesh, N, vec[k], source=str(path))
    mags = arrays.get("magnitudes")
    if mags is not None:
        if mags.shape != vec.shape[:2]:
            raise InputError(
                f"{path}: key 'magnitudes' has shape {mags.shape}, expected {vec.shape[:2]}"
            )
        f = NRoSyField(N, f.angles, np.asarray(mags[k], dtype=float))
    return f


def _design_keyframe(
    mesh: TriMesh, design: dict[str, Any], N: int, seed: int, where: str
) -> NRoSyField:
    from polarinterp.config.models import PrescribedDesign, SmoothestDesign
    from polarinterp.field.design import design_from_indices, design_smoothest

    if design["method"] == "prescribed":
        d = PrescribedDesign.model_validate(design)
        for s in d.singularities:
            if not 0 <= s.vertex < mesh.n_vertices:
                raise InputError(
                    f"{where}.design.singularities: vertex {s.vertex} out of range "
                    f"(the mesh has {mesh.n_vertices} vertices)"
                )
        return design_from_indices(
            mesh,
            N,
            {s.vertex: s.index for s in d.singularities},
            boundary=d.boundary_indices,
            generators=d.generator_indices,
            theta0=d.theta0,
            verify=d.verify,
        ).field
    sd = SmoothestDesign.model_validate(design)
    align: dict[int, float] = {}
    b1, b2 = mesh.face_bases
    for c in sd.constraints:
        if not 0 <= c.face < mesh.n_faces:
            raise InputError(
                f"{where}.design.constraints: face {c.face} out of range "
                f"(the mesh has {mesh.n_faces} faces)"
            )
        if c.angle is not None:
            align[c.face] = float(c.angle)
        else:
            v = np.asarray(c.vector, dtype=float)
            x, y = float(v @ b1[c.face]), float(v @ b2[c.face])
            if np.hypot(x, y) <= 1e-12 * max(float(np.linalg.norm(v)), 1e-300):
                raise InputError(
                    f"{where}.design.constraints: vector of face {c.face} is normal to the face"
                )
            align[c.face] = float(np.arctan2(y, x))
    return design_smoothest(mesh, N, align or None, seed=seed)


# -- sites (§5) ----------------------------------------------------------------------------
def matching_sites(
    mesh: TriMesh, p0: Any, p1: Any, *, loops: str = "all", zero_sites: str = "auto"
) -> tuple[Any, Any]:
    """The two :class:`~polarinterp.stages.matcher.Sites` of §5 for two polar keyframes.

    Singular interior vertices and boundary loops (every loop for ``loops="all"``, only
    nonzero ones for ``"nonzero"``); with ``zero_sites`` the other side's singular
    vertices are added as index-0 sites (pair creation), as
    :func:`polarinterp.pipeline.matching.match_indices` does.

    Raises
    ------
    InputError, TopologyError
        Incompatible keyframes (:func:`polarinterp.pipeline.matching.check_indices_compatible`).
    """
    from polarinterp.field.matching import Indices
    from polarinterp.pipeline.matching import matching_sites as site_lists
    from polarinterp.stages.matcher import Sites

    idx = [
        Indices(
            p.N,
            np.asarray(p.vertex_indices),
            np.asarray(p.boundary_indices),
            np.asarray(p.generator_indices),
            mesh.chi,
        )
        for p in (p0, p1)
    ]
    src, q0, tgt, q1 = site_lists(mesh, idx[0], idx[1], loops=loops, zero_sites=zero_sites)

    def as_sites(lst: list[tuple[str, int]], q: np.ndarray) -> Sites:
        return Sites(
            vertex=np.array([v if k == "vertex" else -1 for k, v in lst], dtype=np.int64),
            loop=np.array([v if k == "loop" else -1 for k, v in lst], dtype=np.int64),
            index=np.asarray(q, dtype=np.int64),
        )

    return as_sites(src, q0), as_sites(tgt, q1)


def _transfers(sources: Any, targets: Any, plan: np.ndarray) -> list[dict[str, Any]]:
    """Nonzero plan entries as ``{"from": {"vertex"|"loop": i}, "to": …, "amount": T}``."""
    from polarinterp.plugins._common import sites_to_list

    a, b = sites_to_list(sources), sites_to_list(targets)
    return [
        {"from": {a[i][0]: a[i][1]}, "to": {b[j][0]: b[j][1]}, "amount": int(plan[i, j])}
        for i, j in zip(*np.nonzero(plan), strict=True)
    ]


# -- the stage-driven pipeline ---------------------------------------------------------------
class _Caller:
    """Calls stages through the plugin manager, accumulating wall time per stage kind."""

    def __init__(
        self,
        pm: Any,
        stages: dict[str, Any],
        run_id: str,
        config: dict[str, Any],
        progress: Progress,
        metadata: dict[str, Any],
    ) -> None:
        self.pm, self.stages, self.run_id, self.config = pm, stages, run_id, config
        self.progress, self.metadata = progress, metadata
        self.times: dict[str, dict[str, Any]] = {}

    def __call__(
        self, kind: str, method: str, *args: Any, segment: int = 0, frame: int | None = None
    ) -> Any:
        stage = self.stages.get(kind)
        if stage is None:
            raise InputError(f"no implementation of stage '{kind}' is registered")
        name = getattr(stage, "name", type(stage).__name__)
        ctx = StageContext(
            run_id=self.run_id,
            config=self.config,
            segment=segment,
            frame=frame,
            metadata=self.metadata,
        )
        self.progress.stage(kind, name, segment)
        result, seconds = self.pm.call_stage(kind, name, ctx, getattr(stage, method), *args)
        rec = self.times.setdefault(kind, {"name": name, "seconds": 0.0, "calls": 0})
        rec["seconds"] += seconds
        rec["calls"] += 1
        self.progress.stage_done(kind, name, segment, seconds)
        return result


def _keyframe_field(mesh: TriMesh, f: NRoSyField) -> Any:
    from polarinterp.stages.preprocessor import KeyframeField

    unit = NRoSyField(f.N, f.angles, np.ones_like(f.magnitudes))
    return KeyframeField(N=f.N, vectors=unit.vectors(mesh), magnitudes=f.magnitudes.copy())


def _segment(
    call: _Caller,
    mesh: TriMesh,
    s: int,
    f0: NRoSyField,
    f1: NRoSyField,
    p0: Any,
    p1: Any,
    n: int,
    first: int,
    geodesic_backend: Any,
    sync_weights: str = "uniform",
) -> SegmentResult:
    from polarinterp.pipeline.crossings import forced_changes, generator_crossings
    from polarinterp.pipeline.detail import smooth_connections
    from polarinterp.pipeline.generators import exact_connections
    from polarinterp.pipeline.geodesics import site_geodesics
    from polarinterp.pipeline.subedge import detail_offsets
    from polarinterp.pipeline.sync import power_forms
    from polarinterp.plugins._common import sites_to_list
    from polarinterp.solvers.sdp import chain_synchronization_matrix
    from polarinterp.stages import (
        BoundaryProblem,
        DetailProblem,
        GeneratorProblem,
        MagnitudeProblem,
        MatchingProblem,
        ReconstructionProblem,
        SplatProblem,
        SynchronizationProblem,
    )

    N = f0.N
    times = np.arange(n + 1) / n
    statuses: dict[str, Any] = {}
    # §5 matching: sites, squared geodesic costs (the splatter's geodesic backend)
    matcher = call.stages["matcher"]
    src, tgt = matching_sites(
        mesh,
        p0,
        p1,
        loops=getattr(matcher.options, "loops", "all"),
        zero_sites=getattr(matcher.options, "zero_sites", "auto"),
    )
    sg = site_geodesics(mesh, geodesic_backend)
    D = sg.distance_matrix(sites_to_list(src), sites_to_list(tgt))
    cost = D**2
    mt = call("matcher", "match", MatchingProblem(N, src, tgt, cost), segment=s)
    plan = np.asarray(mt.plan)
    if (
        not np.issubdtype(plan.dtype, np.integer)
        or plan.shape != D.shape
        or np.any(plan.sum(axis=1) != src.index)
        or np.any(plan.sum(axis=0) != tgt.index)
    ):
        raise SolverError(
            f"matcher '{matcher.name}' returned a plan that is not integral or "
            "does not meet the marginals (Prop. 5.1)"
        )
    statuses["matcher"] = {
        "solver": mt.solver,
        "status": str(mt.status),
        "objective": float(mt.objective),
        "max_fractionality": float(mt.max_fractionality),
        "integral": bool(mt.max_fractionality <= 1e-6),
    }
    # §6.1 splatting
    sched = call(
        "splatter",
        "splat",
        mesh,
        SplatProblem(
            N, times, src, tgt, plan, p0.generator_indices, p1.generator_indices
        ),
        segment=s,
    )
    sums = sched.vertex_indices.sum(axis=1) + sched.boundary_budget.sum(axis=1)
    bad = np.flatnonzero(sums != N * mesh.chi)
    if bad.size:
        raise SolverError(
            f"splatter: frame {first + int(bad[0])} breaks the index theorem "
            f"({int(sums[bad[0]])} != N·χ = {N * mesh.chi})"
        )
    statuses["splatter"] = {
        "paths": len(sched.paths),
        "path_vertices": int(sum(len(p) for p in sched.paths)),
        "pair_paths": max(len(sched.paths) - int(np.count_nonzero(plan)), 0),
    }
    # §6.2 eq. 6
    pot = call(
        "boundary_optimizer",
        "optimize",
        mesh,
        BoundaryProblem(N, sched, p0.curvature, p1.curvature, p0.psi_v, p1.psi_v),
        segment=s,
    )
    statuses["boundary_optimizer"] = {
        "status": str(pot.status),
        "objective": float(pot.objective),
        "iterations": int(pot.iterations),
    }
    psi_v = np.asarray(pot.psi_v, dtype=float)
    # §7 eq. 7, with the singularities' crossings of the generator cycles
    theta_ex = exact_connections(mesh, psi_v)
    crossings = generator_crossings(mesh, sched.vertex_indices, sched.boundary_budget)
    gen = call(
        "generator_solver",
        "solve",
        mesh,
        GeneratorProblem(
            N, times, theta_ex, p0.generator_indices, p1.generator_indices, crossings
        ),
        segment=s,
    )
    alpha = np.asarray(gen.alpha, dtype=float).reshape(n + 1, 2 * mesh.genus)
    gen_indices = np.asarray(gen.indices, dtype=np.int64).reshape(n + 1, -1)
    forced = forced_changes(gen_indices, crossings, first_frame=first)
    statuses["generator_solver"] = {
        "objective": float(gen.objective),
        "crossings": int(np.abs(np.diff(crossings, axis=0)).sum()),
        "forced_changes": forced,
    }
    # §8 eq. 8 (ψ_v and α travel with the connection: no split back)
    conn = smooth_connections(mesh, psi_v, alpha)
    sub_edge = getattr(sched, "sub_edge", None)
    offsets = None if sub_edge is None else detail_offsets(mesh, N, sub_edge)
    det = call(
        "detail_interpolator",
        "interpolate",
        mesh,
        DetailProblem(times, p0.psi_f, p1.psi_f, conn, psi_v, alpha, N, offsets),
        segment=s,
    )
    statuses["detail_interpolator"] = {
        "status": str(det.status),
        "objective": float(det.objective),
        "iterations": int(det.iterations),
    }
    legal = getattr(det, "legalization", None)
    if legal is not None:
        statuses["detail_interpolator"]["legalization"] = {
            **legal,
            "corrected_frames": [first + int(k) for k in legal.get("corrected_frames", [])],
            "failed_frames": [first + int(k) for k in legal.get("failed_frames", [])],
        }
    psi_f = np.asarray(det.psi_f, dtype=float)
    # §9 reconstruction
    rec = call(
        "reconstructor",
        "reconstruct",
        mesh,
        ReconstructionProblem(N, conn, psi_f, int(p0.anchor_face), psi_v, alpha),
        segment=s,
    )
    statuses["reconstructor"] = {"residual": float(np.max(rec.residual, initial=0.0))}
    phi = np.angle(np.asarray(rec.vectors))
    # §9 eq. 9 on the (weighted) unit power forms
    W, z0, zn = power_forms(mesh, N, phi, f0.angles, f1.angles, weights=sync_weights)
    C = chain_synchronization_matrix(W)
    sync = call(
        "synchronizer",
        "synchronize",
        SynchronizationProblem(
            C, np.array([0, n], dtype=np.int64), np.array([z0, zn], dtype=np.complex128)
        ),
        segment=s,
    )
    gamma = np.angle(np.asarray(sync.z))
    statuses["synchronizer"] = {
        "solver": sync.solver,
        "status": str(sync.status),
        "objective": float(sync.objective),
        "relaxation_gap": float(sync.relaxation_gap),
    }
    angles = phi + gamma[:, None] / N
    err = max(
        float(np.abs(np.angle(np.exp(1j * N * (angles[k] - f.angles)))).max()) / N
        for k, f in ((0, f0), (n, f1))
    )
    angles[0], angles[n] = f0.angles, f1.angles  # the keyframes themselves, exactly
    # magnitudes
    mag = call(
        "magnitude_interpolator",
        "interpolate",
        mesh,
        MagnitudeProblem(times, f0.magnitudes, f1.magnitudes),
        segment=s,
    )
    return SegmentResult(
        first=first,
        last=first + n,
        angles=angles,
        magnitudes=np.asarray(mag.magnitudes, dtype=float),
        vertex_indices=np.asarray(sched.vertex_indices, dtype=np.int64),
        boundary_indices=np.asarray(sched.boundary_budget, dtype=np.int64),
        generator_indices=gen_indices,
        psi_v=psi_v,
        alpha=alpha,
        psi_f=psi_f,
        gamma=gamma,
        matching=_transfers(src, tgt, plan),
        statuses=statuses,
        reproduction_error=err,
        results={
            "sources": src,
            "targets": tgt,
            "cost": cost,
            "site_geodesics": sg,
            "power_forms": W,
            "matcher": mt,
            "splatter": sched,
            "crossings": crossings,
            "boundary_optimizer": pot,
            "generator_solver": gen,
            "detail_interpolator": det,
            "reconstructor": rec,
            "synchronizer": sync,
        },
    )


def _linear_segment(
    mesh: TriMesh, f0: NRoSyField, f1: NRoSyField, n: int, first: int
) -> SegmentResult:
    """The Fig. 18 baseline on one segment; indices are recomputed (nothing is prescribed)."""
    from polarinterp.field import field_indices
    from polarinterp.pipeline.magnitudes import linear_baseline

    times = np.arange(n + 1) / n
    ang, mag = linear_baseline(f0, f1, times)
    ang[0], ang[n], mag[0], mag[n] = f0.angles, f1.angles, f0.magnitudes, f1.magnitudes
    vi, bi, gi = [], [], []
    for k in range(n + 1):
        _, idx = field_indices(mesh, NRoSyField(f0.N, ang[k], np.ones(mesh.n_faces)))
        vi.append(idx.vertex)
        bi.append(idx.boundary)
        gi.append(idx.generator)
    z = np.zeros((n + 1, 0))
    return SegmentResult(
        first=first,
        last=first + n,
        angles=ang,
        magnitudes=mag,
        vertex_indices=np.asarray(vi, dtype=np.int64).reshape(n + 1, mesh.n_vertices),
        boundary_indices=np.asarray(bi, dtype=np.int64).reshape(n + 1, mesh.n_boundary_loops),
        generator_indices=np.asarray(gi, dtype=np.int64).reshape(n + 1, 2 * mesh.genus),
        psi_v=z,
        alpha=z,
        psi_f=z,
        gamma=np.zeros(n + 1),
        matching=[],
        statuses={"linear": {"zero_faces": int(np.count_nonzero(mag == 0))}},
    )


def run_stages(
    mesh: TriMesh,
    keyframes: Sequence[NRoSyField],
    key_frames: Sequence[int],
    stages: dict[str, Any],
    pm: Any,
    *,
    geodesic_backend: Any | None = None,
    pipeline: str = "polar",
    run_id: str = "",
    config: dict[str, Any] | None = None,
    progress: Progress | None = None,
    sync_weights: str = "uniform",
) -> tuple[list[SegmentResult], dict[str, dict[str, Any]]]:
    """Interpolate piecewise through ``keyframes`` placed at frames ``key_frames``.

    This is the stage-driven core (no config, no files) and the only implementation of
    the glue between stages: every stage is called through its interface with
    ``pm.call_stage``. :func:`polarinterp.pipeline.interpolate_keyframes` delegates to it
    with stages built from ``PipelineOptions``.

    Parameters
    ----------
    mesh : TriMesh
    keyframes : sequence of NRoSyField
        Same N, fields of ``mesh``; at least two.
    key_frames : sequence of int
        Strictly increasing frame numbers, starting at 0.
    stages : dict
        Stage kind → instance (e.g. from :func:`polarinterp.config.build_stages`).
    pm : PolarInterpPluginManager
        Observer hooks and timings go through it.
    geodesic_backend : GeodesicSolver, optional
        For the matching costs when the splatter has none (default: edge Dijkstra).
    pipeline : {"polar", "linear"}
    run_id : str
    config : dict, optional
        The resolved config as plain data, for the observer hooks' context.
    progress : Progress, optional
    sync_weights : {"uniform", "area"}
        Face weights of the synchronisation's power forms (eq. 9).

    Returns
    -------
    segments : list of SegmentResult
    stage_times : dict
        Per stage kind ``{"name", "seconds", "calls"}``.

    Raises
    ------
    InputError
        Fewer than two keyframes, different N, fields of another mesh, bad frames.
    """
    progress = progress or NullProgress()
    if len(keyframes) < 2:
        raise InputError(f"need at least two keyframes, got {len(keyframes)}")
    kf = [int(k) for k in key_frames]
    if len(kf) != len(keyframes) or kf[0] != 0 or any(b <= a for a, b in itertools.pairwise(kf)):
        raise InputError(
            f"keyframes must fall on strictly increasing frames from 0, got {kf} "
            "(use more frames or fewer keyframes)"
        )
    N = keyframes[0].N
    for i, f in enumerate(keyframes):
        if f.N != N:
            raise InputError(
                f"keyframes have different symmetry orders: keyframe 0 has N={N}, "
                f"keyframe {i} has N={f.N}"
            )
        if f.n_faces != mesh.n_faces:
            raise InputError(
                f"keyframe {i} has {f.n_faces} faces but the mesh has "
                f"{mesh.n_faces} (a field of another mesh?)"
            )
    nseg = len(keyframes) - 1
    call = _Caller(
        pm,
        stages,
        run_id or uuid.uuid4().hex,
        config or {},
        progress,
        {
            "mesh": mesh.source,
            "n_faces": mesh.n_faces,
            "n_vertices": mesh.n_vertices,
            "N": N,
            "frames": kf[-1],
        },
    )
    progress.start(0 if pipeline == "linear" else len(keyframes) + 8 * nseg, kf[-1] + 1)
    segments: list[SegmentResult] = []
    if pipeline == "linear":
        for s in range(nseg):
            segments.append(
                _linear_segment(mesh, keyframes[s], keyframes[s + 1], kf[s + 1] - kf[s], kf[s])
            )
        return segments, call.times
    if pipeline != "polar":
        raise InputError(f"unknown pipeline {pipeline!r} (choose polar, linear)")
    polars = [
        call("preprocessor", "decompose", mesh, _keyframe_field(mesh, f), segment=max(i - 1, 0))
        for i, f in enumerate(keyframes)
    ]
    splatter = stages.get("splatter")
    geo = getattr(splatter, "backends", {}).get("geodesic", geodesic_backend)
    for s in range(nseg):
        segments.append(
            _segment(
                call,
                mesh,
                s,
                keyframes[s],
                keyframes[s + 1],
                polars[s],
                polars[s + 1],
                kf[s + 1] - kf[s],
                kf[s],
                geo,
                sync_weights,
            )
        )
    return segments, call.times


# -- whole runs ----------------------------------------------------------------------------
def run_config(
    config: Any,
    *,
    pm: Any | None = None,
    progress: Progress | None = None,
    baseline: bool | None = None,
) -> RunResult:
    """Run a config end to end (no files written; see :mod:`polarinterp.run.outputs`).

    Parameters
    ----------
    config : RunConfig, ResolvedConfig, str or Path
        A config object or a YAML file.
    pm : PolarInterpPluginManager, optional
        Default: a fresh :func:`~polarinterp.registry.get_plugin_manager`.
    progress : Progress, optional
    baseline : bool, optional
        Compute the linear baseline's metrics (default: the config's ``output.baseline``).

    Returns
    -------
    RunResult

    Raises
    ------
    ConfigValidationError
        The config does not resolve.
    InputError, TopologyError, SolverError
        Bad keyframes, incompatible indices, a failed solve.
    """
    from polarinterp.config import build_backends, build_mesh, load_config, resolve
    from polarinterp.config.load import ResolvedConfig
    from polarinterp.pipeline.interpolate import Interpolation
    from polarinterp.pipeline.metrics import baseline_metrics, evaluate
    from polarinterp.registry import get_plugin_manager

    t_start = time.perf_counter()
    progress = progress or NullProgress()
    pm = pm or get_plugin_manager()
    if isinstance(config, (str, Path)):
        config = load_config(config)
    resolved = config if isinstance(config, ResolvedConfig) else resolve(config, pm)
    if resolved.pipeline == "polar" and resolved.missing_stages:
        raise InputError(
            "no implementation registered for stage(s): " + ", ".join(resolved.missing_stages)
        )
    setup: dict[str, float] = {}
    t = time.perf_counter()
    progress.message("backends")
    instances = build_backends(resolved, pm)

    def instance(b: Any) -> Any:
        return instances[(b.kind, b.name, json.dumps(b.options, sort_keys=True))]

    stages = {
        kind: pm.create_stage(
            kind,
            s.name,
            s.options,
            {k: instance(b) for k, b in resolved.stage_backends(kind).items()},
        )
        for kind, s in resolved.stages.items()
    }
    setup["backends"] = time.perf_counter() - t
    t = time.perf_counter()
    progress.message("mesh")
    built = build_mesh(resolved, pm)
    poisson = instance(resolved.backends["poisson"]) if "poisson" in resolved.backends else None
    mesh = TriMesh(built.V, built.F, source=built.source, validate=False, poisson=poisson)
    setup["mesh"] = time.perf_counter() - t
    t = time.perf_counter()
    progress.message("keyframes")
    keyframes = [
        load_keyframe(mesh, k, resolved.N, resolved.seed, f"keyframes[{i}]")
        for i, k in enumerate(resolved.keyframes)
    ]
    key_frames = [k.frame_index for k in resolved.keyframes]
    setup["keyframes"] = time.perf_counter() - t
    run_id = uuid.uuid4().hex
    cfg_json = resolved.model_dump(mode="json")
    geo = instance(resolved.backends["geodesic"]) if "geodesic" in resolved.backends else None
    segments, stage_times = run_stages(
        mesh,
        keyframes,
        key_frames,
        stages,
        pm,
        geodesic_backend=geo,
        pipeline=resolved.pipeline,
        run_id=run_id,
        config=cfg_json,
        progress=progress,
    )

    n = key_frames[-1]
    times = np.arange(n + 1) / n
    interp = Interpolation.from_segments(
        resolved.N,
        times,
        segments,
        key_frames,
        statuses={"reproduction_error": max(s.reproduction_error for s in segments)},
    )
    res = RunResult(
        resolved=resolved,
        mesh=mesh,
        N=resolved.N,
        times=times,
        angles=interp.angles,
        magnitudes=interp.magnitudes,
        vertex_indices=interp.vertex_indices,
        boundary_indices=interp.boundary_indices,
        generator_indices=interp.generator_indices,
        key_frames=key_frames,
        keyframes=keyframes,
        segments=segments,
        stage_times=stage_times,
        setup_times=setup,
        run_id=run_id,
    )
    # quality metrics of the output (recomputed singularities vs prescribed, …)
    t = time.perf_counter()
    progress.frame("metrics", 0, res.n_frames)
    res.metrics = evaluate(mesh, interp, keyframes)
    progress.frame("metrics", res.n_frames, res.n_frames)
    setup["metrics"] = time.perf_counter() - t
    if baseline is None:
        baseline = bool(resolved.output.baseline)
    if baseline:
        t = time.perf_counter()
        res.baseline = []
        for s, seg in enumerate(segments):
            progress.frame("baseline", seg.first, res.n_frames)
            b = baseline_metrics(mesh, keyframes[s], keyframes[s + 1], seg.last - seg.first)
            res.baseline.append(dict(b, first_frame=seg.first, last_frame=seg.last))
        progress.frame("baseline", res.n_frames, res.n_frames)
        setup["baseline"] = time.perf_counter() - t
    res.wall_time = time.perf_counter() - t_start
    return res
