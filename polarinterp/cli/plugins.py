"""``polarinterp plugins [--json] [--type TYPE]``: every registered backend, stage and mesh."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``plugins`` subcommand."""
    p = sub.add_parser(
        "plugins",
        help="list backends, stage implementations and meshes with their providers",
        description="Every backend, stage implementation and built-in mesh the plugin "
        "registry knows: name, kind, provider distribution and version, availability "
        "(checked without importing), capabilities and where the code is (module:Class). "
        "Plugins that failed to load are listed as 'failed'.",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.add_argument(
        "--type", choices=("backend", "stage", "mesh", "failed"), help="only this type"
    )
    p.set_defaults(func=run)


def _provider(row: dict[str, Any]) -> str:
    prov = row.get("provider") or {}
    dist = prov.get("distribution") or prov.get("plugin") or "?"
    ver = prov.get("version")
    return f"{dist} {ver}" if ver else dist


def table(rows: list[dict[str, Any]]) -> str:
    """Plain-text table of :meth:`PolarInterpPluginManager.describe` rows."""
    header = ("TYPE", "KIND", "NAME", "AVAILABLE", "PROVIDER", "CAPABILITIES", "CODE")
    lines = [header]
    for r in rows:
        if r["type"] == "failed":
            avail = "failed"
        elif r["available"]:
            avail = "yes"
        else:
            avail = f"no ({r['install']})" if r.get("install") else "no"
        lines.append((
            r["type"], r["kind"] or "-", r["name"], avail, _provider(r),
            ",".join(r.get("capabilities") or []) or "-", r.get("code") or "-",
        ))
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(header))]
    out = ["  ".join(str(c).ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
           for line in lines]
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    """List the plugins; exit 0."""
    import warnings

    from polarinterp.registry import PluginLoadWarning, get_plugin_manager

    with warnings.catch_warnings():
        # failed plugins are listed as rows; no need to warn about them as well
        warnings.simplefilter("ignore", PluginLoadWarning)
        pm = get_plugin_manager()
        rows = pm.describe()
    if args.type:
        rows = [r for r in rows if r["type"] == args.type]
    if args.json:
        for r in rows:
            r.pop("options_schema", None)
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(table(rows) + "\n")
    return 0
