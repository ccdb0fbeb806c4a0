"""Reconstructors (§9): ``tree`` (dual-tree integration, DESIGN §4) and ``lsq`` (the paper).

Thin adapters over :func:`polarinterp.pipeline.reconstruct.reconstruct_frames`. Each
frame is rotated so the representative at ``anchor_face`` has angle 0 (the global
rotation is the Synchronizer's job). They agree to 1e-8.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from polarinterp.plugins._common import connection_parts
from pydantic import BaseModel, ConfigDict

from polarinterp.errors import InputError
from polarinterp.stages.reconstructor import FrameVectors, ReconstructionProblem, Reconstructor

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["LSQReconstructor", "ReconstructorOptions", "TreeReconstructor"]


class ReconstructorOptions(BaseModel):
    """Options of ``tree`` and ``lsq`` (none)."""

    model_config = ConfigDict(extra="forbid")


def _reconstruct(mesh: TriMesh, problem: ReconstructionProblem, method: str) -> FrameVectors:
    from polarinterp.pipeline.reconstruct import reconstruct_frames

    conn = np.asarray(problem.connection, dtype=float)
    psi_f = np.asarray(problem.psi_f, dtype=float)
    if psi_f.shape != (conn.shape[0], mesh.n_faces):
        raise InputError(
            f"reconstructor: psi_f has shape {psi_f.shape}, expected ({conn.shape[0]}, "
            f"{mesh.n_faces})"
        )
    a = int(problem.anchor_face)
    if not 0 <= a < mesh.n_faces:
        raise InputError(f"reconstructor: anchor face {a} out of range")
    psi_v, alpha = connection_parts(mesh, problem)
    rr = reconstruct_frames(mesh, problem.N, psi_v, alpha, psi_f, method=method)  # type: ignore[arg-type]
    phi = rr.angles - rr.angles[:, a : a + 1]
    return FrameVectors(
        vectors=np.exp(1j * phi),
        residual=np.full(conn.shape[0], float(rr.residual)),
    )


class TreeReconstructor(Reconstructor):
    """Integrate the connection along a fixed dual spanning tree, detail as a phase."""

    name: ClassVar[str] = "tree"
    Options: ClassVar[type[BaseModel]] = ReconstructorOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame, O(|F|) per frame."""
        return _reconstruct(mesh, problem, "tree")


class LSQReconstructor(Reconstructor):
    """Per-frame least squares on the power form (the paper, §9)."""

    name: ClassVar[str] = "lsq"
    Options: ClassVar[type[BaseModel]] = ReconstructorOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame by a sparse solve per frame."""
        return _reconstruct(mesh, problem, "lsq")
