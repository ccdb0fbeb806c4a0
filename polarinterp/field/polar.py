"""Polar Hodge decomposition of an N-RoSy field and its inverse (paper §3.1).

On interior edges the principal-matching connection splits as

.. math::  θ = ⋆_1 d_0 ψ_v + d_1^⊤ ψ_f + H α,

with :math:`Δ_0 ψ_v = d_0^⊤ θ` (every vertex, boundary included; ``ψ_v`` mean zero),
:math:`α = P^{-1} G (θ − ⋆_1 d_0 ψ_v)` (generator periods; ``G d_1^⊤ = 0``) and
``ψ_f`` the solution of :math:`d_1^⊤ ψ_f = θ − ⋆_1 d_0 ψ_v − H α` (the right-hand side
is in the range, so it is integrated along the dual spanning tree), constant on the faces
along each boundary loop and mean zero. The field is fixed up to
the global rotation ``θ0``: the representative's angle in the reference face
(``mesh.dual_tree.root``, face 0).

Conventions: ``docs/conventions.md``. The connection's parts are built by
:mod:`polarinterp.numerics.connection`. The inverse needs no linear solve: the smooth
connection ``⋆1 d0 ψ_v + H α`` is integrated with ``ρ`` along the mesh's dual spanning
tree, and the detail is applied as a phase, since adding ``d1ᵀψ_f``
(``(d1ᵀψ)_e = ψ(L) − ψ(R)``) to ``θ`` multiplies face ``f``'s vector by ``e^{−iψ_f(f)}``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field.matching import Indices, connection_indices, principal_matching
from polarinterp.field.nrosy import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.numerics.connection import detail_connection, exact_connection, smooth_connection


@dataclass(frozen=True, eq=False)
class PolarField:
    """Polar representation ``(ψ_v, α, ψ_f, θ0)`` of an N-RoSy field plus magnitudes.

    Attributes
    ----------
    N : int
    psi_v : (|V|,) float
        Curvature potential, ``Δ0 ψ_v = K − K̄``.
    alpha : (2g,) float
        Harmonic coefficients in the basis ``mesh.harmonic``.
    psi_f : (|F|,) float
        Detail function (radians), constant along each boundary loop, mean zero.
    theta0 : float
        Angle of the representative in the reference face, radians.
    magnitudes : (|F|,) float
    indices : Indices
        Integer indices of the connection.
    residual : float
        ``max |d1ᵀψ_f − (θ − ⋆1 d0 ψ_v − Hα)|`` over interior edges.
    """

    N: int
    psi_v: np.ndarray
    alpha: np.ndarray
    psi_f: np.ndarray
    theta0: float
    magnitudes: np.ndarray
    indices: Indices
    residual: float = 0.0


def decompose_connection(
    mesh: TriMesh, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Split a dual 1-form ``θ`` ``(|E|,)`` into ``(ψ_v, α, ψ_f, residual)``."""
    psi_v = mesh.solve_laplacian(mesh.d0.T @ theta)
    r = theta - exact_connection(mesh, psi_v)
    r[~mesh.interior_edges] = 0.0
    if mesh.genus:
        alpha = np.linalg.solve(mesh.period_matrix, mesh.generators @ r)
        r = r - mesh.harmonic @ alpha
    else:
        alpha = np.zeros(0)
    # r is in the range of d1_rᵀ, so ψ_f follows exactly from integrating
    # ψ(R) = ψ(L) − r_e along the dual spanning tree: O(|F|), no face factorisation.
    # It is constant along each boundary loop because r is; `resid` certifies both.
    psi_f = mesh.dual_tree.integrate(-r, 0.0)
    psi_f -= psi_f.mean()
    resid = detail_connection(mesh, psi_f) - r
    return psi_v, alpha, psi_f, float(np.abs(resid).max(initial=0.0))


def decompose(mesh: TriMesh, field: NRoSyField) -> PolarField:
    """Polar decomposition of ``field`` (principal matching first).

    Raises
    ------
    TopologyError
        Never for a field given by angles (principal matching always yields a trivial
        connection); kept for connections assembled by hand.
    """
    theta = principal_matching(mesh, field)
    idx = connection_indices(mesh, theta, field.N)
    psi_v, alpha, psi_f, resid = decompose_connection(mesh, theta)
    root = mesh.dual_tree.root
    return PolarField(
        N=field.N,
        psi_v=psi_v,
        alpha=alpha,
        psi_f=psi_f,
        theta0=float(field.angles[root]),
        magnitudes=field.magnitudes.copy(),
        indices=idx,
        residual=resid,
    )


def integrate_angles(mesh: TriMesh, theta: np.ndarray, angle_at_root: float) -> np.ndarray:
    """Face angles ``φ`` ``(|F|,)`` with ``φ_R = φ_L + ρ_e + θ_e`` along the dual tree."""
    return mesh.dual_tree.integrate(mesh.transport + theta, angle_at_root)


def polar_to_angles(
    mesh: TriMesh, psi_v: np.ndarray, alpha: np.ndarray, psi_f: np.ndarray, theta0: float
) -> np.ndarray:
    """Face angles ``(|F|,)`` of the field ``(ψ_v, α, ψ_f, θ0)`` (tree integration + phase)."""
    root = mesh.dual_tree.root
    smooth = smooth_connection(mesh, psi_v, alpha)
    phi_smooth = integrate_angles(mesh, smooth, theta0 + psi_f[root])
    return phi_smooth - psi_f


def reconstruct(mesh: TriMesh, polar: PolarField) -> NRoSyField:
    """The N-RoSy field of a polar representation (inverse of :func:`decompose`)."""
    if not isinstance(polar, PolarField):
        raise InputError(f"reconstruct needs a PolarField (from decompose), not "
                         f"{type(polar).__name__}")  # fmt: skip
    if np.shape(polar.psi_f) != (mesh.n_faces,) or np.shape(polar.psi_v) != (mesh.n_vertices,):
        raise InputError(f"the PolarField has psi_v {np.shape(polar.psi_v)} and psi_f "
                         f"{np.shape(polar.psi_f)}; the mesh has {mesh.n_vertices} vertices "
                         f"and {mesh.n_faces} faces (a field of another mesh?)")  # fmt: skip
    phi = polar_to_angles(mesh, polar.psi_v, polar.alpha, polar.psi_f, polar.theta0)
    return NRoSyField(polar.N, phi, polar.magnitudes.copy())
