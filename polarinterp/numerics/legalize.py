r"""Legal connections: every edge's rotation under :math:`π/N` (an improvement over the paper).

Principal matching (``docs/conventions.md``) sees the rotation across an edge only modulo
:math:`2π/N`. The interpolated connection :math:`θ^k = g^k + d_1^⊤ψ_f^k` has exactly the
prescribed holonomies, but the field reconstructed from it shows the prescribed
singularities to principal matching only if :math:`|θ^k_e| < π/N` on every interior
edge. Tight configurations break this on real meshes: a singularity on a vertex next to
a boundary whose curvature eq. 6 gathered beside it (a dipole across one edge), or a
singular vertex whose cotangent weights put most of the flux on one edge.

The detail part is free to fix it: adding :math:`d_1^⊤β` changes no holonomy around a
vertex or a boundary loop, and the generators' are held by explicit constraints. In a
frame with violations, the smallest area-weighted correction on a patch of faces around
the offending edges is

.. math::

    \min_β \tfrac12 \sum_{f∈P} \frac{A_f}{\bar A} β_f^2 \quad\text{s.t.}\quad
    |θ_e + (d_1^⊤β)_e| \le b_e \ \ ∀e \text{ touching } P,\qquad
    G\,d_1^⊤β = 0,

a small convex QP, with ``b_e = (1 − margin) π/N``, raised on
edges where a keyframe of the segment itself is closer to :math:`π/N` (it is never stricter than the
keyframes). The patch is the faces within ``rings`` vertex rings of the offending edges,
grown until the QP is feasible. The correction is continuous in time: it starts from
zero when an edge crosses ``b_e``. Keyframes are never changed.

The QP is solved exactly by a primal–dual active set
(:mod:`polarinterp.numerics.active_set`: its optimum is determined by the few edges held
at their bound, an equality-constrained least-norm problem of that size), started from
the previous frame's active set (:class:`WarmStart`; neighbouring frames differ little),
and by Clarabel (interior point, :func:`_qp`) where the active set does not settle or
its point fails the bounds check; ``LegalizeResult.qp_active_set`` /
``qp_interior_point`` / ``qp_infeasible`` count the patch QPs by outcome (solved by
either, or by neither: the patch then grows). On the Fig. 16
meshes every QP settled in 1–5 updates (chinese lion's 49 QPs: 0.04 s against Clarabel's
1.26 s), at the same optimum to Clarabel's tolerance (the fields moved by ≤ 2.4e-5 rad,
the QP objectives never above Clarabel's).

:func:`legal_correction` is that QP for one connection and any bound; keyframe design
(:mod:`polarinterp.field.correction`) uses it too.

The frames' rotations, the bounds, the patches grown around the offending edges, the
holonomy checks and the per-frame driver with its warm start serve one QP: one concept,
hence one module (its assembly is :mod:`~polarinterp.numerics.patch_qp`, its exact solver
:mod:`~polarinterp.numerics.active_set`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.numerics.active_set import ActiveSet, solve_active_set
from polarinterp.numerics.patch_qp import (
    circulation,
    grow,
    members,
    patch_equalities,
    patch_matrix,
    patch_rows,
    patch_system,
    rows_coo,
)
from polarinterp.numerics.rows import rows_product

__all__ = [
    "LegalizeResult",
    "WarmStart",
    "excess_of",
    "interior_excess",
    "interior_rotation",
    "legal_correction",
    "legalize_detail",
    "rotation_excess",
]


@dataclass
class LegalizeResult:
    """Output of :func:`legalize_detail`.

    Attributes
    ----------
    psi_f : (n+1, |F|) float
        Corrected detail functions (rows of unchanged frames are the input's; the input
        array itself when no frame needed a correction).
    corrected : list of int
        Frames that were corrected (frame numbers within the sequence).
    failed : list of int
        Frames where no feasible patch was found (left as they were).
    max_excess_before, max_excess_after : float
        Largest ``max_e |θ_e| / (π/N)`` over the non-key frames, before and after.
    max_correction : float
        Largest ``|β_f|`` (rad).
    qp_active_set, qp_interior_point, qp_infeasible : int
        Patch QPs by outcome (:func:`_patch_qp`), each after the bounds check of its
        result: solved by the active set (exact); solved by Clarabel (the active set
        unsettled or its point rejected); solved by neither (infeasible on that patch,
        or no point passing the check: the next, larger patch is tried).
    theta_in : (n+1, |E_int|) float or None
        The rotations ``g + d1ᵀψ_f`` of the returned ``psi_f`` on the interior edges
        (:func:`interior_rotation`).
    """

    psi_f: np.ndarray
    corrected: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    max_excess_before: float = 0.0
    max_excess_after: float = 0.0
    max_correction: float = 0.0
    qp_active_set: int = 0
    qp_interior_point: int = 0
    qp_infeasible: int = 0
    theta_in: np.ndarray | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """Plain data (``report.json``)."""
        return {
            "corrected_frames": [int(k) for k in self.corrected],
            "failed_frames": [int(k) for k in self.failed],
            "max_rotation_before": float(self.max_excess_before),
            "max_rotation_after": float(self.max_excess_after),
            "max_correction": float(self.max_correction),
            "qp_solves": {
                "active_set": int(self.qp_active_set),
                "interior_point": int(self.qp_interior_point),
                "infeasible": int(self.qp_infeasible),
            },
        }


def rotation_excess(mesh: TriMesh, N: int, theta: np.ndarray) -> np.ndarray:
    """``max_e |θ_e| / (π/N)`` over interior edges, per frame ``(n+1,)`` for ``θ`` ``(n+1, |E|)``.

    A frame's singularities are visible to principal matching iff its value is ``< 1``.
    """
    th = np.atleast_2d(theta)[:, mesh.interior_edges]
    if th.shape[1] == 0:
        return np.zeros(th.shape[0])
    return np.abs(th).max(axis=1) * N / np.pi


def interior_rotation(
    mesh: TriMesh, connection: np.ndarray, psi_f: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """``θ = g + d1ᵀψ_f`` on the interior edges, ``(k, |E_int|)`` (C order).

    ``connection`` ``(k, |E|)`` and ``psi_f`` ``(k, |F|)``; columns in the order of
    ``np.flatnonzero(mesh.interior_edges)``. The same values as
    ``(connection + (d1ᵀ psi_fᵀ)ᵀ)[:, mesh.interior_edges]``, without the boundary rows
    of the product. One sparse matrix-vector product per frame, each written into its
    row of the result: the same sums in the same order (a CSR row's entries, from 0) as
    the product on all frames at once, without that product's two layout copies
    (``psi_fᵀ`` to ``(|F|, k)`` C order and the result back; 2.6x faster on 100k faces
    and 52 frames, bit for bit the same: ``tests/test_vectorised_equivalence.py``).
    On a closed mesh every edge is interior and ``connection`` is added as it is (the
    gather of all its columns is a copy: the same sums); else its interior columns are
    gathered by fancy index (half the time of ``np.take(…, axis=1)``, the same values).
    ``out`` ``(k, |E_int|)``: written there (a caller's preallocated block).
    """
    st = _structure(mesh)
    g = np.atleast_2d(connection)
    psi = np.atleast_2d(psi_f)
    th = rows_product(st.d1T_in, psi, out)
    th += g if st.closed else g[:, st.inner_idx]
    return th


def excess_of(N: int, theta_in: np.ndarray) -> np.ndarray:
    """``max_e |θ_e| / (π/N)`` per row of interior rotations ``(k, |E_int|)`` → ``(k,)``."""
    th = np.atleast_2d(theta_in)
    if th.shape[1] == 0:
        return np.zeros(th.shape[0])
    return np.maximum(th.max(axis=1), -th.min(axis=1)) * N / np.pi


def interior_excess(
    mesh: TriMesh, N: int, connection: np.ndarray, psi_f: np.ndarray
) -> np.ndarray:
    """:func:`rotation_excess` of ``θ = g + d1ᵀψ_f`` per frame, on the interior edges only.

    ``connection`` ``(k, |E|)`` and ``psi_f`` ``(k, |F|)``; the same values as
    ``rotation_excess(mesh, N, connection + (d1ᵀ psi_fᵀ)ᵀ)`` without the boundary rows of
    the product (:func:`interior_rotation`).
    """
    return excess_of(N, interior_rotation(mesh, connection, psi_f))


def _vertex_faces(mesh: TriMesh) -> sp.csr_matrix:
    def build() -> sp.csr_matrix:
        F = mesh.F
        nF = F.shape[0]
        rows = F.reshape(-1)
        cols = np.repeat(np.arange(nF), 3)
        return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(mesh.n_vertices, nF))

    return mesh.cached("legalize.vertex_faces", build)


#: Clarabel's gap and feasibility tolerances for the legalisation QP (the result is then
#: checked against the bounds to 1e-6 rad, :func:`legal_correction`).
QP_TOL = 1e-9


def _qp(
    weights: np.ndarray, A: sp.csc_matrix, b: np.ndarray, n_eq: int, n_in: int
) -> np.ndarray | None:
    """``argmin ½ Σ w_i x_i²`` s.t. ``(A x)[:n_eq] = b[:n_eq]``, ``(A x)[n_eq:] ≤ b[n_eq:]``.

    ``None`` if infeasible. ``A`` (CSC, sorted indices) has the ``n_eq`` equality rows
    first, then ``n_in`` inequality rows. Solved by Clarabel (an interior-point method;
    equalities a zero cone, inequalities a nonnegative cone). An active-set QP (HiGHS's,
    used before) took 20–50 s on the 3000-face patches a 60k-face scan needs, where
    Clarabel's ten to fifteen Newton steps take 0.03 s, to the same optimum (1e-8).
    """
    import clarabel

    n = A.shape[1]
    cones = ([clarabel.ZeroConeT(n_eq)] if n_eq else []) + (
        [clarabel.NonnegativeConeT(n_in)] if n_in else []
    )
    w = np.asarray(weights, dtype=float)
    ar = np.arange(n + 1, dtype=np.int64)
    P = sp.csc_matrix((w, ar[:n], ar), shape=(n, n))  # the diagonal, built directly
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = QP_TOL
    solver = clarabel.DefaultSolver(P, np.zeros(n), A, b, cones, settings)
    sol = solver.solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        return None
    x = np.asarray(sol.x, dtype=float)
    return x if np.all(np.isfinite(x)) else None


@dataclass
class WarmStart:
    """The active set of the last patch QP solved, by mesh edge (:func:`legalize_detail`
    hands it from one frame to the next; any value gives the same optimum).

    Attributes
    ----------
    edges : (k,) int64
        Edges held at their bound.
    sign : (k,) int8
        +1 where ``θ_e + (d1ᵀβ)_e`` is at ``+b_e``, −1 at ``−b_e``.
    active_set, interior_point, infeasible : int
        Patch QPs by outcome (:func:`_patch_qp`): accepted from the active set, accepted
        from Clarabel, and solved by neither (no point passing the bounds check).
    """

    edges: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    sign: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    active_set: int = 0
    interior_point: int = 0
    infeasible: int = 0


def _fits(
    theta: np.ndarray,
    bound: np.ndarray,
    C: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    beta_p: np.ndarray,
) -> bool:
    """Whether ``|θ + d1ᵀβ_P| ≤ bound`` (to 1e-6 rad, the QP feasibility tolerance) on the
    patch's edges ``C`` (only they change; every edge over its bound is one)."""
    r_, lc, v = rows
    new = theta[C] + np.bincount(r_, weights=v * beta_p[lc], minlength=C.size)
    return bool(np.all(np.abs(new) <= bound[C] + 1e-6))


def _patch_qp(
    st: _Structure,
    theta: np.ndarray,
    bound: np.ndarray,
    C: np.ndarray,
    P: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    warm: WarmStart | None,
) -> np.ndarray | None:
    """The patch QP's optimum ``β_P``, checked against the bounds (:func:`_fits`).

    By active set (:mod:`~polarinterp.numerics.active_set`, exact); where it does not
    settle or its point fails the check, by Clarabel (:func:`_qp`) on the same patch;
    ``None`` when neither gives a point that passes (infeasible on this patch). ``warm``
    takes the accepted active set and counts the outcome.
    """
    D = patch_matrix(rows, C.size, P.size)
    E = patch_equalities(st.G, C, D)
    bc, tc = bound[C], theta[C]
    hint = None
    if warm is not None and warm.edges.size:
        loc = np.searchsorted(C, warm.edges)  # C is sorted
        loc = np.minimum(loc, C.size - 1)
        ok = C[loc] == warm.edges
        hint = ActiveSet(loc[ok], warm.sign[ok])
    sol = solve_active_set(st.areas[P], D, -bc - tc, bc - tc, E, hint)
    if sol is not None and _fits(theta, bound, C, rows, sol[0]):
        x, act = sol
        if warm is not None:
            warm.edges, warm.sign = C[act.rows], act.sign
            warm.active_set += 1
        return x
    A, b, n_eq, n_in = patch_system(st.d1T, st.G, theta, bound, C, P, rows)
    x = _qp(st.areas[P], A, b, n_eq, n_in)
    ok = x is not None and _fits(theta, bound, C, rows, x)
    if warm is not None:
        if ok:
            warm.interior_point += 1
        else:
            warm.infeasible += 1
    return x if ok else None


class _Structure:
    """Per-mesh arrays the legalisation reuses for every frame (:meth:`TriMesh.cached`)."""

    def __init__(self, mesh: TriMesh) -> None:
        t = mesh.topology
        self.inner = mesh.interior_edges
        self.inner_idx = np.flatnonzero(self.inner)
        self.inner_pos = np.full(mesh.n_edges, -1, dtype=np.int64)  # edge → its column
        self.inner_pos[self.inner_idx] = np.arange(self.inner_idx.size)
        self.closed = bool(self.inner_idx.size == mesh.n_edges)  # every edge interior
        self.ie = t.edges[self.inner]
        self.iv = mesh.interior_vertices
        self.d0T = sp.csr_matrix(mesh.d0.T)
        self.d1T = sp.csr_matrix(mesh.d1.T)
        self.d1T.sort_indices()
        self.d1T_in = self.d1T[self.inner_idx]  # rows of the interior edges
        self.adj = mesh.vertex_adjacency
        self.F = mesh.F
        ef = t.edge_faces
        self.ef0 = np.maximum(ef[:, 0], 0)
        self.ef1 = np.maximum(ef[:, 1], 0)
        self.has0, self.has1 = ef[:, 0] >= 0, ef[:, 1] >= 0
        # per loop: its vertices and the interior edges leaving it (one end on the loop)
        loops = t.vertex_loop[self.ie]
        self.loops = [
            (np.asarray(lp), np.flatnonzero((loops[:, 0] == i) != (loops[:, 1] == i)))
            for i, lp in enumerate(mesh.boundary_loops)
        ]
        self.areas = mesh.face_areas / mesh.face_areas.mean()
        self.G = sp.csr_matrix(mesh.generators)
        # for patches grown and checked locally (cost of the patch, not of the mesh)
        self.d0T.sort_indices()
        self.vf = _vertex_faces(mesh)  # (|V|, |F|) incidence, sorted columns per row
        self.vf.sort_indices()
        self.fe = t.face_edges
        self.adj.sort_indices()
        nl = len(self.loops)
        le = np.concatenate([self.inner_idx[lv] for _, lv in self.loops] or [np.zeros(0, int)])
        ll = np.concatenate([np.full(lv.size, i) for i, (_, lv) in enumerate(self.loops)]
                            or [np.zeros(0, int)])  # fmt: skip
        self.edge_loops = sp.csr_matrix(
            (np.ones(le.size), (le, ll)), shape=(mesh.n_edges, max(nl, 1))
        )  # the loops an interior edge leaves

    def caps(self, bound: np.ndarray) -> tuple[np.ndarray, list[float]]:
        """Holonomy capacity of every vertex and loop under ``bound`` (see
        :func:`_holonomies_fit`)."""
        b = bound[self.inner]
        cap = np.bincount(self.ie.reshape(-1), weights=np.repeat(b, 2), minlength=self.iv.size)
        return cap, [float(b[leaving].sum()) for _, leaving in self.loops]


def _structure(mesh: TriMesh) -> _Structure:
    return mesh.cached("legalize.structure", lambda: _Structure(mesh))


def _holonomies_fit(
    mesh: TriMesh,
    theta: np.ndarray,
    bound: np.ndarray,
    caps: tuple[np.ndarray, list[float]] | None = None,
    bad: np.ndarray | None = None,
) -> bool:
    """Whether every interior vertex's and boundary loop's holonomy fits under ``bound``.

    ``d1ᵀβ`` changes neither, so where ``|(d0ᵀθ)_v|`` exceeds the sum of the bounds of
    ``v``'s edges (or a loop's holonomy that of the edges leaving it) no patch is
    feasible: the QPs are not tried. ``caps`` are those sums when already known
    (:meth:`_Structure.caps` of the same ``bound``), ``bad`` the interior edges over it
    (``np.flatnonzero(inner & (|θ| > bound))``) when the caller has them.
    """
    st = _structure(mesh)
    cap, loop_cap = caps if caps is not None else st.caps(bound)
    if bad is None:
        bad = np.flatnonzero(st.inner & (np.abs(theta) > bound))
    # only a vertex or loop with an edge over its bound can exceed its capacity (the
    # others' holonomies are sums of rotations each under its bound): check those
    th = np.where(st.inner, theta, 0.0)
    ends = np.unique(mesh.topology.edges[bad].reshape(-1))
    verts = ends[st.iv[ends]]
    if verts.size and np.any(np.abs(circulation(st.d0T, th, verts)) > cap[verts] * (1.0 + 1e-9)):
        return False
    if bad.size and len(st.loops):
        _, loops, _ = rows_coo(st.edge_loops, bad)
        for i in np.unique(loops):
            lp = st.loops[int(i)][0]
            if abs(circulation(st.d0T, th, lp).sum()) > loop_cap[int(i)] * (1.0 + 1e-9):
                return False
    return True


def legal_correction(
    mesh: TriMesh,
    theta: np.ndarray,
    bound: float | np.ndarray,
    rings: Sequence[int] = (2, 4, 8, 16),
    *,
    whole_mesh: bool = False,
) -> np.ndarray | None:
    """The smallest ``β`` ``(|F|,)`` with ``|θ + d1ᵀβ| ≤ bound`` on every interior edge.

    The QP of the module notes on a patch: the faces within ``r`` vertex rings of the
    edges where ``|θ_e| > bound_e``, for each ``r`` of ``rings`` in turn, then (with
    ``whole_mesh``) every face. Vertex and boundary-loop holonomies cannot change;
    generator holonomies are held by constraints. When a vertex's or loop's holonomy
    exceeds what the bounds of its edges carry, no QP is tried (``None``).

    Parameters
    ----------
    mesh : TriMesh
    theta : (|E|,) float
        A connection (radians), zero on boundary edges.
    bound : float or (|E|,) float
        Largest admissible ``|θ_e|`` (radians).
    rings : sequence of int
        Patch radii tried in turn.
    whole_mesh : bool
        Try the whole mesh when no patch is feasible.

    Returns
    -------
    (|F|,) float or None
        ``β`` (radians; zero outside the patch; all zero when no edge exceeds its bound),
        or ``None`` when no patch is feasible.
    """
    return _legal_correction(mesh, theta, bound, rings, whole_mesh=whole_mesh)


def _legal_correction(
    mesh: TriMesh,
    theta: np.ndarray,
    bound: float | np.ndarray,
    rings: Sequence[int],
    *,
    whole_mesh: bool = False,
    caps: tuple[np.ndarray, list[float]] | None = None,
    warm: WarmStart | None = None,
) -> np.ndarray | None:
    """:func:`legal_correction`, with the holonomy capacities of ``bound`` when known and
    the active set of a neighbouring frame's QP (``warm``, updated in place)."""
    got = _patch_correction(mesh, theta, bound, rings, whole_mesh=whole_mesh, caps=caps,
                            warm=warm)  # fmt: skip
    if got is None:
        return None
    beta = np.zeros(mesh.n_faces)
    beta[got.faces] = got.beta
    return beta


@dataclass
class _Patch:
    """A patch QP's accepted correction: ``beta`` ``(|P|,)`` on the faces ``faces``
    (sorted), the interior edges ``edges`` touching them (sorted) and ``d1ᵀ[edges,
    faces]`` as COO ``rows`` (:func:`~polarinterp.numerics.patch_qp.patch_rows`)."""

    faces: np.ndarray
    edges: np.ndarray
    rows: tuple[np.ndarray, np.ndarray, np.ndarray]
    beta: np.ndarray

    def edge_change(self) -> np.ndarray:
        """``(d1ᵀβ)`` on ``edges``: each edge's terms summed in ``d1ᵀ``'s row order, from
        zero (the values of ``d1ᵀ @ β`` there, the zero terms outside the patch left
        out; the other edges do not change)."""
        r_, lc, v = self.rows
        return np.bincount(r_, weights=v * self.beta[lc], minlength=self.edges.size)


def _patch_correction(
    mesh: TriMesh,
    theta: np.ndarray,
    bound: float | np.ndarray,
    rings: Sequence[int],
    *,
    whole_mesh: bool = False,
    caps: tuple[np.ndarray, list[float]] | None = None,
    warm: WarmStart | None = None,
) -> _Patch | None:
    """:func:`_legal_correction` on the patch it solved (no ``(|F|,)`` array): an empty
    patch when no edge exceeds its bound, ``None`` when no patch is feasible."""
    st = _structure(mesh)
    inner = st.inner
    bound = np.broadcast_to(np.asarray(bound, dtype=float), (mesh.n_edges,))
    bad = np.flatnonzero(inner & (np.abs(theta) > bound))
    if bad.size == 0:
        none = np.zeros(0, dtype=np.int64)
        return _Patch(none, none, (none, none, np.zeros(0)), np.zeros(0))
    if not _holonomies_fit(mesh, theta, bound, caps, bad):
        return None
    d1T = st.d1T
    patches: list[int | None] = [int(r) for r in rings] + ([None] if whole_mesh else [])
    mark = np.unique(mesh.topology.edges[bad].reshape(-1))
    grown = 0
    for r in patches:
        if r is None:
            P = np.arange(mesh.n_faces)
            C = st.inner_idx
        else:  # rings grow on the previous patch's
            mark = grow(st.adj, mark, r - grown)
            grown = r
            _, faces, _ = rows_coo(st.vf, mark)
            P = members(faces, mesh.n_faces)  # the faces with a vertex in the rings
            C = members(st.fe[P], mesh.n_edges)
            C = C[inner[C]]  # the interior edges touching the patch
        rows = patch_rows(d1T, C, P)
        beta_p = _patch_qp(st, theta, bound, C, P, rows, warm)  # checked (_fits)
        if beta_p is None:
            continue
        return _Patch(P, C, rows, beta_p)
    return None


def legalize_detail(
    mesh: TriMesh,
    N: int,
    connection: np.ndarray | None,
    psi_f: np.ndarray,
    *,
    fixed: Sequence[int] = (0, -1),
    margin: float = 0.05,
    rings: Sequence[int] = (2, 4, 8, 16),
    warm: WarmStart | None = None,
    theta_in: np.ndarray | None = None,
) -> LegalizeResult:
    """Correct ``ψ_f`` so that every frame's connection is legal (see module notes).

    Parameters
    ----------
    mesh : TriMesh
    N : int
    connection : (n+1, |E|) float or None
        ``g^k = ⋆1 d0 ψ_v^k + Hα^k`` (no detail part), radians; read only to form
        ``theta_in`` (``None`` when that is given).
    psi_f : (n+1, |F|) float
        Detail functions (eq. 8), radians.
    fixed : sequence of int
        Frames never changed (the keyframes).
    margin : float
        Target bound ``(1 − margin) π/N``; ``0 ≤ margin < 1``.
    rings : sequence of int
        Patch radii tried in turn.
    warm : WarmStart, optional
        The active set of the QP last solved (e.g. by the previous block of a streamed
        sequence), updated in place; frame ``k``'s QP starts from frame ``k − 1``'s. It
        changes how fast the active set settles, not the optimum.
    theta_in : (n+1, |E_int|) float, optional
        :func:`interior_rotation` of ``(connection, psi_f)`` when the caller has it
        (updated in place to that of the result: ``LegalizeResult.theta_in``).

    Returns
    -------
    LegalizeResult
    """
    if not 0.0 <= margin < 1.0:
        raise InputError(f"legalize margin must be in [0, 1), got {margin!r}")
    if connection is None and theta_in is None:
        raise InputError("legalize_detail: connection is needed without theta_in")
    g = None if connection is None else np.atleast_2d(np.asarray(connection, dtype=float))
    psi = np.asarray(psi_f, dtype=float)
    copied = False  # copy on the first correction only (frames × faces can be GBs)
    n1 = np.atleast_2d(theta_in).shape[0] if g is None else g.shape[0]
    keys = sorted({int(k) % n1 for k in fixed})
    st = _structure(mesh)
    ii = st.inner_idx
    # every frame's rotation on the interior edges at once (frames, |E_int|)
    if theta_in is None:
        assert g is not None
        theta_in = interior_rotation(mesh, g, psi)
    elif theta_in.shape != (n1, ii.size):
        raise InputError(f"theta_in must be {(n1, ii.size)}, got {theta_in.shape}")
    lim = np.pi / N
    bound = np.full(mesh.n_edges, (1.0 - margin) * lim)
    for k in keys:  # never stricter than a keyframe
        bound[ii] = np.maximum(bound[ii], np.minimum(np.abs(theta_in[k]), lim * (1.0 - 1e-9)))
    out = LegalizeResult(psi_f=psi, theta_in=theta_in)
    free = np.array([k for k in range(n1) if k not in keys], dtype=np.int64)
    if free.size == 0:
        return out
    b_in = bound[ii]
    if ii.size:  # max_e |θ_e| per frame; excess_of's values
        most = np.maximum(theta_in.max(axis=1), -theta_in.min(axis=1))
        excess = (most * N / np.pi)[free]
    else:
        most, excess = np.zeros(n1), np.zeros(free.size)
    # every bound is at least (1 − margin) π/N: a frame whose rotations all stay under it
    # needs no comparison edge by edge
    least = (1.0 - margin) * lim
    needs = np.array([bool(most[k] > least and (np.abs(theta_in[k]) > b_in).any())
                      for k in free], dtype=bool)  # fmt: skip
    out.max_excess_before = float(excess.max(initial=0.0))
    out.max_excess_after = float(excess[~needs].max(initial=0.0))
    caps = st.caps(bound) if needs.any() else None
    warm = WarmStart() if warm is None else warm
    n_as, n_ip, n_no = warm.active_set, warm.interior_point, warm.infeasible
    for j in np.flatnonzero(needs):
        k = int(free[j])
        th = np.zeros(mesh.n_edges)
        th[ii] = theta_in[k]
        got = _patch_correction(mesh, th, bound, rings, caps=caps, warm=warm)
        if got is None:
            out.failed.append(k)
            out.max_excess_after = max(out.max_excess_after, float(excess[j]))
            continue
        if not copied:
            psi, copied = psi.copy(), True
            out.psi_f = psi
        # only the patch changes: its faces' values and its edges' rotations (the sums of
        # ψ_f + β and θ + d1ᵀβ there; the zeros elsewhere added no value)
        psi[k, got.faces] += got.beta
        theta_in[k, st.inner_pos[got.edges]] += got.edge_change()
        out.corrected.append(k)
        out.max_correction = max(out.max_correction,
                                 float(np.abs(got.beta).max(initial=0.0)))  # fmt: skip
        out.max_excess_after = max(out.max_excess_after, float(excess_of(N, theta_in[k])[0]))
    out.qp_active_set = warm.active_set - n_as
    out.qp_interior_point = warm.interior_point - n_ip
    out.qp_infeasible = warm.infeasible - n_no
    return out
