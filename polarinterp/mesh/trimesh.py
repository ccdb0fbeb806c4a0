"""The :class:`TriMesh`: a validated triangle mesh and its operators, built once, cached.

One concept — the mesh and what it caches (operators, trees, factorisations by name) —
in one class, hence one module longer than most.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property
from pathlib import Path
from typing import TypeVar

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import InputError
from polarinterp.mesh import geometry as geo
from polarinterp.mesh.factor import PinnedFactor, resolve_poisson
from polarinterp.mesh.factor_cache import FactorCache
from polarinterp.mesh.harmonic import harmonic_basis
from polarinterp.mesh.operators import build_d0, build_d1, build_laplacian, build_star1
from polarinterp.mesh.topology import Topology, build_topology
from polarinterp.mesh.treecotree import DualTree, build_dual_tree, generator_cycles

T = TypeVar("T")


class TriMesh:
    """An oriented, manifold, connected triangle mesh with cached DEC operators.

    Every operator is computed on first access and cached, so one ``TriMesh`` serves
    any number of fields and frames ("prepare once, solve many").

    Parameters
    ----------
    V : (|V|, 3) float
        Vertex positions.
    F : (|F|, 3) int
        Faces, counter-clockwise.
    source : str, optional
        File name used in error messages.
    validate : bool
        Run :func:`polarinterp.mesh.validate.validate_mesh` first (default). Only skip
        it for arrays known to be valid (e.g. generated meshes).
    poisson : PoissonSolver or str, optional
        Backend for the mesh's Poisson factorisations (default:
        :func:`polarinterp.mesh.factor.default_poisson`).
    """

    def __init__(
        self,
        V: np.ndarray,
        F: np.ndarray,
        *,
        source: str | None = None,
        validate: bool = True,
        poisson: object | None = None,
    ) -> None:
        if validate:
            from polarinterp.mesh.validate import validate_mesh

            vm = validate_mesh(V, F, source=source)
            V, F = vm.V, vm.F
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        self.source = source
        self._poisson = poisson

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_file(cls, path: str | Path) -> TriMesh:
        """Load and validate an OBJ/OFF/PLY file."""
        import os

        from polarinterp.io.mesh_io import load_mesh

        if not isinstance(path, (str, os.PathLike)):
            raise InputError(f"a mesh file is named by a str or a pathlib.Path, got "
                             f"{type(path).__name__}")  # fmt: skip
        V, F = load_mesh(path)
        return cls(V, F, source=str(path))

    @classmethod
    def builtin(cls, spec: str) -> TriMesh:
        """A generated mesh by name (``"icosphere:3"``, ``"torus"``, ``"disk"`` …)."""
        from polarinterp.mesh.generate import builtin_mesh

        if not isinstance(spec, str):
            raise InputError(f"a built-in mesh is named by a string such as 'torus:48', got "
                             f"{type(spec).__name__}")  # fmt: skip
        V, F = builtin_mesh(spec)
        return cls(V, F, source=f"builtin:{spec}")

    @classmethod
    def load(cls, spec: str | Path) -> TriMesh:
        """A file path, or ``builtin:NAME`` / a bare built-in name when no such file exists."""
        s = str(spec)
        if s.startswith("builtin:"):
            return cls.builtin(s[len("builtin:") :])
        if Path(s).exists() or Path(s).suffix:
            return cls.from_file(s)
        return cls.builtin(s)

    @cached_property
    def poisson(self):
        """The Poisson backend used for this mesh's factorisations (a backend that orders
        its matrices, ``use_orderings``, uses ``factors.orderings``)."""
        backend = resolve_poisson(self._poisson)
        bind = getattr(backend, "use_orderings", None)
        if callable(bind):
            bind(self.factors.orderings)
        return backend

    def cached(self, key: str, build: Callable[[], T]) -> T:
        """Per-mesh cache for objects other modules build once per mesh.

        ``build()`` runs on the first call with ``key``; later calls return its result
        (e.g. a geodesic solver or a design-specific factorisation).
        """
        store = self.__dict__.setdefault("_extra_cache", {})
        if key not in store:
            store[key] = build()
        return store[key]

    @cached_property
    def factors(self) -> FactorCache:
        """This mesh's factorisations, by name, with a memory budget
        (:mod:`polarinterp.mesh.factor_cache`), with the orderings of its vertex graph
        (edges) and face graph (faces across interior edges)."""
        cache = FactorCache()
        cache.orderings.register_mesh(self)
        return cache

    def factor(self, A: sp.spmatrix, pinned: np.ndarray) -> PinnedFactor:
        """Factorise ``A`` with ``pinned`` unknowns fixed to 0, using :attr:`poisson`."""
        return PinnedFactor(A, pinned, self.poisson)

    # ------------------------------------------------------------------ sizes
    @property
    def n_vertices(self) -> int:
        return int(self.V.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.F.shape[0])

    @property
    def n_edges(self) -> int:
        return self.topology.n_edges

    @property
    def chi(self) -> int:
        """Euler characteristic ``χ``."""
        return self.topology.euler_characteristic

    @property
    def genus(self) -> int:
        return self.topology.genus

    @property
    def boundary_loops(self) -> tuple[np.ndarray, ...]:
        return self.topology.boundary_loops

    @property
    def n_boundary_loops(self) -> int:
        return self.topology.n_boundary_loops

    @property
    def interior_edges(self) -> np.ndarray:
        """(|E|,) bool."""
        return self.topology.interior

    @property
    def interior_vertices(self) -> np.ndarray:
        """(|V|,) bool: vertices not on the boundary."""
        return ~self.topology.boundary_vertex_mask

    # ------------------------------------------------------------------ topology
    @cached_property
    def topology(self) -> Topology:
        return build_topology(self.F, self.n_vertices)

    @cached_property
    def generators(self) -> sp.csr_matrix:
        """Dual generator cycles ``G`` ``(2g, |E|)`` (tree–cotree)."""
        return generator_cycles(self.topology)

    @cached_property
    def vertex_adjacency(self) -> sp.csr_matrix:
        """``(|V|, |V|)`` 0/1 vertex adjacency along mesh edges (symmetric CSR)."""
        e = self.topology.edges
        nV = self.n_vertices
        A = sp.coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(nV, nV))
        return (A + A.T).tocsr()

    @cached_property
    def dual_tree(self) -> DualTree:
        """BFS spanning tree of the dual graph rooted at face 0 (for integration)."""
        return build_dual_tree(self.topology, 0)

    @cached_property
    def ears(self) -> np.ndarray:
        """(|V|,) bool: vertices with no interior edge; they drop out of Poisson systems."""
        t = self.topology
        cnt = np.bincount(t.edges[t.interior].reshape(-1), minlength=self.n_vertices)
        return cnt == 0

    @cached_property
    def boundary_cycles(self) -> sp.csr_matrix:
        """``B`` ``(|B|, |E|)``: row ``b`` is the sum of the ``d0ᵀ`` rows of loop ``b``'s vertices,
        restricted to interior edges."""
        t = self.topology
        nb = t.n_boundary_loops
        S = sp.csr_matrix(
            (
                np.ones(int(t.boundary_vertex_mask.sum())),
                (t.vertex_loop[t.boundary_vertex_mask], np.flatnonzero(t.boundary_vertex_mask)),
            ),
            shape=(nb, self.n_vertices),
        )
        return sp.csr_matrix(S @ self.d0.T @ sp.diags(t.interior.astype(float)))

    # ------------------------------------------------------------------ geometry
    @cached_property
    def _normals_areas(self) -> tuple[np.ndarray, np.ndarray]:
        return geo.face_normals_areas(self.V, self.F)

    @property
    def face_normals(self) -> np.ndarray:
        """(|F|, 3) unit normals."""
        return self._normals_areas[0]

    @property
    def face_areas(self) -> np.ndarray:
        """(|F|,) areas."""
        return self._normals_areas[1]

    @cached_property
    def face_bases(self) -> tuple[np.ndarray, np.ndarray]:
        """``(B1, B2)``, each ``(|F|, 3)``."""
        return geo.face_bases(self.V, self.F, self.face_normals)

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """(|F|, 3) interior angles."""
        return geo.corner_angles(self.V, self.F)

    @cached_property
    def cotan(self) -> np.ndarray:
        """Unclamped cotan weights ``(|E|,)``."""
        return geo.cotan_weights(self.topology, self.corner_angles)

    @cached_property
    def angle_defect(self) -> np.ndarray:
        """``K̄_v`` ``(|V|,)``."""
        return geo.angle_defects(self.topology, self.F, self.corner_angles)

    @cached_property
    def loop_defect(self) -> np.ndarray:
        """``K̄_b = Σ_{v∈b} K̄_v`` ``(|B|,)`` (geodesic curvature of each loop)."""
        return np.array([self.angle_defect[lp].sum() for lp in self.boundary_loops])

    @cached_property
    def transport(self) -> np.ndarray:
        """Levi-Civita transport ``ρ`` ``(|E|,)`` (0 on boundary edges)."""
        b1, b2 = self.face_bases
        return geo.levi_civita_transport(self.V, self.topology, b1, b2)

    @cached_property
    def generator_defect(self) -> np.ndarray:
        """Generator holonomies ``K̄_c = G ρ`` ``(2g,)``."""
        return np.asarray(self.generators @ self.transport)

    @cached_property
    def mean_edge_length(self) -> float:
        e = self.topology.edges
        return float(np.linalg.norm(self.V[e[:, 1]] - self.V[e[:, 0]], axis=1).mean())

    # ------------------------------------------------------------------ operators
    @cached_property
    def d0(self) -> sp.csr_matrix:
        """``d0`` ``(|E|, |V|)``."""
        return build_d0(self.topology)

    @cached_property
    def d1(self) -> sp.csr_matrix:
        """``d1`` ``(|F|, |E|)``."""
        return build_d1(self.topology)

    @cached_property
    def star1(self) -> np.ndarray:
        """Diagonal of ``⋆1`` ``(|E|,)``."""
        return build_star1(self.topology, self.cotan)

    @cached_property
    def laplacian(self) -> sp.csc_matrix:
        """``Δ0 = d0ᵀ ⋆1 d0`` ``(|V|, |V|)``."""
        return build_laplacian(self.d0, self.star1)

    @property
    def laplacian_factor(self) -> PinnedFactor:
        """Factorisation of ``Δ0`` with the ears and the vertex of largest degree pinned
        (``factors["laplacian"]``)."""
        return self.factors.get("laplacian", self._build_laplacian_factor)

    def _build_laplacian_factor(self) -> PinnedFactor:
        # pin the most strongly connected vertex: pinning a vertex whose edges all
        # carry clamped weights leaves a near-constant mode with a tiny eigenvalue
        diag = np.where(self.ears, -np.inf, self.laplacian.diagonal())
        pin = int(np.argmax(diag))
        return self.factor(self.laplacian, np.append(np.flatnonzero(self.ears), pin))

    def factor_builds(self, names: Sequence[str]) -> list[tuple[str, Callable[[], PinnedFactor]]]:
        """``(name, build)`` of the named mesh factors (:data:`polarinterp.records.MESH_FACTORS`),
        for :meth:`FactorCache.prefetch <polarinterp.mesh.factor_cache.FactorCache.prefetch>`
        (:attr:`poisson` and :attr:`factors` are bound here, not raced for by its thread)."""
        builds = {"laplacian": self._build_laplacian_factor,
                  "face_laplacian": self._build_face_laplacian_factor}  # fmt: skip
        if unknown := [n for n in names if n not in builds]:
            choose = ", ".join(builds)
            raise InputError(f"unknown mesh factor {unknown[0]!r}. Choose one of: {choose}")
        _ = self.poisson, self.factors
        return [(n, builds[n]) for n in names]

    def solve_laplacian(self, rhs: np.ndarray) -> np.ndarray:
        """``ψ`` with ``Δ0 ψ = rhs`` and mean zero over non-ear vertices (ears get 0).

        ``rhs`` ``(|V|,)`` or ``(|V|, k)`` must sum to zero (per column).
        """
        psi = self.laplacian_factor.solve(rhs)
        keep = ~self.ears
        if keep.any():  # a lone triangle has only ears
            psi[keep] -= psi[keep].mean(axis=0)
        return psi

    @cached_property
    def face_group(self) -> np.ndarray:
        """(|F|,) reduced face index: faces along one boundary loop share an index."""
        t = self.topology
        nF = self.n_faces
        bnd_edges = np.flatnonzero(~t.interior)
        if bnd_edges.size == 0:
            return np.arange(nF, dtype=np.int64)
        face = np.where(
            t.edge_faces[bnd_edges, 0] >= 0, t.edge_faces[bnd_edges, 0], t.edge_faces[bnd_edges, 1]
        )
        loop = t.vertex_loop[t.edges[bnd_edges, 0]]
        # union loops that share a face (a face with boundary edges on two loops)
        parent = np.arange(t.n_boundary_loops)

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = int(parent[i])
            return i

        first_loop = {}
        for f, lp in zip(face.tolist(), loop.tolist(), strict=False):
            if f in first_loop:
                ra, rb = find(first_loop[f]), find(lp)
                if ra != rb:
                    parent[rb] = ra
            else:
                first_loop[f] = lp
        roots = np.array([find(i) for i in range(t.n_boundary_loops)])
        on_loop = np.full(nF, -1, dtype=np.int64)
        on_loop[face] = roots[loop]
        free = on_loop < 0
        group = np.empty(nF, dtype=np.int64)
        group[free] = np.arange(int(free.sum()))
        _, root_ids = np.unique(roots, return_inverse=True)
        group[~free] = int(free.sum()) + root_ids[on_loop[~free]]
        return group

    @cached_property
    def n_face_groups(self) -> int:
        return int(self.face_group.max()) + 1

    @cached_property
    def face_lift(self) -> sp.csr_matrix:
        """``M`` ``(|F|, |F_r|)``: lifts reduced face values to faces."""
        nF = self.n_faces
        return sp.csr_matrix(
            (np.ones(nF), (np.arange(nF), self.face_group)), shape=(nF, self.n_face_groups)
        )

    @cached_property
    def d1_reduced(self) -> sp.csr_matrix:
        """``d1_r = Mᵀ d1`` restricted to interior edges ``(|F_r|, |E|)``."""
        return sp.csr_matrix(
            self.face_lift.T @ self.d1 @ sp.diags(self.interior_edges.astype(float))
        )

    @property
    def face_laplacian_factor(self) -> PinnedFactor:
        """Factorisation of ``d1_r d1_rᵀ`` (reduced face 0 pinned;
        ``factors["face_laplacian"]``)."""
        return self.factors.get("face_laplacian", self._build_face_laplacian_factor)

    def _build_face_laplacian_factor(self) -> PinnedFactor:
        return self.factor((self.d1_reduced @ self.d1_reduced.T).tocsc(), np.array([0]))

    @cached_property
    def harmonic(self) -> np.ndarray:
        """Harmonic basis ``H`` ``(|E|, 2g)`` (see :mod:`polarinterp.mesh.harmonic`)."""
        if self.generators.shape[0] == 0:
            return np.zeros((self.n_edges, 0))
        return harmonic_basis(
            self.generators, self.star1, self.interior_edges, self.d0, self.laplacian_factor
        )

    @cached_property
    def period_matrix(self) -> np.ndarray:
        """``P = G H`` ``(2g, 2g)``, symmetric positive definite."""
        return np.asarray(self.generators @ self.harmonic)

    def summary(self) -> dict:
        """Plain-data summary: sizes, χ, genus, loops."""
        return {
            "vertices": self.n_vertices,
            "faces": self.n_faces,
            "edges": self.n_edges,
            "chi": self.chi,
            "genus": self.genus,
            "boundary_loops": self.n_boundary_loops,
            "boundary_vertices": int(self.topology.boundary_vertex_mask.sum()),
        }

    def __repr__(self) -> str:
        s = self.summary()
        return (
            f"TriMesh(|V|={s['vertices']}, |F|={s['faces']}, chi={s['chi']}, "
            f"genus={s['genus']}, loops={s['boundary_loops']})"
        )
