"""``polarinterp plugins [--json] [--type TYPE] [--check]``: every backend, stage and mesh.

Plugins that failed (import error, refused plugin API or hooks, a registration hook that
raised) are rows of type ``failed`` with the reason in the ``REASON`` column (``reason``
in ``--json``); ``--check`` makes their presence exit status 1.
"""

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
        "Plugins that failed to load or were refused are listed as 'failed', with the "
        "reason.",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.add_argument(
        "--type", choices=("backend", "stage", "mesh", "failed"), help="only this type"
    )
    p.add_argument("--check", action="store_true",
                   help="exit with status 1 if any plugin failed (for CI)")
    p.set_defaults(func=run)


def _provider(row: dict[str, Any]) -> str:
    prov = row.get("provider") or {}
    dist = prov.get("distribution") or prov.get("plugin") or "?"
    ver = prov.get("version")
    return f"{dist} {ver}" if ver else dist


def _backends(row: dict[str, Any]) -> str:
    """A stage's backends: ``kind(needed capabilities)``, then the run-wide kinds it uses."""
    kinds = []
    if row.get("backend_kind"):
        need = ",".join(row.get("required_capabilities") or [])
        kinds.append(f"{row['backend_kind']}({need})" if need else row["backend_kind"])
    text = "".join([*kinds, *(f"+{k}" for k in row.get("uses") or [])])
    return text or "-"


def table(rows: list[dict[str, Any]]) -> str:
    """Plain-text table of :meth:`PolarInterpPluginManager.describe` rows."""
    header = ("TYPE", "KIND", "NAME", "DEFAULT", "AVAILABLE", "PROVIDER", "CAPABILITIES",
              "BACKENDS", "CODE", "REASON")
    lines = [header]
    for r in rows:
        reason = ""
        if r["type"] == "failed":
            avail = "failed"
            reason = f"{r.get('phase', 'import')}: {r.get('error') or r.get('description')}"
        elif r["available"]:
            avail = "yes"
        else:
            avail = f"no ({r['install']})" if r.get("install") else "no"
        lines.append((
            r["type"], r["kind"] or "-", r["name"], "yes" if r.get("default") else "-", avail,
            _provider(r),
            ",".join(r.get("capabilities") or []) or "-", _backends(r), r.get("code") or "-",
            reason,
        ))
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(header))]
    out = ["  ".join(str(c).ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
           for line in lines]
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    """List the plugins; exit 0 (1 with ``--check`` when a plugin failed)."""
    import warnings

    from polarinterp.registry import PluginLoadWarning, get_plugin_manager

    with warnings.catch_warnings():
        # failed plugins are listed as rows; no need to warn about them as well
        warnings.simplefilter("ignore", PluginLoadWarning)
        pm = get_plugin_manager()
        rows = pm.describe()
    failed = [r for r in rows if r["type"] == "failed"]
    if args.type:
        rows = [r for r in rows if r["type"] == args.type]
    if args.json:
        for r in rows:
            r.pop("options_schema", None)
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(table(rows) + "\n")
    if args.check and failed:
        for r in failed:
            sys.stderr.write(f"polarinterp: error: {r['reason']}\n")
        return 1
    return 0
