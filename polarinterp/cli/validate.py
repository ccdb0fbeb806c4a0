"""``polarinterp validate CONFIG…``: check run configs and study files against the installed
plugins (a file with ``axes:`` or ``base:`` at the top is a study: every cell is resolved)."""

from __future__ import annotations

import argparse
import json
import sys


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``validate`` subcommand."""
    p = sub.add_parser(
        "validate",
        help="check YAML run configs and study files (names, options, capabilities, files)",
        description="Load and resolve each CONFIG against the installed plugins, then "
        "build its mesh and check its keyframes and memory needs against it (everything "
        "'run' checks before solving; --no-files skips this). A study file (top-level "
        "'axes' or 'base') has every cell resolved. Every problem is printed on its own "
        "line as 'FILE: KEY.PATH: cause — suggestion'. Exit status 0 if all files are "
        "valid, 2 otherwise.",
    )
    p.add_argument("configs", metavar="CONFIG", nargs="+")
    p.add_argument("--json", action="store_true",
                   help="print {file: [issues]} as JSON instead of lines")
    p.add_argument("--resolved", action="store_true",
                   help="print each valid config fully resolved (JSON; for a study: its "
                   "cells with their values and fingerprints)")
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

    from polarinterp.cli import printable
    from polarinterp.config import ConfigValidationError
    from polarinterp.registry import PluginLoadWarning, get_plugin_manager

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PluginLoadWarning)
        pm = get_plugin_manager()
        pm.backends(), pm.stages(), pm.meshes()  # collect now, so failures warn here
    for w in caught:
        if issubclass(w.category, PluginLoadWarning):
            sys.stderr.write(f"polarinterp: warning: {printable(str(w.message))}\n")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    report: dict[str, list[str]] = {}
    resolved: dict[str, object] = {}
    for path in args.configs:
        try:
            resolved[path], report[path] = _check(path, pm, files=not args.no_files)
        except ConfigValidationError as err:
            report[path] = [str(i) for i in err.issues]
        if report[path]:
            resolved.pop(path, None)
    bad = any(report.values())
    if args.json:
        json.dump({"valid": not bad, "files": report}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for path, issues in report.items():  # in argument order, stdout and stderr
            for line in issues:
                sys.stderr.write(printable(line) + "\n")
            if not issues and not args.quiet:
                skipped = (resolved.get(path) or {}).get("skipped") or []  # a study's
                note = "" if not skipped else (
                    f" ({len(skipped)} cells will be skipped: {skipped[0]['why']}"
                    + (", …" if len(skipped) > 1 else "") + "; --resolved lists them)")
                # with --resolved the JSON is stdout's alone (parseable as it is)
                out = sys.stderr if args.resolved else sys.stdout
                out.write(f"{path}: ok{note}\n")
                out.flush()
    if args.resolved and resolved and not args.json:
        json.dump(resolved, sys.stdout, indent=2)
        sys.stdout.write("\n")
    return 2 if bad else 0


def _check(path: str, pm: object, *, files: bool) -> tuple[object, list[str]]:
    """The resolved config of a run config, or the resolved cells of a study file, and the
    problems ``run`` would find before solving (run configs with ``files``: the mesh is
    built and the keyframes are read or designed against it)."""
    from polarinterp.config import load_config, resolve
    from polarinterp.run.preflight import preflight_config
    from polarinterp.study import is_study_file, load_study

    if is_study_file(path):
        study = load_study(path, pm)  # type: ignore[arg-type]
        problems: list[str] = []
        if files:  # every cell as run checks it before solving (meshes built once)
            meshes: dict[str, object] = {}
            for c in study.cells:
                for issue in preflight_config(c.resolved, pm, meshes):
                    where = f"{issue.path}: " if issue.path else ""
                    problems.append(f"{path}: cell {c.index} ({c.label()}): {where}"
                                    f"{issue.message}")  # fmt: skip
        return {
            "study": study.name,
            "cells": [{"cell": c.index, "values": c.values, "fingerprint": c.fingerprint}
                      for c in study.cells],
            "skipped": [{"values": v, "why": why} for v, why in study.skipped],
        }, problems
    r = resolve(load_config(path), pm)  # type: ignore[arg-type]
    issues = [str(i) for i in preflight_config(r, pm)] if files else []
    return r.model_dump(mode="json"), issues
