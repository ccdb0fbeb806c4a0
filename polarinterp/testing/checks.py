"""Conformance checks for backends, records and whole plugins (one concept: the kit).

Each ``check_*`` function raises :class:`ConformanceError` (an ``AssertionError``,
so pytest shows it as a failure) naming what is wrong, and returns ``None`` when
the object conforms. Plugin authors call them from their own tests::

    from polarinterp.testing import check_plugin
    def test_conformance():
        check_plugin(my_plugin_module)

The stage checks are in :mod:`polarinterp.testing.stage_checks`. Every built-in backend
and stage passes these checks (polarinterp's own test suite runs them).
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from pydantic import BaseModel

from polarinterp.errors import PluginError, SolverError
from polarinterp.records import BACKEND_KINDS, STAGE_KINDS, BackendRecord, StageRecord
from polarinterp.testing.base import ConformanceError, check_pure_result
from polarinterp.testing.base import require as _require
from polarinterp.testing.problems import (
    geodesic_case,
    poisson_case,
    reference_transport_objective,
    sync_case,
    transport_case,
)

__all__ = [
    "ConformanceError",
    "check_backend",
    "check_backend_class",
    "check_backend_record",
    "check_geodesic_backend",
    "check_lp_backend",
    "check_plugin",
    "check_poisson_backend",
    "check_pure_result",
    "check_sdp_backend",
    "check_stage_record",
]


def _check_options_model(what: str, model: Any) -> None:
    _require(isinstance(model, type) and issubclass(model, BaseModel),
             f"{what}: Options must be a pydantic BaseModel subclass")
    _require(model.model_config.get("extra") == "forbid",
             f"{what}: Options must forbid unknown keys (ConfigDict(extra='forbid'))")
    try:
        model()
    except Exception as err:
        raise ConformanceError(f"{what}: Options() must work with every default: {err}") from err
    schema = model.model_json_schema()
    _require(isinstance(schema, dict), f"{what}: Options must have a JSON schema")


# -- backends -------------------------------------------------------------------------------
def check_backend_class(cls: type) -> None:
    """Check the catalog contract of a backend class, without instantiating it.

    ``name``, ``kind``, ``capabilities`` (frozenset of str), ``requires`` (tuple of
    str), ``extra``, ``Options`` (extra="forbid", defaults), ``available()`` and
    ``missing_modules()`` consistent and not importing any required module, and a
    valid :class:`BackendRecord` from it.
    """
    what = f"backend class {getattr(cls, '__name__', cls)!r}"
    for attr in ("name", "kind", "capabilities", "requires", "extra", "Options"):
        _require(hasattr(cls, attr), f"{what}: missing class attribute {attr!r}")
    _require(isinstance(cls.name, str) and cls.name != "", f"{what}: name must be a str")
    _require(cls.kind in BACKEND_KINDS, f"{what}: kind {cls.kind!r} not in {BACKEND_KINDS}")
    _require(isinstance(cls.capabilities, frozenset)
             and all(isinstance(c, str) for c in cls.capabilities),
             f"{what}: capabilities must be a frozenset of str")
    _require(isinstance(cls.requires, tuple) and all(isinstance(m, str) for m in cls.requires),
             f"{what}: requires must be a tuple of module names")
    _require(cls.extra is None or isinstance(cls.extra, str), f"{what}: extra must be str or None")
    _check_options_model(what, cls.Options)
    not_loaded = [m for m in cls.requires if m not in sys.modules]
    try:
        available = cls.available()
        missing = cls.missing_modules()
    except Exception as err:  # e.g. an override importing a module that is not there
        raise ConformanceError(
            f"{what}: available() / missing_modules() raised {type(err).__name__}: {err} "
            "(they are inherited: availability comes from requires, checked without "
            "importing; do not override them)"
        ) from err
    _require(isinstance(missing, tuple), f"{what}: missing_modules() must return a tuple")
    _require(available == (not missing),
             f"{what}: available() disagrees with missing_modules() (availability comes from "
             "requires alone; an override of available() is never consulted)")  # fmt: skip
    _require(set(missing) <= set(cls.requires),
             f"{what}: missing_modules() names modules outside requires")
    imported = [m for m in not_loaded if m in sys.modules]
    _require(not imported,
             f"{what}: available() imported {imported}; check with importlib.util.find_spec")
    try:
        BackendRecord.from_class(cls)
    except PluginError as err:
        raise ConformanceError(f"{what}: not a valid backend record: {err}") from err


def check_backend_record(rec: BackendRecord) -> None:
    """Check a :class:`BackendRecord` (metadata only; nothing is instantiated)."""
    _require(isinstance(rec, BackendRecord), f"{rec!r}: not a BackendRecord")
    what = f"{rec.label} (record)"
    _check_options_model(what, rec.options_model)
    _require(callable(rec.factory), f"{what}: factory must be callable")
    _require(rec.available() == (not rec.missing_modules()), f"{what}: inconsistent availability")


def check_poisson_backend(backend: Any, *, tol: float = 1e-6) -> None:
    """Solve pinned grid Laplacians (and a complex one with ``"complex"``).

    Checks many right-hand sides at once and one vector, pinned entries exactly 0,
    relative error below ``tol``, and that an unpinned singular Laplacian is a
    :class:`~polarinterp.errors.SolverError` rather than an arbitrary answer.
    """
    what = f"poisson backend '{backend.name}'"
    cases = [poisson_case(seed=1)]
    if "complex" in backend.capabilities:
        cases.append(poisson_case(seed=2, complex_=True))
    for case in cases:
        prepared = backend.prepare(case.A, pin=case.pin)
        X = np.asarray(prepared.solve(case.B))
        _require(X.shape == case.B.shape, f"{what}: solution shape {X.shape} != {case.B.shape}")
        _require(np.all(X[case.pin] == 0), f"{what}: pinned entries must be exactly 0")
        err = np.linalg.norm(X - case.X) / np.linalg.norm(case.X)
        _require(err < tol, f"{what}: relative error {err:.2e} >= {tol:.0e}")
        x = np.asarray(prepared.solve(case.B[:, 0]))
        _require(x.shape == case.B[:, :1].shape[:1], f"{what}: one rhs must give shape (n,)")
        _require(np.linalg.norm(x - case.X[:, 0]) / np.linalg.norm(case.X[:, 0]) < tol,
                 f"{what}: single right-hand side differs from the batched one")
    try:
        backend.prepare(cases[0].A)
    except SolverError:
        pass  # the contract: a singular, unpinned Laplacian is refused
    else:
        raise ConformanceError(f"{what}: an unpinned singular Laplacian must raise SolverError")


def check_lp_backend(backend: Any, *, seeds: tuple[int, ...] = (0, 1, 2)) -> None:
    """Signed transport LPs (§5): optimal objective, and integral plans with ``"milp"``.

    Without ``"milp"``, asking for integrality must be a
    :class:`~polarinterp.errors.PluginError`.
    """
    from polarinterp.backend_kinds.lp import signed_transport_lp
    from polarinterp.status import SolveStatus

    what = f"lp backend '{backend.name}'"
    milp = "milp" in backend.capabilities
    for seed in seeds:
        case = transport_case(seed=seed)
        prob, m, n = signed_transport_lp(case.D2, case.q0, case.q1, integral=milp)
        res = backend.solve_problem(prob)
        _require(res.status == SolveStatus.OPTIMAL, f"{what}: status {res.status} (seed {seed})")
        ref = reference_transport_objective(case)
        _require(abs(res.objective - ref) <= 1e-6 * max(1.0, abs(ref)),
                 f"{what}: objective {res.objective} != reference {ref} (seed {seed})")
        x = np.asarray(res.x)
        T = x[: m * n].reshape(m, n) - x[m * n :].reshape(m, n)
        _require(np.allclose(T.sum(1), case.q0, atol=1e-6)
                 and np.allclose(T.sum(0), case.q1, atol=1e-6),
                 f"{what}: plan does not meet the marginals (seed {seed})")
        if milp:
            _require(np.abs(x - np.round(x)).max() < 1e-6,
                     f"{what}: MILP solution is not integral (seed {seed})")
    if not milp:
        case = transport_case(seed=0)
        prob, _, _ = signed_transport_lp(case.D2, case.q0, case.q1, integral=True)
        try:
            backend.solve_problem(prob)
        except PluginError:
            pass  # the contract: no silent relaxation of an integer program
        else:
            raise ConformanceError(f"{what}: integrality without 'milp' must raise PluginError")


def check_sdp_backend(backend: Any, *, tol: float = 1e-4, allow_inaccurate: bool = True) -> None:
    """Chain synchronisation with a known answer (eq. 9): the rounded ``z`` recovers it."""
    from polarinterp.status import SolveStatus

    what = f"sdp backend '{backend.name}'"
    ok = {SolveStatus.OPTIMAL} | ({SolveStatus.OPTIMAL_INACCURATE} if allow_inaccurate else set())
    for seed in (0, 1):
        case = sync_case(seed=seed)
        res = backend.solve(case.C, fixed=case.fixed)
        _require(res.status in ok, f"{what}: status {res.status} (seed {seed})")
        z = np.asarray(res.rounded)
        _require(np.allclose(np.abs(z), 1, atol=1e-9), f"{what}: rounded z must be unit")
        for i, a in case.fixed.items():
            _require(abs(z[i] - a) < 1e-9, f"{what}: fixed node {i} not honoured")
        err = float(np.abs(z - case.z).max())
        _require(err < tol, f"{what}: rotations off by {err:.2e} (seed {seed})")


def check_geodesic_backend(backend: Any, *, tol: float | None = None) -> None:
    """Distances on a flat grid (= Euclidean, with ``"distances"``) and vertex paths
    (with ``"paths"``).

    ``tol`` bounds the mean relative distance error; default ``1e-6`` for
    ``"exact"`` backends, else ``0.2`` (Dijkstra along the edges of this grid, whose
    diagonals all run one way, is ~16% long on average).
    """
    what = f"geodesic backend '{backend.name}'"
    case = geodesic_case()
    tol = tol if tol is not None else (1e-6 if "exact" in backend.capabilities else 0.2)
    prepared = backend.prepare(case.V, case.F)
    caps = backend.capabilities
    _require(bool({"distances", "paths"} & caps),
             f"{what}: must have the 'distances' or the 'paths' capability")
    for row, s in enumerate(case.sources if "distances" in caps else ()):
        d = np.asarray(prepared.distances(int(s)))
        _require(d.shape == (case.V.shape[0],), f"{what}: distances shape {d.shape}")
        ref = case.D[row]
        mask = ref > 0
        err = float(np.mean(np.abs(d[mask] - ref[mask]) / ref[mask]))
        _require(err < tol, f"{what}: mean relative distance error {err:.3f} >= {tol}")
    if "paths" in backend.capabilities:
        edges = {tuple(sorted(e)) for f in case.F for e in ((f[0], f[1]), (f[1], f[2]),
                                                           (f[2], f[0]))}
        s, t = int(case.sources[0]), int(case.V.shape[0] - 1)
        path = [int(v) for v in prepared.path(s, t)]
        _require(path[0] == s and path[-1] == t, f"{what}: path must go from source to target")
        _require(len(set(path)) == len(path), f"{what}: path repeats a vertex")
        _require(all(tuple(sorted(p)) in edges for p in itertools.pairwise(path)),
                 f"{what}: consecutive path vertices must share a mesh edge")


_KIND_CHECKS = {
    "poisson": check_poisson_backend,
    "lp": check_lp_backend,
    "sdp": check_sdp_backend,
    "geodesic": check_geodesic_backend,
}


def check_backend(obj: Any) -> None:
    """Check a backend class or instance: contract, then its kind's numerical checks.

    An unavailable backend class gets the metadata checks only.
    """
    cls = obj if isinstance(obj, type) else type(obj)
    check_backend_class(cls)
    if isinstance(obj, type):
        if not cls.available():
            return
        obj = cls()
    _kind_checks(obj)


def _kind_checks(backend: Any) -> None:
    """The kind's numerical checks; anything the backend raises is a ConformanceError."""
    try:
        _KIND_CHECKS[backend.kind](backend)
    except ConformanceError:
        raise
    except Exception as err:
        text = " ".join(str(err).split())
        raise ConformanceError(f"{backend.kind} backend '{backend.name}': its {backend.kind} "
                               f"checks raised {type(err).__name__}: {text}") from err


