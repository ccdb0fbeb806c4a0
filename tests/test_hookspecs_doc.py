"""Every hookspec is documented in docs/plugins.md with its exact signature."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pluggy

from polarinterp import hookspecs

REPO = Path(__file__).resolve().parents[1]
DOC = (REPO / "docs" / "plugins.md").read_text(encoding="utf-8")


def _specs() -> dict[str, str]:
    """``{name: "def name(args) -> returns:"}`` for every ``@hookspec`` in hookspecs.py."""
    tree = ast.parse(Path(hookspecs.__file__).read_text(encoding="utf-8"))
    out = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and any(
            ast.unparse(d) == "hookspec" for d in node.decorator_list
        ):
            out[node.name] = f"def {node.name}({ast.unparse(node.args)}) -> " \
                             f"{ast.unparse(node.returns)}:"
    return out


def test_specs_found_and_named_polarinterp() -> None:
    specs = _specs()
    assert len(specs) >= 5
    assert all(name.startswith("polarinterp_") for name in specs)
    # the AST view agrees with what pluggy registers
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    assert set(specs) == {n for n in dir(pm.hook) if n.startswith("polarinterp_")}


def test_every_hookspec_documented_with_exact_signature() -> None:
    doc_lines = {line.strip() for line in DOC.splitlines()}
    for name, signature in _specs().items():
        assert f"### `{name}`" in doc_lines, f"docs/plugins.md lacks a section for {name}"
        assert signature in doc_lines, f"docs/plugins.md: signature of {name} must be\n{signature}"


def test_doc_documents_no_other_hooks() -> None:
    documented = set(re.findall(r"^def (polarinterp_\w+)\(", DOC, flags=re.M))
    assert documented == set(_specs())
