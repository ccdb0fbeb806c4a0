"""Strict number arguments of the command line.

``argparse``'s ``type=int`` and ``type=float`` are Python's ``int`` and ``float``, which
read ``1_0`` as 10, Arabic-Indic or full-width digits as ASCII ones, and ``int`` reads
numbers of thousands of digits. A number on our command line is ASCII decimal: an
integer of at most 30 digits, a float of any number of digits with an optional fraction
and exponent (or ``inf``/``nan``); no underscores. Ranges, finiteness included, are each
option's own check, which names the option. So a slip is refused instead of read as
something else.
"""

from __future__ import annotations

import argparse
import re

from polarinterp.limits import is_decimal

__all__ = ["strict_float", "strict_int"]

_INT = re.compile(r"[+-]?[0-9]{1,30}")

_SPECIAL = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)


def strict_int(text: str) -> int:
    """``text`` as an int: ASCII decimal digits, an optional sign, at most 30 digits."""
    if not _INT.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(
            f"{text[:40]!r} is not an integer (ASCII digits, at most 30)"
        )
    return int(text)


def strict_float(text: str) -> float:
    """``text`` as a float in ASCII decimal notation (``0.5``, ``1e-3``, ``-2``, ``inf``)."""
    t = text.strip()
    if not (is_decimal(t) or _SPECIAL.fullmatch(t)):
        raise argparse.ArgumentTypeError(
            f"{text[:40]!r} is not a number (ASCII decimal, e.g. 0.5 or 1e-3)"
        )
    return float(t)


def add_frame_option(p: argparse.ArgumentParser) -> None:
    """``--frame K`` of ``render`` / ``view`` ``MESH FIELD`` (as ``analyze --frame``)."""
    p.add_argument(
        "--frame",
        type=strict_int,
        default=None,
        metavar="K",
        help="with MESH FIELD and a run's field.npz: which frame (negative counts from "
        "the end; default the last)",
    )
