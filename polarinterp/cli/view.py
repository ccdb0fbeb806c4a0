"""``polarinterp view OUTDIR`` / ``polarinterp view MESH FIELD``: an interactive polyscope window.

A time slider over the frames, play/pause, toggles (glyphs, singularities,
trajectories, loops), polar / linear baseline when ``baseline.npz`` is there, and "save
camera" (a camera file for ``polarinterp render --camera``). Without a display: one line
``polarinterp: error: no display — use polarinterp render``, exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from polarinterp.cli.argtypes import add_frame_option
from polarinterp.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser(
        "view",
        usage="polarinterp view OUTDIR [options]\n       polarinterp view MESH FIELD [options]",
        help="open a run's frames (or one field) in an interactive polyscope window",
        description="Interactive viewer: time slider, play/pause, toggles for glyphs, "
        "singularities, trajectories and loops, and 'save camera' (a camera file for "
        "polarinterp render --camera). Needs a display.",
    )
    p.add_argument(
        "inputs",
        metavar="OUTDIR | MESH FIELD",
        nargs="+",
        help="a run output directory, or a mesh and a field file",
    )
    p.add_argument(
        "--camera",
        default="auto",
        metavar="PRESET|CAMERA.json",
        help="initial view: auto, front, back, left, right, top or a camera file",
    )
    p.add_argument(
        "--glyphs", default="density", metavar="density|all|K", help="glyph density (as render)"
    )
    add_frame_option(p)
    p.add_argument(
        "--save-camera",
        default="camera.json",
        metavar="FILE",
        help="where 'save camera' writes (default camera.json; editable in the panel)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Open the viewer; exit 0 when the window is closed, 2 on bad input or no display."""
    from polarinterp.errors import BackendUnavailableError
    from polarinterp.render.backend import import_polyscope
    from polarinterp.render.camera import PRESETS, load_camera
    from polarinterp.render.glyphs import parse_glyphs
    from polarinterp.render.inputs import load_run, load_single
    from polarinterp.render.viewer import NO_DISPLAY, has_display, open_viewer

    if len(args.inputs) not in (1, 2):
        raise InputError("give OUTDIR (a run output directory) or MESH FIELD")
    if args.frame is not None and len(args.inputs) == 1:
        raise InputError("--frame K is for MESH FIELD; a run directory has the time slider")
    if not has_display():
        raise BackendUnavailableError(NO_DISPLAY)
    import_polyscope()
    glyphs = parse_glyphs(args.glyphs)
    camera = args.camera if args.camera in PRESETS else load_camera(args.camera)
    if len(args.inputs) == 1:
        d = Path(args.inputs[0])
        inp = load_run(d, baseline=(d / "baseline.npz").is_file())
    else:
        inp = load_single(*args.inputs, frame=args.frame)
    open_viewer(inp, camera=camera, glyphs=glyphs, camera_path=args.save_camera)
    return 0
