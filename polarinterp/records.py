"""Frozen records that plugins yield from the registration hooks.

One concept — what a plugin hands the registry — hence one module: the three record
types (backends, stages, meshes), their providers, failures and the observer context.

A plugin never hands polarinterp a live solver or stage: it yields small, frozen
descriptions (in the style of conda's solver plugins) holding a *lazy* factory, the
options model, capability flags and the modules it needs. The registry reads
metadata (names, availability, options schemas) without importing any optional
module; the factory runs only when a resolved config instantiates the implementation.

Records are validated on construction (:class:`~polarinterp.errors.PluginError` on a
bad name, kind or options model). ``provider`` is filled in by the registry (which
plugin, distribution and version registered the record); plugins leave it ``None``.

Naming rule of every message: a stage implementation is ``<stage kind> '<name>'``
(``matcher 'lp'``, :func:`stage_label`), a backend ``<kind> backend '<name>'`` (``lp
backend 'highs-lp'``, :func:`backend_label`), a built-in mesh ``mesh '<name>'``; a
plugin is named by its distribution, with the entry point in parentheses
(``polarinterp-template 0.1.0 (entry point 'template')``, :class:`Provider`).
"""

from __future__ import annotations

import importlib
import re
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from pydantic import BaseModel, ValidationError

from polarinterp.errors import BackendUnavailableError, ConfigError, PluginError
from polarinterp.options import NoOptions, coerce_options, install_hint, missing_modules

__all__ = [
    "BACKEND_KINDS",
    "FAILURE_PHASES",
    "HEURISTIC",
    "MESH_FACTORS",
    "STAGE_KINDS",
    "BackendRecord",
    "FailedPlugin",
    "MeshRecord",
    "NameConflict",
    "NoOptions",
    "Provider",
    "StageContext",
    "StageRecord",
    "backend_label",
    "lazy",
    "missing_modules",
    "stage_label",
]

#: Backend kinds (the four backend interfaces in :mod:`polarinterp.backend_kinds`).
BACKEND_KINDS: tuple[str, ...] = ("poisson", "lp", "sdp", "geodesic")

#: Pipeline stages, in pipeline order; the keys of ``stages:`` in a run config and of
#: :data:`polarinterp.stages.STAGE_INTERFACES`.
STAGE_KINDS: tuple[str, ...] = (
    "preprocessor",
    "matcher",
    "splatter",
    "boundary_optimizer",
    "generator_solver",
    "detail_interpolator",
    "reconstructor",
    "synchronizer",
    "magnitude_interpolator",
)

_NAME_RE = re.compile(r"^[a-z0-9][a-z0-9._+-]*$")

#: The capability a stage implementation declares when it does not guarantee the optimum
#: of its stage's problem (e.g. greedy rounding): the conformance kit then checks its
#: contracts and invariants but not optimality, and its results report ``feasible``
#: (:attr:`polarinterp.status.SolveStatus.FEASIBLE`) unless they certify optimality.
HEURISTIC = "heuristic"

#: The mesh's own factorisations a stage may declare it uses
#: (:attr:`StageRecord.mesh_factors`): ``"laplacian"`` (``Δ0``,
#: :attr:`TriMesh.laplacian_factor <polarinterp.mesh.trimesh.TriMesh.laplacian_factor>`)
#: and ``"face_laplacian"`` (eq. 8's ``d1_r d1_rᵀ``, :attr:`TriMesh.face_laplacian_factor
#: <polarinterp.mesh.trimesh.TriMesh.face_laplacian_factor>`).
MESH_FACTORS: tuple[str, ...] = ("laplacian", "face_laplacian")


def stage_label(stage: str, name: str) -> str:
    """``"matcher 'lp'"``: how every message names a stage implementation."""
    return f"{stage} '{name}'"


def backend_label(kind: str, name: str) -> str:
    """``"lp backend 'highs-lp'"``: how every message names a backend."""
    return f"{kind} backend '{name}'"


