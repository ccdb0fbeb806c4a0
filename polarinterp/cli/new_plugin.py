"""``polarinterp new-plugin NAME [--stage KIND] [--backend KIND]``: a ready plugin package."""

from __future__ import annotations

import argparse
import sys

from polarinterp.records import BACKEND_KINDS, STAGE_KINDS


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``new-plugin`` subcommand."""
    p = sub.add_parser(
        "new-plugin",
        help="write a ready third-party plugin package (stage and/or backend skeleton)",
        description="Write an installable plugin package NAME (the distribution name): "
        "pyproject.toml with the 'polarinterp' entry point, README.md, src/<package>/plugin.py "
        "(the hooks and POLARINTERP_API), a stage skeleton with its options model, a backend "
        "skeleton, and tests with polarinterp's conformance kit and pytest plugin. The "
        "package works and passes the kit as generated (pip install -e DIR; pytest).",
    )
    p.add_argument("name", metavar="NAME", help="distribution name, e.g. polarinterp-greedy")
    p.add_argument("--stage", choices=STAGE_KINDS, help="write a stage implementation of KIND")
    p.add_argument("--backend", choices=BACKEND_KINDS, help="write a backend of KIND")
    p.add_argument("--heuristic", action="store_true",
                   help="the stage does not guarantee optimality (capability 'heuristic')")
    p.add_argument("--impl-name", dest="impl_name", metavar="IMPL",
                   help="implementation name (default: NAME without 'polarinterp-')")
    p.add_argument("--dir", metavar="DIR", help="where to write it (default: ./NAME)")
    p.add_argument("--force", action="store_true", help="replace a non-empty DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the package; exit 0 (2 with one line for a bad name or an existing DIR)."""
    from pathlib import Path

    from polarinterp.scaffold import PluginSpec, plan_plugin, write_plugin

    spec = PluginSpec(dist=args.name, stage=args.stage, backend=args.backend,
                      heuristic=args.heuristic, name=args.impl_name)
    target = Path(args.dir or args.name)
    write_plugin(spec, target, force=args.force)
    for rel in sorted(plan_plugin(spec)):
        sys.stdout.write(f"{target / rel}\n")
    sys.stdout.write(f"next: pip install -e '{target}[test]' && (cd {target} && pytest)\n")
    return 0
