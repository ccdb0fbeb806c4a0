"""Pictures of runs and fields: polyscope offscreen (EGL) or in a window.

``polarinterp render`` and ``polarinterp view`` are built from these modules (one
concept each; nothing imports polyscope before it draws):

========================  ==============================================================
:mod:`.inputs`            a run's output directory or one mesh + field, checked
:mod:`.spec`              ``--frames`` and ``--size``
:mod:`.camera`            one camera for all frames: fitted, presets, camera files
:mod:`.palette`           index colours (one diverging palette) and the scene's greys
:mod:`.glyphs`            which faces carry a glyph; the glyphs' triangles
:mod:`.trajectories`      singularities linked over frames, as polylines
:mod:`.backend`           polyscope, initialised once (EGL / window), one-line errors
:mod:`.scene`             the polyscope scene of one mesh, updated per frame
:mod:`.captions`          captions, legends, labels (Pillow)
:mod:`.pictures`          frames → pictures and files (``render_run``, ``render_field``)
:mod:`.sheet`             contact sheets
:mod:`.animation`         GIF and MP4 writers
:mod:`.plots`             matplotlib plots of ``report.json``
:mod:`.viewer`            the interactive viewer
========================  ==============================================================

Example::

    from polarinterp.render import RenderOptions, Renderer, load_run

    inp = load_run("out", baseline=True)             # polarinterp run … --baseline-frames
    r = Renderer(inp, RenderOptions(size=(640, 480)), frames=[0, 5, 10], baseline=True)
    r.picture(5).save("frame5.png")                   # polar | linear baseline
    r.sheet([0, 5, 10]).save("sheet.png")
"""

from polarinterp.render.camera import Camera, fit_camera, load_camera
from polarinterp.render.inputs import RenderInput, load_run, load_single
from polarinterp.render.pictures import Renderer, RenderOptions, render_field, render_run

__all__ = [
    "Camera",
    "RenderInput",
    "RenderOptions",
    "Renderer",
    "fit_camera",
    "load_camera",
    "load_run",
    "load_single",
    "render_field",
    "render_run",
]