def lazy(target: str) -> Callable[..., Any]:
    """A factory that imports ``"package.module:attr"`` only when it is called.

    Parameters
    ----------
    target : str
        ``"module:attribute"`` (the attribute may be dotted, ``"mod:Class.method"``).

    Returns
    -------
    callable
        ``f(*args, **kwargs)`` imports the module, looks up the attribute and calls it
        with the same arguments. ``f.target`` holds ``target``.

    Raises
    ------
    PluginError
        When called, if the module cannot be imported or lacks the attribute.
    """
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise PluginError(f"lazy factory target {target!r} must look like 'package.module:attr'")

    def load() -> Any:
        try:
            obj: Any = importlib.import_module(module_name)
            for part in attr.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError) as err:
            raise FactoryLoadError(f"cannot load its factory {target!r}: {err}") from err
        return obj

    def factory(*args: Any, **kwargs: Any) -> Any:
        return load()(*args, **kwargs)

    factory.target = target  # type: ignore[attr-defined]
    factory.load = load  # type: ignore[attr-defined]
    factory.__name__ = f"lazy({target})"
    return factory


class FactoryLoadError(PluginError):
    """A :func:`lazy` factory's module or attribute cannot be loaded; a record's
    ``create`` and ``load_factory`` re-raise it naming the record and its provider."""


@dataclass(frozen=True)
class Provider:
    """Who registered a record: a pluggy plugin, and the distribution that ships it.

    Attributes
    ----------
    plugin : str
        The pluggy registration name (for an entry point: its name).
    distribution : str or None
        Distribution (pip package) name, when known.
    version : str or None
        Its version, when known.
    entry_point : str or None
        ``"name = value"`` of the entry point it was loaded from, if any.
    builtin : bool
        Whether it is one of polarinterp's built-in plugins.
    """

    plugin: str
    distribution: str | None = None
    version: str | None = None
    entry_point: str | None = None
    builtin: bool = False

    def __str__(self) -> str:
        """``"dist 1.2 (entry point 'ep')"``, ``"polarinterp 0.1.0 (built-in)"``, or
        ``"plugin 'name'"`` for a plugin object registered in code (no distribution)."""
        how = "built-in" if self.builtin else (
            f"entry point '{self.plugin}'" if self.entry_point else f"plugin '{self.plugin}'"
        )
        if not self.distribution:
            return how if not self.builtin else f"polarinterp ({how})"
        ver = f" {self.version}" if self.version else ""
        return f"{self.distribution}{ver} ({how})"

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (for JSON output and resolved configs)."""
        return {
            "plugin": self.plugin,
            "distribution": self.distribution,
            "version": self.version,
            "entry_point": self.entry_point,
            "builtin": self.builtin,
        }


#: What went wrong with a :class:`FailedPlugin`, and how its message says it.
FAILURE_PHASES: dict[str, str] = {
    "import": "failed to import",
    "api": "was refused",
    "hooks": "was refused",
    "registration": "failed to register",
    "conflict": "was refused",
}


@dataclass(frozen=True)
class NameConflict:
    """A name more than one provider registers for the same backend kind, stage or meshes.

    The name is unusable until one provider goes (uninstalled, or disabled with
    ``POLARINTERP_DISABLE_PLUGINS``): asking for it is a
    :class:`~polarinterp.errors.PluginError` with :attr:`message`; every other name of
    those providers works.

    Attributes
    ----------
    kind : str
        Backend kind, stage kind or ``"mesh"``.
    name : str
    label : str
        ``"poisson backend 'cg'"`` (the naming rule).
    providers : tuple of Provider
        Who registers it, in registration order (built-ins first).
    message : str
        One line naming every provider and the way out.
    """

    kind: str
    name: str
    label: str
    providers: tuple[Provider, ...]
    message: str

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class FailedPlugin:
    """A plugin that could not be loaded; an error only if a config needs it.

    Attributes
    ----------
    name : str
        Entry-point (or plugin) name.
    distribution, version : str or None
        Who ships it.
    error : str
        One line: ``"ExceptionType: message"`` of an import or registration failure, or
        what was refused (``"unknown hook 'polarinterp_register_backend' (did you mean
        'polarinterp_register_backends'?)"``, an incompatible plugin API).
    phase : {"import", "api", "hooks", "registration", "conflict"}
        When it failed: importing the entry point, checking its declared plugin API,
        validating its hook implementations, calling a registration hook, or (not
        loaded) another distribution declaring the same entry-point name.
    entry_point : str or None
        ``"name = value"`` of the entry point, when it came from one.
    """

    name: str
    distribution: str | None
    version: str | None
    error: str
    phase: str = "import"
    entry_point: str | None = None

    @property
    def provider(self) -> Provider:
        """Who it is, as a :class:`Provider` (for the naming rule)."""
        return Provider(plugin=self.name, distribution=self.distribution,
                        version=self.version, entry_point=self.entry_point)

    def __str__(self) -> str:
        verb = FAILURE_PHASES.get(self.phase, "failed")
        return f"{self.provider} {verb}: {self.error}"

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (``polarinterp plugins --json``)."""
        return {
            "name": self.name,
            "distribution": self.distribution,
            "version": self.version,
            "entry_point": self.entry_point,
            "phase": self.phase,
            "error": self.error,
            "reason": str(self),
        }


