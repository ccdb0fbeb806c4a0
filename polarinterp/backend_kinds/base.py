"""Base class of every solver backend: metadata, options and availability.

A backend is one class (in the style of cvxpy's solver classes) whose class
attributes describe it without importing any optional module:

``name``
    Unique within its ``kind`` (e.g. ``"scipy-direct"``).
``kind``
    One of ``"poisson"``, ``"lp"``, ``"sdp"``, ``"geodesic"``.
``capabilities``
    Flags a caller may require (e.g. ``"milp"``, ``"complex"``, ``"paths"``).
``requires``
    Top-level module names, checked with :func:`importlib.util.find_spec`.
``extra``
    The pip extra (or package) that installs the missing modules.
``Options``
    A pydantic model (unknown keys forbidden, a default for every field).

Optional modules are imported lazily inside methods through :meth:`Backend._import`.
"""

from __future__ import annotations

import contextlib
import importlib
from abc import ABC
from collections.abc import Iterator, Mapping
from types import ModuleType
from typing import Any, ClassVar

from pydantic import BaseModel

from polarinterp.errors import BackendUnavailableError, PolarInterpError, SolverError
from polarinterp.options import NoOptions, coerce_options, install_hint, missing_modules

__all__ = ["Backend", "NoOptions", "is_builtin_code", "third_party_errors"]


def is_builtin_code(obj: object) -> bool:
    """Whether ``obj``'s class is polarinterp's own (not a plugin's)."""
    return type(obj).__module__.split(".", 1)[0] == "polarinterp"


@contextlib.contextmanager
def third_party_errors(impl: object, label: str, what: str) -> Iterator[None]:
    """Name a third-party backend whose code raises something not polarinterp's own.

    The backend-kind base classes call their subclass's hooks (``_factor``, ``_solve``,
    ``_distances``, …) inside this: an exception from a backend whose class is not
    polarinterp's (a plugin's) becomes a :class:`~polarinterp.errors.SolverError`
    ``"poisson backend 'x': factorisation raised RuntimeError: Factor is exactly
    singular (…)"`` with the original as its cause, so a run ends with one line naming
    the backend. polarinterp's own errors, ``MemoryError`` and a built-in backend's
    exceptions pass as they are.

    Parameters
    ----------
    impl : object
        The object whose code runs (its class's module decides whose it is).
    label : str
        ``"poisson backend 'x'"``.
    what : str
        The step, for the message (``"factorisation"``, ``"solve"``).
    """
    try:
        yield
    except (PolarInterpError, MemoryError):
        raise
    except Exception as err:
        if is_builtin_code(impl):
            raise
        text = " ".join(str(err).split()) or "(no message)"
        raise SolverError(
            f"{label}: {what} raised {type(err).__name__}: {text} (the backend's bug or its "
            "library's failure; POLARINTERP_TRACEBACK=1 shows where)"
        ) from err

class Backend(ABC):
    """Common base of every solver backend.

    Parameters
    ----------
    options : Options or mapping, optional
        The backend's options; ``None`` uses every default. A mapping is
        validated against :attr:`Options` (unknown keys are an error).

    Raises
    ------
    BackendUnavailableError
        If a module in :attr:`requires` is not installed.
    InputError
        If ``options`` does not validate.
    """

    name: ClassVar[str]
    kind: ClassVar[str]
    capabilities: ClassVar[frozenset[str]] = frozenset()
    requires: ClassVar[tuple[str, ...]] = ()
    extra: ClassVar[str | None] = None
    Options: ClassVar[type[BaseModel]] = NoOptions

    options: BaseModel

    def __init__(self, options: BaseModel | Mapping[str, Any] | None = None) -> None:
        self.ensure_available()
        self.options = coerce_options(self.Options, options, f"{self.kind} backend '{self.name}'")

    # -- availability -----------------------------------------------------------------
    @classmethod
    def missing_modules(cls) -> tuple[str, ...]:
        """Modules of :attr:`requires` that are not installed (checked without importing)."""
        return missing_modules(cls.requires)

    @classmethod
    def available(cls) -> bool:
        """Whether every module in :attr:`requires` is installed."""
        return not cls.missing_modules()

    @classmethod
    def unavailable_message(cls) -> str:
        """Human-readable reason the backend is unavailable (empty when available)."""
        missing = cls.missing_modules()
        if not missing:
            return ""
        return (
            f"{cls.kind} backend '{cls.name}' is unavailable: module(s) "
            f"{', '.join(repr(m) for m in missing)} not installed; "
            f"install it with: {install_hint(cls.extra, missing)}"
        )

    @classmethod
    def ensure_available(cls) -> None:
        """Raise :class:`BackendUnavailableError` naming the missing module and extra."""
        if cls.missing_modules():
            raise BackendUnavailableError(cls.unavailable_message())

    @classmethod
    def _import(cls, module: str) -> ModuleType:
        """Import an optional module lazily, as a typed error if it fails."""
        try:
            return importlib.import_module(module)
        except ImportError as err:
            raise BackendUnavailableError(
                f"{cls.kind} backend '{cls.name}': importing {module!r} failed ({err}); "
                + (f"reinstall with: pip install 'polarinterp[{cls.extra}]'" if cls.extra else "")
            ) from err

    @classmethod
    def describe(cls) -> dict[str, Any]:
        """Metadata as plain data (no optional module is imported)."""
        return {
            "name": cls.name,
            "kind": cls.kind,
            "capabilities": sorted(cls.capabilities),
            "requires": list(cls.requires),
            "extra": cls.extra,
            "available": cls.available(),
        }

    def __repr__(self) -> str:
        return f"<{self.kind} backend {self.name!r} {self.options!r}>"
