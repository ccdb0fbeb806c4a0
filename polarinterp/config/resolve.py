"""Resolve a run config against the plugin registry: every name, option and default.

One concept (resolution, with its collected errors), hence one module.

:func:`resolve` looks every name up in a :class:`PolarInterpPluginManager`, validates each
``options`` against the chosen implementation's own model, checks capabilities,
availability and files, fills in every default and returns a
:class:`~polarinterp.config.resolved.ResolvedConfig`. :func:`resolve_choices` does the
same for the ``stages:`` / ``backends:`` / ``plugins:`` part alone (the Python API's
path). All problems are collected and raised together as one
:class:`~polarinterp.config.errors.ConfigValidationError`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from polarinterp.config.envvars import unset_note
from polarinterp.config.errors import (
    ConfigIssue,
    ConfigValidationError,
    dotted,
    issues_from_validation_error,
)
from polarinterp.config.load import config_source, load_config
from polarinterp.config.models import (
    BackendsConfig,
    RunConfig,
    StageChoice,
    StagesConfig,
)
from polarinterp.config.resolved import (
    ProviderInfo,
    ResolvedBackend,
    ResolvedChoices,
    ResolvedConfig,
    ResolvedKeyframe,
    ResolvedMesh,
    ResolvedStage,
)
from polarinterp.errors import PluginError
from polarinterp.options import validate_config_options
from polarinterp.records import (
    BACKEND_KINDS,
    STAGE_KINDS,
    BackendRecord,
    StageRecord,
    backend_label,
)
from polarinterp.registry import (
    AUTOLOAD_ENV,
    DISABLE_ENV,
    PolarInterpPluginManager,
    choose_one_of,
    get_plugin_manager,
)

__all__ = ["load_resolved", "resolve", "resolve_choices", "validate_files"]


class _Issues:
    def __init__(self, file: str | None) -> None:
        self.file = file
        self.items: list[ConfigIssue] = []

    def add(self, loc: tuple[str | int, ...], message: str, suggestion: str | None = None) -> None:
        self.items.append(ConfigIssue(self.file, dotted(loc), message, suggestion))

    def options(
        self,
        loc: tuple[str | int, ...],
        model: type[BaseModel],
        options: Mapping[str, Any],
    ) -> dict[str, Any] | None:
        try:
            return validate_config_options(model, options).model_dump(mode="json")
        except ValidationError as err:
            self.items.extend(issues_from_validation_error(
                err, file=self.file, model=model, prefix=loc, unknown_key_label="option"
            ))
            return None


def _failed_note(pm: PolarInterpPluginManager) -> str:
    return pm.notes()


def _resolve_backend(
    issues: _Issues,
    pm: PolarInterpPluginManager,
    loc: tuple[str | int, ...],
    kind: str,
    name: str,
    options: Mapping[str, Any],
    need: frozenset[str] = frozenset(),
    needed_by: str = "",
) -> ResolvedBackend | None:
    names = [r.name for r in pm.backends(kind)]
    try:
        rec = pm.backend(kind, name)
    except PluginError:
        conflict = pm.conflict(kind, name)
        if conflict is not None:
            issues.add(loc, str(conflict))
        else:
            issues.add(loc, f"unknown {backend_label(kind, name)}",
                       choose_one_of(name, names) + _failed_note(pm))
        return None
    ok = True
    lacking = sorted(need - rec.capabilities)
    unheard = _unheard_of(pm, kind, lacking, needed_by)
    if unheard is not None:
        issues.add(loc, unheard)
        return None
    if lacking:
        capable = [
            r.name + ("" if r.available() else " (unavailable)")
            for r in pm.backends(kind) if need <= r.capabilities
        ]
        issues.add(
            loc,
            f"{rec.label} lacks capabilit{'ies' if len(lacking) > 1 else 'y'} "
            f"{', '.join(repr(c) for c in lacking)} required by {needed_by}",
            (f"choose one of: {', '.join(sorted(capable))}" if capable
             else f"no registered {kind} backend has {', '.join(sorted(need))}"),
        )
        ok = False
    if not rec.available():
        issues.add(loc, f"{rec.label} is unavailable: {rec.unavailable_reason()}")
        ok = False
    opts_loc = (*loc[:-1], "backend_options") if loc[-1] == "backend" else (*loc[:-1], "options")
    opts = issues.options(opts_loc, rec.options_model, options)
    if opts is None or not ok:
        return None
    return _backend_out(rec, opts)


def _backend_out(rec: BackendRecord, options: dict[str, Any]) -> ResolvedBackend:
    return ResolvedBackend(
        kind=rec.kind,
        name=rec.name,
        options=options,
        capabilities=sorted(rec.capabilities),
        provider=ProviderInfo.of(rec.provider),
    )


def _default_backend(
    issues: _Issues,
    pm: PolarInterpPluginManager,
    loc: tuple[str | int, ...],
    kind: str,
    options: Mapping[str, Any],
    need: frozenset[str] = frozenset(),
    needed_by: str = "",
    options_key: str = "options",
) -> ResolvedBackend | None:
    try:
        rec = pm.default_backend(kind, need)
    except PluginError as err:  # the default is a name two plugins give
        issues.add(loc, str(err))
        return None
    if rec is None:
        all_kind = pm.backends(kind)
        capable = [r for r in all_kind if need <= r.capabilities]
        what = f"{kind} backend" + (f" with {', '.join(sorted(need))}" if need else "")
        if capable:
            hints = "; ".join(f"{r.name}: {r.unavailable_reason()}" for r in capable)
            issues.add(loc, f"no available {what} (needed by {needed_by})",
                       f"install one — {hints}")
        else:
            unheard = _unheard_of(pm, kind, sorted(need), needed_by)
            issues.add(loc, unheard or f"no registered {what} (needed by {needed_by})",
                       None if unheard else "install a plugin that provides one" + _failed_note(pm))
        return None
    opts = issues.options((*loc, options_key), rec.options_model, options)
    return None if opts is None else _backend_out(rec, opts)


def resolve(
    config: RunConfig,
    pm: PolarInterpPluginManager | None = None,
    *,
    check_files: bool = True,
) -> ResolvedConfig:
    """Resolve every name in ``config`` and fill in every default.

    Parameters
    ----------
    config : RunConfig
        From :func:`~polarinterp.config.load_config` (or built in memory).
    pm : PolarInterpPluginManager, optional
        Default: a fresh :func:`~polarinterp.registry.get_plugin_manager`.
    check_files : bool, default True
        Check that mesh / keyframe files exist.

    Returns
    -------
    ResolvedConfig

    Raises
    ------
    ConfigValidationError
        Every problem found: unknown stage/backend/mesh/plugin names (with
        suggestions), bad options (validated against the chosen implementation's
        options model), a backend lacking a capability the stage requires, an
        unavailable backend or stage (missing module and the extra installing it),
        missing files, a needed plugin that failed to load.
    """
    pm = pm or get_plugin_manager()
    issues = _Issues(config_source(config))
    _check_plugins(issues, pm, config.plugins)
    mesh = _resolve_mesh(issues, pm, config, check_files)
    keyframes = _resolve_keyframes(issues, config, check_files)
    choices = _choices(issues, pm, config.stages, config.backends)
    if issues.items:
        raise ConfigValidationError(issues.items)
    assert mesh is not None and choices is not None  # no issues: both resolved
    plugins = list(choices.plugins)
    if mesh.provider is not None and all(p.plugin != mesh.provider.plugin for p in plugins):
        plugins.insert(0, mesh.provider)
    return ResolvedConfig(
        source=config_source(config),
        pipeline=config.pipeline,
        mesh=mesh,
        N=config.N,
        frames=config.frames,
        seed=config.seed,
        keyframes=keyframes,
        stages=choices.stages,
        missing_stages=choices.missing_stages,
        backends=choices.backends,
        plugins=plugins,
        output=config.output,
    )


def resolve_choices(
    stages: StagesConfig | Mapping[str, Any] | None = None,
    backends: BackendsConfig | Mapping[str, Any] | None = None,
    pm: PolarInterpPluginManager | None = None,
    *,
    plugins: Iterable[str] = (),
    source: str | None = None,
) -> ResolvedChoices:
    """Resolve a config's ``stages:``, ``backends:`` and ``plugins:`` parts alone.

    Parameters
    ----------
    stages, backends : model or mapping, optional
        In the YAML vocabulary (``{"matcher": "milp", "detail_interpolator":
        {"name": "cg", "options": {"tol": 1e-10}}}``); ``None`` picks every default.
    pm : PolarInterpPluginManager, optional
    plugins : iterable of str
        Third-party plugins the choices need.
    source : str, optional
        Names the origin in error messages.

    Returns
    -------
    ResolvedChoices

    Raises
    ------
    ConfigValidationError
        As :func:`resolve`, with key paths ``stages.…`` / ``backends.…``.
    """
    pm = pm or get_plugin_manager()
    issues = _Issues(source)
    _check_plugins(issues, pm, list(plugins))
    st = _model(issues, StagesConfig, stages, "stages")
    bk = _model(issues, BackendsConfig, backends, "backends")
    out = None
    if st is not None and bk is not None:
        out = _choices(issues, pm, st, bk)
    if issues.items or out is None:
        raise ConfigValidationError(issues.items)
    return out


def _model(issues: _Issues, model: type[BaseModel], data: Any, key: str) -> Any:
    """``data`` as ``model`` (a mapping validated; issues under ``key``), or ``None``."""
    if data is None:
        return model()
    if isinstance(data, model):
        return data
    try:
        return model.model_validate(dict(data) if isinstance(data, Mapping) else data)
    except ValidationError as err:
        issues.items.extend(
            issues_from_validation_error(err, file=issues.file, model=model, prefix=(key,))
        )
        return None


def _choices(
    issues: _Issues,
    pm: PolarInterpPluginManager,
    stages_cfg: StagesConfig,
    backends_cfg: BackendsConfig,
) -> ResolvedChoices | None:
    """Stages, run-wide backends and their providers (``None`` if anything failed)."""
    n_before = len(issues.items)
    backends = _resolve_run_backends(issues, pm, backends_cfg)
    stages: dict[str, ResolvedStage] = {}
    missing: list[str] = []
    for stage in STAGE_KINDS:
        srec = _pick_stage(issues, pm, stages_cfg, stage)
        if srec is None:
            if stages_cfg.choice(stage) is None and not pm.stages(stage):
                missing.append(stage)
            continue
        out = _resolve_stage(issues, pm, stages_cfg, backends_cfg, backends, stage, srec)
        if out is not None:
            stages[stage] = out
    if len(issues.items) > n_before:
        return None
    providers: dict[str, ProviderInfo] = {}
    chosen = [s.provider for s in stages.values()]
    chosen += [b.provider for b in backends.values()]
    chosen += [s.backend.provider for s in stages.values() if s.backend]
    for info in chosen:
        providers.setdefault(info.plugin, info)
    return ResolvedChoices(
        stages=stages, missing_stages=missing, backends=backends, plugins=list(providers.values())
    )


def _check_plugins(issues: _Issues, pm: PolarInterpPluginManager, names: list[str]) -> None:
    """``plugins:`` — each must be registered (by plugin or distribution name) and loaded."""
    providers = pm.providers()
    known = {p.plugin for p in providers} | {p.distribution for p in providers if p.distribution}
    third = sorted({p.plugin for p in providers if not p.builtin}
                   | {p.distribution for p in providers if not p.builtin and p.distribution})
    for i, name in enumerate(names):
        failed = pm.failure(name)
        if failed is not None:
            issues.add(("plugins", i), str(failed),
                       None if failed.phase == "conflict" else "fix or reinstall it")
        elif name not in known and pm.disabled_as(name) is not None:
            issues.add(("plugins", i), f"{pm.disabled_as(name)} is disabled by {DISABLE_ENV}",
                       f"remove '{name}' from {DISABLE_ENV}")  # fmt: skip
        elif name not in known and pm.autoload_off_by_env:
            issues.add(("plugins", i), f"plugin '{name}' is not loaded: third-party plugins are "
                       f"off ({AUTOLOAD_ENV} is set)", f"unset {AUTOLOAD_ENV}")  # fmt: skip
        elif name not in known:
            issues.add(("plugins", i), f"plugin '{name}' is not installed",
                       choose_one_of(name, third) if third else "install it (pip install …)")


def _missing(path: Path, what: str) -> str:
    """Why ``path`` (not a regular file) cannot be read: absent, a directory, or another kind."""
    if path.is_dir():
        return f"{what} {path} is a directory, not a regular file"
    if path.exists():
        return f"{what} {path} is not a regular file (a FIFO, device or socket)"
    return f"{what} not found: {os.path.normpath(path)}{unset_note(str(path))}"


def _resolve_mesh(
    issues: _Issues, pm: PolarInterpPluginManager, config: RunConfig, check_files: bool
) -> ResolvedMesh | None:
    """A file path (checked to exist), or a built-in mesh record with validated options."""
    if config.mesh.path is not None:
        from polarinterp.io.mesh_io import SUPPORTED_MESH_EXTENSIONS

        path = config.mesh.path
        if "${" in str(path) and unset_note(str(path)):  # an unset variable, no default
            issues.add(("mesh",), f"mesh file not found: {path}{unset_note(str(path))}")
        elif path.suffix.lower() not in SUPPORTED_MESH_EXTENSIONS:
            issues.add(("mesh",), f"unsupported mesh format {path.suffix or '(none)'!r}",
                       f"choose one of: {', '.join(SUPPORTED_MESH_EXTENSIONS)}")
        elif check_files and not path.is_file():
            issues.add(("mesh",), _missing(path, "mesh file"))
        return ResolvedMesh(path=str(path))
    name = str(config.mesh.name)
    options = dict(config.mesh.options)
    if name.startswith("builtin:"):  # the spelling polarinterp.mesh.TriMesh.load accepts
        name = name[len("builtin:"):]
    param: str | None = None
    if ":" in name:  # "icosphere:3" sets the mesh's first option
        name, _, param = name.partition(":")
    first: str | None = None
    genus = re.fullmatch(r"genus([0-9]+)", name, flags=re.IGNORECASE)
    if genus is not None and not _has_mesh(pm, name) and _has_mesh(pm, "genus"):
        g = int(genus.group(1))  # "genus5:6": genus 5, resolution 6
        if "genus" in options and options["genus"] != g:
            issues.add(("mesh", "options", "genus"),
                       f"{options['genus']!r} contradicts the mesh name '{name}' (genus {g})",
                       "give the genus once")  # fmt: skip
            return None
        if g < 2:
            issues.add(("mesh",), f"built-in mesh '{name}': genus must be >= 2",
                       "use torus for genus 1, icosphere for genus 0")  # fmt: skip
            return None
        options["genus"] = g
        name, first = "genus", "resolution"
    if param is not None:
        if first is None:
            try:
                first = next(iter(pm.mesh(name).options_model.model_fields))
            except (PluginError, StopIteration):
                first = None
        if first is not None and first not in options:
            options[first] = _scalar(param)
    try:
        rec = pm.mesh(name)
    except PluginError:
        choices = [m.name for m in pm.meshes()]
        issues.add(("mesh",), f"unknown built-in mesh '{name}'",
                   (choose_one_of(name, choices) if choices
                    else "no built-in meshes are registered; give a file path")
                   + _failed_note(pm))
        return None
    opts = issues.options(("mesh", "options"), rec.options_model, options)
    if opts is None:
        return None
    return ResolvedMesh(name=name, options=opts, provider=ProviderInfo.of(rec.provider))


def _scalar(text: str) -> Any:
    """The value ``RES`` of ``name:RES`` spells: decimal digits an integer (``010`` is
    ten, as ``builtin_mesh`` reads it), a plain decimal fraction a float, anything else
    the text itself (refused by the options model if it needs a number)."""
    t = text.strip()
    if re.fullmatch(r"[0-9]+", t):
        return int(t)
    if re.fullmatch(r"[0-9]+\.[0-9]*|\.[0-9]+", t):
        return float(t)
    return text


def _has_mesh(pm: Any, name: str) -> bool:
    try:
        pm.mesh(name)
    except PluginError:
        return False
    return True


def _resolve_keyframes(
    issues: _Issues, config: RunConfig, check_files: bool
) -> list[ResolvedKeyframe]:
    """Times filled in, files checked, design specs with every default."""
    out: list[ResolvedKeyframe] = []
    for i, (k, t) in enumerate(zip(config.keyframes, config.keyframe_times(), strict=True)):
        for attr in ("rawfield", "npz"):
            path = getattr(k, attr)
            if path is not None and check_files and not path.is_file():
                issues.add(("keyframes", i, attr), _missing(path, "file"))
        out.append(ResolvedKeyframe(
            t=t,
            frame_index=round(t * config.frames),
            source=k.source,  # type: ignore[arg-type]
            rawfield=str(k.rawfield) if k.rawfield else None,
            npz=str(k.npz) if k.npz else None,
            frame=(-1 if k.frame is None else k.frame) if k.npz else None,
            design=k.design.model_dump(mode="json") if k.design else None,
        ))
    return out


def _resolve_run_backends(
    issues: _Issues, pm: PolarInterpPluginManager, backends_cfg: BackendsConfig
) -> dict[str, ResolvedBackend]:
    """``backends:`` — every kind named, or its default when one is available."""
    backends: dict[str, ResolvedBackend] = {}
    for kind in BACKEND_KINDS:
        choice = backends_cfg.choice(kind)
        loc: tuple[str | int, ...] = ("backends", kind)
        if choice is not None and choice.name is not None:
            out = _resolve_backend(issues, pm, (*loc, "name"), kind, choice.name,
                                   choice.options, needed_by="backends")
        elif choice is not None:
            out = _default_backend(issues, pm, loc, kind, choice.options, needed_by=dotted(loc))
        else:
            try:
                rec = pm.default_backend(kind)
            except PluginError as err:  # the default is a name two plugins give
                issues.add(loc, str(err))
                rec = None
            out = _backend_out(rec, rec.options_model().model_dump(mode="json")) if rec else None
        if out is not None:
            backends[kind] = out
    return backends


def _pick_stage(
    issues: _Issues, pm: PolarInterpPluginManager, stages_cfg: StagesConfig, stage: str
) -> StageRecord | None:
    """The named implementation, or the default; ``None`` (with an issue if it matters)."""
    choice = stages_cfg.choice(stage)
    loc = ("stages", stage)
    if choice is not None and choice.name is not None:
        try:
            rec = pm.stage(stage, choice.name)
        except PluginError:
            conflict = pm.conflict(stage, choice.name)
            if conflict is not None:
                issues.add((*loc, "name"), str(conflict))
                return None
            names = [r.name for r in pm.stages(stage)]
            issues.add((*loc, "name"), f"unknown {stage} '{choice.name}'",
                       (choose_one_of(choice.name, names) if names
                        else f"no implementation of stage '{stage}' is registered")
                       + _failed_note(pm))
            return None
        if not rec.available():
            issues.add((*loc, "name"), f"{rec.label} is unavailable: "
                       f"{rec.unavailable_reason()}")
            return None
        return rec
    try:
        default = pm.default_stage(stage)
    except PluginError as err:  # the default is a name two plugins give
        issues.add(loc, str(err))
        return None
    recs = pm.stages(stage)
    if default is None and (choice is not None or recs):
        if recs:
            hint = "unavailable: " + "; ".join(f"{r.name}: {r.unavailable_reason()}"
                                               for r in recs)
        else:
            hint = "install a plugin that provides one" + _failed_note(pm)
        issues.add(loc, f"no available implementation of stage '{stage}'", hint)
    return default


def _resolve_stage(
    issues: _Issues,
    pm: PolarInterpPluginManager,
    stages_cfg: StagesConfig,
    backends_cfg: BackendsConfig,
    backends: Mapping[str, ResolvedBackend],
    stage: str,
    rec: StageRecord,
) -> ResolvedStage | None:
    """Options, the stage's own backend (with capabilities), and its ``uses`` kinds."""
    choice = stages_cfg.choice(stage) or StageChoice()
    loc = ("stages", stage)
    opts = issues.options((*loc, "options"), rec.options_model, choice.options)
    needed_by = rec.label
    ok = opts is not None
    backend: ResolvedBackend | None = None
    if rec.backend_kind is None:
        if choice.backend is not None or choice.backend_options:
            key = "backend" if choice.backend is not None else "backend_options"
            issues.add((*loc, key), f"{needed_by} uses no backend", "remove this key")
            ok = False
    else:
        need = rec.required_backend_capabilities(
            rec.options_model.model_validate(opts) if opts is not None else None
        )
        backend = _stage_backend(issues, pm, backends_cfg, backends, stage, rec.backend_kind,
                                 choice, need, needed_by)
        ok = ok and backend is not None
    for kind in rec.uses:
        if kind not in backends and not (backend and backend.kind == kind):
            recs = pm.backends(kind)
            hint = ("install one — " + "; ".join(
                f"{r.name}: {r.unavailable_reason()}" for r in recs)) if recs else (
                "install a plugin that provides one")
            issues.add(loc, f"{needed_by} needs a {kind} backend but none is available", hint)
            ok = False
    if not ok or opts is None:
        return None
    return ResolvedStage(stage=stage, name=rec.name, options=opts, backend=backend,
                         uses=list(rec.uses), provider=ProviderInfo.of(rec.provider))


