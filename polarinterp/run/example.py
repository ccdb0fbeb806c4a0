"""The built-in example run (``polarinterp run --example -o OUT``): no files needed.

The same run as ``configs/example.yaml``: a 4-RoSy on the built-in ``icosphere:2``
from eight +1/4 singularities at icosahedron vertices to the smoothest field with one
direction constraint, 10 frames, the default (fast exact) stages.
"""

from __future__ import annotations

from typing import Any

__all__ = ["EXAMPLE_SOURCE", "EXAMPLE_YAML", "example_config"]

#: Name used for the example in messages and ``report.json``'s ``config.source``.
EXAMPLE_SOURCE = "<built-in example>"

EXAMPLE_YAML = """\
version: 1
mesh: icosphere:2
N: 4
frames: 10
seed: 0
keyframes:
  - design:
      method: prescribed
      singularities:
        - {vertex: 0, index: 1}
        - {vertex: 1, index: 1}
        - {vertex: 2, index: 1}
        - {vertex: 3, index: 1}
        - {vertex: 4, index: 1}
        - {vertex: 5, index: 1}
        - {vertex: 6, index: 1}
        - {vertex: 7, index: 1}
  - design:
      method: smoothest
      constraints:
        - {face: 0, angle: 0.0}
backends:
  poisson: scipy-direct
  lp: highs-lp
  sdp: scs
  geodesic: heat
output:
  rawfield: false
  baseline: true
"""


def example_config() -> Any:
    """The example as a validated :class:`~polarinterp.config.RunConfig`."""
    import yaml

    from polarinterp.config.load import parse_config

    return parse_config(yaml.safe_load(EXAMPLE_YAML), source=EXAMPLE_SOURCE)
