"""The plugin registry: a pluggy ``PluginManager`` built per run.

One concept — registering plugins and answering for their records — hence one module.

There is no import-time global: :func:`get_plugin_manager` builds a fresh
:class:`PolarInterpPluginManager` each time (a run, a CLI command, a test). It

1. registers the built-in plugins listed in :data:`BUILTIN_PLUGINS` as ordinary
   plugins (the solver backends, the pipeline stages, the generated meshes),
2. loads third-party plugins from the ``polarinterp`` entry-point group, unless
   ``POLARINTERP_DISABLE_PLUGIN_AUTOLOAD=1`` is set (or ``autoload=False``),
   skipping the entry-point or distribution names in ``POLARINTERP_DISABLE_PLUGINS``
   (comma separated),
3. registers extra plugin objects passed by the caller (tests, embedding apps),
4. calls ``check_pending()`` (nothing can be pending by then: every third-party plugin
   was validated on registration, and a built-in one with a bad hook is a bug).

Every plugin that is not built in is isolated: one that fails to import, declares an
incompatible plugin API, implements an unknown hook (a typo; the message suggests the
closest hook) or raises in a registration hook only warns (:class:`PluginLoadWarning`),
is never registered (or is unregistered) and is listed in
:attr:`PolarInterpPluginManager.failed` with the phase and the reason
(:mod:`polarinterp.plugin_validation`). It becomes an error only when a config needs it
(``plugins: [name]``, or an unknown implementation name while a plugin is broken).
Built-in plugins are strict. A name that two providers register (for the same backend
kind or stage) is a :class:`~polarinterp.records.NameConflict`: it warns, is listed by
``polarinterp plugins`` as failed (phase ``conflict``), and asking for that name is a
:class:`PluginError` naming both providers; every other name works. Two built-ins of
one name are a bug: a :class:`PluginError` at once.
"""

from __future__ import annotations

import contextlib
import difflib
import importlib
import importlib.metadata
import os
import re
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import pluggy

from polarinterp import __version__, hookspecs
from polarinterp.errors import PluginError, PolarInterpError, PolarInterpWarning
from polarinterp.options import options_schema, options_summary
from polarinterp.plugin_validation import declared_api, refusal
from polarinterp.records import (
    BACKEND_KINDS,
    STAGE_KINDS,
    BackendRecord,
    FailedPlugin,
    MeshRecord,
    NameConflict,
    Provider,
    StageContext,
    StageRecord,
)

__all__ = [
    "AUTOLOAD_ENV",
    "BUILTIN_PLUGINS",
    "DISABLE_ENV",
    "ENTRY_POINT_GROUP",
    "PluginLoadWarning",
    "PolarInterpPluginManager",
    "StageTiming",
    "choose_one_of",
    "code_of",
    "get_plugin_manager",
]

#: Entry-point group third-party plugins register under.
ENTRY_POINT_GROUP = "polarinterp"
#: Set to ``1`` (or ``true``/``yes``) to skip loading entry-point plugins.
AUTOLOAD_ENV = "POLARINTERP_DISABLE_PLUGIN_AUTOLOAD"
#: Comma-separated entry-point or distribution names never to load.
DISABLE_ENV = "POLARINTERP_DISABLE_PLUGINS"

R = TypeVar("R", BackendRecord, StageRecord, MeshRecord)

#: polarinterp's own plugins, registered in this order before any third-party one (their
#: order is the tie-break for defaults: earlier wins). Each is an ordinary plugin module.
BUILTIN_PLUGINS: tuple[str, ...] = (
    "polarinterp.backends",  # every solver backend (BUILTIN_BACKENDS)
    "polarinterp.plugins",  # every pipeline-stage implementation (BUILTIN_STAGES)
    "polarinterp.mesh.builtins",  # the generated meshes
)


class PluginLoadWarning(PolarInterpWarning):
    """A plugin failed to load, or two give one name; ignored unless a config needs it.

    A :class:`~polarinterp.errors.PolarInterpWarning` (hence a ``UserWarning``): the
    command line prints it as one line ``polarinterp: warning: …`` in every command."""


def _truthy(value: str | None) -> bool:
    return (value or "").strip().lower() in {"1", "true", "yes", "on"}


def choose_one_of(name: str, choices: Iterable[str]) -> str:
    """``"choose one of: a, b, c (did you mean 'b'?)"`` for an unknown ``name``.

    Parameters
    ----------
    name : str
        What the user wrote.
    choices : iterable of str
        The valid names.

    Returns
    -------
    str
        The suggestion text (``"no choices are registered"`` when empty).
    """
    options = sorted(set(choices))
    if not options:
        return "none is registered"
    text = f"choose one of: {', '.join(options)}"
    close = difflib.get_close_matches(str(name), options, n=1, cutoff=0.6)
    if close:
        text += f" (did you mean '{close[0]}'?)"
    return text


