"""``polarinterp-template`` against polarinterp's conformance kit (``polarinterp.testing``).

``pytest`` also runs polarinterp's pytest plugin (``pyproject.toml``: ``addopts``), which
checks every entry point of the installed distribution the same way.
"""

from __future__ import annotations

from polarinterp.testing import check_backend, check_plugin, check_stage

from polarinterp_template import plugin
from polarinterp_template.backend import TemplateLP
from polarinterp_template.stage import TemplateMatcher


def test_plugin_conforms() -> None:
    """Every record the plugin registers, and the numerical checks of each."""
    counts = check_plugin(plugin)
    # what the plugin registers today: a record added (another backend, stage or mesh)
    # raises these counts ("numerical": one numerical check per backend and stage)
    assert counts == {"backends": 1, "stages": 1, "meshes": 0, "numerical": 2}


def test_backend_conforms() -> None:
    """The lp backend alone: its contract and numerical checks."""
    check_backend(TemplateLP)


def test_stage_conforms() -> None:
    """The matcher on this package's own lp backend."""
    check_stage(TemplateMatcher(backends={"lp": TemplateLP()}))

