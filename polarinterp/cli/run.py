"""``polarinterp run CONFIG -o OUTDIR [--rawfield] [--baseline-frames] [--profile] [--quiet]
[--overwrite]`` (or ``--example`` instead of ``CONFIG``).

The run streams into the temporary output directory (``run_config(..., output=tmp)``:
every frame is written as soon as it is final) which is renamed at the end. With
``--profile`` the whole command after start-up is profiled into ``OUTDIR/profile.html``
(pyinstrument, the ``profile`` extra) or, without pyinstrument, ``OUTDIR/profile.txt``
(a cProfile table by cumulative time).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from polarinterp.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    p = sub.add_parser(
        "run",
        help="interpolate keyframes as a YAML config says; write field.npz, "
        "singularities.json, report.json",
        description="Run the interpolation pipeline of CONFIG (or the built-in example "
        "with --example) and write OUTDIR/field.npz, OUTDIR/singularities.json and "
        "OUTDIR/report.json (and OUTDIR/frames/*.rawfield with --rawfield). The output is "
        "written to a temporary directory and renamed at the end, so a failed run leaves "
        "no OUTDIR. Bad input prints one line and exits with status 2.",
    )
    p.add_argument("config", metavar="CONFIG", nargs="?", help="YAML run config")
    p.add_argument(
        "--example",
        action="store_true",
        help="run the built-in example (no files needed) instead of CONFIG",
    )
    p.add_argument("-o", "--output", metavar="OUTDIR", required=True, help="output directory")
    p.add_argument(
        "--rawfield",
        action="store_true",
        help="also write OUTDIR/frames/frame_NNNN.rawfield (Directional)",
    )
    p.add_argument(
        "--baseline-frames",
        action="store_true",
        help="also write OUTDIR/baseline.npz, the linear baseline's frames (render --baseline)",
    )
    p.add_argument(
        "--profile",
        action="store_true",
        help="also write OUTDIR/profile.html (pyinstrument, pip install 'polarinterp[profile]') "
        "or, without pyinstrument, OUTDIR/profile.txt (cProfile): where the time goes",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing non-empty OUTDIR (only once the run succeeded)",
    )
    p.set_defaults(func=run)


class RichProgress:
    """Progress per stage and per frame on stderr with ``rich``."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        self.console = Console(stderr=True)
        self.bar = Progress(
            TextColumn("{task.description:<36}"),
            BarColumn(),
            MofNCompleteColumn(),
            console=self.console,
            transient=False,
        )
        self.stages_task: Any = None
        self.frames_task: Any = None
        self.frames_total = 1

    def __enter__(self) -> RichProgress:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def start(self, total_stage_calls: int, n_frames: int) -> None:
        """Create the stage and frame bars."""
        self.frames_total = n_frames
        self.stages_task = self.bar.add_task("stages", total=max(total_stage_calls, 1))
        self.frames_task = self.bar.add_task("frames", total=n_frames)

    def stage(self, stage: str, name: str, segment: int) -> None:
        """Show the running stage."""
        if self.stages_task is not None:
            self.bar.update(self.stages_task, description=f"{stage} '{name}' (segment {segment})")

    def stage_done(self, stage: str, name: str, segment: int, seconds: float) -> None:
        """Advance the stage bar."""
        if self.stages_task is not None:
            self.bar.advance(self.stages_task)
            self.console.print(
                f"{stage:<22} {name:<10} segment {segment}  {seconds:8.3f} s", highlight=False
            )

    def frame(self, what: str, k: int, total: int) -> None:
        """Advance the frame bar."""
        if self.frames_task is not None:
            self.bar.update(
                self.frames_task, description=f"frames: {what}", completed=k, total=total
            )

    def message(self, text: str) -> None:
        """A setup step."""
        self.console.print(f"setting up: {text}", highlight=False)


def _one_line(err: Exception) -> str:
    from polarinterp.config import ConfigValidationError

    if isinstance(err, ConfigValidationError):
        issues = [str(i) for i in err.issues]
        more = f" (and {len(issues) - 1} more; see polarinterp validate)" if len(issues) > 1 else ""
        return (issues[0] if issues else str(err)).replace("\n", " ") + more
    return str(err).replace("\n", " ")


