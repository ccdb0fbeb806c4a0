"""Option descriptions reach ``polarinterp schema --plugins`` and ``plugins --json``.

A description is a pydantic ``Field(description=…)`` or, without one, the option's entry
in the numpydoc ``Attributes`` section of the options model's docstring.
"""

from __future__ import annotations

import argparse
import json
from typing import ClassVar, Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.cli import plugins as cli_plugins
from polarinterp.cli import schema as cli_schema
from polarinterp.hookspecs import hookimpl
from polarinterp.options import option_descriptions, options_schema, options_summary
from polarinterp.registry import AUTOLOAD_ENV
from polarinterp.stages import Synchronization, SynchronizationProblem, Synchronizer


class BaseOpts(BaseModel):
    """Shared options.

    Attributes
    ----------
    weights : {"uniform", "area"}
        Face weights, documented once in
        the base class.
    """

    model_config = ConfigDict(extra="forbid")
    weights: Literal["uniform", "area"] = "uniform"


class DescribedOptions(BaseOpts):
    """Options of the described synchronizer.

    Attributes
    ----------
    iterations : int, default 10
        From the docstring (loses to the Field description).
    damping, shift : float
        Two names, one description.

    Notes
    -----
    not_an_option : str
        A later section is not read.
    """

    iterations: int = Field(default=10, ge=1, description="Sweeps over the chain.")
    damping: float = 0.5
    shift: float = 0.0
    undocumented: bool = False


class DescribedSync(Synchronizer):
    """Synchronizer with documented options (for the description tests only)."""

    name: ClassVar[str] = "described"
    Options: ClassVar[type[BaseModel]] = DescribedOptions

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Not called."""
        raise NotImplementedError


class DescribedPlugin:
    @hookimpl
    def polarinterp_register_stages(self):
        yield DescribedSync.record()


def test_descriptions_from_fields_docstrings_and_bases() -> None:
    d = option_descriptions(DescribedOptions)
    assert d == {
        "weights": "Face weights, documented once in the base class.",
        "iterations": "Sweeps over the chain.",
        "damping": "Two names, one description.",
        "shift": "Two names, one description.",
        "undocumented": "",
    }
    schema = options_schema(DescribedOptions)
    assert schema["properties"]["damping"]["description"] == "Two names, one description."
    assert "description" not in schema["properties"]["undocumented"]
    summary = {o["name"]: o for o in options_summary(DescribedOptions)}
    assert summary["iterations"] == {"name": "iterations", "type": "integer", "default": 10,
                                     "description": "Sweeps over the chain."}
    assert summary["weights"]["type"] == "one of 'uniform', 'area'"


@pytest.fixture
def with_plugin(monkeypatch):
    """The CLI's plugin manager gets the described plugin."""
    import polarinterp.registry as registry

    real = registry.get_plugin_manager
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    monkeypatch.setattr(registry, "get_plugin_manager",
                        lambda **kw: real(plugins=[("described", DescribedPlugin())], **kw))


def _run(module, argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="polarinterp")
    module.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_schema_plugins_has_the_descriptions(with_plugin, capsys) -> None:
    assert _run(cli_schema, ["schema", "--plugins"]) == 0
    out = json.loads(capsys.readouterr().out)["x-polarinterp-options"]
    props = out["stages"]["synchronizer"]["described"]["properties"]
    assert props["iterations"]["description"] == "Sweeps over the chain."
    assert props["weights"]["description"].startswith("Face weights")
    # the built-ins' docstring descriptions come through as well
    spread = out["stages"]["splatter"]["geodesic"]["properties"]["spread"]["description"]
    assert "principal matching recovers every singularity" in spread
    assert out["backends"]["lp"]["highs-milp"]["properties"]["mip_rel_gap"]["description"] == (
        "Relative optimality gap at which branch-and-bound stops.")


def test_plugins_json_lists_options_with_descriptions(with_plugin, capsys) -> None:
    assert _run(cli_plugins, ["plugins", "--json", "--type", "stage"]) == 0
    rows = {(r["kind"], r["name"]): r for r in json.loads(capsys.readouterr().out)}
    opts = {o["name"]: o for o in rows[("synchronizer", "described")]["options"]}
    assert opts["damping"] == {"name": "damping", "type": "number", "default": 0.5,
                               "description": "Two names, one description."}
    assert "options_schema" not in rows[("synchronizer", "described")]  # that is `schema`'s
    dp_options = {o["name"]: o for o in rows[("generator_solver", "dp")]["options"]}
    assert {"radius", "changes"} <= set(dp_options)
    assert all(o["description"] for o in dp_options.values())
