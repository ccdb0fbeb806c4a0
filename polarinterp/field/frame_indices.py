"""The indices of many frames at once: integer wrap counts and one sparse product.

:func:`polarinterp.field.matching.field_indices` computes one field's indices from the
principal-matching connection: ``θ_e = wrap(x_e)`` with ``x_e = φ_R − φ_L − ρ_e``
(``wrap`` into ``(−π/N, π/N]``), then ``I = N (Mθ + K̄) / 2π`` rounded, where the rows of
``M`` are ``d0ᵀ`` at the interior vertices, the boundary loops' sums of them and the
generator cycles. A run recomputes the indices of every output frame and of every frame
of the linear baseline (:mod:`polarinterp.run.frame_metrics`); here the same integers
come for a block of frames ``(b, |F|)`` from two facts:

* ``wrap(x) = x + p k`` with ``p = 2π/N`` and an integer ``k_e`` per edge;
* every row of ``M`` is a closed cycle of the dual (a vertex's ring, a loop's band of
  faces, a generator), so ``M (φ_R − φ_L) = 0``; hence
  ``I = N (K̄ − Mρ) / 2π + M k = c + M k``, with the integer ``c`` computed once per
  mesh and ``N`` (:meth:`IndexOperator.base`).

Per frame this is two gathers of the angles, ``k_e = ⌊(p/2 − x_e)/p⌋`` (with the
few edges whose remainder lies within rounding of ``0`` or ``p`` sent through
``np.mod`` itself, so that ``k_e`` is exactly the integer ``wrap_angle``'s ``np.mod``
takes away) and, for the block, one sparse product ``M k`` (sums of ``±k_e``: exact).
The integers equal ``field_indices``' (which rounds the same sums from within
:data:`~polarinterp.field.matching.INTEGER_TOL`); ``tests/test_frame_indices.py``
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
    rho_max : float
        ``max |ρ_e|`` (bounds the rounding in :meth:`wrap_counts`).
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
    rho_max: float = 0.0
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
                   mesh.n_vertices, mesh.n_boundary_loops, mesh.chi,
                   float(np.abs(rho).max(initial=0.0)))  # fmt: skip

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

    def wrap_counts(
        self, angles: np.ndarray, N: int, eps: float
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """Principal matching's ``k_e`` on the interior edges for one frame.

        ``wrap_angle(x_e, p) = half − np.mod(half − x_e, p) = x_e + p k_e`` with
        ``x_e = φ_R − φ_L − ρ_e`` (the same operations as
        :func:`~polarinterp.field.matching.principal_matching`) and ``p = 2π/N``, so
        ``k_e`` is the integer ``np.mod`` takes away from ``y = half − x_e``: 0 where
        ``0 ≤ y < p``; elsewhere ``⌊y / p⌋`` unless ``y − ⌊y/p⌋ p`` comes within ``eps``
        (a bound of its rounding) of ``0`` or ``p``, where ``np.mod`` itself decides.

        Parameters
        ----------
        angles : (|F|,) float
        N : int
        eps : float
            Bound of the rounding of ``y − ⌊y/p⌋ p`` (``frame_indices``: a few ulp of
            the largest ``|y|``).

        Returns
        -------
        e : (w,) intp or None
            The edges (positions in :attr:`edges`) with ``k_e ≠ 0`` when they are few
            (then ``k`` is ``(w,)``); ``None`` when ``k`` is ``(|E_int|,)``, every edge.
        k : float (integral values)
        """
        p = 2 * np.pi / N
        half = 0.5 * p
        y = angles[self.right]
        y -= angles[self.left]
        y -= self.transport  # x_e
        np.subtract(half, y, out=y)  # half − x_e
        out = (y < 0.0) | (y >= p)
        if 8 * np.count_nonzero(out) <= y.size:  # few wrap (face bases that agree): those
            e = np.flatnonzero(out)
            ye = y[e]
            return e, np.rint((ye - np.mod(ye, p)) / p)
        k = np.divide(y, p)
        np.floor(k, out=k)
        r = np.multiply(k, p)
        np.subtract(y, r, out=r)  # y − K p, to within eps
        near = (r < eps) | (r > p - eps)
        if near.any():  # np.mod's own K: θ = half − m, K = (y − m) / p
            yn = y[near]
            k[near] = np.rint((yn - np.mod(yn, p)) / p)
        return None, k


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
    amax = max(float(a.max()), -float(a.min())) if a.size else 0.0
    if amax > ANGLE_BOUND:
        return _frame_by_frame(mesh, N, a, first)
    c = op.base(N)
    # |y| = |p/2 − x| ≤ 2 max|φ| + max|ρ| + p/2; K p and y − K p round by ≤ ½ ulp each
    eps = 8 * float(np.spacing(2 * amax + op.rho_max + 4 * np.pi / N))
    I = np.repeat(c[None, :], b, axis=0)  # (b, m)
    M = op.incidence
    dense: list[tuple[int, np.ndarray]] = []
    es, js, ks = [], [], []
    for j in range(b):
        e, k = op.wrap_counts(a[j], N, eps)
        if e is None:
            dense.append((j, k))
        elif e.size:
            es.append(e)
            ks.append(k)
            js.append(np.full(e.size, j, dtype=np.intp))
    for j, k in dense:  # M k for a whole frame (sums of ±k_e: exact)
        I[j] += np.rint(M @ k).astype(np.int64)
    if es:  # M k over the few wrapped edges' columns: their CSC entries, expanded
        e, k, j = np.concatenate(es), np.concatenate(ks), np.concatenate(js)
        start, cnt = M.indptr[e], np.diff(M.indptr)[e]
        owner = np.repeat(np.arange(e.size), cnt)
        pos = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        pos += np.repeat(start, cnt)
        flat = j[owner] * m + M.indices[pos]
        add = np.bincount(flat, weights=M.data[pos] * k[owner], minlength=b * m)
        I += np.rint(add).astype(np.int64).reshape(b, m)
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