#: Options models whose defaults passed their own constraints (this process).
_DEFAULTS_CHECKED: weakref.WeakSet[type] = weakref.WeakSet()


def _check_options_model(what: str, model: Any) -> None:
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        raise PluginError(
            f"{what}: options_model must be a pydantic BaseModel subclass, got {model!r}"
        )
    if model.model_config.get("extra") != "forbid":
        raise PluginError(
            f"{what}: options model {model.__name__} must forbid unknown keys "
            "(model_config = ConfigDict(extra='forbid'))"
        )
    try:
        model()
    except ValidationError as err:
        missing = [str(e["loc"][0]) for e in err.errors() if e["type"] == "missing" and e["loc"]]
        named = f": {', '.join(missing)}" if missing else f" ({err.error_count()} field(s))"
        raise PluginError(
            f"{what}: options model {model.__name__} must give every field a default "
            f"(without one{named})"
        ) from err
    # the defaults themselves must pass the model's own constraints (pydantic does not
    # check a default unless asked): a config naming none of the options uses them.
    # Once per model and process: the check builds a model class (~1 ms), and every
    # plugin manager makes every record anew.
    if model in _DEFAULTS_CHECKED:
        return
    checked = type(model.__name__, (model,), {
        "model_config": {**model.model_config, "validate_default": True}, "__module__":
        model.__module__})  # fmt: skip
    try:
        checked()
    except ValidationError as err:
        from polarinterp.options import options_problems

        raise PluginError(
            f"{what}: options model {model.__name__} has a default its own constraints "
            f"refuse: {options_problems(err, model)}"
        ) from err
    _DEFAULTS_CHECKED.add(model)


def _check_name(what: str, name: Any) -> None:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise PluginError(
            f"{what}: name {name!r} must be lower-case letters, digits and '.', '_', '+', '-'"
        )


def _freeze(obj: Any, attr: str, kind: type) -> None:
    value = getattr(obj, attr)
    if isinstance(value, str):
        value = (value,)
    object.__setattr__(obj, attr, kind(value))


class _Available:
    """What every record shares (mixin): availability, options validation, the provider.

    Needs ``requires``, ``extra``, ``options_model``, ``label`` and ``provider``.
    """

    options_model: type[BaseModel]
    label: str

    def validate_options(self, options: BaseModel | Mapping[str, Any] | None) -> BaseModel:
        """Validate ``options`` against :attr:`options_model` (``None``: all defaults).

        Raises
        ------
        ConfigError
            On unknown keys or bad values (the message names the implementation).
        """
        return coerce_options(self.options_model, options, self.label, ConfigError)

    def with_provider(self, provider: Provider) -> Any:
        """A copy with :attr:`provider` set (used by the registry)."""
        return replace(self, provider=provider)  # type: ignore[type-var]

    def _named(self, err: FactoryLoadError) -> PluginError:
        provider = getattr(self, "provider", None)
        who = "" if provider is None or provider.builtin else f" ({provider})"
        return PluginError(f"{self.label}{who}: {err}")

    def load_factory(self) -> None:
        """Import a :func:`lazy` factory's target now (``polarinterp validate`` does, for
        the implementations a config chooses): its module and attribute must exist.

        Raises
        ------
        PluginError
            Naming the record, its provider and what cannot be imported.
        """
        load = getattr(getattr(self, "factory", None), "load", None)
        if load is None:
            return
        try:
            load()
        except FactoryLoadError as err:
            raise self._named(err) from err.__cause__

    def _make(self, *args: Any) -> Any:
        try:
            return self.factory(*args)  # type: ignore[attr-defined]
        except FactoryLoadError as err:
            raise self._named(err) from err.__cause__

    requires: tuple[str, ...]
    extra: str | None

    def missing_modules(self) -> tuple[str, ...]:
        """Required modules that are not installed (checked without importing them)."""
        return missing_modules(self.requires)

    def available(self) -> bool:
        """Whether every required module is installed."""
        return not self.missing_modules()

    def install_hint(self) -> str:
        """How to install what is missing, e.g. ``pip install 'polarinterp[fast]'``.

        ``extra`` is read as an extra of the provider's distribution when that
        distribution declares it (``Provides-Extra``), else as a package name.
        """
        provider = getattr(self, "provider", None)
        dist = provider.distribution if provider and provider.distribution else "polarinterp"
        return install_hint(self.extra, self.missing_modules(), dist)

    def unavailable_reason(self) -> str:
        """``"missing module 'x' (install with: …)"``, or ``""`` when available."""
        missing = self.missing_modules()
        if not missing:
            return ""
        mods = ", ".join(repr(m) for m in missing)
        plural = "s" if len(missing) > 1 else ""
        return f"missing module{plural} {mods} (install with: {self.install_hint()})"