@dataclass
class StageTiming:
    """Filled in by :meth:`PolarInterpPluginManager.observe_stage`.

    Attributes
    ----------
    result : object
        Set it to the stage's result inside the ``with`` block; it is passed to
        ``polarinterp_after_stage``.
    seconds : float
        Wall time of the block (set on exit).
    """

    result: object = None
    seconds: float = 0.0


class PolarInterpPluginManager(pluggy.PluginManager):
    """pluggy ``PluginManager`` with typed access to the registered records.

    Build it with :func:`get_plugin_manager`. Records are collected lazily (on first
    access) and cached until another plugin is registered or unregistered. Names
    registered by more than one provider (of the same kind or stage) are
    :meth:`conflicts`: such a name is unusable (an error naming every provider when a
    config asks for it), every other name works.

    Attributes
    ----------
    failed : dict of str to FailedPlugin
        Third-party plugins that failed to import, were refused (plugin API, hooks) or
        whose registration hook raised, by entry-point (or plugin) name.
    """

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT)
        self.add_hookspecs(hookspecs)
        self.failed: dict[str, FailedPlugin] = {}
        #: Entry points skipped because POLARINTERP_DISABLE_PLUGINS names them (or their
        #: distribution), by entry-point name.
        self.disabled: dict[str, Provider] = {}
        #: Whether POLARINTERP_DISABLE_PLUGIN_AUTOLOAD kept every entry-point plugin out.
        self.autoload_off_by_env = False
        #: distribution → entry-point name, for entry points declared by two distributions
        self._conflicted: dict[str, str] = {}
        self._providers: dict[str, Provider] = {}
        self._order: dict[str, int] = {}
        self._api: dict[str, str] = {}
        self._cache: dict[str, dict[tuple[str, str], Any]] = {}
        self._conflicts: dict[str, dict[tuple[str, str], NameConflict]] = {}
        self._ordered: dict[str, list[Any]] = {}  # every record, clashing ones too, in order

    # -- registration -------------------------------------------------------------------
    def get_canonical_name(self, plugin: object) -> str:
        """Module name for modules, ``module.Class`` for other objects (not an id)."""
        name = getattr(plugin, "__name__", None)
        if isinstance(name, str):
            return name
        cls = type(plugin)
        return f"{cls.__module__}.{cls.__qualname__}"

    def register(self, plugin: object, name: str | None = None) -> str | None:
        """Register ``plugin`` (pluggy semantics), as a :class:`PluginError` on conflicts."""
        return self.register_plugin(plugin, name=name)

    def register_plugin(
        self, plugin: object, name: str | None = None, provider: Provider | None = None
    ) -> str | None:
        """Register a plugin object and remember who provides it.

        Parameters
        ----------
        plugin : module or object
            Holds ``@hookimpl`` functions.
        name : str, optional
            Registration name (default: pluggy's canonical name).
        provider : Provider, optional
            Distribution metadata; default ``Provider(plugin=name)``.

        Returns
        -------
        str or None
            The registration name, or ``None`` if the name is blocked or the plugin was
            refused (a third-party plugin with an incompatible plugin API or a bad hook:
            then it is in :attr:`failed`).

        Raises
        ------
        PluginError
            If the name or the object is already registered (naming both providers), or
            a built-in plugin fails hook validation.
        """
        reg_name = name or self.get_canonical_name(plugin)
        new = provider or Provider(plugin=reg_name)
        if self.has_plugin(reg_name) or self.is_registered(plugin):
            other_name = reg_name if self.has_plugin(reg_name) else self.get_name(plugin)
            other = self._providers.get(str(other_name), Provider(plugin=str(other_name)))
            raise PluginError(
                f"plugin '{reg_name}' is registered twice: by {other} and by {new}; "
                f"uninstall one, or disable one with {DISABLE_ENV}={reg_name}"
            )
        if not new.builtin and not self.is_blocked(reg_name):
            refused = refusal(self, plugin)
            if refused is not None:
                self._fail(reg_name, new, refused[1], phase=refused[0])
                return None
        try:
            result = super().register(plugin, name=reg_name)
        except pluggy.PluginValidationError as err:  # e.g. an argument the spec lacks
            reason = self._validation_reason(err)
            if new.builtin:
                raise PluginError(f"built-in {new}: {reason}") from err
            self._fail(reg_name, new, reason, phase="hooks")
            return None
        except ValueError as err:  # pluggy's own duplicate / bad-name checks
            raise PluginError(f"cannot register plugin '{reg_name}': {err}") from err
        if result is not None:
            self._providers[reg_name] = new
            self._order[reg_name] = len(self._order)
            declared = declared_api(plugin)
            if declared is not None:
                self._api[reg_name] = str(declared)
        self._cache.clear()
        self._conflicts.clear()
        self._ordered.clear()
        return result

    def _validation_reason(self, err: pluggy.PluginValidationError) -> str:
        """pluggy's refusal in one line; an argument the hook's specification does not
        give is said as such, with the arguments it does give."""
        text = str(err)
        m = re.search(r"for hook '(\w+)'.*Argument\(s\) (\{.*?\}) are declared in the hookimpl",
                      text, flags=re.S)  # fmt: skip
        caller = getattr(self.hook, m.group(1), None) if m else None
        spec = getattr(caller, "spec", None)
        if m and spec is not None:
            given = ", ".join(spec.argnames) or "none"
            return (f"hook {m.group(1)} takes argument(s) {m.group(2)} its specification does "
                    f"not give (it gives: {given}; see polarinterp.hookspecs)")
        return " ".join(text.split())

    def unregister(self, plugin: object | None = None, name: str | None = None) -> Any:
        """Unregister a plugin (pluggy semantics) and drop cached records."""
        self._cache.clear()
        self._conflicts.clear()
        self._ordered.clear()
        return super().unregister(plugin=plugin, name=name)

    def load_builtins(self, modules: Sequence[str] | None = None) -> None:
        """Import and register the built-in plugin modules.

        Parameters
        ----------
        modules : sequence of str, optional
            Module names; default :data:`BUILTIN_PLUGINS`.
        """
        if modules is None:
            modules = BUILTIN_PLUGINS
        for module_name in modules:
            module = importlib.import_module(module_name)
            self.register_plugin(
                module,
                name=module_name,
                provider=Provider(
                    plugin=module_name,
                    distribution="polarinterp",
                    version=__version__,
                    builtin=True,
                ),
            )

    def load_entrypoints(
        self, group: str = ENTRY_POINT_GROUP, disabled: Iterable[str] = ()
    ) -> int:
        """Load third-party plugins from an entry-point group.

        Import failures and refused plugins warn (:class:`PluginLoadWarning`) and are
        recorded in :attr:`failed`.

        Parameters
        ----------
        group : str, default "polarinterp"
        disabled : iterable of str
            Entry-point or distribution names to skip (entry-point names are blocked in
            pluggy too).

        Returns
        -------
        int
            Number of plugins registered.

        Entry points of one name declared by two distributions are loaded from neither
        (a failure of phase ``conflict`` under that name, naming both).
        """
        disabled = set(disabled)
        for name in disabled:
            self.set_blocked(name)
        declared: dict[str, list[tuple[Any, Provider]]] = {}
        for ep in importlib.metadata.entry_points(group=group):
            dist = getattr(ep, "dist", None)
            dist_name = dist.metadata["Name"] if dist is not None else None
            provider = Provider(
                plugin=ep.name,
                distribution=dist_name,
                version=dist.version if dist is not None else None,
                entry_point=f"{ep.name} = {ep.value}",
            )
            if self.is_blocked(ep.name) or (dist_name is not None and dist_name in disabled):
                self.disabled[ep.name] = provider
                continue
            declared.setdefault(ep.name, []).append((ep, provider))
        found: list[tuple[Any, Provider]] = []
        for name, eps in declared.items():
            if len(eps) == 1:
                found.append(eps[0])
                continue
            # checked before anything is imported: neither is loaded, the others are
            by = " and by ".join(str(p) for _, p in eps)
            last = eps[-1][1]
            for _, p in eps:  # a config's plugins: may name any of them
                if p.distribution:
                    self._conflicted[p.distribution] = name
            self._fail(name, last, (
                f"entry point '{name}' is declared twice: by {by}; uninstall one, or "
                f"disable one with {DISABLE_ENV}={last.distribution or name}"
            ), phase="conflict")  # fmt: skip
        count = 0
        for ep, provider in found:
            try:
                plugin = ep.load()
            except Exception as err:  # a broken third-party plugin must not stop the run
                self._fail(ep.name, provider, f"{type(err).__name__}: {err}{_where(err)}",
                           phase="import")  # fmt: skip
                continue
            if self.register_plugin(plugin, name=ep.name, provider=provider) is not None:
                count += 1
        return count

    def _fail(self, name: str, provider: Provider, reason: str, *, phase: str) -> None:
        """Record (and warn about) a failed third-party plugin, one line."""
        failure = FailedPlugin(
            name=name,
            distribution=provider.distribution,
            version=provider.version,
            error=" ".join(str(reason).split()),
            phase=phase,
            entry_point=provider.entry_point,
        )
        self.failed[name] = failure
        warnings.warn(
            PluginLoadWarning(f"{failure}; it is ignored unless a config needs it"),
            stacklevel=3,
        )

    def failure(self, name: str) -> FailedPlugin | None:
        """The failed plugin whose entry-point (plugin) or distribution name is ``name``."""
        if name in self.failed:
            return self.failed[name]
        if name in self._conflicted:  # one of the distributions of a clashing entry point
            return self.failed.get(self._conflicted[name])
        return next((f for f in self.failed.values() if f.distribution == name), None)

    def api_of(self, plugin_name: str) -> str | None:
        """The plugin API a registered plugin declares (``POLARINTERP_API``), if any."""
        return self._api.get(plugin_name)

    def provider_of(self, plugin_name: str) -> Provider:
        """The :class:`Provider` of a registered plugin."""
        return self._providers.get(plugin_name, Provider(plugin=plugin_name))

    def providers(self) -> list[Provider]:
        """Providers of every registered plugin, in registration order."""
        names = sorted(self._providers, key=lambda n: self._order.get(n, 0))
        return [self._providers[n] for n in names if self.has_plugin(n)]

    # -- records --------------------------------------------------------------------------
    def _collect(self, hook_name: str, kind: type[R]) -> dict[tuple[str, str], R]:
        """Every record of one registration hook, cached.

        A third-party plugin whose hook raises (or returns something else than ``kind``)
        is recorded as failed and unregistered, so none of its records (of any hook)
        is used.
        """
        if hook_name in self._cache:
            return self._cache[hook_name]
        caller = getattr(self.hook, hook_name)
        impls = sorted(caller.get_hookimpls(), key=lambda i: self._order.get(i.plugin_name, 0))
        records: dict[tuple[str, str], R] = {}
        clashes: dict[tuple[str, str], list[R]] = {}  # a name more than one provider gives
        ordered: list[R] = []
        dropped = False
        for impl in impls:
            provider = self.provider_of(impl.plugin_name)
            try:
                out = impl.function()
                produced = [out] if isinstance(out, kind) else list(out or ())  # one, or many
                for rec in produced:
                    if not isinstance(rec, kind):
                        raise PluginError(_not_a_record(hook_name, rec, kind))
            except Exception as err:  # a third-party hook that raises is a failed plugin
                if provider.builtin:
                    if isinstance(err, PluginError):
                        raise
                    raise PluginError(
                        f"built-in plugin '{impl.plugin_name}' failed in {hook_name}: "
                        f"{type(err).__name__}: {err}"
                    ) from err
                reason = str(err) if isinstance(err, PluginError) else (
                    f"{hook_name} raised {type(err).__name__}: {err}{_where(err)}"
                )
                self._fail(impl.plugin_name, provider, reason, phase="registration")
                super().unregister(name=impl.plugin_name)
                dropped = True
                continue
            for rec in produced:
                rec = rec.with_provider(provider)
                ordered.append(rec)
                if rec.key in clashes:
                    clashes[rec.key].append(rec)
                elif rec.key in records:
                    clashes[rec.key] = [records.pop(rec.key), rec]
                else:
                    records[rec.key] = rec
        conflicts: dict[tuple[str, str], NameConflict] = {}
        for key, recs in clashes.items():
            conflict = _conflict(recs)
            if all(r.provider is not None and r.provider.builtin for r in recs):
                raise PluginError(str(conflict))  # a bug of ours: never hidden
            conflicts[key] = conflict
            warnings.warn(
                PluginLoadWarning(f"{conflict}; the name is unusable until then"),
                stacklevel=3,
            )
        if dropped:  # records of other hooks may hold the dropped plugin's
            self._cache.clear()
            self._conflicts.clear()
            self._ordered.clear()
        self._cache[hook_name] = records
        self._conflicts[hook_name] = conflicts
        self._ordered[hook_name] = ordered
        return records

    def conflicts(self) -> tuple[NameConflict, ...]:
        """Names registered by more than one provider (every registration hook run)."""
        self._backend_map(), self._stage_map(), self._mesh_map()
        return tuple(c for per in self._conflicts.values() for c in per.values())

    def _conflict_of(self, hook_name: str, key: tuple[str, str]) -> NameConflict | None:
        return self._conflicts.get(hook_name, {}).get(key)

    def conflict(self, kind: str, name: str) -> NameConflict | None:
        """The conflict of ``name`` among ``kind``'s names (a backend kind, a stage kind
        or ``"mesh"``), or ``None``."""
        return next((c for c in self.conflicts() if (c.kind, c.name) == (kind, name)), None)

    def _default_among(self, hook_name: str, match: Callable[[Any], bool], what: str) -> Any:
        """The default of the records ``match`` selects, clashing ones included: when
        the rule picks a name two providers give, a :class:`PluginError` (defaulting would
        otherwise silently pick another implementation than the one a config without
        this name always got)."""
        if hook_name == "polarinterp_register_backends":
            self._backend_map()
        else:
            self._stage_map()
        best = _best([r for r in self._ordered.get(hook_name, []) if match(r) and r.available()])
        if best is None:
            return None
        conflict = self._conflict_of(hook_name, best.key)
        if conflict is not None:
            raise PluginError(f"{conflict} (it would be the default {what}: name another, or "
                              "resolve the conflict)")  # fmt: skip
        return best

    def _backend_map(self) -> dict[tuple[str, str], BackendRecord]:
        return self._collect("polarinterp_register_backends", BackendRecord)

    def _stage_map(self) -> dict[tuple[str, str], StageRecord]:
        return self._collect("polarinterp_register_stages", StageRecord)

    def _mesh_map(self) -> dict[tuple[str, str], MeshRecord]:
        return self._collect("polarinterp_register_meshes", MeshRecord)

    def backends(self, kind: str | None = None) -> tuple[BackendRecord, ...]:
        """Registered backends (of one kind), in registration order."""
        return tuple(r for r in self._backend_map().values() if kind in (None, r.kind))

    def stages(self, stage: str | None = None) -> tuple[StageRecord, ...]:
        """Registered stage implementations (of one stage), in registration order."""
        return tuple(r for r in self._stage_map().values() if stage in (None, r.stage))

    def meshes(self) -> tuple[MeshRecord, ...]:
        """Registered built-in meshes."""
        return tuple(self._mesh_map().values())

    def _unknown(self, what: str, name: str, choices: Iterable[str]) -> PluginError:
        msg = f"unknown {what} '{name}' — {choose_one_of(name, choices)}"
        return PluginError(msg + self.notes())

    def disabled_as(self, name: str) -> Provider | None:
        """The skipped entry point whose entry-point or distribution name is ``name``."""
        for ep, provider in self.disabled.items():
            if name in (ep, provider.distribution):
                return provider
        return None

    def notes(self) -> str:
        """``"; note: …"`` naming what might have provided a missing name: failed
        plugins, plugins disabled by POLARINTERP_DISABLE_PLUGINS (empty if none)."""
        parts = [str(f) for f in self.failed.values()]
        if self.disabled:
            names = sorted({p.distribution or p.plugin for p in self.disabled.values()})
            parts.append(f"disabled by {DISABLE_ENV}: {', '.join(names)}")
        return "; note: " + "; ".join(parts) if parts else ""

    def backend(self, kind: str, name: str) -> BackendRecord:
        """The backend record ``name`` of ``kind``.

        Raises
        ------
        PluginError
            ``"unknown lp backend 'higs' — choose one of: … (did you mean …?)"``.
        """
        if kind not in BACKEND_KINDS:
            raise self._unknown("backend kind", kind, BACKEND_KINDS)
        rec = self._backend_map().get((kind, name))
        if rec is None:
            conflict = self._conflict_of("polarinterp_register_backends", (kind, name))
            if conflict is not None:
                raise PluginError(str(conflict))
            raise self._unknown(f"{kind} backend", name, (r.name for r in self.backends(kind)))
        return rec

    def stage(self, stage: str, name: str) -> StageRecord:
        """The implementation ``name`` of ``stage``.

        Raises
        ------
        PluginError
            Unknown stage or implementation ("choose one of: …").
        """
        if stage not in STAGE_KINDS:
            raise self._unknown("stage", stage, STAGE_KINDS)
        rec = self._stage_map().get((stage, name))
        if rec is None:
            conflict = self._conflict_of("polarinterp_register_stages", (stage, name))
            if conflict is not None:
                raise PluginError(str(conflict))
            raise self._unknown(stage, name, (r.name for r in self.stages(stage)))
        return rec

    def mesh(self, name: str) -> MeshRecord:
        """The built-in mesh ``name`` (PluginError with choices when unknown)."""
        rec = self._mesh_map().get(("mesh", name))
        if rec is None:
            conflict = self._conflict_of("polarinterp_register_meshes", ("mesh", name))
            if conflict is not None:
                raise PluginError(str(conflict))
            raise self._unknown("built-in mesh", name, (r.name for r in self.meshes()))
        return rec

    def default_backend(
        self, kind: str, required: Iterable[str] = ()
    ) -> BackendRecord | None:
        """The default backend of ``kind`` having every ``required`` capability.

        The available candidate with the highest ``priority``, then the earliest
        registered (built-ins first, in catalog order). ``None`` if there is none.

        Raises
        ------
        PluginError
            The rule picks a name two providers register (:meth:`conflicts`).
        """
        need = frozenset(required)
        what = f"{kind} backend" + (f" with {', '.join(sorted(need))}" if need else "")
        return self._default_among(  # type: ignore[no-any-return]
            "polarinterp_register_backends",
            lambda r: r.kind == kind and need <= r.capabilities, what,
        )

    def default_stage(self, stage: str) -> StageRecord | None:
        """The default implementation of ``stage`` (same rule), or ``None``.

        Raises
        ------
        PluginError
            The rule picks a name two providers register (:meth:`conflicts`).
        """
        return self._default_among(  # type: ignore[no-any-return]
            "polarinterp_register_stages", lambda r: r.stage == stage, stage
        )

    # -- instantiation ------------------------------------------------------------------
    def create_backend(
        self, kind: str, name: str, options: Mapping[str, Any] | None = None
    ) -> Any:
        """Instantiate backend ``name`` of ``kind`` with validated ``options``."""
        return self.backend(kind, name).create(options)

    def create_stage(
        self,
        stage: str,
        name: str,
        options: Mapping[str, Any] | None = None,
        backends: Mapping[str, Any] | None = None,
    ) -> Any:
        """Instantiate implementation ``name`` of ``stage``."""
        return self.stage(stage, name).create(options, backends)

    # -- observers ------------------------------------------------------------------------
    @contextlib.contextmanager
    def observe_stage(
        self, stage: str, name: str, context: StageContext
    ) -> Iterator[StageTiming]:
        """Call the before/after observer hooks around a stage call, timing it.

        Examples
        --------
        >>> with pm.observe_stage("matcher", "lp", ctx) as obs:   # doctest: +SKIP
        ...     obs.result = matcher.match(problem)
        >>> obs.seconds                                            # doctest: +SKIP

        The after hook runs only if the block completes without an exception.
        """
        timing = StageTiming()
        self._observe("polarinterp_before_stage", stage=stage, name=name, context=context)
        t0 = time.perf_counter()
        yield timing
        timing.seconds = time.perf_counter() - t0
        self._observe(
            "polarinterp_after_stage", stage=stage, name=name, context=context,
            result=timing.result, seconds=timing.seconds,
        )

    def _observe(self, hook_name: str, **kwargs: Any) -> None:
        """Call an observer hook; a third-party observer that raises anything but
        polarinterp's own errors is a :class:`PluginError` naming its plugin and the hook
        (the original chained), whichever stage it observed."""
        caller = getattr(self.hook, hook_name)
        try:
            caller(**kwargs)
        except Exception as err:
            if isinstance(err, PolarInterpError | MemoryError):
                raise
            impl = _raising_impl(caller.get_hookimpls(), err)
            provider = None if impl is None else self.provider_of(impl.plugin_name)
            if provider is None or provider.builtin:
                raise
            text = " ".join(str(err).split()) or "(no message)"
            raise PluginError(
                f"{hook_name} of {provider} raised {type(err).__name__}: {text}{_where(err)} "
                f"(a bug of that plugin, which observes every run; disable it with "
                f"{DISABLE_ENV}={provider.distribution or impl.plugin_name})"
            ) from err

    def call_stage(
        self,
        stage: str,
        name: str,
        context: StageContext,
        fn: Callable[..., Any],
        *args: Any,
        **kwargs: Any,
    ) -> tuple[Any, float]:
        """``fn(*args, **kwargs)`` between the observer hooks; returns ``(result, seconds)``."""
        with self.observe_stage(stage, name, context) as obs:
            obs.result = fn(*args, **kwargs)
        return obs.result, obs.seconds

    # -- description ----------------------------------------------------------------------
    def describe(self) -> list[dict[str, Any]]:
        """Every backend, stage implementation and mesh as plain data.

        Each entry has ``type`` (``"backend"``/``"stage"``/``"mesh"``), ``name``,
        ``kind`` (backend kind, stage kind or ``"mesh"``), ``code`` (where the
        implementation is: ``"module:Class"``), ``provider`` (plugin, distribution,
        version), ``available``, ``missing``, ``install``,
        ``capabilities``, ``description``, ``options`` (every option's name, type, default
        and description, :func:`polarinterp.options.options_summary`), ``options_schema``
        (its JSON schema with the descriptions, :func:`polarinterp.options.options_schema`),
        ``api`` (the plugin API its plugin declares,
        or ``None``), ``default`` (backends and stages: whether a config that names none of
        its kind gets this one — :meth:`default_backend` without required capabilities,
        :meth:`default_stage`); stages add ``backend_kind``, ``uses``, ``required_capabilities``
        and ``heuristic``. Failed plugins are listed with ``type="failed"``, their
        ``reason`` (one line naming the distribution, the entry point and what went
        wrong), ``phase`` and ``error``.
        """
        rows: list[dict[str, Any]] = []

        def common(rec: BackendRecord | StageRecord | MeshRecord) -> dict[str, Any]:
            missing = rec.missing_modules()
            return {
                "name": rec.name,
                "code": code_of(rec.factory),
                "provider": rec.provider.as_dict() if rec.provider else None,
                "api": self.api_of(rec.provider.plugin) if rec.provider else None,
                "available": not missing,
                "missing": list(missing),
                "install": rec.install_hint() if missing else None,
                "description": rec.description,
                "options": options_summary(rec.options_model),
                "options_schema": options_schema(rec.options_model),
            }

        defaults: dict[tuple[str, str], Any] = {}

        def default(pick: Callable[[str], Any], kind: str) -> Any:
            try:
                return pick(kind)
            except PluginError:  # the default is a conflicted name: listed as such
                return None

        for b in self.backends():
            defaults.setdefault(("backend", b.kind), default(self.default_backend, b.kind))
        for s in self.stages():
            defaults.setdefault(("stage", s.stage), default(self.default_stage, s.stage))
        # grouped by kind in the kinds' order (a plugin's backend beside the built-ins of its
        # kind), registration order within a kind
        by_kind = sorted(self.backends(), key=lambda r: _order_of(BACKEND_KINDS, r.kind))
        by_stage = sorted(self.stages(), key=lambda r: _order_of(STAGE_KINDS, r.stage))
        for b in by_kind:
            rows.append(
                {"type": "backend", "kind": b.kind, **common(b),
                 "default": defaults[("backend", b.kind)] is b,
                 "capabilities": sorted(b.capabilities)}
            )
        for s in by_stage:
            rows.append(
                {"type": "stage", "kind": s.stage, **common(s),
                 "default": defaults[("stage", s.stage)] is s,
                 "capabilities": sorted(s.capabilities), "backend_kind": s.backend_kind,
                 "uses": list(s.uses),
                 "required_capabilities": sorted(s.required_capabilities),
                 "heuristic": s.heuristic}
            )
        for m in self.meshes():
            rows.append({"type": "mesh", "kind": "mesh", **common(m), "capabilities": []})
        for c in self.conflicts():
            rows.append(
                {"type": "failed", "kind": c.kind, "name": c.name, "code": None,
                 "provider": c.providers[-1].as_dict(), "api": None,
                 "available": False, "missing": [], "install": None,
                 "description": str(c), "capabilities": [],
                 "phase": "conflict", "error": str(c), "reason": str(c)}
            )
        for f in self.failed.values():
            rows.append(
                {"type": "failed", "kind": None, "name": f.name,
                 "code": f.entry_point.partition("=")[2].strip() if f.entry_point else None,
                 "provider": f.provider.as_dict(), "api": None,
                 "available": False, "missing": [], "install": None,
                 "description": f.error, "capabilities": [],
                 "phase": f.phase, "error": f.error, "reason": str(f)}
            )
        return rows


