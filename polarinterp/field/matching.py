"""Principal matching and the integer indices of an N-RoSy field (``docs/conventions.md``).

``θ_e = wrap(φ_R − φ_L − ρ_e)`` into ``(−π/N, π/N]`` on interior edges (0 on
boundary edges). Indices are integers ``I`` (the index is ``I/N``):

* interior vertex: ``(d0ᵀθ)_v + K̄_v = 2π I_v / N``
* boundary loop:   ``Σ_{v∈b} (d0ᵀθ)_v + K̄_b = 2π I_b / N``
* generator:       ``(Gθ)_c + K̄_c = 2π I_c / N``

and the index theorem reads ``Σ I_v + Σ I_b = N χ``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from polarinterp.errors import InputError, TopologyError
from polarinterp.field.nrosy import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.mesh.geometry import wrap_angle

#: Largest distance of ``N (d0ᵀθ + K̄) / 2π`` from an integer that is still rounded.
INTEGER_TOL = 1e-6


def principal_matching(mesh: TriMesh, field: NRoSyField) -> np.ndarray:
    """The principal-matching connection ``θ`` ``(|E|,)`` of ``field``.

    Returns the smallest rotation (modulo ``2π/N``) between the field in ``L(e)``
    transported to ``R(e)`` and the field in ``R(e)``; ``0`` on boundary edges.
    """
    check_field_of(mesh, field)
    it, L, R, rho = interior_matching_data(mesh)
    a = field.angles
    x = a[R]
    x -= a[L]
    x -= rho
    theta = np.zeros(mesh.n_edges)
    theta[it] = wrap_angle(x, 2 * np.pi / field.N)
    return theta


def check_field_of(mesh: TriMesh, field: object, what: str = "field") -> None:
    """Refuse anything but an :class:`NRoSyField` with one angle per face of ``mesh``.

    Raises
    ------
    InputError
        Another type, or a field of another mesh (its face count).
    """
    if not isinstance(field, NRoSyField):
        raise InputError(f"{what} must be an NRoSyField (e.g. design_smoothest(mesh, N) or "
                         f"load_field(mesh, path)), not {type(field).__name__}")  # fmt: skip
    n = int(np.shape(field.angles)[0]) if np.ndim(field.angles) == 1 else -1
    if n != mesh.n_faces:
        raise InputError(f"{what} has {n if n >= 0 else 'no'} face angles but the mesh has "
                         f"{mesh.n_faces} faces (a field of another mesh?)")  # fmt: skip


def interior_matching_data(
    mesh: TriMesh,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The interior edges, their faces ``L(e)``, ``R(e)`` and transport ``ρ_e``.

    Gathered once per mesh (kept in ``mesh.cached``): ``(|E_int|,)`` each, the first
    three ``intp``, ``ρ`` float (rad).
    """

    def build() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = mesh.topology
        it = np.flatnonzero(t.interior)
        ef = t.edge_faces[it]
        return (
            it.astype(np.intp),
            np.ascontiguousarray(ef[:, 0], dtype=np.intp),
            np.ascontiguousarray(ef[:, 1], dtype=np.intp),
            np.ascontiguousarray(mesh.transport[it], dtype=float),
        )

    return mesh.cached("field.interior_matching", build)


@dataclass(frozen=True, eq=False)
class Indices:
    """Integer index numerators of a field (index = ``I / N``).

    Attributes
    ----------
    N : int
    vertex : (|V|,) int64
        ``I_v`` at interior vertices, 0 at boundary vertices.
    boundary : (|B|,) int64
        ``I_b`` per loop, in loop order.
    generator : (2g,) int64
        ``I_c`` per generator cycle.
    chi : int
    """

    N: int
    vertex: np.ndarray
    boundary: np.ndarray
    generator: np.ndarray
    chi: int
    residual: float = field(default=0.0)

    @property
    def singular_vertices(self) -> np.ndarray:
        """Interior vertices with ``I_v ≠ 0``, ascending."""
        return np.flatnonzero(self.vertex)

    def singularities(self) -> list[dict[str, int]]:
        """``[{"vertex": v, "index": I_v}, …]`` for singular interior vertices."""
        return [{"vertex": int(v), "index": int(self.vertex[v])} for v in self.singular_vertices]

    @property
    def index_sum(self) -> int:
        """``Σ I_v + Σ I_b``."""
        return int(self.vertex.sum() + self.boundary.sum())

    @property
    def theorem_holds(self) -> bool:
        """Whether ``Σ I_v + Σ I_b = N χ``."""
        return self.index_sum == self.N * self.chi

    def to_dict(self) -> dict:
        """Plain data, the ``analyze --json`` contract."""
        return {
            "N": self.N,
            "chi": self.chi,
            "singularities": self.singularities(),
            "boundary_indices": [int(x) for x in self.boundary],
            "generator_indices": [int(x) for x in self.generator],
            "index_sum": self.index_sum,
            "theorem_holds": self.theorem_holds,
        }


def _round(
    values: np.ndarray, what: str, ids: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    r = np.rint(values)
    res = float(np.abs(values - r).max(initial=0.0))
    if res > INTEGER_TOL:
        i = int(np.argmax(np.abs(values - r)))
        name = int(ids[i]) if ids is not None else i
        raise TopologyError(
            f"{what} {name}: index {values[i]:.9f} is not an integer (residual {res:.2e}); "
            "θ is not a trivial connection"
        )
    return r.astype(np.int64), res


def connection_indices(mesh: TriMesh, theta: np.ndarray, N: int) -> Indices:
    """Integer indices of a trivial connection ``θ`` ``(|E|,)`` for an N-RoSy.

    Raises
    ------
    TopologyError
        If any cycle sum is not ``2π/N`` times an integer (to :data:`INTEGER_TOL`).
    """
    scale = N / (2 * np.pi)
    circ = mesh.d0.T @ theta
    inner = mesh.interior_vertices
    Kv = (circ + mesh.angle_defect) * scale
    vertex = np.zeros(mesh.n_vertices, dtype=np.int64)
    vi = np.flatnonzero(inner)
    r1 = 0.0
    if vi.size:
        rounded, r1 = _round(Kv[vi], "vertex", vi)
        vertex[vi] = rounded
    loops = mesh.boundary_loops
    Kb = np.array([circ[lp].sum() for lp in loops]) + mesh.loop_defect
    boundary, r2 = _round(Kb * scale, "boundary loop") if loops else (np.zeros(0, np.int64), 0.0)
    Kc = (mesh.generators @ theta + mesh.generator_defect) * scale
    generator, r3 = _round(Kc, "generator") if Kc.size else (np.zeros(0, np.int64), 0.0)
    return Indices(N, vertex, boundary, generator, mesh.chi, max(r1, r2, r3))


def field_indices(mesh: TriMesh, field: NRoSyField) -> tuple[np.ndarray, Indices]:
    """Principal matching ``θ`` and the indices of ``field``."""
    theta = principal_matching(mesh, field)
    return theta, connection_indices(mesh, theta, field.N)
