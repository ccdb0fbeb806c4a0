"""Load a YAML run config and resolve it against the plugin registry.

:func:`load_config` parses and validates the structure (:class:`RunConfig`);
:func:`resolve` looks every name up in a :class:`PolarInterpPluginManager`,
validates each ``options`` against the chosen implementation's own model, checks
capabilities, availability and files, fills in every default and returns a
:class:`ResolvedConfig`: fully explicit, with provider names and versions, and
serialisable with ``model_dump(mode="json")`` to reproduce the run
(:meth:`ResolvedConfig.to_run_config` gives the equivalent explicit config).
All problems are collected and raised together as one
:class:`~polarinterp.config.errors.ConfigValidationError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from polarinterp import __version__
from polarinterp.config.errors import (
    ConfigIssue,
    ConfigValidationError,
    dotted,
    issues_from_validation_error,
)
from polarinterp.config.models import (
    SCHEMA_VERSION,
    BackendChoice,
    BackendsConfig,
    KeyframeSpec,
    MeshSpec,
    OutputConfig,
    RunConfig,
    StageChoice,
    StagesConfig,
)
from polarinterp.errors import PluginError
from polarinterp.records import (
    BACKEND_KINDS,
    STAGE_KINDS,
    BackendRecord,
    Provider,
    StageRecord,
)
from polarinterp.registry import PolarInterpPluginManager, choose_one_of, get_plugin_manager

__all__ = [
    "ProviderInfo",
    "ResolvedBackend",
    "ResolvedConfig",
    "ResolvedKeyframe",
    "ResolvedMesh",
    "ResolvedStage",
    "build_backends",
    "build_mesh",
    "build_stages",
    "load_config",
    "load_resolved",
    "resolve",
    "validate_files",
]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ProviderInfo(_Frozen):
    """Plain-data :class:`~polarinterp.records.Provider`."""

    plugin: str
    distribution: str | None = None
    version: str | None = None
    entry_point: str | None = None
    builtin: bool = False

    @classmethod
    def of(cls, provider: Provider | None) -> ProviderInfo:
        """From a record's provider (``plugin="?"`` when unknown)."""
        if provider is None:
            return cls(plugin="?")
        return cls(**provider.as_dict())


class ResolvedBackend(_Frozen):
    """A backend choice with every option filled in.

    Attributes
    ----------
    kind, name : str
    options : dict
        ``options_model(...).model_dump(mode="json")``: every field explicit.
    capabilities : list of str
    provider : ProviderInfo
    """

    kind: str
    name: str
    options: dict[str, Any]
    capabilities: list[str]
    provider: ProviderInfo


class ResolvedStage(_Frozen):
    """A stage choice with every option filled in.

    Attributes
    ----------
    stage, name : str
    options : dict
        Every field of the implementation's options model, explicit.
    backend : ResolvedBackend or None
        Its ``backend_kind`` backend (per stage; may differ from the run-wide one).
    uses : list of str
        Further backend kinds, taken from :attr:`ResolvedConfig.backends`.
    provider : ProviderInfo
    """

    stage: str
    name: str
    options: dict[str, Any]
    backend: ResolvedBackend | None
    uses: list[str]
    provider: ProviderInfo


class ResolvedMesh(_Frozen):
    """``path`` (absolute) or built-in ``name`` with explicit ``options``."""

    path: str | None = None
    name: str | None = None
    options: dict[str, Any] = Field(default_factory=dict)
    provider: ProviderInfo | None = None


class ResolvedKeyframe(_Frozen):
    """A keyframe with its time filled in and its path absolute.

    Attributes
    ----------
    t : float
    frame_index : int
        ``round(t * frames)``: the output frame equal to this keyframe.
    source : {"rawfield", "npz", "design"}
    rawfield, npz : str or None
    frame : int or None
        For ``npz``: which frame of ``vectors`` (``-1`` = last).
    design : dict or None
        The design spec with every default filled in.
    """

    t: float
    frame_index: int
    source: Literal["rawfield", "npz", "design"]
    rawfield: str | None = None
    npz: str | None = None
    frame: int | None = None
    design: dict[str, Any] | None = None


