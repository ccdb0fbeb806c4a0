"""``polarinterp render``: pictures, animations, contact sheets and plots of a run or a field.

``polarinterp render OUTDIR [-o DIR] [--frames all|0,10,20|::5|none] [--gif] [--mp4]
[--fps F] [--size 1280x960] [--ssaa 2] [--camera auto|front|back|left|right|top|CAMERA.json]
[--glyphs density|all|K] [--trajectories] [--baseline] [--sheet [K]] [--plots]
[--overwrite] [--quiet]`` renders the frames of a ``polarinterp run`` output;
``polarinterp render MESH FIELD [-o FIELD.png] [--frame K]`` one field. See ``docs/render.md``.

Everything is checked before anything is drawn; the pictures go to a temporary
directory renamed to ``DIR`` at the end (default ``OUTDIR/render``), so a bad input or a
failure leaves nothing behind.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path
from typing import Any

from polarinterp.cli.argtypes import add_frame_option, strict_float, strict_int
from polarinterp.errors import InputError

#: Largest side of the offscreen buffer (``--size`` × ``--ssaa``): Mesa's and most
#: drivers' maximum viewport; a larger one failed inside OpenGL.
MAX_RENDER_SIDE = 8192
#: Largest contact sheet (pixels, before cropping to the content): Pillow's
#: ``MAX_IMAGE_PIXELS``, above which opening the image warns of a decompression bomb.
MAX_SHEET_PIXELS = 89_478_485
#: Animation frame rates a GIF can hold (its frame delay is in hundredths of a second,
#: at most 655.35 s) and a sane top.
MIN_FPS, MAX_FPS = 0.01, 1000.0

RUN_ONLY = ("frames", "gif", "mp4", "trajectories", "baseline", "sheet", "plots", "fps")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand."""
    p = sub.add_parser(
        "render",
        usage="polarinterp render OUTDIR [options]\n       polarinterp render MESH FIELD "
        "[-o FIELD.png] [--frame K] [--size WxH] [--ssaa S] [--camera C] [--glyphs G] [-q]",
        help="render a run's frames (PNG, GIF, MP4, contact sheet, plots) or one field",
        description="Render the frames of a polarinterp run output directory OUTDIR "
        "(polyscope, offscreen EGL) into DIR (default OUTDIR/render): frame_NNNN.png per "
        "chosen frame, camera.json, and on request animation.gif/.mp4, sheet.png and "
        "plots/*.png. With MESH FIELD, render one field into one PNG. Bad input prints one "
        "line and exits with status 2; nothing is written then.",
    )
    p.add_argument(
        "inputs",
        metavar="OUTDIR | MESH FIELD",
        nargs="+",
        help="a run output directory, or a mesh and a field file",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR|FILE",
        help="output directory (default OUTDIR/render); with MESH FIELD the PNG "
        "file (default FIELD with .png)",
    )
    p.add_argument(
        "--frames",
        default="all",
        metavar="SPEC",
        help="frames to render: all (default), none, 0,10,20, ::5, 10:20, -1",
    )
    add_frame_option(p)
    p.add_argument("--gif", action="store_true", help="also write animation.gif")
    p.add_argument(
        "--mp4",
        action="store_true",
        help="also write animation.mp4 (needs the mp4 extra: imageio-ffmpeg)",
    )
    p.add_argument(
        "--fps", type=strict_float, default=10.0, help="animation frames per second (10)"
    )
    p.add_argument(
        "--size",
        default="1280x960",
        metavar="WxH",
        help="size of one picture (panel) in pixels (1280x960)",
    )
    p.add_argument(
        "--ssaa",
        type=strict_int,
        default=2,
        metavar="S",
        help="antialiasing: draw at S times the size, 1 … 4 (default 2; cost ~ S²)",
    )
    p.add_argument(
        "--camera",
        default="auto",
        metavar="PRESET|CAMERA.json",
        help="auto (fitted to the mesh), front, back, left, right, top, or a "
        "camera file (polarinterp view's 'save camera')",
    )
    p.add_argument(
        "--glyphs",
        default="density",
        metavar="density|all|K",
        help="glyph density: readable on screen (default), every face, or at most K glyphs",
    )
    p.add_argument(
        "--trajectories",
        action="store_true",
        help="draw the singularities' trajectories over the whole run",
    )
    p.add_argument(
        "--baseline",
        action="store_true",
        help="the linear baseline's frames beside the polar ones (needs "
        "baseline.npz: output.baseline_frames: true)",
    )
    p.add_argument(
        "--sheet",
        nargs="?",
        type=strict_int,
        const=5,
        default=None,
        metavar="K",
        help="also write sheet.png: K (default 5) of the chosen frames in a row",
    )
    p.add_argument(
        "--plots",
        action="store_true",
        help="also write plots/*.png of report.json (timings, angle change, "
        "singularities per frame, polar vs baseline)",
    )
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing output: a DIR a polarinterp render wrote, or the "
                   ".png of MESH FIELD")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary line")
    p.set_defaults(func=run)


