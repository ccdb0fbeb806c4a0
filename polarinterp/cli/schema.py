"""``polarinterp schema``: JSON Schema of the run config."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``schema`` subcommand."""
    p = sub.add_parser(
        "schema",
        help="print the JSON Schema of run configs",
        description="JSON Schema (draft 2020-12) of the YAML run config. With --plugins, "
        "the options schema of every installed stage implementation, backend and "
        "built-in mesh is added under 'x-polarinterp-options', each option with its "
        "description (pydantic Field(description=...), else the options model's numpydoc "
        "Attributes section).",
    )
    p.add_argument("--plugins", action="store_true",
                   help="add the installed implementations' options schemas")
    p.add_argument("--resolved", action="store_true",
                   help="schema of the resolved config (report.json) instead")
    p.set_defaults(func=run)


def schema(*, plugins: bool = False, resolved: bool = False) -> dict[str, Any]:
    """The JSON Schema dict that ``polarinterp schema`` prints."""
    from polarinterp.config import ResolvedConfig, RunConfig

    model = ResolvedConfig if resolved else RunConfig
    out: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        **model.model_json_schema(),
    }
    if plugins:
        from polarinterp.options import options_schema
        from polarinterp.registry import get_plugin_manager

        pm = get_plugin_manager()
        extra: dict[str, Any] = {"stages": {}, "backends": {}, "meshes": {}}
        for s in pm.stages():
            extra["stages"].setdefault(s.stage, {})[s.name] = options_schema(s.options_model)
        for b in pm.backends():
            extra["backends"].setdefault(b.kind, {})[b.name] = options_schema(b.options_model)
        for m in pm.meshes():
            extra["meshes"][m.name] = options_schema(m.options_model)
        out["x-polarinterp-options"] = extra
    return out


def run(args: argparse.Namespace) -> int:
    """Print the schema; exit 0."""
    json.dump(schema(plugins=args.plugins, resolved=args.resolved), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0