# -- stages ---------------------------------------------------------------------------------
def check_stage_record(rec: StageRecord) -> None:
    """Check a :class:`StageRecord`; a class factory must subclass its stage interface."""
    from polarinterp.stages import STAGE_INTERFACES

    _require(isinstance(rec, StageRecord), f"{rec!r}: not a StageRecord")
    what = f"{rec.label} (record)"
    _require(rec.stage in STAGE_KINDS, f"{what}: unknown stage")
    _check_options_model(what, rec.options_model)
    if isinstance(rec.factory, type):
        iface = STAGE_INTERFACES[rec.stage]
        _require(issubclass(rec.factory, iface),
                 f"{what}: factory {rec.factory.__name__} must subclass {iface.__name__}")


# -- whole plugins ------------------------------------------------------------------------
def check_plugin(plugin: object, *, backends: Mapping[str, Any] | None = None) -> dict[str, int]:
    """Check every record a plugin registers, and run the numerical checks.

    The plugin is registered the way the registry registers an installed one (hook names,
    plugin API, registration hooks); any failure is a :class:`ConformanceError` with the
    registry's reason, and so is a name the plugin registers twice or that a built-in of
    the same kind already has (a config could not choose it). Backends: metadata, and
    the kind's checks when available. Stages: record checks, and the stage checks of their kind
    (:func:`polarinterp.testing.stage_checks.check_stage`; heuristic ones — capability
    ``"heuristic"`` — without the optimality layer), built with their default options and
    with the plugin's own backend of each needed kind when it has a capable one, else
    ``backends[kind]``, else polarinterp's default.

    Parameters
    ----------
    plugin : module or object
        Holds ``@hookimpl`` functions.
    backends : mapping of str to backend instance, optional

    Returns
    -------
    dict
        Counts: ``{"backends": …, "stages": …, "meshes": …, "numerical": …}``.
    """
    import warnings

    from polarinterp.registry import BUILTIN_PLUGINS, PluginLoadWarning, get_plugin_manager
    from polarinterp.testing.stage_checks import STAGE_CHECKS

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginLoadWarning)  # reported below, as the error
        own = get_plugin_manager(builtins=False, autoload=False, plugins=[plugin])
        own.backends(), own.stages(), own.meshes()  # run every registration hook
    _require(not own.failed, "; ".join(str(f) for f in own.failed.values()))
    _require(not own.conflicts(), "; ".join(str(c) for c in own.conflicts()))
    taken: set[tuple[str, str]] = set()
    if getattr(plugin, "__name__", None) not in BUILTIN_PLUGINS:  # a built-in checked itself
        builtin = get_plugin_manager(autoload=False)
        taken = {(r.kind, r.name) for r in builtin.backends()} | {(r.stage, r.name) for r in
                 builtin.stages()} | {("mesh", r.name) for r in builtin.meshes()}  # fmt: skip
    for rec in (*own.backends(), *own.stages(), *own.meshes()):
        _require(rec.key not in taken, f"{rec.label} is also built in, so a config could not "
                 "choose it (the name is unusable while both are installed); rename it")
    counts = {"backends": 0, "stages": 0, "meshes": 0, "numerical": 0}
    problems: list[str] = []  # every record is checked; one failure does not hide the others

    def check(what: Callable[[], None]) -> bool:
        try:
            what()
        except ConformanceError as err:
            problems.append(str(err))
            return False
        return True

    for rec in own.backends():
        counts["backends"] += 1
        if check(lambda rec=rec: check_backend_record(rec)) and rec.available():
            if check(lambda rec=rec: _kind_checks(rec.create())):
                counts["numerical"] += 1
    full = None
    for srec in own.stages():
        counts["stages"] += 1
        if not check(lambda srec=srec: check_stage_record(srec)) or not srec.available():
            continue
        chosen: dict[str, Any] = {}
        opts = srec.options_model()
        need = srec.required_backend_capabilities(opts)
        missing = None
        for kind in srec.backend_kinds:
            caps = need if kind == srec.backend_kind else frozenset()
            mine = own.default_backend(kind, caps)
            if mine is not None:
                chosen[kind] = mine.create()
            elif backends and kind in backends:
                chosen[kind] = backends[kind]
            else:
                full = full or get_plugin_manager(autoload=False)
                rec = full.default_backend(kind, caps)
                if rec is None:
                    missing = f"no available {kind} backend to check {srec.label}"
                    break
                chosen[kind] = rec.create()
        if missing is not None:
            problems.append(missing)
            continue
        stage = srec.create(opts, chosen)
        if check(lambda s=srec, st=stage: STAGE_CHECKS[s.stage](st, heuristic=s.heuristic)):
            counts["numerical"] += 1
    _require(not problems, "; ".join(problems))
    counts["meshes"] = len(own.meshes())
    return counts
