"""From a :class:`~polarinterp.render.inputs.RenderInput` to picture files.

:class:`Renderer` owns one :class:`~polarinterp.render.scene.Scene` (one camera, one
glyph layout) and draws the chosen frames of every series shown — the polar frames and,
with ``--baseline``, the linear baseline's beside them (two panels side by side, the
polar one on the left). :func:`render_run` writes a run's pictures into a directory,
:func:`render_field` one field's picture.

Files of :func:`render_run` (``polarinterp render OUTDIR -o DIR``):

* ``frame_0000.png …`` — one per chosen frame (numbered as the run's frames);
* ``camera.json`` — the camera used (``render --camera`` / ``view`` read it);
* ``animation.gif`` / ``animation.mp4`` — with ``gif`` / ``mp4``, the chosen frames in order;
* ``sheet.png`` — with ``sheet=k``, k of the chosen frames in a row (two rows with the
  baseline);
* ``plots/*.png`` — with ``plots`` (:mod:`polarinterp.render.plots`).

``size`` is the size of one panel: a frame with the baseline is twice as wide.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.render import palette
from polarinterp.render.camera import Camera, resolve_camera
from polarinterp.render.captions import band_height, compose_frame, index_summary
from polarinterp.render.inputs import FrameSeries, RenderInput

__all__ = [
    "DEFAULT_SIZE",
    "RenderOptions",
    "Renderer",
    "frame_caption",
    "render_field",
    "render_run",
    "series_trajectories",
]

DEFAULT_SIZE = (1280, 960)
#: Frames per second of the animations.
DEFAULT_FPS = 10.0

Progress = Callable[[str, int, int], None]


def _no_progress(what: str, k: int, total: int) -> None:
    del what, k, total


@dataclass(frozen=True)
class RenderOptions:
    """How pictures look.

    Attributes
    ----------
    size : (int, int)
        Width and height of one panel (view + caption band), pixels.
    camera : str or Camera
        A preset (:data:`polarinterp.render.camera.PRESETS`), a camera file, or a camera.
    glyphs : "density", "all" or int
        :func:`polarinterp.render.glyphs.parse_glyphs`.
    trajectories : bool
        Draw every singularity's trajectory over the run.
    ssaa : int
        Supersampling (antialiasing) factor, 1 … 4; drawing costs about ``ssaa²``.
    """

    size: tuple[int, int] = DEFAULT_SIZE
    camera: str | Camera = "auto"
    glyphs: str | int = "density"
    trajectories: bool = False
    ssaa: int = 2


class Renderer:
    """Draw frames of a render input.

    Parameters
    ----------
    inp : RenderInput
    options : RenderOptions
    frames : sequence of int
        The frames that will be drawn (the legend covers all of them).
    baseline : bool
        Draw the baseline's panel beside the polar one (``inp.baseline`` must be set).
    """

    def __init__(
        self,
        inp: RenderInput,
        options: RenderOptions,
        frames: Sequence[int],
        *,
        baseline: bool = False,
    ) -> None:
        from polarinterp.render.scene import Scene

        self.inp, self.options = inp, options
        self.series: list[FrameSeries] = [inp.polar]
        if baseline:
            if inp.baseline is None:
                raise ValueError("baseline requested but the input has no baseline frames")
            self.series.append(inp.baseline)
        w, h = options.size
        self.width, self.height = w, h
        self.view_h = h - band_height(h)
        V = inp.mesh.V
        cam = options.camera
        self.camera = cam if isinstance(cam, Camera) else resolve_camera(cam, V, w, self.view_h)
        self.frames = list(frames)
        N = inp.polar.N
        self.legend: set[Fraction] = set()
        for s in self.series:
            for k in self.frames:
                sings, loops = s.singularities(inp.mesh, k)
                self.legend.update(Fraction(i, N) for i in sings.values())
                self.legend.update(Fraction(int(i), N) for i in loops if i != 0)
        nets = series_trajectories(inp, self.series) if options.trajectories else {}
        self.scene = Scene(
            inp.mesh,
            N,
            self.camera,
            w,
            self.view_h,
            glyphs=options.glyphs,
            trajectories=nets or None,
            ssaa=options.ssaa,
        )

    # -- one frame ----------------------------------------------------------------------
    def view(self, series: FrameSeries, k: int) -> np.ndarray:
        """The rendered view ``(view_h, width, 3)`` of frame ``k`` of ``series``."""
        sings, loops = series.singularities(self.inp.mesh, k)
        return self.scene.draw(
            series.vectors[k],
            series.magnitudes[k],
            sings,
            loops,
            trajectories=series.label if self.options.trajectories else None,
        )

    def caption(self, series: FrameSeries, k: int) -> list[str]:
        """The two caption lines of frame ``k`` of ``series``."""
        return frame_caption(self.inp, series, k, label=len(self.series) > 1)

    def views(self, k: int) -> list[np.ndarray]:
        """The rendered views of frame ``k``, one per series."""
        return [self.view(s, k) for s in self.series]

    def picture(self, k: int, views: Sequence[np.ndarray] | None = None) -> Any:
        """The picture of frame ``k``: one captioned panel per series, side by side."""
        from PIL import Image

        views = self.views(k) if views is None else views
        panels = [
            compose_frame(v, self.caption(s, k), self.legend, height=self.height)
            for s, v in zip(self.series, views, strict=True)
        ]
        if len(panels) == 1:
            return panels[0]
        out = Image.new("RGB", (self.width * len(panels), self.height), palette.BACKGROUND)
        for j, p in enumerate(panels):
            out.paste(p, (j * self.width, 0))
        return out

    def sheet(self, views: dict[int, list[np.ndarray]] | Sequence[int]) -> Any:
        """A contact sheet of frames (:mod:`polarinterp.render.sheet`), one row per series.

        ``views`` maps frame numbers to their :meth:`views` (reused when the frames were
        drawn already), or lists the frames to draw.
        """
        from polarinterp.render.sheet import contact_sheet

        if not isinstance(views, dict):
            views = {k: self.views(k) for k in views}
        ks = sorted(views)
        rows = [(s.label, [views[k][j] for k in ks]) for j, s in enumerate(self.series)]
        times = self.inp.polar.times
        labels = [f"t = {times[k]:.2f}" if times is not None else f"{k}" for k in ks]
        return contact_sheet(rows, labels, self.legend, title=_sheet_title(self.inp))

    def legend_colors(self) -> list[tuple[int, int, int]]:
        """The palette colours of the legend (kept exact in GIFs)."""
        return [palette.index_color(i) for i in sorted(self.legend)]

    def close(self) -> None:
        """Release polyscope's structures."""
        self.scene.close()


