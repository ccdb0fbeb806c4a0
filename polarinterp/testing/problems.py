r"""Problem factories with known answers, for conformance checks.

Every factory is deterministic in its ``seed`` and needs only numpy/scipy, so a
plugin author can run the same cases polarinterp's built-ins pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from polarinterp.stages.matcher import MatchingProblem, Sites
from polarinterp.stages.synchronizer import SynchronizationProblem

__all__ = [
    "GeodesicCase",
    "PoissonCase",
    "SyncCase",
    "TransportCase",
    "flat_grid_mesh",
    "geodesic_case",
    "grid_laplacian",
    "matching_problem",
    "poisson_case",
    "reference_transport_objective",
    "sync_case",
    "transport_case",
]


def flat_grid_mesh(n: int = 8, size: float = 1.0) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A flat, CCW-triangulated ``n × n``-vertex square grid in the ``z = 0`` plane.

    Returns
    -------
    V : ndarray, shape (n*n, 3)
    F : ndarray of int64, shape (2*(n-1)**2, 3)
    """
    xs = np.linspace(0.0, size, n)
    X, Y = np.meshgrid(xs, xs, indexing="xy")
    V = np.column_stack([X.ravel(), Y.ravel(), np.zeros(n * n)])
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            b, c, d = a + 1, a + n, a + n + 1
            faces.append((a, b, d))
            faces.append((a, d, c))
    return V, np.asarray(faces, dtype=np.int64)


def grid_laplacian(n: int = 10) -> sp.csr_matrix:
    """Cotangent Laplacian of :func:`flat_grid_mesh` (symmetric PSD, constant null space)."""
    V, F = flat_grid_mesh(n)
    nV = V.shape[0]
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        u, w = V[i] - V[o], V[j] - V[o]
        cot = np.einsum("ij,ij->i", u, w) / np.linalg.norm(np.cross(u, w), axis=1)
        rows += [i, j]
        cols += [j, i]
        vals += [-0.5 * cot, -0.5 * cot]
    W = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nV, nV)
    ).tocsr()
    L = sp.diags(-np.asarray(W.sum(axis=1)).ravel()) + W
    return sp.csr_matrix(L)


@dataclass(frozen=True)
class PoissonCase:
    """A pinned Poisson problem and its reference solution.

    Attributes
    ----------
    A : csr_matrix, shape (n, n)
        Singular PSD Laplacian (real) or a Hermitian PSD connection Laplacian (complex).
    B : ndarray, shape (n, k)
    pin : int
    X : ndarray, shape (n, k)
        Reference solution with ``X[pin] = 0`` (dense solve).
    """

    A: sp.csr_matrix
    B: NDArray
    pin: int
    X: NDArray


def poisson_case(n: int = 10, k: int = 5, *, complex_: bool = False, seed: int = 0) -> PoissonCase:
    """A pinned grid-Laplacian problem with ``k`` right-hand sides.

    With ``complex_`` the matrix is a Hermitian connection Laplacian
    (:math:`L_{ij} \\to L_{ij} e^{i\\phi_{ij}}` off the diagonal), still singular-free
    only after pinning.
    """
    rng = np.random.default_rng(seed)
    L = grid_laplacian(n)
    if complex_:
        C = sp.triu(L, k=1).tocoo()
        phase = np.exp(1j * rng.uniform(-0.3, 0.3, C.nnz))
        U = sp.coo_matrix((C.data * phase, (C.row, C.col)), shape=L.shape)
        A = sp.csr_matrix(U + U.conj().T + sp.diags(L.diagonal()))
        B = rng.standard_normal((L.shape[0], k)) + 1j * rng.standard_normal((L.shape[0], k))
    else:
        A = L
        B = rng.standard_normal((L.shape[0], k))
    pin = 0
    free = np.arange(1, A.shape[0])
    X = np.zeros_like(B)
    X[free] = np.linalg.solve(A[free][:, free].toarray(), B[free])
    return PoissonCase(A=A, B=B, pin=pin, X=X)


@dataclass(frozen=True)
class TransportCase:
    """A signed transport problem (§5) with integer supplies of both signs.

    Attributes
    ----------
    D2 : ndarray, shape (m0, m1)
    q0 : ndarray of int64, shape (m0,)
    q1 : ndarray of int64, shape (m1,)
        ``q0.sum() == q1.sum()``.
    """

    D2: NDArray[np.float64]
    q0: NDArray[np.int64]
    q1: NDArray[np.int64]


