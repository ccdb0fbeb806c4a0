r"""The interpolation pipeline end to end (§4–§9).

:func:`interpolate` runs, for two keyframes on one mesh:

1. preprocessing — principal matching and polar decomposition of both keyframes;
2. matching (§5) — :func:`polarinterp.pipeline.matching.match_indices`;
3. splatting (§6.1) — :func:`polarinterp.pipeline.splatting.splat`;
4. potentials with boundary distribution (§6.2, eq. 6) —
   :func:`polarinterp.pipeline.boundary.interpolate_potential`;
5. generator indices (§7, eq. 7) —
   :func:`polarinterp.pipeline.generators.interpolate_generators`;
6. detail function (§8, eq. 8) — :func:`polarinterp.pipeline.detail.interpolate_detail`;
7. reconstruction (§9) — :func:`polarinterp.pipeline.reconstruct.reconstruct_frames`;
8. synchronisation (§9, eq. 9) — :func:`polarinterp.pipeline.sync.synchronize`;
9. magnitudes — :func:`polarinterp.pipeline.magnitudes.interpolate_magnitudes`.

:func:`interpolate_keyframes` chains :func:`interpolate` over a sequence of keyframes
at given times; consecutive segments share their keyframe, so the result is
continuous at the keys.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField, PolarField, decompose
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.boundary import interpolate_potential
from polarinterp.pipeline.detail import interpolate_detail
from polarinterp.pipeline.generators import interpolate_generators
from polarinterp.pipeline.geodesics import GeodesicOracle, SiteGeodesics
from polarinterp.pipeline.magnitudes import interpolate_magnitudes
from polarinterp.pipeline.matching import Matching, match_indices
from polarinterp.pipeline.reconstruct import reconstruct_frames
from polarinterp.pipeline.splatting import splat
from polarinterp.pipeline.sync import synchronize

__all__ = ["Interpolation", "PipelineOptions", "interpolate", "interpolate_keyframes"]


@dataclass
class PipelineOptions:
    """Stage choices and their options (defaults: the exact/fast choices).

    Attributes
    ----------
    matcher : {"lp", "milp", "cvxpy", "flow"}
    loops : {"all", "nonzero"}
        Which boundary loops are matching sites.
    loop_times : (float, float) or None
        Loop split/merge timing (§6.2); ``None`` for no waiting.
    spread : bool
        Split overlapping same-sign units onto free nearby vertices (see
        :func:`~polarinterp.pipeline.splatting.splat`); on by default, off in
        :meth:`paper`.
    boundary : {"exact", "cg"}
    boundary_tol : float
        CG ratio on the squared projected gradient.
    boundary_gram : {"schur", "dense"}
        How the exact eq. 6 solver applies ``G⁻¹``.
    boundary_precondition : bool
        Spatial (Schur complement) preconditioner of the eq. 6 CG.
    generators : {"greedy", "dp", "fixed"}
    generator_radius : int
    detail : {"closed", "cg"}
    detail_tol : float
    reconstruct : {"tree", "lsq"}
    sync : {"chain", "eigen", "sdp"}
    sync_weights : {"uniform", "area"}
    magnitudes : {"log", "linear"}
    geodesics : GeodesicOracle, optional
        A prepared geodesic backend (default: Dijkstra on the edge graph).
    geodesic_paths : GeodesicOracle, optional
        A prepared backend for the paths only (default: ``geodesics``).
    lp_backend, sdp_backend : backend instances, optional
    """

    matcher: str = "lp"
    loops: str = "all"
    loop_times: tuple[float, float] | None = (0.25, 0.75)
    spread: bool = True
    boundary: str = "exact"
    boundary_tol: float = 1e-16
    boundary_gram: str = "schur"
    boundary_precondition: bool = True
    generators: str = "dp"
    generator_radius: int = 0
    detail: str = "closed"
    detail_tol: float = 1e-13
    reconstruct: str = "tree"
    sync: str = "chain"
    sync_weights: str = "uniform"
    magnitudes: str = "log"
    geodesics: GeodesicOracle | None = None
    geodesic_paths: GeodesicOracle | None = None
    lp_backend: Any | None = None
    sdp_backend: Any | None = None

    @classmethod
    def paper(cls, **kw: Any) -> PipelineOptions:
        """The paper's choices: MILP matching, CG (eq. 6 and 8), greedy rounding, least
        squares reconstruction, SDP synchronisation."""
        base: dict[str, Any] = dict(
            matcher="milp",
            spread=False,
            boundary="cg",
            generators="greedy",
            detail="cg",
            reconstruct="lsq",
            sync="sdp",
        )
        base.update(kw)
        return cls(**base)


@dataclass
class Interpolation:
    """An interpolated sequence of N-RoSy fields.

    Attributes
    ----------
    N : int
    times : (n+1,) float
    angles : (n+1, |F|) float
        Representative angle per face (face bases), radians.
    magnitudes : (n+1, |F|) float
    vertex_indices : (n+1, |V|) int64
        Prescribed interior-vertex index numerators.
    boundary_indices : (n+1, |B|) int64
        Prescribed loop index numerators.
    generator_indices : (n+1, 2g) int64
        Prescribed generator index numerators.
    psi_v : (n+1, |V|) float
    alpha : (n+1, 2g) float
    psi_f : (n+1, |F|) float
    gamma : (n+1,) float
        Power-form global rotation chosen by the synchroniser.
    matchings : list of Matching
        One per segment.
    key_frames : list of int
        Frame numbers of the keyframes.
    timings : dict
        Seconds per stage (summed over segments).
    statuses : dict
        Per stage: method, solver, status, objective, iterations.
    """

    N: int
    times: np.ndarray
    angles: np.ndarray
    magnitudes: np.ndarray
    vertex_indices: np.ndarray
    boundary_indices: np.ndarray
    generator_indices: np.ndarray
    psi_v: np.ndarray
    alpha: np.ndarray
    psi_f: np.ndarray
    gamma: np.ndarray
    matchings: list[Matching]
    key_frames: list[int]
    timings: dict[str, float] = field(default_factory=dict)
    statuses: dict[str, Any] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def matching(self) -> Matching:
        """The first segment's matching."""
        return self.matchings[0]

    def field(self, k: int) -> NRoSyField:
        """Frame ``k`` as an :class:`NRoSyField`."""
        return NRoSyField(self.N, self.angles[k].copy(), self.magnitudes[k].copy())

    def singularities(self, k: int) -> list[dict[str, int]]:
        """Prescribed ``[{"vertex": v, "index": I}]`` of frame ``k``."""
        vi = self.vertex_indices[k]
        return [{"vertex": int(v), "index": int(vi[v])} for v in np.flatnonzero(vi)]

    def summary(self) -> dict[str, Any]:
        """Plain data for a run report: sizes, key frames, matching, timings, statuses."""
        return {
            "N": self.N,
            "frames": self.n_frames,
            "key_frames": list(self.key_frames),
            "matching": [m.to_dict() for m in self.matchings],
            "timings": dict(self.timings),
            "statuses": self.statuses,
        }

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