@dataclass(frozen=True)
class BackendRecord(_Available):
    """A numerical backend: one implementation of a backend interface.

    Attributes
    ----------
    name : str
        Unique within ``kind`` (e.g. ``"highs-milp"``).
    kind : str
        One of :data:`BACKEND_KINDS`.
    factory : callable
        ``factory(options) -> backend`` where ``options`` is an ``options_model``
        instance. Called only when the backend is instantiated.
    options_model : type of pydantic.BaseModel
        Unknown keys forbidden; every field has a default.
    capabilities : frozenset of str
        Flags a stage may require (``"milp"``, ``"complex"``, ``"paths"`` …).
    requires : tuple of str
        Modules it imports; availability is checked with ``find_spec``.
    extra : str or None
        The pip extra (of the provider's distribution) or package that installs them.
    description : str
        One line for ``polarinterp plugins``.
    priority : int
        Defaults pick the available backend with the highest priority, then the
        earliest registered (built-ins first, in catalog order).
    provider : Provider or None
        Filled in by the registry.
    """

    name: str
    kind: str
    factory: Callable[[BaseModel], Any]
    options_model: type[BaseModel] = NoOptions
    capabilities: frozenset[str] = frozenset()
    requires: tuple[str, ...] = ()
    extra: str | None = None
    description: str = ""
    priority: int = 0
    provider: Provider | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        _check_name("backend record", self.name)
        what = f"backend '{self.name}'"
        if self.kind in BACKEND_KINDS:
            what = backend_label(self.kind, self.name)
        else:
            raise PluginError(
                f"{what}: kind {self.kind!r} is not one of {', '.join(BACKEND_KINDS)}"
            )
        if not callable(self.factory):
            raise PluginError(f"{what}: factory must be callable")
        _check_options_model(what, self.options_model)
        _freeze(self, "capabilities", frozenset)
        _freeze(self, "requires", tuple)

    @property
    def key(self) -> tuple[str, str]:
        """``(kind, name)``: names are unique within a kind."""
        return (self.kind, self.name)

    @property
    def label(self) -> str:
        """``"lp backend 'highs-lp'"`` (:func:`backend_label`)."""
        return backend_label(self.kind, self.name)

    @classmethod
    def from_class(
        cls, backend_cls: type, *, name: str | None = None, description: str | None = None,
        priority: int = 0,
    ) -> BackendRecord:
        """Record for a backend class following the catalog contract.

        The class must have ``name``, ``kind``, ``capabilities``, ``requires``,
        ``extra`` and ``Options`` class attributes and take ``__init__(options)``.
        Nothing optional is imported.

        Parameters
        ----------
        backend_cls : type
            The backend class (it is its own lazy factory).
        name, description : str, optional
            Override ``backend_cls.name`` / the first docstring line.
        priority : int, default 0
            See :attr:`priority`.
        """
        for attr in ("name", "kind", "Options"):
            if not hasattr(backend_cls, attr):
                raise PluginError(f"backend class {backend_cls!r} has no {attr!r} attribute")
        doc = (backend_cls.__doc__ or "").strip().splitlines()
        return cls(
            name=name or backend_cls.name,
            kind=backend_cls.kind,
            factory=backend_cls,
            options_model=backend_cls.Options,
            capabilities=frozenset(getattr(backend_cls, "capabilities", frozenset())),
            requires=tuple(getattr(backend_cls, "requires", ())),
            extra=getattr(backend_cls, "extra", None),
            description=description if description is not None else (doc[0] if doc else ""),
            priority=priority,
        )


    def create(self, options: BaseModel | Mapping[str, Any] | None = None) -> Any:
        """Instantiate the backend (imports its modules now).

        Raises
        ------
        BackendUnavailableError
            If a required module is missing (names it and the extra that installs it).
        ConfigError
            If ``options`` does not validate.
        """
        if not self.available():
            raise BackendUnavailableError(
                f"{self.label} is unavailable: {self.unavailable_reason()}"
            )
        return self._make(self.validate_options(options))