def series_trajectories(
    inp: RenderInput, series: Sequence[FrameSeries]
) -> dict[str, tuple[np.ndarray, np.ndarray, list[Fraction]]]:
    """Per series label, the drawable trajectories of its singularities over all frames.

    Consecutive frames are linked within a quarter of the mesh's bounding-box diagonal
    (:func:`polarinterp.render.trajectories.link_trajectories`). A single field has none.
    """
    from polarinterp.render.trajectories import link_trajectories, trajectory_network

    V = inp.mesh.V
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    out = {}
    for s in series:
        if s.times is None:
            continue
        allf = [s.singularities(inp.mesh, k)[0] for k in range(s.n_frames)]
        out[s.label] = trajectory_network(link_trajectories(allf, V, s.N, 0.25 * diag), V)
    return out


def frame_caption(inp: RenderInput, series: FrameSeries, k: int, *, label: bool) -> list[str]:
    """The two caption lines of frame ``k`` of ``series``.

    Line 1: ``t``, the frame number and ``N`` (with the series' name first when
    ``label``; a single field: its file name and the mesh); line 2: the singular
    vertices and the boundary loops, counted per index.
    """
    N = series.N
    sings, loops = series.singularities(inp.mesh, k)
    counts = Counter(Fraction(i, N) for i in sings.values())
    line2 = index_summary(counts, "singular vertex", "singular vertices")
    if len(loops):
        lc = Counter(Fraction(int(i), N) for i in loops)
        line2 += "   " + index_summary(lc, "loop", "loops")
    if series.times is None:
        return [f"{series.label}   N = {N}   {inp.mesh.source or ''}".rstrip(), line2]
    line1 = f"t = {series.times[k]:.3f}   frame {k} / {series.n_frames - 1}   N = {N}"
    if label or series.label != "polar":
        line1 = f"{series.label}   " + line1
    return [line1, line2]


