"""Is a third-party plugin object acceptable? Its declared API and its hook implementations.

The registry (:mod:`polarinterp.registry`) asks :func:`refusal` before it registers a
plugin that is not built in. A refused plugin is recorded as failed (with the returned
phase and one-line reason) and never registered, so it cannot break any other plugin or
command; built-in plugins are not asked (a problem there is a bug, raised as such).

A plugin is refused when

* it declares a plugin API (``POLARINTERP_API``) this polarinterp does not provide
  (:func:`polarinterp.hookspecs.api_incompatibility`);
* a function marked ``@hookimpl`` names no hook specification (a typo), with the closest
  hook name as a suggestion;
* a function named ``polarinterp_*`` is not marked ``@hookimpl`` (pluggy would silently
  ignore it), or it has no hook implementation at all.
"""

from __future__ import annotations

import difflib
import inspect
from typing import Any

import pluggy

from polarinterp import hookspecs

__all__ = ["declared_api", "refusal"]


def declared_api(plugin: object) -> Any:
    """The plugin's ``POLARINTERP_API`` attribute, or ``None`` when it declares none."""
    return getattr(plugin, hookspecs.API_ATTRIBUTE, None)


def _did_you_mean(name: str, choices: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, choices, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else f" (hooks: {', '.join(choices)})"


def refusal(pm: pluggy.PluginManager, plugin: object) -> tuple[str, str] | None:
    """Why ``plugin`` must not be registered, as ``(phase, one-line reason)``, or ``None``.

    Parameters
    ----------
    pm : pluggy.PluginManager
        Parses hook-implementation markers (``pm.parse_hookimpl_opts``).
    plugin : module or object
        The candidate plugin.

    Returns
    -------
    tuple of (str, str) or None
        ``("api", …)`` or ``("hooks", …)``; ``None`` when it is acceptable.
    """
    declared = declared_api(plugin)
    if declared is not None:
        problem = hookspecs.api_incompatibility(declared)
        if problem:
            return ("api", problem)
    specs = hookspecs.hook_names()
    marked: list[str] = []
    unmarked: list[str] = []
    for attr in dir(plugin):
        try:
            opts = pm.parse_hookimpl_opts(plugin, attr)
        except Exception as err:  # a property that raises, a broken descriptor
            return ("hooks", f"attribute {attr!r} cannot be inspected: {type(err).__name__}: {err}")
        if opts is not None:
            hook = opts.get("specname") or attr
            if hook not in specs and not opts.get("optionalhook"):
                return ("hooks", f"unknown hook '{hook}'{_did_you_mean(hook, specs)}")
            marked.append(hook)
        elif attr.startswith("polarinterp_"):
            value = getattr(plugin, attr, None)
            if inspect.isfunction(value) or inspect.ismethod(value):
                unmarked.append(attr)
    if unmarked:
        names = ", ".join(f"'{n}'" for n in unmarked)
        return ("hooks", f"function(s) {names} not marked @polarinterp.hookimpl "
                "(pluggy would ignore them)")
    if not marked:
        return ("hooks", "it implements no hook (mark its polarinterp_* functions with "
                "@polarinterp.hookimpl)")
    return None
