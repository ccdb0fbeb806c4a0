"""Animations of rendered frames: GIF (Pillow) and MP4 (imageio-ffmpeg).

Both writers take frames one at a time (:meth:`add`, RGB ``PIL.Image`` of one size) and
produce the file on :meth:`close`; they write to the path they are given, so callers
that need atomic output give a temporary path (``polarinterp render`` writes into a
temporary output directory that is renamed at the end).

* GIF: one palette for the whole animation (the first frame's most representative
  colours plus, exactly, the background, glyph and text greys and every index colour of
  the legend), no dithering, so the surface does not flicker and singularities keep
  their colours; loops forever. Frames are stored palettised (one byte per pixel) until
  :meth:`GifWriter.close`.
* MP4: H.264 (``libx264``, ``yuv420p``) through the ffmpeg binary that ``imageio-ffmpeg``
  ships (extra ``mp4``), streamed; frames are padded with background to even sizes.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from polarinterp.errors import BackendUnavailableError
from polarinterp.render import palette

__all__ = ["MP4_HINT", "GifWriter", "Mp4Writer", "check_mp4", "palette_for", "palettize"]

MP4_HINT = "MP4 needs imageio-ffmpeg: pip install 'polarinterp[mp4]'"


def check_mp4() -> Any:
    """The ``imageio_ffmpeg`` module, or a one-line error naming the ``mp4`` extra."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise BackendUnavailableError(f"--mp4: {MP4_HINT}") from None
    return imageio_ffmpeg


def palette_for(image: Any, keep: Sequence[tuple[int, int, int]]) -> list[int]:
    """A 256-colour palette: ``keep`` exactly, the rest median-cut from ``image``."""
    from PIL import Image

    keep = list(dict.fromkeys(keep))[:64]
    n = 256 - len(keep)
    q = image.quantize(colors=n, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    pal = list(q.getpalette() or [])[: 3 * n]
    pal += list(palette.BACKGROUND) * (n - len(pal) // 3)
    for c in keep:
        pal += list(c)
    return pal


def palettize(image: Any, pal: list[int], keep: Sequence[tuple[int, int, int]]) -> Any:
    """``image`` (RGB) as a ``P`` image of palette ``pal``, no dithering.

    Pillow maps colours to a fixed palette approximately (a near colour may win over an
    exact one); pixels of a ``keep`` colour (which must be in ``pal``) are then set to
    their exact entry, so background, glyphs and index colours stay exact.
    """
    import numpy as np
    from PIL import Image

    ref = Image.new("P", (1, 1))
    ref.putpalette(pal)
    p = image.quantize(palette=ref, dither=Image.Dither.NONE)
    idx = np.array(p)
    # one 32-bit word per pixel (RGBA bytes), compared with each kept colour's word
    packed = np.asarray(image.convert("RGBA")).view(np.uint32)[..., 0]
    entries = np.asarray(pal, dtype=np.int64).reshape(-1, 3)
    for c in dict.fromkeys(keep):
        where = np.flatnonzero(np.all(entries == np.asarray(c), axis=1))
        if len(where):
            word = np.array([[c[0], c[1], c[2], 255]], dtype=np.uint8).view(np.uint32)[0, 0]
            idx[packed == word] = where[-1]
    out = Image.fromarray(idx.astype(np.uint8), mode="P")
    out.putpalette(pal)
    return out


class GifWriter:
    """Collect frames and write an animated GIF.

    Parameters
    ----------
    path : str or PathLike
    fps : float
        Frames per second (GIF stores delays in 1/100 s, at least 2/100).
    colors : sequence of (r, g, b)
        Colours kept exactly besides the background, glyph and text greys (the
        legend's index colours).
    """

    def __init__(
        self, path: str | os.PathLike[str], fps: float, colors: Sequence[tuple[int, int, int]] = ()
    ) -> None:
        self.path, self.fps = path, float(fps)
        self.keep = [palette.BACKGROUND, palette.GLYPH, palette.TEXT, *colors]
        self._pal: list[int] | None = None
        self._frames: list[Any] = []

    def add(self, image: Any) -> None:
        """Append one RGB frame."""
        if self._pal is None:
            self._pal = palette_for(image, self.keep)
        self._frames.append(palettize(image, self._pal, self.keep))

    def close(self) -> int:
        """Write the file; returns the number of frames."""
        if not self._frames:
            raise ValueError("no frame to write")
        duration = max(20, round(1000 / self.fps / 10) * 10)
        self._frames[0].save(
            self.path,
            format="GIF",
            save_all=True,
            append_images=self._frames[1:],
            duration=duration,
            loop=0,
            optimize=False,
            disposal=1,
        )
        n = len(self._frames)
        self._frames = []
        return n


class Mp4Writer:
    """Stream frames to ffmpeg (H.264); raises the ``mp4`` extra's hint when it is missing."""

    def __init__(self, path: str | os.PathLike[str], fps: float) -> None:
        self._iio = check_mp4()
        self.path, self.fps = str(path), float(fps)
        self._writer: Any = None
        self._size: tuple[int, int] | None = None
        self.n = 0

    def add(self, image: Any) -> None:
        """Append one RGB frame."""
        from PIL import Image

        w, h = image.size
        W, H = w + (w % 2), h + (h % 2)
        if (W, H) != (w, h):
            padded = Image.new("RGB", (W, H), palette.BACKGROUND)
            padded.paste(image, (0, 0))
            image = padded
        if self._writer is None:
            self._size = (W, H)
            self._writer = self._iio.write_frames(
                self.path,
                (W, H),
                fps=self.fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=8,
                macro_block_size=1,
                ffmpeg_log_level="error",
            )
            self._writer.send(None)
        elif (W, H) != self._size:
            raise ValueError(f"frame size {(W, H)} differs from the first frame's {self._size}")
        self._writer.send(image.convert("RGB").tobytes())
        self.n += 1

    def close(self) -> int:
        """Finish the file; returns the number of frames."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        return self.n
