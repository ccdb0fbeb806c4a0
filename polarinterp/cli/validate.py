"""``polarinterp validate CONFIG…``: check run configs against the installed plugins."""

from __future__ import annotations

import argparse
import json
import sys


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``validate`` subcommand."""
    p = sub.add_parser(
        "validate",
        help="check YAML run configs (names, options, capabilities, files)",
        description="Load and resolve each CONFIG against the installed plugins, then "
        "build its mesh and check its keyframes and memory needs against it (everything "
        "'run' checks before solving; --no-files skips this). Every problem is printed "
        "on its own line as 'FILE: KEY.PATH: cause — suggestion'. Exit status 0 if all "
        "configs are valid, 2 otherwise.",
    )
    p.add_argument("configs", metavar="CONFIG", nargs="+")
    p.add_argument("--json", action="store_true",
                   help="print {file: [issues]} as JSON instead of lines")
    p.add_argument("--resolved", action="store_true",
                   help="print each valid config fully resolved (JSON)")
    p.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    p.add_argument(
        "--no-files",
        action="store_true",
        help="skip building the mesh and reading keyframe files (names and options only)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Validate; exit 0 if every config is valid, else 2."""
    import warnings

    from polarinterp.config import ConfigValidationError, load_config, resolve
    from polarinterp.registry import PluginLoadWarning, get_plugin_manager
    from polarinterp.run.preflight import preflight_config

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PluginLoadWarning)
        pm = get_plugin_manager()
        pm.backends(), pm.stages(), pm.meshes()  # collect now, so failures warn here
    for w in caught:
        if issubclass(w.category, PluginLoadWarning):
            sys.stderr.write(f"polarinterp: warning: {w.message}\n")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    report: dict[str, list[str]] = {}
    resolved: dict[str, object] = {}
    for path in args.configs:
        try:
            r = resolve(load_config(path), pm)
        except ConfigValidationError as err:
            report[path] = [str(i) for i in err.issues]
            continue
        report[path] = [str(i) for i in ([] if args.no_files else preflight_config(r, pm))]
        if not report[path]:
            resolved[path] = r.model_dump(mode="json")
    bad = any(report.values())
    if args.json:
        json.dump({"valid": not bad, "files": report}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for path, issues in report.items():  # in argument order, stdout and stderr
            for line in issues:
                sys.stderr.write(line + "\n")
            if not issues and not args.quiet:
                sys.stdout.write(f"{path}: ok\n")
                sys.stdout.flush()
    if args.resolved and resolved and not args.json:
        json.dump(resolved, sys.stdout, indent=2)
        sys.stdout.write("\n")
    return 2 if bad else 0
