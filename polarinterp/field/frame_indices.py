"""The indices of many frames at once, in integer arithmetic on the edges that wrap.

:func:`polarinterp.field.matching.field_indices` computes one field's indices from the
principal-matching connection: ``θ_e = wrap(x_e)`` with ``x_e = φ_R − φ_L − ρ_e``
(``wrap`` into ``(−π/N, π/N]``), then ``I = N (Mθ + K̄) / 2π`` rounded, where the rows of
``M`` are ``d0ᵀ`` at the interior vertices, the boundary loops' sums of them and the
generator cycles. A run recomputes the indices of every output frame and of every frame
of the linear baseline (:mod:`polarinterp.run.frame_metrics`); here the same integers
come for a block of frames ``(b, |F|)`` from two facts:

* ``wrap(x) = x + p k`` with ``p = 2π/N`` and an integer ``k_e`` that is 0 wherever
  ``x_e`` is already in range — on all but the few edges where the representative angle
  jumps by about a period;
* every row of ``M`` is a closed cycle of the dual (a vertex's ring, a loop's band of
  faces, a generator), so ``M (φ_R − φ_L) = 0``; hence
  ``I = N (K̄ − Mρ) / 2π + M k = c + M k``, with the integer ``c`` computed once per
  mesh and ``N`` (:meth:`IndexOperator.base`).

Per frame this is two gathers of the angles, the edges out of range, and ``M k`` over
those edges' columns only. ``k_e`` is read off the same ``np.mod`` that ``wrap_angle``
applies, so the integers equal ``field_indices``' (which rounds the same sums from
within :data:`~polarinterp.field.matching.INTEGER_TOL`); ``tests/test_frame_indices.py``
checks both on random and real fields. Angles above :data:`ANGLE_BOUND` in magnitude
(where ``φ_R − φ_L`` itself rounds noticeably) go through ``field_indices`` frame by
frame instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import TopologyError
from polarinterp.field.matching import (
    INTEGER_TOL,
    field_indices,
    interior_matching_data,
)
from polarinterp.field.nrosy import NRoSyField
from polarinterp.mesh import TriMesh

__all__ = [
    "ANGLE_BOUND",
    "FrameIndices",
    "IndexOperator",
    "compact_indices",
    "frame_indices",
    "index_dtype",
]

#: Largest ``|φ|`` (rad) handled in integer arithmetic; larger angles are matched frame
#: by frame by :func:`~polarinterp.field.matching.field_indices`.
ANGLE_BOUND = float(2**16)


def index_dtype(lo: int, hi: int) -> np.dtype:
    """The smallest signed integer dtype (int8, int16, int32, int64) holding ``lo..hi``."""
    for dt in (np.int8, np.int16, np.int32):
        info = np.iinfo(dt)
        if info.min <= lo and hi <= info.max:
            return np.dtype(dt)
    return np.dtype(np.int64)


def compact_indices(values: np.ndarray) -> np.ndarray:
    """Integer ``values`` in the smallest signed dtype that holds them (:func:`index_dtype`).

    Exact (the same integers); ``values`` itself when it already has that dtype. What a
    run keeps of its per-frame index numerators ``(n+1, |V|)``: int8 unless an index
    numerator leaves ``−128..127``.
    """
    a = np.asarray(values)
    if a.dtype.kind not in "iu":
        raise TypeError(f"index numerators must be integers, got {a.dtype}")
    lo, hi = (int(a.min()), int(a.max())) if a.size else (0, 0)
    return a.astype(index_dtype(lo, hi), copy=False)


@dataclass(frozen=True, eq=False)
class FrameIndices:
    """Integer index numerators of ``b`` frames (index = ``I / N``).

    Attributes
    ----------
    N : int
    vertex : (b, |V|) int64
        ``I_v`` at interior vertices, 0 at boundary vertices.
    boundary : (b, |B|) int64
        ``I_b`` per loop, in loop order.
    generator : (b, 2g) int64
        ``I_c`` per generator cycle.
    chi : int
    """

    N: int
    vertex: np.ndarray
    boundary: np.ndarray
    generator: np.ndarray
    chi: int

    @property
    def index_sums(self) -> np.ndarray:
        """``Σ I_v + Σ I_b`` per frame ``(b,)`` int64."""
        return self.vertex.sum(axis=1) + self.boundary.sum(axis=1)

    @property
    def theorem_holds(self) -> np.ndarray:
        """Whether ``Σ I_v + Σ I_b = N χ``, per frame ``(b,)`` bool."""
        return self.index_sums == self.N * self.chi


@dataclass(frozen=True, eq=False)
class IndexOperator:
    """What the indices of a frame need from the mesh, built once (:meth:`of`).

    Attributes
    ----------
    edges : (|E_int|,) intp
        The interior edges.
    left, right : (|E_int|,) intp
        Their faces ``L(e)``, ``R(e)``.
    transport : (|E_int|,) float
        ``ρ_e`` (rad).
    incidence : (m, |E_int|) CSC, float
        ``m = |V_int| + |B| + 2g`` rows: ``d0ᵀ`` of the interior vertices, the boundary
        loops' sums of ``d0ᵀ`` rows, the generator cycles ``G`` (entries ``±1``).
    defect : (m,) float
        ``K̄_v``, ``K̄_b``, ``K̄_c`` of those rows (rad).
    inner : (|V_int|,) intp
        The interior vertices (the first rows).
    n_vertices, n_loops, chi : int
    """

    edges: np.ndarray
    left: np.ndarray
    right: np.ndarray
    transport: np.ndarray
    incidence: sp.csc_matrix
    defect: np.ndarray
    inner: np.ndarray
    n_vertices: int
    n_loops: int
    chi: int
    _base: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def n_rows(self) -> int:
        """``m = |V_int| + |B| + 2g``."""
        return int(self.incidence.shape[0])

    @classmethod
    def of(cls, mesh: TriMesh) -> IndexOperator:
        """The mesh's operator (built on first use, then kept in ``mesh.cached``)."""
        return mesh.cached("field.index_operator", lambda: cls._build(mesh))

    @classmethod
    def _build(cls, mesh: TriMesh) -> IndexOperator:
        it, L, R, rho = interior_matching_data(mesh)
        inner = np.flatnonzero(mesh.interior_vertices).astype(np.intp)
        parts = [sp.csc_matrix(mesh.d0[it].T)[inner]]
        defect = [mesh.angle_defect[inner]]
        if mesh.n_boundary_loops:
            parts.append(sp.csc_matrix(mesh.boundary_cycles)[:, it])
            defect.append(np.asarray(mesh.loop_defect, dtype=float))
        G = sp.csc_matrix(mesh.generators)
        if G.shape[0]:
            parts.append(G[:, it])
            defect.append(np.asarray(mesh.generator_defect, dtype=float))
        M = sp.csc_matrix(sp.vstack(parts, format="csc"), dtype=float)
        M.sum_duplicates()
        M.eliminate_zeros()
        M.sort_indices()
        return cls(it, L, R, rho, M, np.concatenate(defect), inner,
                   mesh.n_vertices, mesh.n_boundary_loops, mesh.chi)  # fmt: skip

    def base(self, N: int) -> np.ndarray:
        """``c = N (K̄ − Mρ) / 2π`` ``(m,)`` int64: the indices of a field that wraps nowhere.

        Raises
        ------
        TopologyError
            If ``c`` is not an integer to ``INTEGER_TOL`` (the mesh's transport does not
            close around its cycles: no field on it has integer indices).
        """
        N = int(N)
        if N not in self._base:
            v = (self.defect - self.incidence @ self.transport) * (N / (2 * np.pi))
            r = np.rint(v)
            res = np.abs(v - r)
            if res.size and float(res.max()) > INTEGER_TOL:
                raise TopologyError(
                    f"{self._row_name(int(np.argmax(res)))}: index "
                    f"{v[int(np.argmax(res))]:.9f} is not an integer (residual "
                    f"{float(res.max()):.2e}); θ is not a trivial connection"
                )
            self._base[N] = r.astype(np.int64)
        return self._base[N]

    def _row_name(self, i: int) -> str:
        nv = self.inner.size
        if i < nv:
            return f"vertex {int(self.inner[i])}"
        if i < nv + self.n_loops:
            return f"boundary loop {i - nv}"
        return f"generator {i - nv - self.n_loops}"

    def wrapped_edges(self, angles: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
        """The interior edges (positions in :attr:`edges`) where one frame's matching wraps.

        Parameters
        ----------
        angles : (|F|,) float
        N : int

        Returns
        -------
        e : (w,) intp
            Positions of the edges with ``k_e ≠ 0`` (``wrap(x_e) = x_e + (2π/N) k_e``).
        k : (w,) int64
            Their ``k_e``: ``half − np.mod(half − x_e, p)`` is principal matching's
            ``θ_e`` exactly (``wrap_angle``), and ``k_e = rint((θ_e − x_e) / p)``.
        """
        p = 2 * np.pi / N
        half = 0.5 * p
        y = angles[self.right]
        y -= angles[self.left]
        y -= self.transport  # x_e, the same operations as principal_matching
        np.subtract(half, y, out=y)  # half − x
        e = np.flatnonzero((y < 0.0) | (y >= p))
        if not e.size:
            return e, np.zeros(0, dtype=np.int64)
        ye = y[e]
        m = np.mod(ye, p)  # θ = half − m, and θ − x = (half − x) − m = ye − m
        k = np.rint((ye - m) / p).astype(np.int64)
        nz = k != 0
        return e[nz], k[nz]


def frame_indices(mesh: TriMesh, N: int, angles: np.ndarray, *, first: int = 0) -> FrameIndices:
    """The indices of ``b`` frames of an N-RoSy field by principal matching.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    angles : (b, |F|) or (|F|,) float
        Representative angles per frame (rad); magnitudes do not enter the indices.
    first : int
        The first frame's number (for an error message only).

    Returns
    -------
    FrameIndices
        The same integers as ``field_indices(mesh, NRoSyField(N, angles[j], …))[1]``
        frame by frame (module notes).

    Raises
    ------
    TopologyError
        If a cycle sum is not ``2π/N`` times an integer, naming the vertex, loop or
        generator (and, on the frame-by-frame path, the frame).
    """
    a = np.asarray(angles, dtype=float)
    a = a[None, :] if a.ndim == 1 else a
    op = IndexOperator.of(mesh)
    b, m = a.shape[0], op.n_rows
    if b and float(np.abs(a).max()) > ANGLE_BOUND:
        return _frame_by_frame(mesh, N, a, first)
    c = op.base(N)
    es, js, ks = [], [], []
    for j in range(b):
        e, k = op.wrapped_edges(a[j], N)
        es.append(e)
        ks.append(k)
        js.append(np.full(e.size, j, dtype=np.intp))
    I = np.repeat(c[None, :], b, axis=0)  # (b, m)
    e = np.concatenate(es) if es else np.zeros(0, dtype=np.intp)
    if e.size:
        k, j = np.concatenate(ks), np.concatenate(js)
        # M k over the wrapped edges' columns only: their CSC entries, expanded
        M = op.incidence
        start, cnt = M.indptr[e], np.diff(M.indptr)[e]
        owner = np.repeat(np.arange(e.size), cnt)
        pos = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        pos += np.repeat(start, cnt)
        w = M.data[pos] * k[owner]
        flat = j[owner] * m + M.indices[pos]
        I += np.rint(np.bincount(flat, weights=w, minlength=b * m)).astype(np.int64).reshape(b, m)
    nv = op.inner.size
    vertex = np.zeros((b, op.n_vertices), dtype=np.int64)
    vertex[:, op.inner] = I[:, :nv]
    boundary = np.ascontiguousarray(I[:, nv : nv + op.n_loops])
    generator = np.ascontiguousarray(I[:, nv + op.n_loops :])
    return FrameIndices(int(N), vertex, boundary, generator, op.chi)


def _frame_by_frame(mesh: TriMesh, N: int, a: np.ndarray, first: int) -> FrameIndices:
    """:func:`field_indices` per frame (angles beyond :data:`ANGLE_BOUND`)."""
    got = []
    for j in range(a.shape[0]):
        try:
            got.append(field_indices(mesh, NRoSyField.unit(N, a[j]))[1])
        except TopologyError as exc:
            raise TopologyError(f"frame {first + j}: {exc}") from None
    return FrameIndices(
        int(N),
        np.stack([g.vertex for g in got]),
        np.stack([g.boundary for g in got]).reshape(len(got), -1),
        np.stack([g.generator for g in got]).reshape(len(got), -1),
        mesh.chi,
    )