def _conflict(recs: Sequence[BackendRecord | StageRecord | MeshRecord]) -> NameConflict:
    """The :class:`NameConflict` of records sharing one key (in registration order)."""
    providers = tuple(r.provider or Provider(plugin="?") for r in recs)
    by = " and by ".join(str(p) for p in providers)
    last = providers[-1]
    first = recs[0]
    kind = first.key[0]  # the backend kind, the stage kind or "mesh"
    message = (
        f"{first.label} is provided twice: by {by}; uninstall one, or disable one with "
        f"{DISABLE_ENV}={last.distribution or last.plugin}"
    )
    return NameConflict(kind=kind, name=first.name, label=first.label, providers=providers,
                        message=message)  # fmt: skip


def _order_of(kinds: Sequence[str], kind: str) -> int:
    return kinds.index(kind) if kind in kinds else len(kinds)


def _not_a_record(hook_name: str, item: Any, kind: type) -> str:
    """What a registration hook yielded instead of a ``kind`` record, and the fix."""
    if isinstance(item, type):  # the class itself: its record was meant
        how = (f"BackendRecord.from_class({item.__name__})" if kind is BackendRecord
               else f"{item.__name__}.record()")  # fmt: skip
        return (f"{hook_name} yielded the class {item.__name__}, not a {kind.__name__}: "
                f"yield {how}")
    return f"{hook_name} yielded {type(item).__name__}, expected {kind.__name__}"


