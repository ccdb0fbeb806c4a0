"""The Python API: interpolate in-memory keyframes with the same resolve → assemble → run.

>>> from polarinterp.mesh import TriMesh                                    # doctest: +SKIP
>>> from polarinterp.run import interpolate, PAPER                          # doctest: +SKIP
>>> res = interpolate(mesh, f0, f1, 20)                       # the default (fast) stages
>>> res = interpolate(mesh, f0, f1, 20, **PAPER)              # the paper's choices
>>> res = interpolate(mesh, f0, f1, 20, stages={"matcher": "flow",
...                   "detail_interpolator": {"name": "cg", "options": {"tol": 1e-10}}})

``stages`` and ``backends`` use the YAML config's vocabulary (``docs/configs.md``): every
option a config can set is reachable here and nothing else is. The choices are resolved
by :func:`polarinterp.config.resolve_choices` (so a typo gets the config's "did you
mean") and recorded in :attr:`Result.choices <polarinterp.run.Result.choices>`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField
from polarinterp.limits import MAX_ANGLE, shown
from polarinterp.mesh import TriMesh
from polarinterp.run.result import Result

__all__ = ["PAPER", "interpolate", "interpolate_keyframes"]

#: Largest key time (absolute value) of :func:`interpolate_keyframes`: frame times are
#: key times' differences times frame fractions, which 1e308 overflowed (infinite times).
MAX_KEY_TIME = 1e15

#: The paper's choices (``configs/paper.yaml``'s ``stages`` and ``backends``), as keyword
#: arguments of :func:`interpolate`: MILP matching, snapping at constant arc-length speed
#: without spreading or sub-edge motion, CG for eq. 6 and 8, greedy rounding,
#: least-squares reconstruction, the SDP relaxation, and no legalisation of the detail part.
#: One difference: ``configs/paper.yaml`` also picks the ``cholespy`` Poisson backend (the
#: ``fast`` extra); ``PAPER`` leaves the default so that it works on a base install.
PAPER: dict[str, dict[str, Any]] = {
    "stages": {
        "matcher": "milp",
        "splatter": {
            "name": "geodesic",
            "options": {"spread": False, "sub_edge": False, "pace": "arc", "lanes": False,
                        "loop_times": [0.25, 0.75]},
        },
        "boundary_optimizer": {"name": "cg", "options": {"tol": 1.0e-16, "precondition": True}},
        "generator_solver": "greedy",
        "detail_interpolator": {"name": "cg", "options": {"legalize": False}},
        "reconstructor": "lsq",
        "synchronizer": "sdp",
        "magnitude_interpolator": "log",
    },
    "backends": {"lp": "highs-milp", "sdp": "ipm"},
}


def interpolate(
    mesh: TriMesh,
    field0: NRoSyField,
    field1: NRoSyField,
    n: int,
    *,
    stages: Mapping[str, Any] | None = None,
    backends: Mapping[str, Any] | None = None,
    pm: Any | None = None,
) -> Result:
    """Interpolate two keyframe N-RoSy fields in ``n`` steps (frames ``0..n``).

    Parameters
    ----------
    mesh : TriMesh
    field0, field1 : NRoSyField
        Keyframes at ``t = 0`` and ``t = 1`` (same N, fields of ``mesh``).
    n : int
        Number of intervals (``n ≥ 1``).
    stages, backends : mapping, optional
        Stage and backend choices in the YAML vocabulary; ``None`` for the defaults.
    pm : PolarInterpPluginManager, optional
        Default: a fresh :func:`~polarinterp.registry.get_plugin_manager`.

    Returns
    -------
    Result

    Raises
    ------
    ConfigValidationError
        A stage/backend name or option that does not resolve.
    InputError
        Different N, fields of another mesh, ``n < 1``, a mesh without an interior vertex.
    TopologyError
        Keyframe indices that break the index theorem.
    """
    return interpolate_keyframes(mesh, [field0, field1], n, stages=stages, backends=backends, pm=pm)


def interpolate_keyframes(
    mesh: TriMesh,
    fields: Sequence[NRoSyField],
    n: int | Sequence[int],
    *,
    times: Sequence[float] | None = None,
    stages: Mapping[str, Any] | None = None,
    backends: Mapping[str, Any] | None = None,
    pm: Any | None = None,
) -> Result:
    """Piecewise interpolation through ``m ≥ 2`` keyframes.

    Parameters
    ----------
    mesh : TriMesh
        Its own Poisson backend is used (and recorded) unless ``backends`` names one,
        in which case the mesh's factorisations are rebuilt with that one.
    fields : sequence of NRoSyField
        Keyframes in time order.
    n : int or sequence of int
        Intervals per segment (one int for all segments).
    times : sequence of float, optional
        Strictly increasing key times (default ``0, 1, …, m−1``). Frame times are
        uniform within each segment.
    stages, backends, pm
        As for :func:`interpolate`.

    Returns
    -------
    Result
        Frames of all segments, each shared keyframe once; ``keyframe_frames`` lists their
        frame numbers.
    """
    from polarinterp.config import resolve_choices
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run.assembly import assemble
    from polarinterp.run.runner import run_stages

    if not isinstance(mesh, TriMesh):
        raise InputError(f"mesh must be a TriMesh (TriMesh.load('icosphere:3'), "
                         f"TriMesh.from_file(path)), not {type(mesh).__name__}")  # fmt: skip
    fields = list(fields)
    for i, f in enumerate(fields):
        if not isinstance(f, NRoSyField):
            raise InputError(f"keyframe {i} must be an NRoSyField (e.g. design_smoothest(...) "
                             f"or load_field(mesh, path)), not {type(f).__name__}")  # fmt: skip
        ang, mag = np.asarray(f.angles), np.asarray(f.magnitudes)
        if ang.shape != (mesh.n_faces,) or mag.shape != (mesh.n_faces,):
            raise InputError(f"keyframe {i} has {ang.shape[0] if ang.ndim else 0} faces but "
                             f"the mesh has {mesh.n_faces} (angles {ang.shape}, magnitudes "
                             f"{mag.shape})")  # fmt: skip
        bad = ~(np.isfinite(ang) & np.isfinite(mag) & (mag >= 0) & (np.abs(ang) <= MAX_ANGLE))
        if bad.any():
            k = int(np.argmax(bad))
            a, g = float(ang[k]), float(mag[k])
            raise InputError(f"keyframe {i}, face {k}: angle {a!r}, magnitude {g!r} "
                             f"(angles finite, at most {MAX_ANGLE:g} rad in absolute value as "
                             "in a config; magnitudes finite and >= 0)")  # fmt: skip
    if not isinstance(backends, (Mapping, type(None))):
        raise InputError(f"backends must be a mapping of backend kind to name, e.g. "
                         f"{{'poisson': 'cholespy'}}, not {type(backends).__name__}")  # fmt: skip
    if not isinstance(stages, (Mapping, type(None))):
        raise InputError(f"stages must be a mapping of stage kind to choice, e.g. "
                         f"{{'matcher': 'milp'}}, not {type(stages).__name__}")  # fmt: skip
    nseg = len(fields) - 1
    ns = [n] * max(nseg, 1) if np.ndim(n) == 0 else list(n)  # type: ignore[arg-type]
    if nseg >= 1 and len(ns) != nseg:
        raise InputError(f"{len(ns)} segment lengths given for {nseg} segments")
    for v in ns:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise InputError(f"the number of frame intervals n must be an integer >= 1, got {v!r}")
    ns = [int(v) for v in ns]
    try:
        kt = np.arange(nseg + 1, dtype=float) if times is None else np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        kt = np.full(0, np.nan)
    bounded = (kt.shape == (nseg + 1,) and bool(np.all(np.isfinite(kt)))
               and float(np.abs(kt).max(initial=0.0)) <= MAX_KEY_TIME)  # fmt: skip
    if not bounded or np.any(np.diff(kt) <= 0):  # (the bound first: a diff overflowed)
        raise InputError(f"key times must be {nseg + 1} strictly increasing finite numbers of "
                         f"at most {MAX_KEY_TIME:g} in absolute value, got "
                         f"{shown(times)}")  # fmt: skip
    from polarinterp.run.memory import check_run_memory
    from polarinterp.run.preflight import check_interior

    check_interior(mesh)  # as polarinterp run's preflight
    check_run_memory(mesh.n_vertices, mesh.n_faces, 2 * mesh.genus, sum(ns) + 1,
                     int(fields[0].N) if len(fields) else 1,
                     segments=ns)  # the frames stay in memory; eq. 9 per segment
    pm = pm or get_plugin_manager()
    backends = dict(backends or {})
    rebuild = "poisson" in backends
    if not rebuild and any(r.name == mesh.poisson.name for r in pm.backends("poisson")):
        # record (and keep) the backend the mesh already factorises with
        backends["poisson"] = {
            "name": mesh.poisson.name,
            "options": mesh.poisson.options.model_dump(mode="json"),
        }
    choices = resolve_choices(stages, backends, pm, source="<interpolate>")
    assembly = assemble(choices, pm)
    if rebuild:
        mesh = TriMesh(
            mesh.V, mesh.F, source=mesh.source, validate=False, poisson=assembly.backend("poisson")
        )
    keyframe_frames = [0, *(int(x) for x in np.cumsum(ns[:nseg]))]
    segments, stage_times = run_stages(mesh, fields, keyframe_frames, assembly, pm)
    frame_times = np.concatenate(
        [
            (kt[s] + (kt[s + 1] - kt[s]) * np.arange(ns[s] + 1) / ns[s])[(0 if s == 0 else 1) :]
            for s in range(nseg)
        ]
    )
    return Result(
        mesh=mesh,
        N=fields[0].N,
        times=frame_times,
        keyframe_frames=keyframe_frames,
        keyframes=list(fields),
        segments=segments,
        choices=choices,
        stage_times=stage_times,
        usage=assembly.usage,
    )
