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
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from polarinterp.records import BackendRecord, MeshRecord, StageContext, StageRecord

__all__ = ["PROJECT", "hookimpl", "hookspec"]

#: pluggy project name (also the entry-point group).
PROJECT = "polarinterp"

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
