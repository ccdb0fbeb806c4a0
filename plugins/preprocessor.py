"""Preprocessor ``polar``: principal matching + polar Hodge decomposition (§3.1).

A thin adapter over :func:`polarinterp.field.matching.principal_matching`,
:func:`~polarinterp.field.matching.connection_indices` and
:func:`polarinterp.field.polar.decompose_connection`. Poisson solves go through the
mesh's Poisson backend (the runner builds the mesh with the run-wide ``poisson``
backend, so ``Δ0`` is factorised once per run).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from polarinterp.errors import InputError
from polarinterp.stages.preprocessor import KeyframeField, PolarKeyframe, Preprocessor

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["PolarPreprocessor"]


class PolarPreprocessor(Preprocessor):
    """Principal matching and polar Hodge decomposition (``docs/conventions.md``)."""

    name: ClassVar[str] = "polar"
    mesh_factors: ClassVar[tuple[str, ...]] = ("laplacian",)
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "exact"})

    def decompose(self, mesh: TriMesh, field: KeyframeField) -> PolarKeyframe:
        """Polar representation of ``field`` (see :class:`Preprocessor`).

        Parameters
        ----------
        mesh : TriMesh
        field : KeyframeField

        Returns
        -------
        PolarKeyframe
        """
        from polarinterp.field import NRoSyField
        from polarinterp.field.matching import connection_indices, principal_matching
        from polarinterp.field.polar import decompose_connection

        vec = np.asarray(field.vectors, dtype=float)
        nf = NRoSyField.from_vectors(mesh, field.N, vec)
        if field.magnitudes is not None:
            mags = np.asarray(field.magnitudes, dtype=float)
            if mags.shape != (mesh.n_faces,):
                raise InputError(
                    f"preprocessor: magnitudes have shape {mags.shape}, expected ({mesh.n_faces},)"
                )
        else:
            mags = nf.magnitudes
        theta = principal_matching(mesh, nf)
        idx = connection_indices(mesh, theta, field.N)
        psi_v, alpha, psi_f, _ = decompose_connection(mesh, theta)
        root = int(mesh.dual_tree.root)
        return PolarKeyframe(
            N=int(field.N),
            theta=theta,
            psi_v=psi_v,
            psi_f=psi_f,
            alpha=np.asarray(alpha, dtype=float),
            theta0=float(nf.angles[root]),
            anchor_face=root,
            curvature=mesh.angle_defect + mesh.d0.T @ theta,
            vertex_indices=np.asarray(idx.vertex, dtype=np.int64),
            boundary_indices=np.asarray(idx.boundary, dtype=np.int64),
            generator_indices=np.asarray(idx.generator, dtype=np.int64),
            magnitudes=np.array(mags, dtype=float),
        )
