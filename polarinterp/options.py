"""What every implementation (solver backend, stage, built-in mesh) shares: options and
availability.

* :class:`NoOptions` — the options model of an implementation that takes none;
* :func:`coerce_options` — the one validator of an implementation's options (records,
  stage and backend constructors all call it);
* :func:`missing_modules` — which optional modules are not installed, checked with
  :func:`importlib.util.find_spec` without importing them, and :func:`install_hint`,
  the one way of saying how to install them.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
from collections.abc import Iterable, Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from polarinterp.errors import InputError, PolarInterpError

__all__ = ["NoOptions", "coerce_options", "install_hint", "missing_modules"]


class NoOptions(BaseModel):
    """Options model of an implementation that takes none (unknown keys forbidden)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def coerce_options(
    model: type[BaseModel],
    options: BaseModel | Mapping[str, Any] | None,
    what: str,
    error: type[PolarInterpError] = InputError,
) -> BaseModel:
    """``options`` as an instance of ``model``.

    Parameters
    ----------
    model : pydantic model class
        The implementation's ``Options`` (unknown keys forbidden, every field defaulted).
    options : model instance, other pydantic model, mapping or None
        ``None`` gives every default; another model is validated through its dump.
    what : str
        Names the implementation in error messages (``"lp backend 'highs-lp'"``).
    error : PolarInterpError subclass
        Raised when ``options`` fails validation or has the wrong type.

    Returns
    -------
    pydantic.BaseModel
        An instance of ``model``.
    """
    if options is None:
        return model()
    if isinstance(options, model):
        return options
    if isinstance(options, BaseModel):
        options = options.model_dump()
    if isinstance(options, Mapping):
        try:
            return model.model_validate(dict(options))
        except ValidationError as err:
            raise error(f"{what}: bad options: {err}") from err
    raise error(
        f"{what}: options must be {model.__name__}, a mapping or None, not {type(options).__name__}"
    )


def missing_modules(modules: Iterable[str]) -> tuple[str, ...]:
    """Modules among ``modules`` that cannot be imported, checked without importing them.

    Uses :func:`importlib.util.find_spec`, looked up at call time (tests monkeypatch it).
    For a dotted name the parent packages are imported by Python's import machinery
    (never the module itself); if a parent is missing the module counts as missing.

    Parameters
    ----------
    modules : iterable of str
        Module names, e.g. ``("pyamg", "igl")``.

    Returns
    -------
    tuple of str
        The missing ones, in input order.
    """
    missing: list[str] = []
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            # ImportError: a parent package is missing; ValueError: a module in
            # sys.modules whose __spec__ is None. Neither is usable.
            found = False
        if not found:
            missing.append(module)
    return tuple(missing)


def _declared_extras(distribution: str) -> frozenset[str]:
    """Extras a distribution declares (empty if it is not installed)."""
    try:
        return frozenset(importlib.metadata.metadata(distribution).get_all("Provides-Extra") or ())
    except importlib.metadata.PackageNotFoundError:
        return frozenset()


def install_hint(
    extra: str | None, missing: Iterable[str], distribution: str = "polarinterp"
) -> str:
    """How to install what is missing, e.g. ``pip install 'polarinterp[fast]'``.

    Parameters
    ----------
    extra : str or None
        Read as an extra of ``distribution`` when that distribution declares it
        (``Provides-Extra``), else as a package name.
    missing : iterable of str
        The missing modules (the first names the package when there is no ``extra``).
    distribution : str
        Who ships the implementation.

    Returns
    -------
    str
        ``""`` when nothing is missing and there is no extra.
    """
    missing = tuple(missing)
    if extra:
        if extra in _declared_extras(distribution):
            return f"pip install '{distribution}[{extra}]'"
        return f"pip install {extra}"
    return f"pip install {missing[0]}" if missing else ""