def _stage_backend(
    issues: _Issues,
    pm: PolarInterpPluginManager,
    backends_cfg: BackendsConfig,
    backends: Mapping[str, ResolvedBackend],
    stage: str,
    kind: str,
    choice: StageChoice,
    need: frozenset[str],
    needed_by: str,
) -> ResolvedBackend | None:
    """The stage's backend: named; else the run-wide one if capable; else a capable default.

    A *named* run-wide backend lacking a required capability is an error, never
    silently replaced.
    """
    loc = ("stages", stage, "backend")
    if choice.backend is not None:
        return _resolve_backend(issues, pm, loc, kind, choice.backend, choice.backend_options,
                                need, needed_by)
    run_wide = backends.get(kind)
    if run_wide is not None and need <= set(run_wide.capabilities):
        if not choice.backend_options:
            return run_wide
        return _resolve_backend(issues, pm, loc, kind, run_wide.name, choice.backend_options,
                                need, needed_by)
    named = backends_cfg.choice(kind)
    if run_wide is not None and named is not None and named.name is not None:
        lacking = sorted(need - set(run_wide.capabilities))
        unheard = _unheard_of(pm, kind, lacking, needed_by)
        if unheard is not None:
            issues.add(loc, unheard)
            return None
        capable = [r.name for r in pm.backends(kind) if need <= r.capabilities]
        issues.add(
            loc,
            f"run-wide {backend_label(kind, run_wide.name)} (backends.{kind}) lacks "
            f"{', '.join(repr(c) for c in lacking)} required by {needed_by}",
            f"set stages.{stage}.backend to one of: {', '.join(sorted(capable))}"
            if capable else None,
        )
        return None
    return _default_backend(issues, pm, loc[:-1], kind, choice.backend_options,
                            options_key="backend_options", need=need, needed_by=needed_by)


