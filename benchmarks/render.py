"""Benchmark: ``polarinterp render`` of 51 frames of the beetle (38k faces), offscreen.

Runs the pipeline once (beetle, N = 4, 50 intervals, with the baseline's frames), then
times ``polarinterp render`` in fresh processes (Python start, polyscope/EGL start,
reading the run, every frame drawn, captioned and written):

* ``frames``: 51 PNGs at 1280×960 (the target: under 30 s);
* ``frames + gif``: the same and ``animation.gif``;
* ``baseline``: 51 side-by-side frames (2560×960; the baseline's singularities are
  recomputed per frame by principal matching).

and, in this process, where the time of one frame goes (scene update, polyscope draw
and read-back, caption, PNG). The machine is shared: the load average before each case
is reported, each case runs ``--repeat`` times (default 2) and the fastest is kept.
Writes ``benchmarks/results/render.md``.

Usage::

    python benchmarks/render.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def shared_meshes() -> Path | None:
    """``$POLARINTERP_SHARED/meshes`` or ``../shared/meshes``, when it exists."""
    root = os.environ.get("POLARINTERP_SHARED")
    p = Path(root) / "meshes" if root else ROOT.parent / "shared" / "meshes"
    return p if p.is_dir() else None


CONFIG = """\
mesh: {mesh}
N: 4
frames: 50
keyframes:
  - design: {{method: smoothest}}
  - design: {{method: smoothest, constraints: [{{face: 0, angle: 0.7}}]}}
output: {{baseline: true, baseline_frames: true}}
"""


def gl_renderer() -> str:
    """Polyscope's OpenGL line (``Mesa …``), from a fresh process."""
    code = "import polyscope as ps; ps.set_allow_headless_backends(True); ps.init('openGL3_egl')"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    for line in (proc.stdout + proc.stderr).splitlines():
        if "Loaded openGL version" in line:
            return line.split("Loaded openGL version:")[-1].strip()
    return "unknown"


def timed(argv: list[str]) -> tuple[float, float]:
    """Wall and CPU (user + sys of the child) seconds of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def breakdown(run: Path, n: int = 10) -> dict[str, float]:
    """Mean seconds per frame of each step, over ``n`` frames, in this process."""
    from polarinterp.render.inputs import load_run
    from polarinterp.render.pictures import Renderer, RenderOptions, _save_png

    t = time.perf_counter()
    inp = load_run(run)
    out = {"load run (once)": time.perf_counter() - t}
    t = time.perf_counter()
    r = Renderer(inp, RenderOptions(), list(range(n)))
    out["scene setup (once)"] = time.perf_counter() - t
    out["glyph faces"] = float(len(r.scene.layout.faces))
    steps = {"update scene": 0.0, "draw + read back": 0.0, "caption": 0.0, "PNG": 0.0}
    s = inp.polar
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n):
            t = time.perf_counter()
            sings, loops = s.singularities(inp.mesh, k)
            r.scene.update(s.vectors[k], s.magnitudes[k], sings, loops)
            steps["update scene"] += time.perf_counter() - t
            t = time.perf_counter()
            view = r.scene.screenshot()
            steps["draw + read back"] += time.perf_counter() - t
            t = time.perf_counter()
            img = r.picture(k, [view])
            steps["caption"] += time.perf_counter() - t
            t = time.perf_counter()
            _save_png(img, Path(tmp) / "f.png")
            steps["PNG"] += time.perf_counter() - t
    r.close()
    out.update({f"{k} (per frame)": v / n for k, v in steps.items()})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "render.md"))
    args = ap.parse_args()
    shared = shared_meshes()
    if shared is None or not (shared / "beetle.off").is_file():
        print("beetle.off not found (set POLARINTERP_SHARED)", file=sys.stderr)
        return 2
    exe = [sys.executable, "-m", "polarinterp"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "beetle.yaml"
        cfg.write_text(CONFIG.format(mesh=shared / "beetle.off"))
        run = Path(tmp) / "run"
        t = time.perf_counter()
        subprocess.run([*exe, "run", str(cfg), "-o", str(run), "-q"], check=True)
        t_run = time.perf_counter() - t
        cases = [
            ("frames (51 PNG, 1280×960)", []),
            ("frames + gif", ["--gif"]),
            ("baseline (51 PNG, 2 × 1280×960)", ["--baseline"]),
        ]
        for name, extra in cases:
            best = None
            for _ in range(args.repeat):
                load = os.getloadavg()[0]
                dest = Path(tmp) / "pics"
                shutil.rmtree(dest, ignore_errors=True)
                wall, cpu = timed([*exe, "render", str(run), "-o", str(dest), "-q", *extra])
                if best is None or wall < best[0]:
                    best = (wall, cpu, load)
            rows.append((name, *best))
            print(
                f"{name}: {best[0]:.1f} s wall, {best[1]:.1f} s CPU (load {best[2]:.1f})",
                flush=True,
            )
        parts = breakdown(run)
    lines = [
        "# Render benchmark: 51 frames of the beetle",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} cores, OpenGL {gl_renderer()} (EGL, offscreen). "
        "Command: `python benchmarks/render.py`.",
        "",
        f"Run: beetle.off (38656 faces, 11 boundary loops), N = 4, 50 intervals, smoothest "
        f"to smoothest with a constraint, baseline frames stored; `polarinterp run` took "
        f"{t_run:.1f} s (not part of the render times).",
        "",
        "`polarinterp render` in a fresh process, default options (auto camera, glyph "
        f"density, SSAA 2); fastest of {args.repeat}. The machine is shared: 'load' is the "
        "1-minute load average just before the case (2 cores; CPU is user + sys of the "
        "process, Mesa's llvmpipe threads included).",
        "",
        "| case | wall (s) | CPU (s) | load |",
        "|---|---|---|---|",
    ]
    for name, wall, cpu, load in rows:
        lines.append(f"| {name} | {wall:.1f} | {cpu:.1f} | {load:.1f} |")
    lines += [
        "",
        "Where the time of a frame goes (this process, mean of 10 frames):",
        "",
        "| step | seconds |",
        "|---|---|",
    ]
    for k, v in parts.items():
        lines.append(f"| {k} | {v:.0f} |" if k == "glyph faces" else f"| {k} | {v:.3f} |")
    lines += ["", "Target: 51 frames of the beetle in under 30 s (the `frames` case)."]
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