def _raising_impl(impls: Sequence[Any], err: BaseException) -> Any:
    """The hook implementation among ``impls`` whose function is on ``err``'s traceback
    (the outermost: the one pluggy called), or ``None``."""
    codes = {}
    for impl in impls:
        fn = getattr(impl.function, "__func__", impl.function)
        code = getattr(fn, "__code__", None)
        if code is not None:
            codes[code] = impl
    tb = err.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code in codes:
            return codes[tb.tb_frame.f_code]
        tb = tb.tb_next
    return None


def _where(err: BaseException) -> str:
    """``" (at pkg/module.py:12)"``: the innermost frame of ``err`` outside Python's
    import machinery and polarinterp — where a plugin's own code failed ("" if none)."""
    import traceback

    here = os.path.dirname(os.path.abspath(__file__))
    for frame in reversed(traceback.extract_tb(err.__traceback__)):
        name = frame.filename
        if name.startswith("<") or "importlib" in name or os.path.abspath(name).startswith(here):
            continue
        parts = os.path.normpath(name).split(os.sep)
        return f" (at {'/'.join(parts[-2:])}:{frame.lineno})"
    return ""


def code_of(factory: Any) -> str:
    """``"package.module:Name"`` of a record's factory (a class, a function, or :func:`lazy`)."""
    target = getattr(factory, "target", None)
    if isinstance(target, str):
        return target
    module = getattr(factory, "__module__", None) or "?"
    name = getattr(factory, "__qualname__", None) or getattr(factory, "__name__", "?")
    return f"{module}:{name}"