class _Bar:
    """A frame counter on stderr (rich), for terminals."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        self.bar = Progress(
            TextColumn("{task.description:<12}"),
            BarColumn(),
            MofNCompleteColumn(),
            console=Console(stderr=True),
            transient=True,
        )
        self.task: Any = None

    def __enter__(self) -> _Bar:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def __call__(self, what: str, k: int, total: int) -> None:
        if self.task is None:
            self.task = self.bar.add_task(what, total=total)
        self.bar.update(self.task, description=what, completed=k, total=total)


def _options(args: argparse.Namespace) -> Any:
    from polarinterp.render.camera import PRESETS, load_camera
    from polarinterp.render.glyphs import parse_glyphs
    from polarinterp.render.pictures import RenderOptions
    from polarinterp.render.spec import parse_size

    size = parse_size(args.size)
    glyphs = parse_glyphs(args.glyphs)
    if not 1 <= args.ssaa <= 4:
        raise InputError(f"--ssaa must be 1, 2, 3 or 4, got {args.ssaa}")
    w, h = size
    if max(w, h) * args.ssaa > MAX_RENDER_SIDE:  # the offscreen buffer OpenGL must allocate
        raise InputError(
            f"--size {w}x{h} with --ssaa {args.ssaa} renders {w * args.ssaa}x{h * args.ssaa} "
            f"pixels; at most {MAX_RENDER_SIDE} per side (lower --size or --ssaa)"
        )
    camera: Any = args.camera
    if camera not in PRESETS:
        if not Path(camera).exists() and not camera.lower().endswith(".json"):
            raise InputError(
                f"--camera: {camera!r} is neither a preset ({', '.join(PRESETS)}) nor a camera file"
            )
        camera = load_camera(camera)
    return RenderOptions(
        size=size,
        camera=camera,
        glyphs=glyphs,
        trajectories=bool(getattr(args, "trajectories", False)),
        ssaa=args.ssaa,
    )


def _run_mode(args: argparse.Namespace) -> int:
    from polarinterp.io.atomic import atomic_output_dir
    from polarinterp.render.animation import check_mp4
    from polarinterp.render.backend import polyscope_offscreen
    from polarinterp.render.inputs import load_run
    from polarinterp.render.pictures import render_run
    from polarinterp.render.spec import parse_frames

    outdir = Path(args.inputs[0])
    if args.frame is not None:
        raise InputError("--frame K is for MESH FIELD; a run directory takes --frames K")
    opts = _options(args)
    if not MIN_FPS <= args.fps <= MAX_FPS:  # a GIF's frame delay is 0.01–655.35 s
        raise InputError(f"--fps must be between {MIN_FPS} and {MAX_FPS:g}, got {args.fps}")
    if args.sheet is not None and args.sheet < 1:
        raise InputError(f"--sheet: the number of frames must be >= 1, got {args.sheet}")
    args.sheet = args.sheet or 0
    inp = load_run(outdir, baseline=args.baseline, report=args.plots)
    frames = parse_frames(args.frames, inp.polar.n_frames)
    if not frames:
        if not args.plots:
            raise InputError("--frames none renders nothing; add --plots (or choose frames)")
        for flag in ("gif", "mp4", "baseline", "trajectories"):
            if getattr(args, flag):
                raise InputError(f"--{flag} needs frames (--frames none was given)")
        if args.sheet:
            raise InputError("--sheet needs frames (--frames none was given)")
    if args.sheet and frames:
        _check_sheet(args, opts.size, min(args.sheet, len(frames)))
    if args.mp4:
        check_mp4()
    if frames:
        polyscope_offscreen()
    dest = Path(args.output) if args.output else outdir / "render"
    notes: list[str] = []
    t0 = time.perf_counter()
    show = not args.quiet and sys.stderr.isatty()
    from polarinterp.render.camera import PRESETS

    camera_file = [args.camera] if args.camera not in PRESETS else []
    with atomic_output_dir(dest, overwrite=args.overwrite, command="render",
                           inputs=[outdir, *camera_file]) as tmp:
        with _Bar() if show else contextlib.nullcontext() as bar:
            written = render_run(
                inp,
                tmp,
                frames,
                opts,
                baseline=args.baseline,
                gif=args.gif,
                mp4=args.mp4,
                sheet=args.sheet,
                plots=args.plots,
                fps=args.fps,
                progress=bar,
                notes=notes,
            )
    for line in notes:
        sys.stderr.write(f"polarinterp: note: {line}\n")
    if not args.quiet:
        extra = [p.name for p in written if p.suffix in (".gif", ".mp4") or p.name == "sheet.png"]
        n_plots = sum(1 for p in written if p.parent.name == "plots")
        if n_plots:
            extra.append(f"{n_plots} plots")
        sys.stderr.write(
            f"polarinterp: wrote {dest} ({len(frames)} frames"
            + (", " + ", ".join(extra) if extra else "")
            + f", {time.perf_counter() - t0:.1f} s)\n"
        )
    return 0


def _check_sheet(args: argparse.Namespace, size: tuple[int, int], k: int) -> None:
    """Refuse a contact sheet larger than :data:`MAX_SHEET_PIXELS` (its ``k`` views of
    ``size``, a row per series, are held in memory and written as one image)."""
    w, h = size
    rows = 2 if args.baseline else 1
    per = w * h * rows
    if k * per > MAX_SHEET_PIXELS:
        most = max(1, MAX_SHEET_PIXELS // per)
        raise InputError(
            f"--sheet {args.sheet}: {k} pictures of {w}x{h}{' in two rows' if rows > 1 else ''} "
            f"make a sheet of {k * per / 1e6:.0f} megapixels; at most {most} at this size "
            f"({MAX_SHEET_PIXELS / 1e6:.0f} megapixels, what image viewers and Pillow open "
            "without a decompression-bomb warning): lower --sheet or --size"
        )


def _field_mode(args: argparse.Namespace) -> int:
    from polarinterp.io.atomic import check_destination
    from polarinterp.render.backend import polyscope_offscreen
    from polarinterp.render.inputs import load_single
    from polarinterp.render.pictures import render_field

    defaults = {"frames": "all", "fps": 10.0}  # the others default to False or None
    used = [f for f in RUN_ONLY
            if getattr(args, f) is not None and getattr(args, f) is not False
            and getattr(args, f) != defaults.get(f)]  # fmt: skip
    if used:
        raise InputError(f"--{used[0]} needs a run output directory (not MESH FIELD)")
    mesh_spec, field = args.inputs
    opts = _options(args)
    dest = Path(args.output) if args.output else Path(field).with_suffix(".png")
    if dest.suffix.lower() != ".png":
        raise InputError(f"{dest}: the picture of one field is a .png file")
    check_destination(dest, overwrite=args.overwrite)  # the one rule, as design -o
    inp = load_single(mesh_spec, field, frame=args.frame)
    polyscope_offscreen()
    render_field(inp, dest, opts)
    if not args.quiet:
        last = ", the last" if args.frame is None else ""
        what = "" if inp.frame_note is None else f" ({inp.frame_note}{last})"
        sys.stderr.write(f"polarinterp: wrote {dest}{what}\n")
    return 0


def run(args: argparse.Namespace) -> int:
    """Render; exit 0, or 2 with one line on stderr for bad input or a missing backend."""
    if len(args.inputs) == 1:
        return _run_mode(args)
    if len(args.inputs) == 2:
        return _field_mode(args)
    raise InputError("give OUTDIR (a run output directory) or MESH FIELD")
