r"""Legal designed fields: the smallest correction that keeps every edge rotation under π/N.

The smoothest connection with prescribed indices
(:func:`~polarinterp.field.design.design_from_indices`) need not be legal: on real
meshes a vertex whose cotangent weights put most of its curvature on one edge, or a
singularity next to a boundary, gives one edge a rotation of π/N or more, and principal
matching then finds other indices. Adding :math:`d_1^⊤β` changes no vertex or
boundary-loop holonomy, and the generators' are held by constraints, so the design is
corrected by the QP of :mod:`polarinterp.numerics.legalize`
(:func:`~polarinterp.numerics.legalize.legal_correction`): the smallest area-weighted
:math:`β` on a patch around the illegal edges (2, 4, 8, 16 vertex rings, then the whole
mesh) with :math:`|θ_e + (d_1^⊤β)_e| \le (1 − m)\,π/N` on the edges that were illegal
and no edge rotating more than before or than :math:`(1 − m)π/N`. Face :math:`f`'s
angle changes by :math:`−β_f`. Edges within :data:`LEGAL_TOL` of π/N count as illegal
(another implementation's round-off could flip their matching); edges below are left as
the smooth design has them. When no correction meets the margin ``m``, ``m/10`` and
``m/100`` are tried on the whole mesh; when none exists, the obstruction is named
(:mod:`polarinterp.field.realisable`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polarinterp.errors import SolverError, TopologyError, UnrealisableError
from polarinterp.field.matching import Indices, field_indices
from polarinterp.field.nrosy import NRoSyField
from polarinterp.field.realisable import check_realisable, diagnose
from polarinterp.mesh import TriMesh

#: An edge with ``|θ_e| ≥ (1 − LEGAL_TOL) π/N`` is treated as illegal.
LEGAL_TOL = 1e-3

#: Margins tried in turn when the requested one admits no correction (fractions of it).
MARGIN_FALLBACK = (1.0, 0.1, 0.01)


@dataclass(frozen=True)
class DesignCorrection:
    """How much a designed field was changed to make every edge rotation legal.

    Attributes
    ----------
    illegal_edges : int
        Interior edges where the uncorrected connection rotates by ``≥ π/N`` (within
        :data:`LEGAL_TOL`).
    vertices : tuple of int
        End points of those edges (where the mesh is too coarse for the smooth design).
    faces : int
        Faces whose angle the correction changed.
    max_angle : float
        ``max_f |β_f|``: the largest change of a face's angle (radians).
    rms_angle : float
        ``sqrt(Σ A_f β_f² / Σ A_f)`` over the whole mesh (radians).
    max_rotation_before, max_rotation_after : float
        ``max_e |θ_e| / (π/N)`` over interior edges, before and after (``< 1``: legal).
    margin : float
        The margin ``m`` the corrected edges were brought under (``(1 − m) π/N``): the
        requested one, or smaller when the requested one admitted no correction (0 when
        the design was not legalised).
    """

    illegal_edges: int = 0
    vertices: tuple[int, ...] = ()
    faces: int = 0
    max_angle: float = 0.0
    rms_angle: float = 0.0
    max_rotation_before: float = 0.0
    max_rotation_after: float = 0.0
    margin: float = 0.0

    @property
    def applied(self) -> bool:
        """Whether the field was changed."""
        return self.faces > 0

    def to_dict(self) -> dict:
        """Plain data (``polarinterp design --json``)."""
        return {
            "applied": self.applied,
            "illegal_edges": int(self.illegal_edges),
            "vertices": [int(v) for v in self.vertices],
            "faces": int(self.faces),
            "max_angle": float(self.max_angle),
            "rms_angle": float(self.rms_angle),
            "max_rotation_before": float(self.max_rotation_before),
            "max_rotation_after": float(self.max_rotation_after),
            "margin": float(self.margin),
        }

    def summary(self) -> str:
        """One line for the command line."""
        if not self.applied:
            return (
                f"no correction needed (largest edge rotation {self.max_rotation_before:.3f} π/N)"
            )
        where = ", ".join(str(v) for v in self.vertices[:6])
        more = f" and {len(self.vertices) - 6} more" if len(self.vertices) > 6 else ""
        return (
            f"corrected {self.illegal_edges} edge(s) rotating by ≥ π/N (at vertices {where}"
            f"{more}): {self.faces} faces turned by at most {self.max_angle:.4f} rad "
            f"(area-weighted RMS {self.rms_angle:.2e} rad); largest edge rotation "
            f"{self.max_rotation_before:.3f} → {self.max_rotation_after:.3f} π/N"
        )


def legalize_design(
    mesh: TriMesh,
    theta: np.ndarray,
    indices: Indices,
    *,
    margin: float = 0.05,
) -> tuple[np.ndarray, DesignCorrection]:
    """The correction of a designed connection and its :class:`DesignCorrection`.

    Parameters
    ----------
    mesh : TriMesh
    theta : (|E|,) float
        The designed trivial connection (radians, zero on boundary edges).
    indices : Indices
        Its indices (``N`` and, for the diagnosis, vertex / loop / generator numerators).
    margin : float
        ``0 < margin < 1``: corrected edges end at ``≤ (1 − margin) π/N``.

    Returns
    -------
    beta : (|F|,) float
        The correction (radians): ``θ + d1ᵀβ`` on interior edges is legal.
    correction : DesignCorrection

    Raises
    ------
    UnrealisableError
        When no correction exists (the message names the vertices and why).
    """
    from polarinterp.numerics.legalize import legal_correction, rotation_excess

    N = indices.N
    Iv, Ib = indices.vertex, indices.boundary
    lim = np.pi / N
    inner = mesh.interior_edges
    before = float(rotation_excess(mesh, N, theta)[0])
    illegal = inner & (np.abs(theta) >= (1.0 - LEGAL_TOL) * lim)
    if not illegal.any():
        return np.zeros(mesh.n_faces), DesignCorrection(
            max_rotation_before=before, max_rotation_after=before, margin=float(margin)
        )
    check_realisable(mesh, N, Iv, Ib)
    beta = None
    used = margin
    for i, f in enumerate(MARGIN_FALLBACK):
        used = margin * f
        target = (1.0 - used) * lim
        bound = np.where(illegal, target, np.maximum(target, np.abs(theta)))
        # patches first; once the whole mesh failed, smaller margins try only the whole mesh
        rings = (2, 4, 8, 16) if i == 0 else ()
        beta = legal_correction(mesh, theta, bound, rings, whole_mesh=True)
        if beta is not None:
            break
    if beta is None:
        diagnose(mesh, N, Iv, Ib, (1.0 - used) * lim)
        if mesh.genus:
            raise UnrealisableError(
                "the indices cannot be realised on this mesh: every vertex set passes the cut "
                f"test, so the generator indices {indices.generator.tolist()} are what no "
                "legal field can carry (prescribe others, or leave them to the tool)",
                vertices=(),
            )
        raise SolverError(
            "design correction: the QP found no legal field although every cut condition "
            "holds (numerical tolerance); try a smaller margin"
        )
    new = theta + mesh.d1.T @ beta
    new[~inner] = 0.0
    t = mesh.topology
    areas = mesh.face_areas
    changed = np.abs(beta) > 1e-12
    return beta, DesignCorrection(
        illegal_edges=int(np.count_nonzero(illegal)),
        vertices=tuple(int(v) for v in np.unique(t.edges[illegal].reshape(-1))),
        faces=int(np.count_nonzero(changed)),
        max_angle=float(np.abs(beta).max()),
        rms_angle=float(np.sqrt((areas * beta**2).sum() / areas.sum())),
        max_rotation_before=before,
        max_rotation_after=float(rotation_excess(mesh, N, new)[0]),
        margin=float(used),
    )


def verify_indices(
    mesh: TriMesh, field: NRoSyField, prescribed: Indices, *, legalized: bool = True
) -> None:
    """Raise :class:`TopologyError` unless principal matching finds ``prescribed`` in ``field``.

    For a field that was not legalized, an unrealisable configuration is reported as
    such (:func:`check_realisable`); otherwise the message says the smooth design
    rotates by ``≥ π/N`` there and that the correction would fix it.
    """
    _, got = field_indices(mesh, field)
    same = (
        np.array_equal(got.vertex, prescribed.vertex)
        and np.array_equal(got.boundary, prescribed.boundary)
        and np.array_equal(got.generator, prescribed.generator)
    )
    if same:
        return
    if not legalized:
        check_realisable(mesh, field.N, prescribed.vertex, prescribed.boundary)
    diff = np.flatnonzero(got.vertex != prescribed.vertex)
    if diff.size:
        v = int(diff[0])
        where = (
            f"principal matching finds index {int(got.vertex[v])} at vertex {v} instead of "
            f"{int(prescribed.vertex[v])}"
        )
    else:
        where = (
            f"principal matching finds boundary indices {got.boundary.tolist()} / generator "
            f"indices {got.generator.tolist()} instead of {prescribed.boundary.tolist()} / "
            f"{prescribed.generator.tolist()}"
        )
    if legalized:
        raise TopologyError(f"internal error: the corrected design is not legal: {where}")
    raise TopologyError(
        f"the mesh is too coarse for the smooth design at N={prescribed.N}: {where} (the "
        "connection rotates by ≥ π/N across an edge there); design with legalize=True to "
        "correct it"
    )
