"""``polarinterp view``: the frames of a run (or one field) in an interactive polyscope window.

The window shows the same scene as ``render`` (:class:`~polarinterp.render.scene.Scene`:
same colours, glyph layout and sizes, starting from the same camera) and a panel with

* a time slider over the frames, play/pause and the playback speed (frames per second);
* toggles for glyphs, singularities, trajectories and boundary loops;
* polar / linear baseline (when the run has ``baseline.npz``);
* the caption of the frame (t, frame number, index summary);
* "save camera": writes the current view as a camera file (default ``camera.json``)
  that ``polarinterp render --camera`` uses — the picture then shows what the window
  showed (same eye, target, up and field of view; the aspect ratio is the picture's).

:class:`Viewer` holds the state and the panel (:meth:`Viewer.gui`, polyscope's user
callback); :func:`camera_from_view` turns polyscope's current view into a
:class:`~polarinterp.render.camera.Camera`.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.errors import BackendUnavailableError
from polarinterp.render.camera import Camera, resolve_camera
from polarinterp.render.inputs import RenderInput

__all__ = ["NO_DISPLAY", "Viewer", "camera_from_view", "has_display", "open_viewer"]

NO_DISPLAY = "no display — use polarinterp render"
#: Initial window size.
WINDOW = (1280, 960)


def has_display() -> bool:
    """Whether a window can be opened (on Linux: ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set)."""
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def camera_from_view(ps: Any) -> Camera:
    """Polyscope's current view as a :class:`Camera` (target: the view centre's depth)."""
    params = ps.get_view_camera_parameters()
    eye = np.asarray(params.get_position(), dtype=float)
    look = np.asarray(params.get_look_dir(), dtype=float)
    up = np.asarray(params.get_up_dir(), dtype=float)
    dist = float(np.linalg.norm(np.asarray(ps.get_view_center(), dtype=float) - eye))
    dist = dist if dist > 1e-9 else 1.0
    return Camera(tuple(eye), tuple(eye + dist * look), tuple(up), params.get_fov_vertical_deg())


class Viewer:
    """State and panel of the interactive viewer.

    Parameters
    ----------
    inp : RenderInput
    ps : module
        An initialised polyscope (a window; tests pass the offscreen one).
    camera : str or Camera
        Initial view (preset or camera file or camera).
    glyphs : "density", "all" or int
    camera_path : str
        Where "save camera" writes.
    """

    def __init__(
        self,
        inp: RenderInput,
        ps: Any,
        *,
        camera: str | Camera = "auto",
        glyphs: str | int = "density",
        camera_path: str = "camera.json",
    ) -> None:
        from polarinterp.render.pictures import series_trajectories
        from polarinterp.render.scene import Scene

        self.inp, self.ps = inp, ps
        w, h = WINDOW
        cam = camera if isinstance(camera, Camera) else resolve_camera(camera, inp.mesh.V, w, h)
        self.series = [inp.polar] + ([inp.baseline] if inp.baseline is not None else [])
        self.n_frames = inp.polar.n_frames
        self.scene = Scene(
            inp.mesh,
            inp.polar.N,
            cam,
            w,
            h,
            glyphs=glyphs,
            trajectories=series_trajectories(inp, self.series) or None,
            ps=ps,
        )
        self.frame, self.which = 0, 0
        self.playing, self.fps = False, 10.0
        self.show = {"glyphs": True, "singularities": True, "trajectories": False, "loops": True}
        self.camera_path, self.message = camera_path, ""
        self._last = time.perf_counter()
        self._shown: tuple[int, int] | None = None
        self.refresh()

    # -- state ------------------------------------------------------------------------
    def refresh(self) -> None:
        """Show the current frame of the current series (when it changed)."""
        key = (self.frame, self.which)
        s = self.series[self.which]
        if key != self._shown:
            sings, loops = s.singularities(self.inp.mesh, self.frame)
            self.scene.update(
                s.vectors[self.frame],
                s.magnitudes[self.frame],
                sings,
                loops,
                trajectories=s.label if self.show["trajectories"] else None,
            )
            self._shown = key
        for what in ("glyphs", "singularities", "loops"):
            self.scene.set_visible(what, self.show[what])
        for label in self.scene.trajectory_labels:
            net = self.ps.get_curve_network(f"trajectories {label}")
            net.set_enabled(self.show["trajectories"] and label == s.label)

    def set_frame(self, k: int) -> None:
        """Go to frame ``k`` (clamped to the run)."""
        self.frame = int(min(max(k, 0), self.n_frames - 1))
        self.refresh()

    def toggle(self, what: str, on: bool) -> None:
        """Show or hide ``glyphs``, ``singularities``, ``trajectories`` or ``loops``."""
        self.show[what] = bool(on)
        self.refresh()

    def advance(self, now: float | None = None) -> None:
        """While playing, move on by ``fps`` frames per second (looping)."""
        now = time.perf_counter() if now is None else now
        if self.playing and now - self._last >= 1.0 / self.fps:
            self._last = now
            self.set_frame((self.frame + 1) % self.n_frames)
        elif not self.playing:
            self._last = now

    def save_camera(self, path: str | None = None) -> Path:
        """Write the current view as a camera file; returns its path."""
        p = Path(path or self.camera_path)
        camera_from_view(self.ps).save(p)
        self.message = f"saved {p}"
        return p

    # -- panel ------------------------------------------------------------------------
    def gui(self) -> None:
        """Polyscope user callback: the panel (imgui), then playback."""
        import polyscope.imgui as psim

        from polarinterp.render.pictures import frame_caption

        if self.n_frames > 1:
            changed, k = psim.SliderInt("frame", self.frame, 0, self.n_frames - 1)
            if changed:
                self.set_frame(k)
            if psim.Button("pause" if self.playing else "play"):
                self.playing = not self.playing
            psim.SameLine()
            psim.PushItemWidth(100)
            changed, fps = psim.InputFloat("fps", self.fps)
            psim.PopItemWidth()
            if changed and fps > 0:
                self.fps = float(fps)
        for what in ("glyphs", "singularities", "trajectories", "loops"):
            if what == "trajectories" and not self.scene.trajectory_labels:
                continue
            if what == "loops" and not self.scene.n_loops:
                continue
            changed, on = psim.Checkbox(what, self.show[what])
            if changed:
                self.toggle(what, on)
        if len(self.series) > 1:
            for j, s in enumerate(self.series):
                if psim.RadioButton(s.label, self.which == j):
                    self.which = j
                    self.refresh()
                if j + 1 < len(self.series):
                    psim.SameLine()
        s = self.series[self.which]
        for line in frame_caption(self.inp, s, self.frame, label=len(self.series) > 1):
            psim.TextUnformatted(line)
        psim.Separator()
        _, self.camera_path = psim.InputText("camera file", self.camera_path)
        if psim.Button("save camera"):
            try:
                self.save_camera()
            except Exception as err:  # shown in the panel; the viewer keeps running
                self.message = f"cannot save: {err}"
        if self.message:
            psim.TextUnformatted(self.message)
        self.advance()


def open_viewer(
    inp: RenderInput,
    *,
    camera: str | Camera = "auto",
    glyphs: str | int = "density",
    camera_path: str = "camera.json",
) -> None:
    """Open the window and block until it is closed.

    Raises
    ------
    BackendUnavailableError
        No display (:data:`NO_DISPLAY`), or polyscope cannot open a window.
    """
    from polarinterp.render.backend import polyscope_window

    if not has_display():
        raise BackendUnavailableError(NO_DISPLAY)
    try:
        ps = polyscope_window()
    except BackendUnavailableError as err:
        raise BackendUnavailableError(f"{NO_DISPLAY} ({err})") from None
    viewer = Viewer(inp, ps, camera=camera, glyphs=glyphs, camera_path=camera_path)
    ps.set_user_callback(viewer.gui)
    ps.show()
    ps.clear_user_callback()
