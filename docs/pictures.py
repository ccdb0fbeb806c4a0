"""Regenerate the README's pictures: contact sheets of runs, polar above linear baseline.

Usage::

    python docs/pictures.py            # docs/images/example.png (+ bumpy.png with shared/)

``example.png`` is the built-in example (``polarinterp run --example``): eight +1/4
singularities of a 4-RoSy on an icosphere moving to the smoothest field's. ``bumpy.png``
is ``configs/bumpy.yaml`` on the shared ``bumpy.off`` (Directional's 4-RoSy to a designed
field), written when the shared meshes are found (``$POLARINTERP_SHARED/meshes`` or
``../shared/meshes`` beside the repository); its baseline row shows the spurious
singularities the linear blend creates half-way.

Each sheet is rendered offscreen with polyscope (the ``render`` extra and EGL), five
frames evenly spaced, and stored as a 256-colour PNG (the palette colours kept) so each
file stays well under 300 KB.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"
PANEL = (440, 420)
FRAMES = 5
MAX_BYTES = 300_000


def shared_meshes() -> Path | None:
    """``$POLARINTERP_SHARED/meshes`` or ``../shared/meshes``, when it exists."""
    root = os.environ.get("POLARINTERP_SHARED")
    p = Path(root) / "meshes" if root else ROOT.parent / "shared" / "meshes"
    return p if p.is_dir() else None


def run(config, out: Path) -> Path:
    """Run ``config`` into ``out`` with the baseline's frames."""
    from polarinterp.io.atomic import atomic_output_dir
    from polarinterp.run import run_config, write_outputs

    res = run_config(config)
    with atomic_output_dir(out) as tmp:
        write_outputs(res, tmp, baseline_frames=True)
    return out


def best_view(inp, frames):
    """The fitted camera, among 14 axis and diagonal views, that sees most singularities.

    (A choice for these pictures; ``render --camera auto`` depends on the mesh only.)
    """
    import itertools

    import numpy as np

    from polarinterp.render.camera import fit_camera
    from polarinterp.render.scene import vertex_normals

    V, F = inp.mesh.V, inp.mesh.F
    vn = vertex_normals(V, F)
    sings = [
        v
        for s in (inp.polar, inp.baseline)
        for k in frames
        for v in s.singularities(inp.mesh, k)[0]
    ]
    dirs = [d for d in itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, d)) in (1, 3)]
    best, score = None, -1.0
    for d in dirs:
        cam = fit_camera(V, PANEL[0], PANEL[1], direction=np.asarray(d, dtype=float))
        to_eye = np.asarray(cam.eye) - V[sings]
        facing = np.einsum("ij,ij->i", vn[sings], to_eye) / np.linalg.norm(to_eye, axis=1)
        s = float(np.sum(facing > 0.3)) + 1e-3 * d[1]  # ties: from above
        if s > score:
            best, score = cam, s
    return best


def sheet(outdir: Path, path: Path) -> None:
    """Render the contact sheet of a run into ``path`` (256 colours)."""
    from polarinterp.io.atomic import atomic_write_path
    from polarinterp.render import Renderer, RenderOptions, load_run
    from polarinterp.render.animation import palette_for, palettize
    from polarinterp.render.palette import BACKGROUND, GLYPH, TEXT, index_color
    from polarinterp.render.sheet import sheet_frames

    inp = load_run(outdir, baseline=True)
    frames = sheet_frames(range(inp.polar.n_frames), FRAMES)
    cam = best_view(inp, frames)
    r = Renderer(inp, RenderOptions(size=PANEL, camera=cam), frames, baseline=True)
    try:
        img = r.sheet(frames)
    finally:
        r.close()
    keep = [BACKGROUND, GLYPH, TEXT] + [index_color(i) for i in sorted(r.legend)]
    out = palettize(img, palette_for(img, keep), keep)
    with atomic_write_path(path) as tmp:
        out.save(tmp, format="PNG", optimize=True)
    size = path.stat().st_size
    print(f"wrote {path.relative_to(ROOT)} ({img.width}x{img.height}, {size / 1000:.0f} KB)")
    if size > MAX_BYTES:
        raise SystemExit(f"{path}: {size} bytes, more than {MAX_BYTES}: use a smaller PANEL")


def main() -> int:
    import yaml

    from polarinterp.config.load import parse_config
    from polarinterp.run.example import example_config

    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        sheet(run(example_config(), Path(tmp) / "example"), IMAGES / "example.png")
        shared = shared_meshes()
        if shared is None:
            print("shared meshes not found: bumpy.png not regenerated", file=sys.stderr)
            return 0
        data = yaml.safe_load((ROOT / "configs" / "bumpy.yaml").read_text())
        data["mesh"] = str(shared / "bumpy.off")
        data["keyframes"][0]["rawfield"] = str(shared / "bumpy.rawfield")
        cfg = parse_config(data, source=str(ROOT / "configs" / "bumpy.yaml"))
        sheet(run(cfg, Path(tmp) / "bumpy"), IMAGES / "bumpy.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
