"""Validation of an implementation's options (shared by solver backends and stages)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from polarinterp.errors import InputError, PolarInterpError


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
    options : model instance, mapping or None
        ``None`` gives every default.
    what : str
        Names the implementation in error messages (``"lp backend 'highs-lp'"``).
    error : PolarInterpError subclass
        Raised when a mapping fails validation.

    Raises
    ------
    InputError
        ``options`` is of another type.
    """
    if options is None:
        return model()
    if isinstance(options, model):
        return options
    if isinstance(options, Mapping):
        try:
            return model.model_validate(dict(options))
        except ValidationError as err:
            raise error(f"{what}: bad options: {err}") from err
    raise InputError(
        f"{what}: options must be {model.__name__}, a mapping or None, not {type(options).__name__}"
    )
