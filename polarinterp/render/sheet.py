"""Contact sheets: k frames in a row, as the paper's figures (one row per series).

The views are cropped to the union of their non-background pixels (the same crop for
every panel, so the mesh stays aligned from panel to panel), laid out left to right
with a small gap, each with ``t = …`` below it; a series label starts each row
(``polar`` / ``linear baseline``) when there are several; one legend band closes the
sheet.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from fractions import Fraction
from typing import Any

import numpy as np

from polarinterp.render import palette
from polarinterp.render.captions import _text, draw_label, font, font_size, legend_band

__all__ = ["contact_sheet", "content_box", "sheet_frames"]


def sheet_frames(frames: Sequence[int], k: int) -> list[int]:
    """``k`` of ``frames``, evenly spaced, first and last included (all when fewer)."""
    frames = list(frames)
    if k >= len(frames):
        return frames
    if k == 1:
        return [frames[0]]
    pos = np.round(np.linspace(0, len(frames) - 1, k)).astype(int)
    return [frames[i] for i in dict.fromkeys(pos.tolist())]


def content_box(views: Iterable[np.ndarray], margin: float = 0.03) -> tuple[int, int, int, int]:
    """``(left, top, right, bottom)`` of the non-background pixels of all ``views``."""
    mask = None
    for v in views:
        m = np.any(v != np.asarray(palette.BACKGROUND, dtype=np.uint8), axis=2)
        mask = m if mask is None else mask | m
    if mask is None or not mask.any():
        h, w = (0, 0) if mask is None else mask.shape
        return 0, 0, w, h
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    pad = round(margin * max(h, w))
    return (
        max(0, cols[0] - pad),
        max(0, rows[0] - pad),
        min(w, cols[-1] + 1 + pad),
        min(h, rows[-1] + 1 + pad),
    )


def contact_sheet(
    rows: Sequence[tuple[str, Sequence[np.ndarray]]],
    labels: Sequence[str],
    legend: Iterable[Fraction],
    *,
    title: str = "",
) -> Any:
    """Compose a contact sheet.

    Parameters
    ----------
    rows : sequence of (label, views)
        One row per series; every row has ``len(labels)`` views of one size.
    labels : sequence of str
        Caption under each column (e.g. ``t = 0.25``).
    legend : iterable of Fraction
        Index values shown in the legend band.
    title : str
        Text at the left of the legend band.

    Returns
    -------
    PIL.Image.Image
    """
    from PIL import Image, ImageDraw

    all_views = [v for _, vs in rows for v in vs]
    x0, y0, x1, y1 = content_box(all_views)
    pw, ph = x1 - x0, y1 - y0
    size = font_size(max(ph, 240))
    gap = max(4, round(0.4 * size))
    lab_h = round(1.6 * size)
    k = len(labels)
    width = k * pw + (k - 1) * gap
    legend_img = legend_band(width, legend, size, title)
    height = len(rows) * (ph + lab_h) + legend_img.height
    sheet = Image.new("RGB", (width, height), palette.BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    f = font(size)
    y = 0
    for name, views in rows:
        for j, v in enumerate(views):
            x = j * (pw + gap)
            sheet.paste(Image.fromarray(np.ascontiguousarray(v[y0:y1, x0:x1])), (x, y))
            text = _text(labels[j])
            tw = draw.textlength(text, font=f)
            draw.text((x + (pw - tw) / 2, y + ph + 0.2 * size), text, font=f, fill=palette.TEXT)
        if len(rows) > 1 and name:
            draw_label(sheet, name, size, (0.4 * size, y + 0.3 * size))
        y += ph + lab_h
    sheet.paste(legend_img, (0, y))
    return sheet