def _unheard_of(
    pm: PolarInterpPluginManager, kind: str, lacking: list[str], needed_by: str
) -> str | None:
    """A required capability no registered backend of ``kind`` has at all: said as the
    requiring stage's likely typo (not as the chosen backend's lack), or ``None``."""
    known = sorted({c for r in pm.backends(kind) for c in r.capabilities})
    unknown = [c for c in lacking if c not in known]
    if not unknown:
        return None
    import difflib

    close = difflib.get_close_matches(unknown[0], known, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return (f"{needed_by} requires {kind} capability '{unknown[0]}', which no registered "
            f"{kind} backend has{hint}: a typo in its required capabilities?")  # fmt: skip


def load_resolved(
    path: str | Path, pm: PolarInterpPluginManager | None = None
) -> ResolvedConfig:
    """``resolve(load_config(path), pm)``."""
    return resolve(load_config(path), pm)


def validate_files(
    paths: list[str | Path], pm: PolarInterpPluginManager | None = None
) -> dict[str, list[ConfigIssue]]:
    """Validate several configs with one plugin manager.

    Returns
    -------
    dict of str to list of ConfigIssue
        Per file (as given); an empty list means valid.
    """
    pm = pm or get_plugin_manager()
    out: dict[str, list[ConfigIssue]] = {}
    for path in paths:
        try:
            resolve(load_config(path), pm)
        except ConfigValidationError as err:
            out[str(path)] = list(err.issues)
        else:
            out[str(path)] = []
    return out