def _best(candidates: list[R]) -> R | None:
    if not candidates:
        return None
    # max() keeps the first of equal keys: stable in registration order.
    return max(candidates, key=lambda r: r.priority)


def get_plugin_manager(
    *,
    builtins: bool | Sequence[str] = True,
    autoload: bool | None = None,
    plugins: Iterable[object | tuple[str, object]] = (),
    disabled: Iterable[str] | None = None,
) -> PolarInterpPluginManager:
    """Build a fresh plugin manager (one per run; there is no global).

    Parameters
    ----------
    builtins : bool or sequence of str, default True
        Register the built-in plugins (or exactly these modules).
    autoload : bool, optional
        Load entry-point plugins. Default: yes, unless
        ``POLARINTERP_DISABLE_PLUGIN_AUTOLOAD`` is truthy.
    plugins : iterable
        Extra plugin objects (or ``(name, object)`` pairs) to register after the
        others, e.g. test doubles.
    disabled : iterable of str, optional
        Entry-point names to skip; default from ``POLARINTERP_DISABLE_PLUGINS``.

    Returns
    -------
    PolarInterpPluginManager

    Raises
    ------
    PluginError
        Duplicate plugin or entry-point names, or a built-in plugin with a bad hook.
        A third-party plugin with a bad hook or an incompatible plugin API is not an
        error: it is in ``pm.failed``.
    """
    pm = PolarInterpPluginManager()
    if builtins:
        pm.load_builtins(None if builtins is True else list(builtins))
    if autoload is None:
        autoload = not _truthy(os.environ.get(AUTOLOAD_ENV))
        pm.autoload_off_by_env = not autoload
    if disabled is None:
        disabled = [n.strip() for n in os.environ.get(DISABLE_ENV, "").split(",") if n.strip()]
    if autoload:
        pm.load_entrypoints(disabled=disabled)
    for item in plugins:
        if isinstance(item, tuple):
            pm.register_plugin(item[1], name=item[0])
        else:
            pm.register_plugin(item)
    try:
        pm.check_pending()  # only built-ins can get here: third-party hooks were validated
    except pluggy.PluginValidationError as err:
        name = pm.get_name(err.plugin) or pm.get_canonical_name(err.plugin)
        raise PluginError(f"{pm.provider_of(name)}: {err}") from err
    return pm