def _check_fields(mesh: TriMesh, fields: Sequence[NRoSyField]) -> int:
    N = fields[0].N
    for i, f in enumerate(fields):
        if not isinstance(f, NRoSyField):
            raise InputError(f"keyframe {i} is a {type(f).__name__}, not an NRoSyField")
        if f.N != N:
            raise InputError(
                f"keyframes have different symmetry orders: keyframe 0 has N={N}, "
                f"keyframe {i} has N={f.N}"
            )
        if f.n_faces != mesh.n_faces:
            raise InputError(
                f"keyframe {i} has {f.n_faces} faces but the mesh has {mesh.n_faces} "
                "(a field of a different mesh?)"
            )
    return N


def _segment(
    mesh: TriMesh,
    f0: NRoSyField,
    f1: NRoSyField,
    p0: PolarField,
    p1: PolarField,
    n: int,
    opt: PipelineOptions,
    sg: SiteGeodesics,
    timings: dict[str, float],
    statuses: dict[str, Any],
) -> dict[str, Any]:
    N = f0.N

    def tick(name: str, t0: float) -> float:
        t1 = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + (t1 - t0)
        return t1

    t = time.perf_counter()
    mt = match_indices(
        mesh,
        p0.indices,
        p1.indices,
        method=opt.matcher,  # type: ignore[arg-type]
        geodesics=sg,
        loops=opt.loops,  # type: ignore[arg-type]
        lp_backend=opt.lp_backend,
    )
    t = tick("matching", t)
    statuses.setdefault("matching", []).append(
        {
            "method": opt.matcher,
            "solver": mt.solver,
            "status": mt.status,
            "objective": mt.objective,
            "integral": mt.integral,
            "integrality_gap": mt.integrality_gap,
        }
    )
    sp_ = splat(mesh, mt, n, loop_times=opt.loop_times, geodesics=sg, spread=opt.spread)
    t = tick("splatting", t)
    br = interpolate_potential(
        mesh,
        N,
        sp_,
        p0.psi_v,
        p1.psi_v,
        method=opt.boundary,  # type: ignore[arg-type]
        tol=opt.boundary_tol,
        gram=opt.boundary_gram,  # type: ignore[arg-type]
        precondition=opt.boundary_precondition,
    )
    t = tick("boundary", t)
    statuses.setdefault("boundary", []).append(
        {
            "method": br.method,
            "iterations": br.iterations,
            "objective": br.objective,
            "residual": br.residual,
        }
    )
    gr = interpolate_generators(
        mesh,
        N,
        br.psi_v,
        p0.indices.generator,
        p1.indices.generator,
        method=opt.generators,  # type: ignore[arg-type]
        radius=opt.generator_radius,
    )
    t = tick("generators", t)
    statuses.setdefault("generators", []).append(
        {"method": gr.method, "objective": gr.objective, "relaxed_objective": gr.relaxed_objective}
    )
    dr = interpolate_detail(
        mesh,
        br.psi_v,
        gr.alpha,
        p0.psi_f,
        p1.psi_f,
        method=opt.detail,  # type: ignore[arg-type]
        tol=opt.detail_tol,
    )
    t = tick("detail", t)
    statuses.setdefault("detail", []).append(
        {"method": dr.method, "iterations": dr.iterations, "objective": dr.objective}
    )
    rr = reconstruct_frames(
        mesh,
        N,
        br.psi_v,
        gr.alpha,
        dr.psi_f,
        method=opt.reconstruct,  # type: ignore[arg-type]
    )
    t = tick("reconstruct", t)
    statuses.setdefault("reconstruct", []).append({"method": rr.method, "residual": rr.residual})
    sr = synchronize(
        mesh,
        N,
        rr.angles,
        f0.angles,
        f1.angles,
        method=opt.sync,  # type: ignore[arg-type]
        weights=opt.sync_weights,  # type: ignore[arg-type]
        sdp_backend=opt.sdp_backend,
    )
    t = tick("sync", t)
    statuses.setdefault("sync", []).append(
        {"method": sr.method, "solver": sr.solver, "status": sr.status, "objective": sr.objective}
    )
    times = np.arange(n + 1) / n
    mags = interpolate_magnitudes(
        f0.magnitudes,
        f1.magnitudes,
        times,
        method=opt.magnitudes,  # type: ignore[arg-type]
    )
    angles = sr.angles
    # the keyframes themselves, exactly (the pipeline reproduces them to ~1e-12)
    angles[0], angles[n] = f0.angles, f1.angles
    tick("magnitudes", t)
    return {
        "angles": angles,
        "magnitudes": mags,
        "vertex": sp_.vertex,
        "boundary": sp_.budget,
        "generator": gr.indices,
        "psi_v": br.psi_v,
        "alpha": gr.alpha,
        "psi_f": dr.psi_f,
        "gamma": sr.gamma,
        "matching": mt,
        "reproduction_error": _endpoint_error(N, sr.angles, f0, f1),
    }


