"""The template's own tests, written with polarinterp's conformance kit."""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp_template import plugin
from polarinterp_template.backend import ScipyLinprog
from polarinterp_template.stage import TransportMatcher

from polarinterp.errors import TopologyError
from polarinterp.testing import (
    check_backend,
    check_matcher,
    check_plugin,
    matching_problem,
    transport_case,
)


def test_plugin_conforms() -> None:
    counts = check_plugin(plugin)
    assert counts == {"backends": 1, "stages": 1, "meshes": 0, "numerical": 2}


def test_backend_conforms() -> None:
    check_backend(ScipyLinprog)


def test_matcher_on_own_backend() -> None:
    matcher = TransportMatcher(backends={"lp": ScipyLinprog()})
    check_matcher(matcher)
    res = matcher.match(matching_problem(transport_case(seed=3)))
    assert res.plan.dtype == np.int64
    assert res.max_fractionality < 1e-9


def test_unbalanced_is_topology_error() -> None:
    case = transport_case(seed=0)
    bad = type(case)(D2=case.D2, q0=case.q0 + 1, q1=case.q1)
    with pytest.raises(TopologyError):
        TransportMatcher(backends={"lp": ScipyLinprog()}).match(matching_problem(bad))