@dataclass(frozen=True)
class StageRecord(_Available):
    """A pipeline-stage implementation.

    Attributes
    ----------
    name : str
        Unique within ``stage`` (e.g. ``"greedy"`` for ``generator_solver``).
    stage : str
        One of :data:`STAGE_KINDS`.
    factory : callable
        ``factory(options, backends) -> stage object`` where ``options`` is an
        ``options_model`` instance and ``backends`` maps a backend kind to a backend
        instance: ``backend_kind`` (chosen per stage) and every kind in ``uses``
        (chosen run-wide in ``backends:``). The object implements the interface in
        :data:`polarinterp.stages.STAGE_INTERFACES` ``[stage]``.
    options_model : type of pydantic.BaseModel
        Unknown keys forbidden; every field has a default.
    backend_kind : str or None
        The backend kind a config selects with ``stages.<stage>.backend``.
    required_capabilities : frozenset of str
        Capabilities the ``backend_kind`` backend must have (e.g. ``{"milp"}``).
    capabilities_for : callable or None
        ``capabilities_for(options) -> frozenset`` of further required capabilities
        that depend on the options (e.g. ``integer=True`` needs ``"milp"``).
    uses : tuple of str
        Other backend kinds it needs, taken from the run-wide ``backends:`` section.
    capabilities : frozenset of str
        Flags describing the implementation itself (e.g. ``"exact"``, ``"paper"``).
        ``"heuristic"`` (:data:`HEURISTIC`) says it does not guarantee the optimum of
        its stage's problem; the conformance kit then checks contracts and invariants,
        not optimality.
    mesh_factors : tuple of str
        The mesh's factorisations it may use (names in :data:`MESH_FACTORS`). A run may
        build them on a second thread ahead of the stage, while the keyframes are
        designed (:mod:`polarinterp.run.prefetch`); declaring one the stage does not
        use costs that factorisation, leaving one out only the overlap.
    requires, extra, description, priority, provider
        As for :class:`BackendRecord`. The default implementation of a stage is the
        available one with the highest priority, then the earliest registered.
    """

    name: str
    stage: str
    factory: Callable[[BaseModel, Mapping[str, Any]], Any]
    options_model: type[BaseModel] = NoOptions
    backend_kind: str | None = None
    required_capabilities: frozenset[str] = frozenset()
    capabilities_for: Callable[[BaseModel], frozenset[str]] | None = None
    uses: tuple[str, ...] = ()
    capabilities: frozenset[str] = frozenset()
    requires: tuple[str, ...] = ()
    extra: str | None = None
    description: str = ""
    priority: int = 0
    provider: Provider | None = field(default=None, compare=False)
    mesh_factors: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _check_name("stage record", self.name)
        what = stage_label(self.stage, self.name)
        if self.stage not in STAGE_KINDS:
            raise PluginError(
                f"stage record {self.name!r}: stage {self.stage!r} must be one of "
                f"{', '.join(STAGE_KINDS)}"
            )
        if not callable(self.factory):
            raise PluginError(f"{what}: factory must be callable")
        _check_options_model(what, self.options_model)
        _freeze(self, "required_capabilities", frozenset)
        _freeze(self, "capabilities", frozenset)
        _freeze(self, "requires", tuple)
        _freeze(self, "uses", tuple)
        if self.backend_kind is not None and self.backend_kind not in BACKEND_KINDS:
            raise PluginError(f"{what}: backend_kind {self.backend_kind!r} is not a backend kind")
        if self.required_capabilities and self.backend_kind is None:
            raise PluginError(f"{what}: required_capabilities given but no backend_kind")
        for kind in self.uses:
            if kind not in BACKEND_KINDS:
                raise PluginError(f"{what}: uses {kind!r}, which is not a backend kind")
        _freeze(self, "mesh_factors", tuple)
        for name in self.mesh_factors:
            if name not in MESH_FACTORS:
                raise PluginError(
                    f"{what}: mesh_factors names {name!r}, which is not a mesh factor. "
                    f"Choose one of: {', '.join(MESH_FACTORS)}"
                )

    @property
    def key(self) -> tuple[str, str]:
        """``(stage, name)``: names are unique within a stage."""
        return (self.stage, self.name)

    @property
    def label(self) -> str:
        """``"matcher 'lp'"`` (:func:`stage_label`)."""
        return stage_label(self.stage, self.name)

    @property
    def heuristic(self) -> bool:
        """Whether it declares the ``"heuristic"`` capability (no optimality guarantee)."""
        return HEURISTIC in self.capabilities

    @property
    def backend_kinds(self) -> tuple[str, ...]:
        """Every backend kind the implementation receives (primary first)."""
        primary = (self.backend_kind,) if self.backend_kind else ()
        return primary + tuple(k for k in self.uses if k not in primary)

    def required_backend_capabilities(self, options: BaseModel | None = None) -> frozenset[str]:
        """Capabilities the ``backend_kind`` backend must have, given ``options``."""
        extra = frozenset()
        if self.capabilities_for is not None:
            extra = frozenset(self.capabilities_for(options or self.options_model()))
        return self.required_capabilities | extra


    def create(
        self,
        options: BaseModel | Mapping[str, Any] | None = None,
        backends: Mapping[str, Any] | None = None,
    ) -> Any:
        """Instantiate the stage with validated options and backend instances.

        Raises
        ------
        BackendUnavailableError
            If a module it requires is missing.
        PluginError
            If a backend kind it needs is absent from ``backends``.
        """
        if not self.available():
            raise BackendUnavailableError(
                f"{self.label} is unavailable: {self.unavailable_reason()}"
            )
        backends = dict(backends or {})
        absent = [k for k in self.backend_kinds if k not in backends]
        if absent:
            raise PluginError(
                f"{self.label} needs {' and '.join(f'a {k} backend' for k in absent)}"
            )
        return self._make(self.validate_options(options), backends)



