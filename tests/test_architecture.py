"""The layout's promises: no import cycle, numerics and contracts never load the runner.

The import graph is built with :mod:`ast` from the source files (``polarinterp/``, and
``backends/`` / ``plugins/`` as the ``polarinterp.backends`` / ``polarinterp.plugins``
subpackages they install as). Every ``import`` counts, inside functions too (a lazy
import that closes a circle is still a circle); imports under ``if TYPE_CHECKING:`` do
not (they are never executed).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Source directory → the package it installs as.
PACKAGES = {
    ROOT / "polarinterp": "polarinterp",
    ROOT / "backends": "polarinterp.backends",
    ROOT / "plugins": "polarinterp.plugins",
}


def _modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for base, pkg in PACKAGES.items():
        for path in base.rglob("*.py"):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts]) if parts else pkg] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, module: str, is_pkg: bool, known: set[str]) -> set[str]:
    """Project modules imported by ``tree`` (``module`` is its dotted name)."""
    found: set[str] = set()

    def target(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for a in node.names:
                t = target(a.name)
                if t:
                    found.add(t)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module if is_pkg else module.rpartition(".")[0]
                for _ in range(node.level - 1):
                    pkg = pkg.rpartition(".")[0]
                base = f"{pkg}.{base}" if base else pkg
            for a in node.names:
                t = target(f"{base}.{a.name}") if f"{base}.{a.name}" in known else target(base)
                if t:
                    found.add(t)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    found.discard(module)
    return found


def import_graph() -> dict[str, set[str]]:
    """Module → the project modules it imports."""
    mods = _modules()
    known = set(mods)
    return {
        m: _imports(ast.parse(p.read_text(encoding="utf-8")), m, p.name == "__init__.py", known)
        for m, p in mods.items()
    }


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (as a closed path), or ``None``."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return [*stack[stack.index(v) :], v]
            if v not in state:
                found = dfs(v)
                if found:
                    return found
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state:
            found = dfs(u)
            if found:
                return found
    return None


def test_the_graph_sees_the_project() -> None:
    g = import_graph()
    assert "polarinterp.plugins.matcher" in g and "polarinterp.backends.lp_highs" in g
    assert "polarinterp.stages.matcher" in g["polarinterp.plugins.matcher"]
    assert "polarinterp.run.assembly" in g["polarinterp.run.runner"]  # a top-level import
    assert "polarinterp.run.streamed" in g["polarinterp.run.runner"]  # an import in a function


def test_the_cycle_finder_finds_one() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle() -> None:
    cycle = _cycle(import_graph())
    assert cycle is None, "import cycle: " + " → ".join(cycle or [])


@pytest.mark.parametrize("layer", ["polarinterp.numerics", "polarinterp.stages"])
def test_numerics_and_contracts_never_import_the_runner(layer: str) -> None:
    g = import_graph()
    for m, deps in g.items():
        if m == layer or m.startswith(layer + "."):
            bad = sorted(d for d in deps if d.startswith(("polarinterp.run", "polarinterp.cli")))
            assert not bad, f"{m} imports {bad}"


def test_importing_numerics_loads_no_run_module() -> None:
    mods = sorted(m for m in _modules() if m.startswith("polarinterp.numerics"))
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}:\n"
        "    importlib.import_module(m)\n"
        "print(sorted(k for k in sys.modules if k.startswith(('polarinterp.run', "
        "'polarinterp.cli'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.parametrize("first", ["polarinterp.run.runner", "polarinterp.run.assembly", None])
def test_run_package_names_are_its_functions_whatever_was_imported_first(first) -> None:
    """No public name of ``polarinterp.run`` is also one of its submodules' names (the
    import system would bind the submodule over it once something imported it — the
    runner does): the package gives the functions, and the modules stay modules, whatever
    was imported first (fresh interpreters)."""
    code = (
        (f"import {first}\n" if first else "") + "import types\n"
        "from polarinterp.run import assemble, run_config, run_stages, build_mesh\n"
        "import polarinterp.run as run\n"
        "import polarinterp.run.assembly as asm\n"
        "names = (assemble, run_config, run_stages, build_mesh, run.assemble)\n"
        "print([isinstance(f, types.FunctionType) for f in names])\n"
        "print(type(asm).__name__, asm.assemble is assemble)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    functions, module = out.stdout.split("\n")[:2]
    assert functions == "[True, True, True, True, True]"
    assert module == "module True"


def test_no_public_run_name_is_a_submodule_name() -> None:
    import polarinterp.run as run

    submodules = {p.stem for p in Path(run.__file__).parent.glob("*.py")}
    assert not submodules & set(run.__all__)


def test_no_module_is_too_long_without_saying_why() -> None:
    """Modules over ~400 lines say in their first docstring why they are one concept."""
    for m, path in _modules().items():
        lines = path.read_text(encoding="utf-8").splitlines()
        if len(lines) <= 420:
            continue
        doc = ast.get_docstring(ast.parse("\n".join(lines))) or ""
        assert "one concept" in doc.lower(), f"{m}: {len(lines)} lines and no reason given"
