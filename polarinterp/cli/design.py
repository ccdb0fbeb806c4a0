"""``polarinterp design MESH --N N (--singularity V:I … | --smoothest) -o OUT``.

Flags: ``--json`` (the ``analyze --json`` keys plus the output and the correction),
``--overwrite``.

An existing OUT is refused unless ``--overwrite`` (the rule ``run -o`` follows), checked
before designing and again before the atomic rename.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from polarinterp.cli.argtypes import strict_float, strict_int
from polarinterp.errors import InputError


def _pair(kind: str, value_type: type = int):
    def parse(text: str) -> tuple[int, float]:
        key, sep, val = text.partition(":")
        try:
            if not sep:
                raise ValueError
            # strictly ASCII decimal: Python reads 1_0 as 10 and "٤" as 4
            return strict_int(key), (strict_float if value_type is float else strict_int)(val)
        except (ValueError, argparse.ArgumentTypeError):
            raise argparse.ArgumentTypeError(
                f"{kind} must look like ID:{'ANGLE' if value_type is float else 'INDEX'}, "
                f"got {text!r}"
            ) from None

    return parse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``design`` subcommand."""
    p = sub.add_parser(
        "design",
        help="design a keyframe field: prescribed singularities, or the smoothest field",
        description="Design an N-RoSy keyframe. With --singularity (and optionally "
        "--boundary/--generator) the smoothest field with exactly those indices "
        "(index = I/N) is built; loop and generator indices not given are chosen by the "
        "tool and reported. Where the smooth design would rotate by π/N or more across "
        "an edge (principal matching would see other indices), the smallest correction "
        "is applied and its size reported; indices no field on the mesh can carry are "
        "refused, naming the vertex and why. With --smoothest, the Knöppel et al. 2013 "
        "smoothest field, optionally with --align FACE:ANGLE constraints (radians in the "
        "face basis).",
    )
    p.add_argument("mesh", metavar="MESH", help="OBJ/OFF/PLY file or built-in mesh name")
    p.add_argument("--N", type=strict_int, required=True, help="symmetry order (1, 2, 4, …)")
    p.add_argument(
        "--singularity",
        action="append",
        default=[],
        type=_pair("--singularity"),
        metavar="VERTEX:INDEX",
        help="interior vertex and integer index numerator",
    )
    p.add_argument(
        "--boundary",
        action="append",
        default=[],
        type=_pair("--boundary"),
        metavar="LOOP:INDEX",
        help="boundary-loop index numerator (loop order)",
    )
    p.add_argument(
        "--generator",
        action="append",
        default=[],
        type=_pair("--generator"),
        metavar="CYCLE:INDEX",
        help="generator-cycle index numerator",
    )
    p.add_argument("--smoothest", action="store_true", help="smoothest field (Knöppel 2013)")
    p.add_argument(
        "--align",
        action="append",
        default=[],
        type=_pair("--align", float),
        metavar="FACE:ANGLE",
        help="with --smoothest: fix a face's direction",
    )
    p.add_argument("--seed", type=strict_int, default=0, help="random start of --smoothest")
    p.add_argument(
        "--theta0",
        type=strict_float,
        default=0.0,
        help="angle of the field in face 0 (prescribed-singularity mode)",
    )
    p.add_argument(
        "--no-legalize",
        dest="legalize",
        action="store_false",
        help="prescribed-singularity mode: no correction (refused if principal matching "
        "would see other indices)",
    )
    p.add_argument(
        "--margin",
        type=strict_float,
        default=None,
        help="corrected edges end at ≤ (1 − MARGIN)·π/N (0 < MARGIN < 1; default 0.05)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object: the analyze --json keys of the written field, the "
        "output path, chosen indices and the correction",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT",
        help="output .rawfield or .npz (written atomically; an existing file needs --overwrite)",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing OUT (refused otherwise)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=run)


def _mapping(pairs: list[tuple[int, int]], what: str) -> dict[int, int]:
    out: dict[int, int] = {}
    for k, v in pairs:
        if k in out:
            raise InputError(f"{what} {k} is given twice")
        out[k] = v
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``design``."""
    from polarinterp.field import field_indices
    from polarinterp.field.design import design_from_indices, design_smoothest
    from polarinterp.io.atomic import check_destination
    from polarinterp.io.fields import check_field_path, save_field
    from polarinterp.mesh import TriMesh

    if args.smoothest and (args.singularity or args.boundary or args.generator):
        raise InputError("--smoothest cannot be combined with --singularity/--boundary/--generator")
    if args.align and not args.smoothest:
        raise InputError("--align needs --smoothest")
    if not all(math.isfinite(a) for _, a in args.align):
        raise InputError("--align angles must be finite")
    if args.smoothest and (not args.legalize or args.margin is not None):
        raise InputError("--no-legalize and --margin need --singularity mode, not --smoothest")
    margin = 0.05 if args.margin is None else args.margin
    if not 0.0 < margin < 1.0:
        raise InputError(f"--margin must be in (0, 1), got {margin}")
    check_field_path(args.output)  # before any work: format, and the overwrite rule
    check_destination(args.output, overwrite=args.overwrite)
    mesh = TriMesh.load(args.mesh)
    say = (lambda s: None) if args.quiet else (lambda s: sys.stderr.write(s + "\n"))
    extra: dict = {"output": str(args.output), "method": "smoothest" if args.smoothest else
                   "prescribed"}  # fmt: skip
    if args.smoothest:
        field = design_smoothest(mesh, args.N, _mapping(args.align, "--align face"), seed=args.seed,
                                 label="--align")
        _, idx = field_indices(mesh, field)
    else:
        res = design_from_indices(
            mesh,
            args.N,
            _mapping(args.singularity, "--singularity vertex"),
            boundary=_mapping(args.boundary, "--boundary loop"),
            generators=_mapping(args.generator, "--generator"),
            theta0=args.theta0,
            legalize=args.legalize,
            margin=margin,
        )
        field, idx = res.field, res.indices
        extra["chosen_boundary"] = list(res.chosen_boundary)
        extra["chosen_generators"] = list(res.chosen_generators)
        extra["correction"] = res.correction.to_dict()
        say("correction: " + res.correction.summary())
        if res.chosen_boundary:
            say(
                "chosen boundary-loop indices: "
                + ", ".join(f"loop {b}: {int(idx.boundary[b]):+d}" for b in res.chosen_boundary)
            )
        if res.chosen_generators:
            say(
                "chosen generator indices: "
                + ", ".join(f"cycle {c}: {int(idx.generator[c]):+d}" for c in res.chosen_generators)
            )
    save_field(mesh, field, args.output, overwrite=args.overwrite)
    if args.json:
        from polarinterp.cli.analyze import analyze_indices

        sys.stdout.write(json.dumps({**analyze_indices(mesh, idx), **extra}) + "\n")
    say(
        f"polarinterp: wrote {args.output}: N={args.N}, {len(idx.singularities())} singularities, "
        f"index sum {idx.index_sum} = N·χ = {args.N * mesh.chi}"
    )
    return 0
