"""N-RoSy fields: representation, principal matching, indices, polar decomposition, design."""

from polarinterp.field.matching import (
    Indices,
    connection_indices,
    field_indices,
    principal_matching,
)
from polarinterp.field.nrosy import NRoSyField
from polarinterp.field.polar import PolarField, decompose, reconstruct

__all__ = [
    "Indices",
    "NRoSyField",
    "PolarField",
    "connection_indices",
    "decompose",
    "field_indices",
    "principal_matching",
    "reconstruct",
]