def transport_case(m0: int = 5, m1: int = 6, *, seed: int = 0, max_index: int = 3) -> TransportCase:
    """Random points in the unit square, squared distances, balanced integer indices."""
    rng = np.random.default_rng(seed)
    P0, P1 = rng.random((m0, 2)), rng.random((m1, 2))
    D2 = ((P0[:, None, :] - P1[None, :, :]) ** 2).sum(-1)

    def nonzero(m: int) -> NDArray[np.int64]:
        q = rng.integers(1, max_index + 1, m) * rng.choice([-1, 1], m)
        return q.astype(np.int64)

    q0, q1 = nonzero(m0), nonzero(m1)
    diff = int(q0.sum() - q1.sum())
    i = 0
    while diff != 0:  # move the imbalance onto q1, keeping entries nonzero
        step = int(np.sign(diff))
        if q1[i % m1] + step != 0:
            q1[i % m1] += step
            diff -= step
        i += 1
    return TransportCase(D2=D2, q0=q0, q1=q1)


def matching_problem(case: TransportCase, N: int = 1) -> MatchingProblem:
    """The :class:`MatchingProblem` of a :class:`TransportCase` (all sites are vertices)."""
    m0, m1 = case.q0.size, case.q1.size
    sources = Sites(np.arange(m0, dtype=np.int64), -np.ones(m0, np.int64), case.q0)
    targets = Sites(np.arange(m1, dtype=np.int64) + m0, -np.ones(m1, np.int64), case.q1)
    return MatchingProblem(N=N, sources=sources, targets=targets, cost=case.D2)


def reference_transport_objective(case: TransportCase) -> float:
    """Optimal value of (4) by scipy's HiGHS (independent of any polarinterp backend)."""
    from scipy.optimize import linprog

    m, n = case.D2.shape
    rows = sp.kron(sp.identity(m), np.ones((1, n)))
    cols = sp.kron(np.ones((1, m)), sp.identity(n))
    A = sp.vstack([sp.hstack([rows, -rows]), sp.hstack([cols, -cols])]).tocsr()
    c = np.concatenate([case.D2.ravel(), case.D2.ravel()])
    res = linprog(c, A_eq=A, b_eq=np.concatenate([case.q0, case.q1]).astype(float),
                  bounds=(0, None), method="highs")
    if res.status != 0:
        raise RuntimeError(f"reference transport LP failed: {res.message}")
    return float(res.fun)


@dataclass(frozen=True)
class SyncCase:
    """A chain synchronisation problem with a known answer.

    Frames are :math:`v^k = \\bar z_k v` (one field rotated), so the optimum
    :math:`z_k v^k = v` is ``z``; ``C`` follows the sdp backends' convention
    (maximised, :math:`C_{k,k-1} = \\langle v^k, v^{k-1}\\rangle`).

    Attributes
    ----------
    C : ndarray of complex, shape (m, m)
    fixed : dict of int to complex
        ``{0: z[0], m-1: z[-1]}``.
    z : ndarray of complex, shape (m,)
        The answer.
    """

    C: NDArray[np.complex128]
    fixed: dict[int, complex]
    z: NDArray[np.complex128]

    def problem(self) -> SynchronizationProblem:
        """As a stage :class:`SynchronizationProblem`."""
        idx = np.array(sorted(self.fixed), dtype=np.int64)
        return SynchronizationProblem(
            C=self.C, fixed_index=idx,
            fixed_value=np.array([self.fixed[i] for i in idx], dtype=np.complex128),
        )


def sync_case(m: int = 9, n_faces: int = 40, *, seed: int = 0) -> SyncCase:
    """Random unit field, smoothly varying true rotations (steps < π/4)."""
    rng = np.random.default_rng(seed)
    v = np.exp(1j * rng.uniform(-np.pi, np.pi, n_faces))
    angles = np.cumsum(rng.uniform(-0.6, 0.6, m))
    z = np.exp(1j * angles)
    frames = np.conj(z)[:, None] * v[None, :]
    c = np.einsum("kf,kf->k", frames[1:].conj(), frames[:-1])
    C = np.zeros((m, m), dtype=np.complex128)
    k = np.arange(1, m)
    C[k, k - 1] = c
    C[k - 1, k] = c.conj()
    return SyncCase(C=C, fixed={0: complex(z[0]), m - 1: complex(z[-1])}, z=z)


@dataclass(frozen=True)
class GeodesicCase:
    """A flat convex mesh, where geodesic distance is Euclidean distance.

    Attributes
    ----------
    V, F : ndarray
    sources : ndarray of int64
    D : ndarray, shape (len(sources), nV)
        Exact distances.
    """

    V: NDArray[np.float64]
    F: NDArray[np.int64]
    sources: NDArray[np.int64]
    D: NDArray[np.float64]


def geodesic_case(n: int = 9) -> GeodesicCase:
    """Flat grid with a corner and a centre source."""
    V, F = flat_grid_mesh(n)
    sources = np.array([0, (n * n) // 2], dtype=np.int64)
    D = np.linalg.norm(V[sources][:, None, :] - V[None, :, :], axis=-1)
    return GeodesicCase(V=V, F=F, sources=sources, D=D)
