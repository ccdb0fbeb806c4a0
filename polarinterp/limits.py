"""Value rules for user-given numbers, shared by the CLI, the configs and the library.

One rule in one place: ``polarinterp design --singularity V:I``, a config's
``design.singularities`` and :func:`polarinterp.field.design.design_from_indices` all call
:func:`singularity_index_problem`; ``--seed``, the config's ``seed`` and
:func:`~polarinterp.field.design.design_smoothest` all use :data:`MAX_SEED`.

- **seed**: an integer in ``[0, MAX_SEED]`` (``numpy.random.default_rng`` refuses
  negative seeds; the upper bound keeps it an int64 in reports and downstream tools);
- **index numerators** (singularities, boundary loops, generators): integers with
  ``|I| <= MAX_INDEX`` (beyond that no mesh can carry the index, and int64 sums could
  overflow); a *singularity* must be nonzero (index 0 is no singularity: leave the vertex
  out);
- **element ids** (vertices, faces, loops, generator cycles) are compared with the
  mesh's sizes as Python integers before any numpy array is built, so
  ``99999999999999999999999`` is "out of range", never an overflow.
"""

from __future__ import annotations

import math
import numbers
import re

from polarinterp.errors import InputError

__all__ = [
    "MAX_ANGLE",
    "MAX_FRAMES",
    "MAX_INDEX",
    "MAX_SEED",
    "check_element_id",
    "check_finite",
    "check_index_numerator",
    "check_seed",
    "index_numerator_problem",
    "is_decimal",
    "is_integer",
    "shown",
    "singularity_index_problem",
]

MAX_SEED: int = 2**63 - 1
"""Largest accepted random seed."""

MAX_INDEX: int = 2**31 - 1
"""Largest accepted ``|index numerator|``."""


MAX_FRAMES: int = 10**8
"""Largest accepted number of frame intervals ``n`` (the memory check refuses far fewer on
any machine; this bound keeps the arithmetic on ``n`` exact)."""


_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def is_decimal(text: str) -> bool:
    """Whether ``text`` (blanks around it aside) is an ASCII decimal number: ``float``
    also reads ``1_0`` as 10 and other scripts' digits, which no number here is."""
    return _DECIMAL.fullmatch(text.strip()) is not None


def shown(value: object) -> str:
    """``repr(value)`` for messages; an integer of more than 30 digits by its size only.

    Python refuses to print integers of more than 4300 digits, and a message should not
    hold thousands of them anyway.
    """
    if is_integer(value) and abs(int(value)).bit_length() > 100:  # type: ignore[call-overload]
        digits = int(abs(int(value)).bit_length() * 0.30103) + 1  # type: ignore[call-overload]
        return f"(an integer of about {digits} digits)"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def is_integer(value: object) -> bool:
    """Python or numpy integer, not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_finite_number(value: object) -> bool:
    """A finite int or float, not a bool (a JSON number): an integer too large for a
    float (hundreds of digits) is not one (``float()`` of it overflows)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def check_seed(seed: object, what: str = "seed") -> int:
    """``seed`` as an int, or :class:`InputError` unless it is an integer in ``[0, MAX_SEED]``."""
    if not is_integer(seed) or not 0 <= int(seed) <= MAX_SEED:  # type: ignore[call-overload]
        raise InputError(f"{what} must be an integer in [0, 2**63 - 1], got {shown(seed)}")
    return int(seed)  # type: ignore[arg-type]


def index_numerator_problem(value: object) -> str | None:
    """Why ``value`` is not an acceptable index numerator, or ``None``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not is_integer(value):
        return f"index numerator {shown(value)} is not an integer"
    value = int(value)  # type: ignore[call-overload]
    if abs(value) > MAX_INDEX:  # type: ignore[arg-type]
        return f"index numerator {shown(value)} is out of range (|I| <= {MAX_INDEX})"
    return None


def singularity_index_problem(value: object) -> str | None:
    """Why ``value`` is not an acceptable singularity index numerator, or ``None``."""
    why = index_numerator_problem(value)
    if why is None and int(value) == 0:  # type: ignore[call-overload]
        return "index numerator 0 is not a singularity (leave the vertex out)"
    return why


def check_index_numerator(value: object, what: str, *, singularity: bool = False) -> int:
    """``value`` as an int, or :class:`InputError` naming ``what``.

    Parameters
    ----------
    value : object
    what : str
        E.g. ``"singularity at vertex 3"``.
    singularity : bool
        Also refuse 0 (:func:`singularity_index_problem`).
    """
    why = (singularity_index_problem if singularity else index_numerator_problem)(value)
    if why is not None:
        raise InputError(f"{what}: {why}")
    return int(value)  # type: ignore[call-overload]


def check_element_id(value: object, n: int, what: str, unit: str) -> int:
    """``value`` as an int in ``[0, n)``, or :class:`InputError`.

    Parameters
    ----------
    value : object
        The id (any integer; huge values are simply out of range).
    n : int
        How many there are.
    what : str
        E.g. ``"--align face"``.
    unit : str
        E.g. ``"faces"``, for "the mesh has n faces".
    """
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not is_integer(value):
        raise InputError(f"{what} {shown(value)} is not an integer")
    value = int(value)  # type: ignore[call-overload]
    if not 0 <= value < n:  # type: ignore[operator]
        raise InputError(f"{what} {shown(value)} is out of range (the mesh has {n} {unit})")
    return int(value)  # type: ignore[arg-type]


MAX_ANGLE: float = 1e6
"""Largest accepted ``|angle|`` in radians (``--align``, ``--theta0``, constraint angles)."""


def check_finite(value: float, what: str, bound: float = MAX_ANGLE) -> float:
    """``value`` as a float, or :class:`InputError` unless finite with ``|value| <= bound``."""
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x) or abs(x) > bound:
        raise InputError(f"{what} must be a finite number with |x| <= {bound:g}, got {value!r}")
    return x
