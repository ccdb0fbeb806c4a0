"""Hook specifications of polarinterp (pluggy project name ``"polarinterp"``).

A plugin is any module or object with functions decorated by :data:`hookimpl`
whose names are among the ``polarinterp_*`` specifications below. Built-in plugins
are registered from :data:`polarinterp.registry.BUILTIN_PLUGINS`; third-party
plugins from the ``polarinterp`` entry-point group. ``docs/plugins.md`` documents
every hook with its exact signature (a test keeps the two in sync).

Registration hooks return (or yield) frozen records from :mod:`polarinterp.records`;
each plugin's implementation is called on its own, so a plugin that raises is
reported as failed without hiding the others. Observer hooks return nothing and must
not modify their arguments.

The plugin API is versioned (:data:`API_VERSION`, ``major.minor``). A third-party plugin
declares the version it was written for as a module (or object) attribute
``POLARINTERP_API = "1"`` (or ``"1.0"``); the registry refuses one whose major version
differs, or whose minor version is newer than this polarinterp's (see
:func:`api_incompatibility` and ``docs/plugins.md``, "Compatibility").
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from polarinterp.records import BackendRecord, MeshRecord, StageContext, StageRecord

__all__ = [
    "API_ATTRIBUTE",
    "API_VERSION",
    "PROJECT",
    "api_incompatibility",
    "hook_names",
    "hookimpl",
    "hookspec",
    "parse_api_version",
]

#: pluggy project name (also the entry-point group).
PROJECT = "polarinterp"

#: The plugin API this polarinterp provides, ``(major, minor)``. Within a major version
#: the API only grows (new optional hooks, new optional record/result fields with
#: defaults, new status values a plugin need not produce); a major version removes or
#: changes something.
API_VERSION: tuple[int, int] = (1, 1)

#: The attribute a plugin module (or plugin object) sets to the API version it targets.
API_ATTRIBUTE = "POLARINTERP_API"

_API_RE = re.compile(r"^\s*(\d+)(?:\.(\d+))?\s*$")


def parse_api_version(declared: Any) -> tuple[int, int]:
    """``"1"``, ``"1.0"``, ``1`` or ``(1, 0)`` as ``(major, minor)`` (minor defaults to 0).

    Raises
    ------
    ValueError
        Anything else (the message says what is accepted).
    """
    if isinstance(declared, bool):
        raise ValueError(f"{API_ATTRIBUTE} = {declared!r} is not a version")
    if isinstance(declared, int):
        return (declared, 0)
    if isinstance(declared, tuple) and 1 <= len(declared) <= 2 and all(
        isinstance(v, int) and not isinstance(v, bool) for v in declared
    ):
        return (declared[0], declared[1] if len(declared) == 2 else 0)
    if isinstance(declared, str):
        m = _API_RE.match(declared)
        if m:
            return (int(m.group(1)), int(m.group(2) or 0))
    raise ValueError(
        f"{API_ATTRIBUTE} = {declared!r} is not a version (write e.g. "
        f"{API_ATTRIBUTE} = \"{API_VERSION[0]}\" or \"{API_VERSION[0]}.{API_VERSION[1]}\")"
    )


def api_incompatibility(declared: Any) -> str | None:
    """Why a plugin declaring ``declared`` cannot be loaded, or ``None`` if it can.

    Compatible means: the same major version as :data:`API_VERSION`, and a minor version
    no newer than this polarinterp's (a plugin for 1.0 loads in every 1.x; a plugin
    for 1.3 needs 1.3 or later).

    Parameters
    ----------
    declared : str, int or tuple
        The plugin's ``POLARINTERP_API``.

    Returns
    -------
    str or None
        One line for the failure message.
    """
    try:
        major, minor = parse_api_version(declared)
    except ValueError as err:
        return str(err)
    have = f"{API_VERSION[0]}.{API_VERSION[1]}"
    if major != API_VERSION[0] or minor > API_VERSION[1]:
        return (
            f"it needs plugin API {major}.{minor} ({API_ATTRIBUTE} = {declared!r}) but this "
            f"polarinterp provides plugin API {have}"
        )
    return None


def hook_names() -> tuple[str, ...]:
    """Names of every hook specification below, sorted."""
    return tuple(sorted(
        name for name, obj in globals().items()
        if name.startswith("polarinterp_") and callable(obj)
    ))

hookspec = pluggy.HookspecMarker(PROJECT)
#: Decorator marking a hook implementation; also exported as ``polarinterp.hookimpl``.
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def polarinterp_register_backends() -> Iterable[BackendRecord]:
    """Return (or yield) the numerical backends this plugin provides.

    Returns
    -------
    iterable of BackendRecord
        Names must be unique within their kind across every installed plugin.
    """


@hookspec
def polarinterp_register_stages() -> Iterable[StageRecord]:
    """Return (or yield) the pipeline-stage implementations this plugin provides.

    Returns
    -------
    iterable of StageRecord
        Names must be unique within their stage across every installed plugin.
    """


@hookspec
def polarinterp_register_meshes() -> Iterable[MeshRecord]:
    """Return (or yield) built-in meshes selectable by name in a config's ``mesh:``.

    Returns
    -------
    iterable of MeshRecord
        Names must be unique across every installed plugin.
    """


@hookspec
def polarinterp_before_stage(stage: str, name: str, context: StageContext) -> None:
    """Observe the start of a stage call (timing, progress, studies).

    Parameters
    ----------
    stage : str
        The stage kind, one of :data:`polarinterp.records.STAGE_KINDS`.
    name : str
        The implementation's name.
    context : StageContext
        Run id, resolved config, segment and frame.
    """


@hookspec
def polarinterp_after_stage(
    stage: str, name: str, context: StageContext, result: object, seconds: float
) -> None:
    """Observe the end of a stage call.

    Parameters
    ----------
    stage : str
        The stage kind.
    name : str
        The implementation's name.
    context : StageContext
        As passed to :func:`polarinterp_before_stage`.
    result : object
        The stage's result (a dataclass from :mod:`polarinterp.stages`); read only.
    seconds : float
        Wall time of the call.
    """