class ResolvedConfig(_Frozen):
    """A fully explicit run description; ``model_dump(mode="json")`` reproduces it.

    Attributes
    ----------
    version : int
    polarinterp_version : str
    source : str or None
        The config file it came from.
    pipeline : str
    mesh : ResolvedMesh
    N, frames, seed : int
    keyframes : list of ResolvedKeyframe
    stages : dict of str to ResolvedStage
        Every stage kind that has an implementation (pipeline order).
    missing_stages : list of str
        Stage kinds with no registered implementation (not named in the config).
    backends : dict of str to ResolvedBackend
        Run-wide backend per kind (every kind with an available backend).
    plugins : list of ProviderInfo
        Every provider of something chosen, deduplicated.
    output : OutputConfig
    """

    version: int = SCHEMA_VERSION
    polarinterp_version: str = __version__
    source: str | None = None
    pipeline: str
    mesh: ResolvedMesh
    N: int
    frames: int
    seed: int
    keyframes: list[ResolvedKeyframe]
    stages: dict[str, ResolvedStage]
    missing_stages: list[str]
    backends: dict[str, ResolvedBackend]
    plugins: list[ProviderInfo]
    output: OutputConfig

    def stage_backends(self, stage: str) -> dict[str, ResolvedBackend]:
        """Backends a stage is built with: its own ``backend`` plus its ``uses`` kinds."""
        s = self.stages[stage]
        out: dict[str, ResolvedBackend] = {}
        if s.backend is not None:
            out[s.backend.kind] = s.backend
        for kind in s.uses:
            if kind not in out:
                out[kind] = self.backends[kind]
        return out

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of everything but ``source``.

        Equal fingerprints mean the same run (same inputs, choices, options and
        provider versions): a key for caches and studies.
        """
        import hashlib
        import json

        data = self.model_dump(mode="json", exclude={"source"})
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def to_run_config(self) -> RunConfig:
        """The equivalent :class:`RunConfig` with everything explicit.

        ``resolve(resolved.to_run_config(), pm)`` gives back an equal config (up to
        ``source``) on the same installation.
        """
        third_party = sorted(
            {p.distribution or p.plugin for p in self.plugins if not p.builtin}
        )
        mesh = (
            MeshSpec(path=Path(self.mesh.path)) if self.mesh.path
            else MeshSpec(name=self.mesh.name, options=dict(self.mesh.options))
        )
        keyframes = []
        for k in self.keyframes:
            data: dict[str, Any] = {"t": k.t}
            if k.rawfield:
                data["rawfield"] = k.rawfield
            elif k.npz:
                data["npz"] = k.npz
                data["frame"] = k.frame
            else:
                data["design"] = k.design
            keyframes.append(KeyframeSpec.model_validate(data))
        stages = StagesConfig(**{
            name: StageChoice(
                name=s.name,
                backend=s.backend.name if s.backend else None,
                backend_options=dict(s.backend.options) if s.backend else {},
                options=dict(s.options),
            )
            for name, s in self.stages.items()
        })
        backends = BackendsConfig(**{
            kind: BackendChoice(name=b.name, options=dict(b.options))
            for kind, b in self.backends.items()
        })
        return RunConfig(
            version=self.version,  # type: ignore[arg-type]
            pipeline=self.pipeline,  # type: ignore[arg-type]
            mesh=mesh,
            N=self.N,
            frames=self.frames,
            keyframes=keyframes,
            stages=stages,
            backends=backends,
            plugins=third_party,
            seed=self.seed,
            output=self.output,
        )


# -- loading ------------------------------------------------------------------------------
def _label(path: Path | str) -> str:
    return str(path)


def load_config(path: str | Path) -> RunConfig:
    """Read and validate a YAML run config (structure only; see :func:`resolve`).

    Relative paths inside it are resolved against its directory.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    RunConfig
        With the file remembered for error messages (``config_source(cfg)``).

    Raises
    ------
    ConfigValidationError
        File missing, invalid YAML, or every schema problem (one issue each).
    """
    from polarinterp.config.yaml_io import load_yaml_file

    path = Path(path)
    label = _label(path)
    data = load_yaml_file(path)  # regular file, size, UTF-8, strict YAML (duplicate keys)
    return parse_config(data, source=label, base_dir=path.resolve().parent)


def parse_config(
    data: Any, *, source: str | None = None, base_dir: str | Path | None = None
) -> RunConfig:
    """Validate an already-parsed mapping as a :class:`RunConfig`.

    Parameters
    ----------
    data : mapping
        E.g. from ``yaml.safe_load``.
    source : str, optional
        Name for error messages.
    base_dir : path, optional
        Directory relative paths are resolved against (default: unchanged).

    Raises
    ------
    ConfigValidationError
    """
    if data is None:
        raise ConfigValidationError([ConfigIssue(source, "", "config is empty")])
    if not isinstance(data, Mapping):
        raise ConfigValidationError(
            [ConfigIssue(source, "", f"top level must be a mapping, not {type(data).__name__}")]
        )
    context = {"base_dir": Path(base_dir)} if base_dir is not None else None
    try:
        cfg = RunConfig.model_validate(dict(data), context=context)
    except ValidationError as err:
        raise ConfigValidationError(
            issues_from_validation_error(err, file=source, model=RunConfig)
        ) from None
    cfg._source = source
    return cfg


def config_source(config: RunConfig) -> str | None:
    """The file a config was loaded from (``None`` if built in memory)."""
    return config._source


# -- resolution ---------------------------------------------------------------------------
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
            return model.model_validate(dict(options)).model_dump(mode="json")
        except ValidationError as err:
            self.items.extend(issues_from_validation_error(
                err, file=self.file, model=model, prefix=loc, unknown_key_label="option"
            ))
            return None


def _failed_note(pm: PolarInterpPluginManager) -> str:
    if not pm.failed:
        return ""
    return "; note: " + "; ".join(str(f) for f in pm.failed.values())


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
        issues.add(loc, f"unknown {kind} backend '{name}'",
                   choose_one_of(name, names) + _failed_note(pm))
        return None
    ok = True
    lacking = sorted(need - rec.capabilities)
    if lacking:
        capable = [
            r.name + ("" if r.available() else " (unavailable)")
            for r in pm.backends(kind) if need <= r.capabilities
        ]
        issues.add(
            loc,
            f"{kind} backend '{name}' lacks capabilit{'ies' if len(lacking) > 1 else 'y'} "
            f"{', '.join(repr(c) for c in lacking)} required by {needed_by}",
            (f"choose one of: {', '.join(sorted(capable))}" if capable
             else f"no registered {kind} backend has {', '.join(sorted(need))}"),
        )
        ok = False
    if not rec.available():
        issues.add(loc, f"{kind} backend '{name}' is unavailable: {rec.unavailable_reason()}")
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
    rec = pm.default_backend(kind, need)
    if rec is None:
        all_kind = pm.backends(kind)
        capable = [r for r in all_kind if need <= r.capabilities]
        what = f"{kind} backend" + (f" with {', '.join(sorted(need))}" if need else "")
        if capable:
            hints = "; ".join(f"{r.name}: {r.unavailable_reason()}" for r in capable)
            issues.add(loc, f"no available {what} (needed by {needed_by})",
                       f"install one — {hints}")
        else:
            issues.add(loc, f"no registered {what} (needed by {needed_by})",
                       "install a plugin that provides one" + _failed_note(pm))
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
        From :func:`load_config` (or built in memory).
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
    backends = _resolve_run_backends(issues, pm, config)
    stages: dict[str, ResolvedStage] = {}
    missing: list[str] = []
    for stage in STAGE_KINDS:
        srec = _pick_stage(issues, pm, config, stage)
        if srec is None:
            if config.stages.choice(stage) is None and not pm.stages(stage):
                missing.append(stage)
            continue
        out = _resolve_stage(issues, pm, config, backends, stage, srec)
        if out is not None:
            stages[stage] = out
    if issues.items:
        raise ConfigValidationError(issues.items)
    assert mesh is not None  # no issues: the mesh resolved

    providers: dict[str, ProviderInfo] = {}
    chosen = [mesh.provider] if mesh.provider else []
    chosen += [s.provider for s in stages.values()]
    chosen += [b.provider for b in backends.values()]
    chosen += [s.backend.provider for s in stages.values() if s.backend]
    for info in chosen:
        providers.setdefault(info.plugin, info)
    return ResolvedConfig(
        source=config_source(config),
        pipeline=config.pipeline,
        mesh=mesh,
        N=config.N,
        frames=config.frames,
        seed=config.seed,
        keyframes=keyframes,
        stages=stages,
        missing_stages=missing,
        backends=backends,
        plugins=list(providers.values()),
        output=config.output,
    )


def _check_plugins(issues: _Issues, pm: PolarInterpPluginManager, names: list[str]) -> None:
    """``plugins:`` — each must be registered (by plugin or distribution name) and loaded."""
    providers = pm.providers()
    known = {p.plugin for p in providers} | {p.distribution for p in providers if p.distribution}
    third = sorted({p.plugin for p in providers if not p.builtin}
                   | {p.distribution for p in providers if not p.builtin and p.distribution})
    for i, name in enumerate(names):
        if name in pm.failed:
            issues.add(("plugins", i), str(pm.failed[name]), "fix or reinstall it")
        elif name not in known:
            issues.add(("plugins", i), f"plugin '{name}' is not installed",
                       choose_one_of(name, third) if third else "install it (pip install …)")


def _resolve_mesh(
    issues: _Issues, pm: PolarInterpPluginManager, config: RunConfig, check_files: bool
) -> ResolvedMesh | None:
    """A file path (checked to exist), or a built-in mesh record with validated options."""
    if config.mesh.path is not None:
        from polarinterp.io.mesh_io import SUPPORTED_MESH_EXTENSIONS

        path = config.mesh.path
        if path.suffix.lower() not in SUPPORTED_MESH_EXTENSIONS:
            issues.add(("mesh",), f"unsupported mesh format {path.suffix or '(none)'!r}",
                       f"choose one of: {', '.join(SUPPORTED_MESH_EXTENSIONS)}")
        elif check_files and not path.is_file():
            issues.add(("mesh",), f"mesh file not found: {path}")
        return ResolvedMesh(path=str(path))
    name = str(config.mesh.name)
    options = dict(config.mesh.options)
    if name.startswith("builtin:"):  # the spelling polarinterp.mesh.TriMesh.load accepts
        name = name[len("builtin:"):]
    if ":" in name:  # "icosphere:3" sets the mesh's first option
        name, _, param = name.partition(":")
        try:
            first: str | None = next(iter(pm.mesh(name).options_model.model_fields))
        except (PluginError, StopIteration):
            first = None
        if first is not None and first not in options:
            options[first] = param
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


def _resolve_keyframes(
    issues: _Issues, config: RunConfig, check_files: bool
) -> list[ResolvedKeyframe]:
    """Times filled in, files checked, design specs with every default."""
    out: list[ResolvedKeyframe] = []
    for i, (k, t) in enumerate(zip(config.keyframes, config.keyframe_times(), strict=True)):
        for attr in ("rawfield", "npz"):
            path = getattr(k, attr)
            if path is not None and check_files and not path.is_file():
                issues.add(("keyframes", i, attr), f"file not found: {path}")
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
    issues: _Issues, pm: PolarInterpPluginManager, config: RunConfig
) -> dict[str, ResolvedBackend]:
    """``backends:`` — every kind named, or its default when one is available."""
    backends: dict[str, ResolvedBackend] = {}
    for kind in BACKEND_KINDS:
        choice = config.backends.choice(kind)
        loc: tuple[str | int, ...] = ("backends", kind)
        if choice is not None and choice.name is not None:
            out = _resolve_backend(issues, pm, (*loc, "name"), kind, choice.name,
                                   choice.options, needed_by="backends")
        elif choice is not None:
            out = _default_backend(issues, pm, loc, kind, choice.options, needed_by=dotted(loc))
        else:
            rec = pm.default_backend(kind)
            out = _backend_out(rec, rec.options_model().model_dump(mode="json")) if rec else None
        if out is not None:
            backends[kind] = out
    return backends


def _pick_stage(
    issues: _Issues, pm: PolarInterpPluginManager, config: RunConfig, stage: str
) -> StageRecord | None:
    """The named implementation, or the default; ``None`` (with an issue if it matters)."""
    choice = config.stages.choice(stage)
    loc = ("stages", stage)
    if choice is not None and choice.name is not None:
        try:
            rec = pm.stage(stage, choice.name)
        except PluginError:
            names = [r.name for r in pm.stages(stage)]
            issues.add((*loc, "name"), f"unknown {stage} implementation '{choice.name}'",
                       (choose_one_of(choice.name, names) if names
                        else f"no implementation of stage '{stage}' is registered")
                       + _failed_note(pm))
            return None
        if not rec.available():
            issues.add((*loc, "name"), f"{stage} implementation '{rec.name}' is "
                       f"unavailable: {rec.unavailable_reason()}")
            return None
        return rec
    default = pm.default_stage(stage)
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
    config: RunConfig,
    backends: Mapping[str, ResolvedBackend],
    stage: str,
    rec: StageRecord,
) -> ResolvedStage | None:
    """Options, the stage's own backend (with capabilities), and its ``uses`` kinds."""
    choice = config.stages.choice(stage) or StageChoice()
    loc = ("stages", stage)
    opts = issues.options((*loc, "options"), rec.options_model, choice.options)
    needed_by = f"{stage} '{rec.name}'"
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
        backend = _stage_backend(issues, pm, config, backends, stage, rec.backend_kind,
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
    config: RunConfig,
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
    named = config.backends.choice(kind)
    if run_wide is not None and named is not None and named.name is not None:
        lacking = sorted(need - set(run_wide.capabilities))
        capable = [r.name for r in pm.backends(kind) if need <= r.capabilities]
        issues.add(
            loc,
            f"run-wide {kind} backend '{run_wide.name}' (backends.{kind}) lacks "
            f"{', '.join(repr(c) for c in lacking)} required by {needed_by}",
            f"set stages.{stage}.backend to one of: {', '.join(sorted(capable))}"
            if capable else None,
        )
        return None
    return _default_backend(issues, pm, loc[:-1], kind, choice.backend_options,
                            options_key="backend_options", need=need, needed_by=needed_by)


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


# -- instantiation --------------------------------------------------------------------------
def build_backends(
    resolved: ResolvedConfig, pm: PolarInterpPluginManager
) -> dict[tuple[str, str, str], Any]:
    """Instantiate every distinct backend a resolved config uses, once.

    Returns
    -------
    dict
        Keyed by ``(kind, name, json-of-options)`` so equal choices share an instance.
    """
    import json

    out: dict[tuple[str, str, str], Any] = {}
    wanted = list(resolved.backends.values()) + [
        s.backend for s in resolved.stages.values() if s.backend is not None
    ]
    for b in wanted:
        key = (b.kind, b.name, json.dumps(b.options, sort_keys=True))
        if key not in out:
            out[key] = pm.create_backend(b.kind, b.name, b.options)
    return out


def build_stages(resolved: ResolvedConfig, pm: PolarInterpPluginManager) -> dict[str, Any]:
    """Instantiate every resolved stage with its backends (backends shared when equal).

    Returns
    -------
    dict of str to stage object
        Keyed by stage kind, in pipeline order.
    """
    import json

    instances = build_backends(resolved, pm)
    stages: dict[str, Any] = {}
    for stage, s in resolved.stages.items():
        backends = {
            kind: instances[(b.kind, b.name, json.dumps(b.options, sort_keys=True))]
            for kind, b in resolved.stage_backends(stage).items()
        }
        stages[stage] = pm.create_stage(stage, s.name, s.options, backends)
    return stages


def build_mesh(resolved: ResolvedConfig, pm: PolarInterpPluginManager) -> Any:
    """Load (a file) or build (a built-in record) the resolved config's mesh.

    Returns
    -------
    polarinterp.mesh.TriMesh
    """
    if resolved.mesh.path is not None:
        from polarinterp.mesh import TriMesh

        return TriMesh.load(resolved.mesh.path)
    assert resolved.mesh.name is not None
    return pm.mesh(resolved.mesh.name).create(resolved.mesh.options)
