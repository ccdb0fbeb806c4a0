"""The one palette of every picture: index colours and the fixed scene colours.

A singularity's colour depends only on its **index** ``I/N`` (a reduced fraction), never
on the frame, the run or the picture, so ``+1/4`` is the same orange in every frame, in
the baseline's panel and in the legend. Positive indices are warm, negative cool; the
colour deepens (saturation and darkness grow) with ``|I/N|``, reaching its darkest at
``|I/N| ≥ 4`` (every index of smaller magnitude, in steps of 1/4, has its own colour).
Colours are 8-bit sRGB triples: singularities and loops are drawn with an unlit ("flat")
material, so a pixel of a singularity has exactly its palette colour.

Every other colour of a picture is a neutral grey (surface, glyphs, index-0 loops), so
a saturated pixel of the view is always a singularity or a loop with non-zero index.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

__all__ = [
    "BACKGROUND",
    "GLYPH",
    "LOOP_ZERO",
    "SURFACE",
    "TEXT",
    "format_index",
    "index_color",
    "index_value",
    "trajectory_color",
]

RGB = tuple[int, int, int]

#: Picture background (white).
BACKGROUND: RGB = (255, 255, 255)
#: The surface: a light neutral grey (flat-shaded, lit).
SURFACE: RGB = (238, 238, 232)
#: Field glyphs (segments / arrows): near-black.
GLYPH: RGB = (38, 38, 38)
#: Boundary loops whose index is 0.
LOOP_ZERO: RGB = (90, 90, 90)
#: Caption text.
TEXT: RGB = (30, 30, 30)

# Ramps over |index| (stops in _STOPS), ColorBrewer RdBu-like; constant beyond |index| = 4.
_WARM = np.array([(253, 174, 97), (230, 85, 50), (140, 0, 25), (70, 0, 10)], dtype=float)
_COOL = np.array([(120, 198, 230), (49, 130, 189), (10, 50, 120), (0, 20, 60)], dtype=float)
_STOPS = np.array([0.0, 0.5, 2.0, 4.0])


def index_value(numerator: int, N: int) -> Fraction:
    """The index ``numerator / N`` as a reduced fraction."""
    return Fraction(int(numerator), int(N))


def index_color(index: Fraction | float) -> RGB:
    """The palette colour of a singularity of index ``index`` (``I/N``).

    Parameters
    ----------
    index : Fraction or float
        Non-zero index value (``I/N``, not the numerator).

    Returns
    -------
    tuple of int
        8-bit sRGB ``(r, g, b)``: warm for positive, cool for negative, deeper with
        ``|index|`` (saturating at ``|index| = 4``).

    Raises
    ------
    ValueError
        For index 0 (index-0 sites are not singular and have no colour).
    """
    x = float(index)
    if x == 0:
        raise ValueError("index 0 has no palette colour")
    ramp = _WARM if x > 0 else _COOL
    rgb = [np.interp(abs(x), _STOPS, ramp[:, c]) for c in range(3)]
    return (round(rgb[0]), round(rgb[1]), round(rgb[2]))


def trajectory_color(index: Fraction | float) -> RGB:
    """The colour of a trajectory of index ``index``: its palette colour, 40 % towards grey.

    Lighter than the singularity itself, so a trajectory pixel is never mistaken for a
    singularity (and the test of "palette colour only near singular vertices" holds
    with trajectories drawn).
    """
    c = np.array(index_color(index), dtype=float)
    g = np.array(SURFACE, dtype=float)
    m = 0.6 * c + 0.4 * g
    return (round(m[0]), round(m[1]), round(m[2]))


def format_index(index: Fraction) -> str:
    """``+1/4``, ``−1/2``, ``+1`` (a true minus sign, an explicit plus)."""
    sign = "+" if index > 0 else "−" if index < 0 else ""
    a = abs(index)
    body = f"{a.numerator}" if a.denominator == 1 else f"{a.numerator}/{a.denominator}"
    return sign + body