def _endpoint_error(N: int, angles: np.ndarray, f0: NRoSyField, f1: NRoSyField) -> float:
    e = [
        np.abs(np.angle(np.exp(1j * N * (angles[k] - f.angles)))).max() / N
        for k, f in ((0, f0), (-1, f1))
    ]
    return float(max(e))


def interpolate(
    mesh: TriMesh,
    field0: NRoSyField,
    field1: NRoSyField,
    n: int,
    *,
    options: PipelineOptions | None = None,
) -> Interpolation:
    """Interpolate two keyframe N-RoSy fields in ``n`` steps (frames ``0..n``).

    Parameters
    ----------
    mesh : TriMesh
    field0, field1 : NRoSyField
        Keyframes at ``t = 0`` and ``t = 1`` (same N, fields of ``mesh``).
    n : int
        Number of intervals (``n ≥ 1``).
    options : PipelineOptions, optional

    Returns
    -------
    Interpolation

    Raises
    ------
    InputError
        Different N, fields of another mesh, ``n < 1``.
    TopologyError
        Keyframe indices that break the index theorem.
    """
    return interpolate_keyframes(mesh, [field0, field1], n, options=options)


def interpolate_keyframes(
    mesh: TriMesh,
    fields: Sequence[NRoSyField],
    n: int | Sequence[int],
    *,
    times: Sequence[float] | None = None,
    options: PipelineOptions | None = None,
) -> Interpolation:
    """Piecewise interpolation through ``m ≥ 2`` keyframes.

    Parameters
    ----------
    mesh : TriMesh
    fields : sequence of NRoSyField
        Keyframes in time order.
    n : int or sequence of int
        Intervals per segment (one int for all segments).
    times : sequence of float, optional
        Strictly increasing key times (default ``0, 1, …, m−1``). Frame times are
        uniform within each segment.
    options : PipelineOptions, optional

    Returns
    -------
    Interpolation
        Frames of all segments, each shared keyframe once; ``key_frames`` lists their
        frame numbers.
    """
    opt = options or PipelineOptions()
    if len(fields) < 2:
        raise InputError(f"need at least two keyframes, got {len(fields)}")
    N = _check_fields(mesh, fields)
    nseg = len(fields) - 1
    ns = [n] * nseg if np.ndim(n) == 0 else list(n)  # type: ignore[arg-type]
    if len(ns) != nseg:
        raise InputError(f"{len(ns)} segment lengths given for {nseg} segments")
    for v in ns:
        if isinstance(v, bool) or int(v) != v or v < 1:
            raise InputError(f"the number of frame intervals n must be an integer >= 1, got {v!r}")
    kt = np.arange(nseg + 1, dtype=float) if times is None else np.asarray(times, dtype=float)
    if kt.shape != (nseg + 1,) or np.any(np.diff(kt) <= 0):
        raise InputError(f"key times must be {nseg + 1} strictly increasing numbers, got {times!r}")
    timings: dict[str, float] = {}
    statuses: dict[str, Any] = {}
    t = time.perf_counter()
    polars = [decompose(mesh, f) for f in fields]
    timings["preprocess"] = time.perf_counter() - t
    sg = SiteGeodesics(mesh, opt.geodesics, opt.geodesic_paths)
    parts = []
    for s in range(nseg):
        parts.append(
            _segment(
                mesh,
                fields[s],
                fields[s + 1],
                polars[s],
                polars[s + 1],
                int(ns[s]),
                opt,
                sg,
                timings,
                statuses,
            )
        )

    def cat(key: str) -> np.ndarray:
        return np.concatenate([p[key] if i == 0 else p[key][1:] for i, p in enumerate(parts)])

    frame_times = np.concatenate(
        [
            (kt[s] + (kt[s + 1] - kt[s]) * np.arange(ns[s] + 1) / ns[s])[(0 if s == 0 else 1) :]
            for s in range(nseg)
        ]
    )
    statuses["reproduction_error"] = max(p["reproduction_error"] for p in parts)
    return Interpolation(
        N=N,
        times=frame_times,
        angles=cat("angles"),
        magnitudes=cat("magnitudes"),
        vertex_indices=cat("vertex"),
        boundary_indices=cat("boundary"),
        generator_indices=cat("generator"),
        psi_v=cat("psi_v"),
        alpha=cat("alpha"),
        psi_f=cat("psi_f"),
        gamma=cat("gamma"),
        matchings=[p["matching"] for p in parts],
        key_frames=[0, *(int(x) for x in np.cumsum(ns))],
        timings=timings,
        statuses=statuses,
    )
