"""``polarinterp analyze MESH FIELD [--frame K] [--json]``: topology and indices of a field."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from polarinterp.cli.argtypes import strict_int


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``analyze`` subcommand."""
    p = sub.add_parser(
        "analyze",
        help="report N, χ, genus, singularities, boundary and generator indices of a field",
        description="Principal matching of a face field and its integer indices "
        "(index = I/N). MESH is an OBJ/OFF/PLY file or a built-in mesh name.",
    )
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("field", metavar="FIELD", help=".rawfield or .npz")
    p.add_argument("--frame", type=strict_int, default=None, metavar="K",
                   help="for a run's field.npz: which frame (negative counts from the end; "
                   "default: the last)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def analyze(mesh_spec: str, field_path: str, frame: int | None = None) -> dict:
    """The ``analyze --json`` object for a mesh and a field file (``frame``: of a run's
    ``field.npz``; the object's ``frame`` and ``frames`` say which was read)."""
    from polarinterp.field import field_indices
    from polarinterp.io.fields import load_field_frame
    from polarinterp.mesh import TriMesh

    mesh = TriMesh.load(mesh_spec)
    field, which, count = load_field_frame(mesh, field_path, frame=frame)
    _, idx = field_indices(mesh, field)
    return {**analyze_indices(mesh, idx), "frame": which, "frames": count}


def analyze_indices(mesh: Any, idx: Any) -> dict:
    """The ``analyze --json`` object for a mesh and the :class:`Indices` of a field."""
    out = idx.to_dict()
    out = {
        "N": out["N"],
        "chi": out["chi"],
        "genus": mesh.genus,
        "boundary_loops": mesh.n_boundary_loops,
        **{k: v for k, v in out.items() if k not in ("N", "chi")},
    }
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``analyze``; exit 0 (even when the theorem fails: that is reported, not an error)."""
    out = analyze(args.mesh, args.field, args.frame)
    if args.json:
        sys.stdout.write(json.dumps(out) + "\n")
        return 0
    w = sys.stdout.write
    if out["frame"] is not None:
        w(f"frame {out['frame']} of the {out['frames']} frames of {args.field} "
          "(--frame chooses)\n")  # fmt: skip
    w(
        f"N = {out['N']}   χ = {out['chi']}   genus = {out['genus']}   "
        f"boundary loops = {out['boundary_loops']}\n"
    )
    sings = out["singularities"]
    w(f"{len(sings)} singular interior vertices (index = I/N):\n")
    for s in sings:
        w(f"  vertex {s['vertex']:>8}  I = {s['index']:+d}\n")
    if out["boundary_indices"]:
        w("boundary loop indices: " + " ".join(f"{i:+d}" for i in out["boundary_indices"]) + "\n")
    if out["generator_indices"]:
        w("generator indices:     " + " ".join(f"{i:+d}" for i in out["generator_indices"]) + "\n")
    ok = "holds" if out["theorem_holds"] else "FAILS"
    w(f"index sum = {out['index_sum']} (N·χ = {out['N'] * out['chi']}): index theorem {ok}\n")
    return 0
