"""The API reference covers what a plugin author needs, and the docs say the hooks truthfully.

The Sphinx build itself (``sphinx-build -W``: every docstring renders, warnings are errors)
runs in ``.ci/run`` with the ``docs`` extra; these tests need no Sphinx and keep the
reference complete: every module of the stage contracts, the backend interfaces and the
kit is documented, every guide is in the table of contents, and ``docs/backends.md``
states the backend hooks with their real signatures.
"""

from __future__ import annotations

import inspect
import pkgutil
import re
from pathlib import Path

import tomllib

import polarinterp.backend_kinds
import polarinterp.stages
import polarinterp.testing
from polarinterp.backend_kinds.geodesic import GeodesicSolver, PreparedGeodesic
from polarinterp.backend_kinds.lp import LinearProgram
from polarinterp.backend_kinds.poisson import Factor, PoissonSolver
from polarinterp.backend_kinds.sdp import SemidefiniteProgram

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
API = "\n".join(p.read_text(encoding="utf-8") for p in (DOCS / "api").glob("*.rst"))
DOCUMENTED = set(re.findall(r"^\.\. automodule:: (\S+)", API, flags=re.M))


def _modules(pkg) -> set[str]:
    return {f"{pkg.__name__}.{m.name}" for m in pkgutil.iter_modules(pkg.__path__)}


def test_every_contract_interface_and_kit_module_is_in_the_reference() -> None:
    needed = (
        _modules(polarinterp.stages) | _modules(polarinterp.backend_kinds)
        | _modules(polarinterp.testing)
        | {f"polarinterp.{m}" for m in ("hookspecs", "records", "registry", "options", "status",
                                        "usage", "plugin_validation", "errors", "scaffold")}
        | {f"polarinterp.run.{m}" for m in ("api", "runner", "assembly", "result", "report")}
    )
    assert needed <= DOCUMENTED, f"not in docs/api/: {sorted(needed - DOCUMENTED)}"


def test_every_guide_is_in_the_table_of_contents() -> None:
    index = (DOCS / "index.rst").read_text(encoding="utf-8")
    listed = set(re.findall(r"^   (\S+)$", index, flags=re.M))
    guides = {p.stem for p in DOCS.glob("*.md")}
    assert guides <= listed, f"add to docs/index.rst: {sorted(guides - listed)}"
    assert "api/index" in listed


def test_the_docs_build_is_wired() -> None:
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert {d.split(">")[0] for d in extras["docs"]} == {"sphinx", "myst-parser"}
    ci = (REPO / ".ci" / "run").read_text()
    assert "'.[test,docs]'" in ci and "sphinx-build -W" in ci
    conf = (DOCS / "conf.py").read_text()
    for ext in ("sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser"):
        assert ext in conf


def _params(fn) -> list[str]:
    return [p for p in inspect.signature(fn).parameters if p != "self"]


def test_backend_hooks_are_documented_with_their_signatures() -> None:
    text = (DOCS / "backends.md").read_text(encoding="utf-8")
    assert _params(LinearProgram._solve) == ["prob"]
    assert "`_solve(self, prob: LPProblem) -> LPResult`" in text
    assert _params(PoissonSolver._factor) == ["A", "check_singular"]
    assert inspect.signature(PoissonSolver._factor).parameters["check_singular"].kind is \
        inspect.Parameter.KEYWORD_ONLY
    assert "`_factor(self, A: csr_matrix, *, check_singular: bool) -> Factor`" in text
    assert _params(Factor.solve) == ["B"] and "`solve(B) -> (X, info)`" in text
    assert _params(SemidefiniteProgram._solve) == ["prob"]
    assert _params(GeodesicSolver._prepare) == ["V", "F"]
    assert _params(PreparedGeodesic._distances) == ["sources"]
    for hook in (LinearProgram._solve, PoissonSolver._factor, SemidefiniteProgram._solve,
                 GeodesicSolver._prepare, PreparedGeodesic._distances):
        assert getattr(hook, "__isabstractmethod__", False), hook
        assert "Parameters" in hook.__doc__ and "Returns" in hook.__doc__, hook
