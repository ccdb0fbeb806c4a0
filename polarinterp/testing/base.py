"""What every conformance check shares: the error type and the purity check.

:class:`ConformanceError` is what every ``check_*`` of :mod:`polarinterp.testing` raises;
:func:`check_pure_result` calls a stage method twice and checks that it returns equal
plain data without modifying its inputs.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

__all__ = ["ConformanceError", "check_pure_result", "require"]


class ConformanceError(AssertionError):
    """An implementation does not follow the polarinterp plugin contract."""


def require(cond: bool, msg: str) -> None:
    """Raise :class:`ConformanceError` with ``msg`` unless ``cond``."""
    if not cond:
        raise ConformanceError(msg)


def check_pure_result(fn: Any, *args: Any, **kwargs: Any) -> Any:
    """Call a stage method twice: results must be equal plain data, inputs untouched.

    Checks that the result is a dataclass whose fields flatten with
    :func:`polarinterp.stages.to_arrays` into numpy arrays / scalars / strings (so it
    serialises with ``np.savez``) or, for a dict field (``DetailSequence.legalization``),
    JSON data, that a second call gives identical arrays (a stage is
    a pure function of its inputs and options), and that no numpy input array was
    modified in place.

    Parameters
    ----------
    fn : callable
        A bound stage method, e.g. ``matcher.match``.
    *args, **kwargs
        Its inputs.

    Returns
    -------
    object
        The first result.
    """
    import dataclasses

    from polarinterp.stages import to_arrays

    what = getattr(fn, "__qualname__", repr(fn))
    before = [a.copy() for a in _arrays((args, kwargs))]  # the mesh is not copied
    first = fn(*args, **kwargs)
    second = fn(*args, **kwargs)
    require(dataclasses.is_dataclass(first) and not isinstance(first, type),
             f"{what}: must return a dataclass instance, got {type(first).__name__}")
    a, b = to_arrays(first), to_arrays(second)
    require(a.keys() == b.keys(), f"{what}: two calls returned different fields")
    for key, value in a.items():
        require(isinstance(value, (np.ndarray, str)), f"{what}: field {key} is not plain data")
        if isinstance(value, np.ndarray) and value.dtype == object and value.shape == ():
            item = value.item()  # a dict field (e.g. DetailSequence.legalization)
            require(isinstance(item, dict), f"{what}: field {key} has dtype object")
            try:
                text = json.dumps(_plain(item), sort_keys=True)
            except (TypeError, ValueError) as err:
                raise ConformanceError(f"{what}: dict field {key} is not JSON data: {err}") from err
            require(text == json.dumps(_plain(b[key].item()), sort_keys=True),
                     f"{what}: field {key} differs between two identical calls (not pure)")
            continue
        if isinstance(value, np.ndarray):
            require(value.dtype != object, f"{what}: field {key} has dtype object")
            require(np.array_equal(value, b[key], equal_nan=value.dtype.kind in "fc"),
                     f"{what}: field {key} differs between two identical calls (not pure)")
    for old, new in zip(before, _arrays((args, kwargs)), strict=True):
        require(np.array_equal(old, new, equal_nan=old.dtype.kind in "fc"),
                 f"{what}: modified an input array in place")
    return first


def _plain(obj: Any) -> Any:
    """``obj`` with numpy scalars and arrays as Python numbers and lists (for JSON)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _arrays(obj: Any) -> list[np.ndarray]:
    """Every numpy array reachable through tuples, lists, dicts and dataclasses."""
    import dataclasses

    out: list[np.ndarray] = []
    if isinstance(obj, np.ndarray):
        out.append(obj)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            out.extend(_arrays(v))
    elif isinstance(obj, dict):
        for v in obj.values():
            out.extend(_arrays(v))
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            out.extend(_arrays(getattr(obj, f.name)))
    return out