@dataclass(frozen=True)
class MeshRecord(_Available):
    """A built-in (generated or packaged) mesh selectable by name in a config.

    Attributes
    ----------
    name : str
        E.g. ``"sphere"``.
    factory : callable
        ``factory(options) -> polarinterp.mesh.TriMesh``.
    options_model : type of pydantic.BaseModel
        E.g. resolution; unknown keys forbidden, every field defaulted.
    description, requires, extra, provider
        As for :class:`BackendRecord`.
    """

    name: str
    factory: Callable[[BaseModel], Any]
    options_model: type[BaseModel] = NoOptions
    description: str = ""
    requires: tuple[str, ...] = ()
    extra: str | None = None
    provider: Provider | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        _check_name("mesh record", self.name)
        if not callable(self.factory):
            raise PluginError(f"mesh '{self.name}': factory must be callable")
        _check_options_model(f"mesh '{self.name}'", self.options_model)
        _freeze(self, "requires", tuple)

    @property
    def key(self) -> tuple[str, str]:
        """``("mesh", name)``."""
        return ("mesh", self.name)

    @property
    def label(self) -> str:
        """``"mesh 'torus'"``."""
        return f"mesh '{self.name}'"


    def create(self, options: BaseModel | Mapping[str, Any] | None = None) -> Any:
        """Build the mesh."""
        return self._make(self.validate_options(options))



@dataclass(frozen=True)
class StageContext:
    """What the observer hooks receive about the run a stage belongs to.

    Attributes
    ----------
    run_id : str
        Identifies the run (unique per run; studies group by it).
    config : mapping
        The resolved config as plain data (``ResolvedConfig.model_dump(mode="json")``).
    segment : int
        Index of the keyframe interval (0 for two keyframes).
    frame : int or None
        Frame index for per-frame stage calls, ``None`` for whole-sequence calls.
    metadata : mapping
        Free-form extra data from the pipeline (e.g. mesh name, sizes).
    """

    run_id: str
    config: Mapping[str, Any] = field(default_factory=dict)
    segment: int = 0
    frame: int | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