def _save_png(img: Any, path: Path) -> None:
    img.save(path, format="PNG", compress_level=3)


def render_run(
    inp: RenderInput,
    out_dir: str | Path,
    frames: Sequence[int],
    options: RenderOptions,
    *,
    baseline: bool = False,
    gif: bool = False,
    mp4: bool = False,
    sheet: int = 0,
    plots: bool = False,
    fps: float = DEFAULT_FPS,
    progress: Progress | None = None,
    notes: list[str] | None = None,
) -> list[Path]:
    """Write a run's pictures into ``out_dir`` (an existing, empty directory).

    Parameters
    ----------
    inp : RenderInput
        From :func:`polarinterp.render.inputs.load_run`.
    out_dir : str or Path
    frames : sequence of int
        Chosen frames (may be empty: plots only).
    options : RenderOptions
    baseline, gif, mp4 : bool
    sheet : int
        Number of frames of the contact sheet (0: none).
    plots : bool
        Also write ``plots/*.png`` from ``report.json``.
    fps : float
    progress : callable, optional
        ``progress(what, k, total)``.
    notes : list of str, optional
        Receives one line per thing left out (e.g. a report key absent).

    Returns
    -------
    list of Path
        The files written.
    """
    from polarinterp.render.animation import GifWriter, Mp4Writer
    from polarinterp.render.sheet import sheet_frames

    progress = progress or _no_progress
    out = Path(out_dir)
    written: list[Path] = []
    if frames:
        if mp4:
            mp4w: Mp4Writer | None = Mp4Writer(out / "animation.mp4", fps)
        else:
            mp4w = None
        r = Renderer(inp, options, frames, baseline=baseline)
        try:
            r.camera.save(out / "camera.json")
            written.append(out / "camera.json")
            gifw = GifWriter(out / "animation.gif", fps, r.legend_colors()) if gif else None
            sheet_ks = set(sheet_frames(frames, sheet)) if sheet else set()
            sheet_views: dict[int, list[np.ndarray]] = {}

            def emit(img: Any, path: Path) -> None:
                _save_png(img, path)
                if gifw is not None:
                    gifw.add(img)
                if mp4w is not None:
                    mp4w.add(img)

            # encoding (zlib, quantisation, ffmpeg) overlaps with the next frame's drawing;
            # one worker keeps the animation frames in order
            pending: list[Future[None]] = []
            with ThreadPoolExecutor(max_workers=1) as pool:
                for j, k in enumerate(frames):
                    progress("frames", j, len(frames))
                    views = r.views(k)
                    path = out / f"frame_{k:04d}.png"
                    pending.append(pool.submit(emit, r.picture(k, views), path))
                    written.append(path)
                    if k in sheet_ks:
                        sheet_views[k] = views
                    while len(pending) > 2:
                        pending.pop(0).result()
                for f in pending:
                    f.result()
            progress("frames", len(frames), len(frames))
            if gifw is not None:
                gifw.close()
                written.append(out / "animation.gif")
            if mp4w is not None:
                mp4w.close()
                written.append(out / "animation.mp4")
            if sheet_views:
                _save_png(r.sheet(sheet_views), out / "sheet.png")
                written.append(out / "sheet.png")
        finally:
            if mp4w is not None:
                mp4w.close()
            r.close()
    if plots:
        from polarinterp.render.plots import write_plots

        written += write_plots(inp, out / "plots", notes=notes)
    return written


def _sheet_title(inp: RenderInput) -> str:
    """``N = 4   <mesh>`` (the run's mesh source from ``report.json`` when known)."""
    mesh = (inp.report or {}).get("mesh")
    src = mesh.get("source") if isinstance(mesh, dict) else None
    src = src or inp.mesh.source or ""
    name = src.removeprefix("builtin:") if src.startswith("builtin:") else Path(src).name
    return f"N = {inp.polar.N}   {name}".rstrip()


def render_field(inp: RenderInput, path: str | Path, options: RenderOptions) -> Path:
    """Render a single field (:func:`polarinterp.render.inputs.load_single`) to a PNG."""
    from polarinterp.io.atomic import atomic_write_path

    r = Renderer(inp, options, [0])
    try:
        img = r.picture(0)
    finally:
        r.close()
    with atomic_write_path(path) as tmp:
        _save_png(img, tmp)
    return Path(path)
