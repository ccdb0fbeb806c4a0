"""Captions, legends and panel labels, drawn with Pillow.

A frame picture is the rendered view with a caption band below it::

    ┌──────────────────────────────────────────┐
    │ view (polyscope)                 [label] │
    ├──────────────────────────────────────────┤
    │ t = 0.40   frame 20 / 50   N = 4         │
    │ 4 singular vertices: 2 × +1/4, 2 × −1/4   ● +1/4  ● −1/4 │
    └──────────────────────────────────────────┘

The legend lists every index that occurs anywhere in the picture's run (vertices and
loops, every frame), so it is the same in every frame. Text is DejaVu Sans (shipped with
matplotlib, which the ``render`` extra installs); without it Pillow's default font is
used and the text is written in ASCII (``x``, ``-``). Sizes scale with the picture.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from fractions import Fraction
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.render import palette

__all__ = [
    "band_height",
    "compose_frame",
    "draw_label",
    "font",
    "index_summary",
    "legend_band",
]


@lru_cache(maxsize=1)
def _font_path() -> str | None:
    try:
        import matplotlib
    except ImportError:
        return None
    p = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(p) if p.is_file() else None


@lru_cache(maxsize=16)
def font(size: int) -> Any:
    """A Pillow font of ``size`` pixels (DejaVu Sans, or Pillow's default)."""
    from PIL import ImageFont

    path = _font_path()
    if path is not None:
        return ImageFont.truetype(path, size)
    return ImageFont.load_default(size=size)


def _text(s: str) -> str:
    """``s`` as the font can draw it (ASCII when DejaVu Sans is not available)."""
    if _font_path() is not None:
        return s
    return s.replace("−", "-").replace("×", "x").replace("…", "...").replace("·", "-")


def font_size(height: int) -> int:
    """Caption font size (pixels) for a picture ``height`` rows tall."""
    return max(11, round(height / 46))


def band_height(height: int) -> int:
    """Height of the caption band of a picture ``height`` rows tall (two text lines)."""
    return round(3.3 * font_size(height))


def index_summary(counts: Counter, one: str, many: str) -> str:
    """``"4 singular vertices: 2 × −1/4, 2 × +1/4"`` (most negative first; 0 as ``0``).

    ``one`` / ``many`` name the sites (``"singular vertex"``, ``"singular vertices"``).
    """
    total = sum(counts.values())
    if total == 0:
        return f"no {many}"
    parts = [f"{counts[i]} × {palette.format_index(i) if i else '0'}" for i in sorted(counts)]
    return f"{total} {one if total == 1 else many}: " + ", ".join(parts)


def _fit(draw: Any, text: str, f: Any, width: float) -> str:
    if draw.textlength(text, font=f) <= width:
        return text
    while text and draw.textlength(text + "…", font=f) > width:
        text = text[:-1]
    return text + "…"


def _legend_width(draw: Any, items: Sequence[Fraction], f: Any, size: int) -> float:
    return sum(size * 1.6 + draw.textlength(_text(palette.format_index(i)), font=f) for i in items)


def _draw_legend(
    draw: Any, items: Sequence[Fraction], f: Any, size: int, x_right: float, y: float
) -> float:
    """Draw the legend right-aligned at ``x_right``; returns its left edge."""
    x = x_right - _legend_width(draw, items, f, size)
    left = x
    r = 0.42 * size
    for i in items:
        cx, cy = x + r, y + 0.55 * size
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=palette.index_color(i))
        label = _text(palette.format_index(i))
        draw.text((x + 2 * r + 0.25 * size, y), label, font=f, fill=palette.TEXT)
        x += size * 1.6 + draw.textlength(label, font=f)
    return left


def compose_frame(
    view: np.ndarray,
    lines: Sequence[str],
    legend: Iterable[Fraction],
    *,
    label: str | None = None,
    height: int | None = None,
) -> Any:
    """The picture of one frame: ``view`` above a caption band.

    Parameters
    ----------
    view : (h, w, 3) uint8
        The rendered view.
    lines : sequence of str
        One or two caption lines (the second shares its row with the legend).
    legend : iterable of Fraction
        Index values to show with their colours.
    label : str, optional
        Drawn in the view's top-left corner (e.g. ``"linear baseline"``).
    height : int, optional
        Total picture height (default: the view's height plus :func:`band_height`).

    Returns
    -------
    PIL.Image.Image
        RGB, ``w × height``.
    """
    from PIL import Image, ImageDraw

    h, w = view.shape[:2]
    total = height if height is not None else h + band_height(h)
    band = total - h
    img = Image.new("RGB", (w, total), palette.BACKGROUND)
    img.paste(Image.fromarray(view), (0, 0))
    draw = ImageDraw.Draw(img)
    size = font_size(total)
    f = font(size)
    pad = 0.6 * size
    items = sorted(set(legend))
    y0 = h + max(0.0, (band - 2.5 * size) / 2)
    draw.line((0, h, w, h), fill=(200, 200, 200), width=1)
    if lines:
        draw.text((pad, y0), _fit(draw, _text(lines[0]), f, w - 2 * pad), font=f, fill=palette.TEXT)
    y1 = y0 + 1.35 * size
    left = w - pad
    if items:
        left = _draw_legend(draw, items, f, size, w - pad, y1)
    if len(lines) > 1:
        avail = left - 2 * pad - size
        draw.text((pad, y1), _fit(draw, _text(lines[1]), f, avail), font=f, fill=palette.TEXT)
    if label:
        draw_label(img, label, size)
    return img


def draw_label(img: Any, label: str, size: int, xy: tuple[float, float] | None = None) -> None:
    """Write ``label`` in bold-ish text at ``xy`` (default: the top-left corner)."""
    from PIL import ImageDraw

    draw = ImageDraw.Draw(img)
    f = font(max(11, round(size * 1.1)))
    x, y = xy if xy is not None else (0.6 * size, 0.5 * size)
    draw.text((x, y), _text(label), font=f, fill=palette.TEXT, stroke_width=0)


def legend_band(width: int, legend: Iterable[Fraction], size: int, text: str = "") -> Any:
    """A band ``width`` wide with ``text`` on the left and the legend on the right."""
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (width, round(2.0 * size)), palette.BACKGROUND)
    draw = ImageDraw.Draw(img)
    f = font(size)
    items = sorted(set(legend))
    left = width - 0.6 * size
    if items:
        left = _draw_legend(draw, items, f, size, width - 0.6 * size, 0.45 * size)
    if text:
        avail = left - 1.2 * size
        draw.text(
            (0.6 * size, 0.45 * size), _fit(draw, _text(text), f, avail), font=f, fill=palette.TEXT
        )
    return img
