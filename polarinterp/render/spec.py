"""The small languages of ``polarinterp render``: ``--frames`` and ``--size``.

``--frames`` selects frames of a run with ``n + 1`` frames:

* ``all`` — every frame; ``none`` — no frame (e.g. ``--plots`` only);
* a comma-separated list of frame numbers and Python-style slices: ``0,10,20``,
  ``::5`` (every fifth), ``10:20`` (10 … 19), ``-1`` (the last frame), ``0,25:30,-1``.

The selection is returned sorted, without repeats. A number outside the run, a slice
step of 0, anything else, or a selection of no frame (other than ``none``) is an error.

``--size WxH`` is the picture's width and height in pixels, each in
``[MIN_SIZE, MAX_SIZE]``.
"""

from __future__ import annotations

import re

from polarinterp.errors import InputError

__all__ = ["MAX_SIZE", "MIN_SIZE", "parse_frames", "parse_size"]

MIN_SIZE, MAX_SIZE = 64, 8192
_INT = r"-?[0-9]{1,18}"
_ITEM = re.compile(rf"^(?:({_INT})|({_INT})?:({_INT})?(?::({_INT})?)?)$")


def parse_frames(spec: str, n_frames: int) -> list[int]:
    """Frame numbers selected by ``spec`` in a run of ``n_frames`` frames.

    Parameters
    ----------
    spec : str
    n_frames : int
        ``n + 1``.

    Returns
    -------
    list of int
        Sorted, distinct, each in ``[0, n_frames)``; empty only for ``none``.

    Raises
    ------
    InputError
        A malformed spec, a frame outside the run, a step of 0, an empty selection.
    """
    s = spec.strip().lower()
    if s == "all":
        return list(range(n_frames))
    if s == "none":
        return []
    chosen: set[int] = set()
    for raw in s.split(","):
        item = raw.strip()
        m = _ITEM.match(item)
        if not m:
            raise InputError(
                f"--frames: cannot read {raw.strip()[:40]!r} (use all, none, 0,10,20 or slices "
                "like ::5 or 10:20)"
            )
        single, start, stop, step = m.groups()
        if single is not None:
            k = int(single)
            if not -n_frames <= k < n_frames:
                raise InputError(
                    f"--frames: frame {k} is outside the run (frames 0 … {n_frames - 1})"
                )
            chosen.add(k % n_frames)
            continue
        st = int(step) if step is not None else 1
        if st == 0:
            raise InputError(f"--frames: slice {item!r} has step 0")
        sl = slice(
            int(start) if start is not None else None, int(stop) if stop is not None else None, st
        )
        chosen.update(range(n_frames)[sl])
    if not chosen:
        raise InputError(
            f"--frames: {spec[:40]!r} selects no frame (frames 0 … {n_frames - 1})"
        )
    return sorted(chosen)


def parse_size(spec: str) -> tuple[int, int]:
    """``"1280x960"`` → ``(1280, 960)``; each side in ``[MIN_SIZE, MAX_SIZE]``."""
    m = re.fullmatch(r"\s*([0-9]{1,9})\s*[xX×]\s*([0-9]{1,9})\s*", spec)
    if not m:
        raise InputError(
            f"--size: expected WIDTHxHEIGHT in pixels (e.g. 1280x960), got {spec[:40]!r}"
        )
    w, h = int(m.group(1)), int(m.group(2))
    for name, v in (("width", w), ("height", h)):
        if not MIN_SIZE <= v <= MAX_SIZE:
            raise InputError(f"--size: {name} {v} is outside [{MIN_SIZE}, {MAX_SIZE}]")
    return w, h