class Profile:
    """The ``--profile`` profiler: pyinstrument when installed, else cProfile."""

    def __init__(self) -> None:
        try:
            from pyinstrument import Profiler
        except ImportError:
            import cProfile

            self.kind, self.prof = "cprofile", cProfile.Profile()
        else:
            self.kind, self.prof = "pyinstrument", Profiler()

    def __enter__(self) -> Profile:
        if self.kind == "pyinstrument":
            self.prof.start()
        else:
            self.prof.enable()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.kind == "pyinstrument":
            self.prof.stop()
        else:
            self.prof.disable()

    def write(self, directory: Path) -> Path:
        """``directory/profile.html`` or ``directory/profile.txt``."""
        if self.kind == "pyinstrument":
            path = directory / "profile.html"
            path.write_text(self.prof.output_html(), encoding="utf-8")
            return path
        import io
        import pstats

        buf = io.StringIO()
        buf.write(
            "polarinterp run --profile: cProfile, sorted by cumulative time (install "
            "pyinstrument, pip install 'polarinterp[profile]', for profile.html)\n\n"
        )
        pstats.Stats(self.prof, stream=buf).sort_stats("cumulative").print_stats(80)
        path = directory / "profile.txt"
        path.write_text(buf.getvalue(), encoding="utf-8")
        return path


def run(args: argparse.Namespace) -> int:
    """Run; exit 0 on success, 2 on bad input (one line on stderr)."""
    import time
    from contextlib import nullcontext

    from polarinterp.run.timing import process_age

    started = process_age() if getattr(args, "fresh_process", False) else None
    t_imports = time.perf_counter()
    from polarinterp.config import ConfigValidationError, load_config
    from polarinterp.errors import PolarInterpError
    from polarinterp.io.atomic import atomic_output_dir
    from polarinterp.run import run_config
    from polarinterp.run.example import example_config

    startup = {} if started is None else {"process": started}
    startup["imports"] = time.perf_counter() - t_imports
    if args.example == (args.config is not None):
        raise InputError("give either CONFIG or --example")
    try:
        cfg = example_config() if args.example else load_config(args.config)
        show = not args.quiet and sys.stderr.isatty()
        progress = RichProgress() if show else None
        profile = Profile() if args.profile else None
        inputs = [] if args.example else [args.config, cfg.mesh.path] + [
            p for k in cfg.keyframes for p in (k.rawfield, k.npz)]  # never deleted by -o
        with (
            atomic_output_dir(args.output, overwrite=args.overwrite, command="run",
                              inputs=[p for p in inputs if p is not None]) as tmp,
            progress or nullcontext(),
        ):
            with profile or nullcontext():
                res = run_config(
                    cfg,
                    progress=progress,
                    output=tmp,
                    rawfield=args.rawfield or None,
                    baseline_frames=args.baseline_frames or None,
                    startup=startup,
                )
            if profile is not None:
                profile.write(Path(tmp))
    except ConfigValidationError as err:
        raise InputError(_one_line(err)) from None
    except PolarInterpError as err:
        if "\n" in str(err):
            raise type(err)(_one_line(err)) from None
        raise
    from polarinterp.run.metrics import forced_change_note
    from polarinterp.run.report import run_warnings

    for line in run_warnings(res):  # also in report.json; printed even with --quiet
        sys.stderr.write(f"polarinterp: warning: {line}\n")
    note = forced_change_note(res.metrics)  # report.json: forced_generator_changes
    if note is not None:
        sys.stderr.write(f"polarinterp: note: {note}\n")
    if not args.quiet:
        m = res.metrics
        linear = res.resolved is not None and res.resolved.pipeline == "linear"
        match = ("linear pipeline, nothing prescribed" if linear
                 else f"singularities match: {m.get('singularities_match')}")  # fmt: skip
        sys.stderr.write(
            f"polarinterp: wrote {args.output} ({res.n_frames} frames, "
            f"{res.wall_time:.2f} s after start-up; {match})\n"
        )
    return 0
