r"""The interpolation pipeline end to end (§4–§9), as a functional API.

:func:`interpolate` runs, for two keyframes on one mesh, the stages of §4–§9
(preprocessing, matching §5, splatting §6.1, potentials with boundary distribution
§6.2 eq. 6, generator indices §7 eq. 7, detail function §8 eq. 8, reconstruction and
synchronisation §9 eq. 9, magnitudes), each one the built-in stage plugin named by
:class:`PipelineOptions` (``polarinterp.plugins``, adapters over the
:mod:`polarinterp.pipeline` functions).

There is one orchestration: :func:`interpolate_keyframes` maps the options to stage
names, options and backends, builds the stages through a plugin manager
(:func:`polarinterp.registry.get_plugin_manager`) and calls
:func:`polarinterp.run.runner.run_stages` — the stage-driven runner behind
``polarinterp run`` — then wraps its segments in an :class:`Interpolation`.
Consecutive segments share their keyframe, so the result is continuous at the keys.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.geodesics import GeodesicOracle, PreparedBackend
from polarinterp.pipeline.matching import Matching

__all__ = [
    "Interpolation",
    "PipelineOptions",
    "build_stages",
    "interpolate",
    "interpolate_keyframes",
]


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
    spread : bool or "auto"
        Split overlapping same-sign units onto free nearby vertices (see
        :func:`~polarinterp.pipeline.splatting.splat`); ``"auto"`` (default): only where
        the stacked index cannot be held; off in :meth:`paper`.
    sub_edge : bool
        Move the field continuously while a singularity is between two vertices
        (:mod:`~polarinterp.pipeline.subedge`); on by default, off in :meth:`paper`.
    generator_changes : {"jump", "pair"}
        Forced generator changes made in one frame (default, reported), or continuous by
        a pair travelling around the handle (:mod:`~polarinterp.pipeline.handle_pairs`).
    boundary : {"exact", "cg"}
    boundary_tol : float
        CG ratio on the squared projected gradient.
    boundary_gram : {"schur", "dense"}
        How the exact eq. 6 solver applies ``G⁻¹``.
    boundary_precondition : bool
        Spatial (Schur complement) preconditioner of the eq. 6 CG.
    generators : {"greedy", "dp", "fixed"}
    generator_radius : int
    generator_rule : {"once", "free"}
        Generator integers follow the crossings and change once where forced, or eq. 7's
        unconstrained integer program (:mod:`~polarinterp.pipeline.generators`).
    generator_forced_at : {"middle", "objective"}
        Where ``"once"`` puts the forced changes.
    detail : {"closed", "cg"}
    detail_tol : float
    legalize : bool
        Keep every edge's rotation under ``π/N`` by a local correction of the detail
        part (:mod:`~polarinterp.pipeline.legalize`); on by default, off in :meth:`paper`.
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
    spread: bool | str = "auto"
    sub_edge: bool = True
    generator_changes: str = "jump"
    boundary: str = "exact"
    boundary_tol: float = 1e-16
    boundary_gram: str = "schur"
    boundary_precondition: bool = True
    generators: str = "dp"
    generator_radius: int = 0
    generator_rule: str = "once"
    generator_forced_at: str = "middle"
    detail: str = "closed"
    detail_tol: float = 1e-13
    legalize: bool = True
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
            sub_edge=False,
            boundary="cg",
            generators="greedy",
            detail="cg",
            legalize=False,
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
    forced_generator_changes : list of dict
        ``{"frame", "cycle", "amount"}``: generator index changes that no singularity
        crossing explains (the keyframes force them; ``docs/continuity.md``).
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
    forced_generator_changes: list[dict[str, int]] = field(default_factory=list)

    @classmethod
    def from_segments(
        cls,
        N: int,
        times: np.ndarray,
        segments: Sequence[Any],
        key_frames: Sequence[int],
        **kw: Any,
    ) -> Interpolation:
        """Concatenate the runner's segments (each shared keyframe once).

        Parameters
        ----------
        N : int
        times : (n+1,) float
        segments : sequence of :class:`polarinterp.run.runner.SegmentResult`
        key_frames : sequence of int
        **kw
            ``matchings``, ``timings``, ``statuses``, ``forced_generator_changes``
            (default: collected from the segments' generator statuses).
        """

        def cat(attr: str) -> np.ndarray:
            return np.concatenate(
                [
                    getattr(p, attr) if i == 0 else getattr(p, attr)[1:]
                    for i, p in enumerate(segments)
                ]
            )

        kw.setdefault("matchings", [])
        kw.setdefault(
            "forced_generator_changes",
            [
                dict(fc)
                for p in segments
                for fc in getattr(p, "statuses", {})
                .get("generator_solver", {})
                .get("forced_changes", [])
            ],
        )
        return cls(
            N=N,
            times=np.asarray(times, dtype=float),
            **{
                f: cat(f)
                for f in (
                    "angles",
                    "magnitudes",
                    "vertex_indices",
                    "boundary_indices",
                    "generator_indices",
                    "psi_v",
                    "alpha",
                    "psi_f",
                    "gamma",
                )
            },
            key_frames=list(key_frames),
            **kw,
        )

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
        return frames_dict(
            self.times, self.vertex_indices, self.boundary_indices, self.generator_indices
        )


def frames_dict(
    times: np.ndarray,
    vertex_indices: np.ndarray,
    boundary_indices: np.ndarray,
    generator_indices: np.ndarray,
) -> list[dict[str, Any]]:
    """Per frame ``{"t", "singularities", "boundary_indices", "generator_indices"}``.

    ``singularities`` is ``[{"vertex": v, "index": I}]`` of the nonzero prescribed indices.
    """
    return [
        {
            "t": float(times[k]),
            "singularities": [
                {"vertex": int(v), "index": int(vertex_indices[k][v])}
                for v in np.flatnonzero(vertex_indices[k])
            ],
            "boundary_indices": [int(x) for x in boundary_indices[k]],
            "generator_indices": [int(x) for x in generator_indices[k]],
        }
        for k in range(times.shape[0])
    ]


#: Allowed values of the string selectors of :class:`PipelineOptions`.
_CHOICES: dict[str, tuple[str, ...]] = {
    "matcher": ("lp", "milp", "cvxpy", "flow"),
    "boundary": ("exact", "cg"),
    "generators": ("greedy", "dp", "fixed"),
    "detail": ("closed", "cg"),
    "reconstruct": ("tree", "lsq"),
    "sync": ("chain", "eigen", "sdp"),
    "magnitudes": ("log", "linear"),
}

#: Stage kind of the runner → key of :attr:`Interpolation.timings` / ``statuses``.
_TIMING_KEYS = {
    "preprocessor": "preprocess",
    "matcher": "matching",
    "splatter": "splatting",
    "boundary_optimizer": "boundary",
    "generator_solver": "generators",
    "detail_interpolator": "detail",
    "reconstructor": "reconstruct",
    "synchronizer": "sync",
    "magnitude_interpolator": "magnitudes",
}


def _stage_choices(opt: PipelineOptions) -> dict[str, tuple[str, dict[str, Any], dict[str, Any]]]:
    """Stage kind → ``(implementation name, options, backends)`` for ``opt``."""
    for what, choices in _CHOICES.items():
        v = getattr(opt, what)
        if v not in choices:
            raise InputError(f"unknown {what} {v!r} (choose {', '.join(choices)})")
    from polarinterp.backends.geodesic_dijkstra import DijkstraGeodesic

    if opt.geodesics is None and opt.geodesic_paths is None:
        geo: Any = DijkstraGeodesic()
    else:
        geo = PreparedBackend(opt.geodesics, opt.geodesic_paths or opt.geodesics)
    matcher: tuple[str, dict[str, Any], dict[str, Any]]
    if opt.matcher == "flow":
        matcher = ("flow", {}, {})
    elif opt.matcher == "cvxpy" and opt.lp_backend is None:
        matcher = ("cvxpy", {}, {})
    else:
        from polarinterp.backends.lp_highs import HighsMILP, HighsSimplex

        lp = opt.lp_backend
        if lp is None:
            lp = HighsMILP() if opt.matcher == "milp" else HighsSimplex()
        matcher = ("milp" if opt.matcher == "milp" else "lp", {}, {"lp": lp})
    matcher[1]["loops"] = opt.loops
    if opt.sync == "chain":
        sync: tuple[str, dict[str, Any], dict[str, Any]] = ("chain", {}, {})
    elif opt.sync == "eigen" and opt.sdp_backend is None:
        sync = ("eigen", {}, {})
    else:
        sdp = opt.sdp_backend
        if sdp is None:
            from polarinterp.backends.sdp_cvxpy import CvxpySDP

            sdp = CvxpySDP()
        sync = ("sdp", {}, {"sdp": sdp})
    boundary = (
        {"gram": opt.boundary_gram}
        if opt.boundary == "exact"
        else {"tol": opt.boundary_tol, "precondition": opt.boundary_precondition}
    )
    return {
        "preprocessor": ("polar", {}, {}),
        "matcher": matcher,
        "splatter": (
            "geodesic",
            {
                "loop_times": opt.loop_times,
                "spread": opt.spread,
                "sub_edge": opt.sub_edge,
                "generator_changes": opt.generator_changes,
            },
            {"geodesic": geo},
        ),
        "boundary_optimizer": (opt.boundary, boundary, {}),
        "generator_solver": (
            opt.generators,
            {"changes": opt.generator_rule, "forced_at": opt.generator_forced_at}
            | ({"radius": opt.generator_radius} if opt.generators == "dp" else {}),
            {},
        ),
        "detail_interpolator": (
            opt.detail,
            {"legalize": opt.legalize, **({"tol": opt.detail_tol} if opt.detail == "cg" else {})},
            {},
        ),
        "reconstructor": (opt.reconstruct, {}, {}),
        "synchronizer": sync,
        "magnitude_interpolator": (opt.magnitudes, {}, {}),
    }


def build_stages(opt: PipelineOptions, pm: Any | None = None) -> dict[str, Any]:
    """The stage instances :func:`interpolate_keyframes` runs for ``opt``.

    Parameters
    ----------
    opt : PipelineOptions
    pm : PolarInterpPluginManager, optional
        Default: ``get_plugin_manager(autoload=False)`` (the built-in stages).

    Returns
    -------
    dict of str to stage object
        Keyed by stage kind, in pipeline order.

    Raises
    ------
    InputError
        An unknown selector value.
    """
    if pm is None:
        from polarinterp.registry import get_plugin_manager

        pm = get_plugin_manager(autoload=False)
    return {
        kind: pm.create_stage(kind, name, options, backends)
        for kind, (name, options, backends) in _stage_choices(opt).items()
    }


def _matching(seg: Any) -> Matching:
    """The pipeline :class:`Matching` of one runner segment."""
    from polarinterp.pipeline.matching import INTEGRAL_TOL
    from polarinterp.plugins._common import sites_to_list

    r = seg.results
    mt, src, tgt = r["matcher"], r["sources"], r["targets"]
    gap = float(mt.max_fractionality)
    return Matching(
        sources=sites_to_list(src),
        targets=sites_to_list(tgt),
        q0=np.asarray(src.index, dtype=np.int64),
        q1=np.asarray(tgt.index, dtype=np.int64),
        plan=np.asarray(mt.plan, dtype=np.int64),
        cost=r["cost"],
        objective=float(mt.objective),
        status=str(mt.status),
        solver=str(mt.solver),
        integrality_gap=gap,
        integral=gap <= INTEGRAL_TOL,
        extra={"site_geodesics": r["site_geodesics"]},
    )


def _statuses(opt: PipelineOptions, segments: Sequence[Any]) -> dict[str, Any]:
    """Per stage, one entry per segment: method, solver, status, objective, iterations."""
    from polarinterp.pipeline.sync import chain_objective

    out: dict[str, Any] = {}

    def add(key: str, entry: dict[str, Any]) -> None:
        out.setdefault(key, []).append(entry)

    for seg in segments:
        r = seg.results
        mt, pot, gen = r["matcher"], r["boundary_optimizer"], r["generator_solver"]
        det, syn = r["detail_interpolator"], r["synchronizer"]
        gap = float(mt.max_fractionality)
        add(
            "matching",
            {
                "method": opt.matcher,
                "solver": str(mt.solver),
                "status": str(mt.status),
                "objective": float(mt.objective),
                "integral": seg.statuses["matcher"]["integral"],
                "integrality_gap": gap,
            },
        )
        add(
            "boundary",
            {
                "method": opt.boundary,
                "iterations": int(pot.iterations),
                "objective": float(pot.objective),
                "residual": float(pot.residual),
            },
        )
        add(
            "generators",
            {
                "method": opt.generators,
                "objective": float(gen.objective),
                "relaxed_objective": float(gen.relaxed_objective),
                "forced_changes": seg.statuses["generator_solver"].get("forced_changes", []),
            },
        )
        add(
            "detail",
            {
                "method": opt.detail,
                "iterations": int(det.iterations),
                "objective": float(det.objective),
                "legalization": seg.statuses["detail_interpolator"].get("legalization"),
            },
        )
        add(
            "reconstruct",
            {"method": opt.reconstruct, "residual": seg.statuses["reconstructor"]["residual"]},
        )
        add(
            "sync",
            {
                "method": opt.sync,
                "solver": str(syn.solver),
                "status": str(syn.status),
                "objective": chain_objective(r["power_forms"], seg.gamma),
            },
        )
    out["reproduction_error"] = max(seg.reproduction_error for seg in segments)
    return out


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
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run.runner import run_stages

    opt = options or PipelineOptions()
    if len(fields) < 2:
        raise InputError(f"need at least two keyframes, got {len(fields)}")
    for i, f in enumerate(fields):
        if not isinstance(f, NRoSyField):
            raise InputError(f"keyframe {i} is a {type(f).__name__}, not an NRoSyField")
    nseg = len(fields) - 1
    ns = [n] * nseg if np.ndim(n) == 0 else list(n)  # type: ignore[arg-type]
    if len(ns) != nseg:
        raise InputError(f"{len(ns)} segment lengths given for {nseg} segments")
    for v in ns:
        if isinstance(v, bool) or int(v) != v or v < 1:
            raise InputError(f"the number of frame intervals n must be an integer >= 1, got {v!r}")
    ns = [int(v) for v in ns]
    kt = np.arange(nseg + 1, dtype=float) if times is None else np.asarray(times, dtype=float)
    if kt.shape != (nseg + 1,) or np.any(np.diff(kt) <= 0):
        raise InputError(f"key times must be {nseg + 1} strictly increasing numbers, got {times!r}")
    pm = get_plugin_manager(autoload=False)
    key_frames = [0, *(int(x) for x in np.cumsum(ns))]
    segments, stage_times = run_stages(
        mesh,
        fields,
        key_frames,
        build_stages(opt, pm),
        pm,
        sync_weights=opt.sync_weights,
    )

    frame_times = np.concatenate(
        [
            (kt[s] + (kt[s + 1] - kt[s]) * np.arange(ns[s] + 1) / ns[s])[(0 if s == 0 else 1) :]
            for s in range(nseg)
        ]
    )
    return Interpolation.from_segments(
        fields[0].N,
        frame_times,
        segments,
        key_frames,
        matchings=[_matching(seg) for seg in segments],
        timings={_TIMING_KEYS.get(k, k): float(v["seconds"]) for k, v in stage_times.items()},
        statuses=_statuses(opt, segments),
    )
