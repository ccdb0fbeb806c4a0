r"""Heat-method geodesic distances on the project's own operators and Poisson backends.

The heat method (Crane, Weischedel, Wardetzky 2013) in three steps, for a source set
:math:`S` and heat time :math:`t = t_{coef}\,h^2` (:math:`h` the mean edge length):

1. one backward-Euler heat step :math:`(M + t\,\Delta)\,u = \delta_S`;
2. the normalised gradient per face, :math:`X = -\nabla u / |\nabla u|`;
3. the Poisson problem :math:`\Delta\,\phi = G^\top A\,X` (the least-squares fit
   :math:`\min_\phi \int |\nabla\phi - X|^2`), then :math:`d = \phi - \min_S \phi`.

Operators (:func:`heat_operators`, built here from face normals and areas, nothing
clamped — :mod:`polarinterp.mesh.operators` clamps ``⋆1`` and drops boundary edges):
:math:`G` of shape :math:`(3n_F, n_V)` maps vertex values to per-face gradients
(piecewise linear), :math:`A` is the diagonal of face
areas (each repeated three times), :math:`\Delta = G^\top A G` the positive
semidefinite cotan Laplacian (unclamped; boundary edges carry their single cotan,
i.e. natural Neumann conditions) and :math:`M` the lumped (barycentric) mass matrix,
:math:`M_{ii} = \sum_{f\ni i} A_f/3`. The divergence is :math:`-G^\top A`, the exact
adjoint of the gradient, so step 3 is consistent with :math:`\Delta`.

Boundary
--------
``boundary="average"`` (default) averages the Neumann heat solution and the Dirichlet
one (:math:`u = 0` on boundary vertices), Crane et al. §3.3: Neumann alone bends the
isolines to meet the boundary at right angles, Dirichlet alone makes them parallel to
it; the average is closer to the true distance near the boundary. At a source on the
boundary (e.g. a boundary loop as the source set) the Dirichlet solution keeps the
Neumann value instead of 0 (lifted into the right-hand side, same factorisation), so
every column is an average. ``boundary="neumann"``: Neumann only. Measured against
``exact`` (mean relative error): disk 1.43 % (Neumann 2.30 %), annulus 3.43 % (5.09 %);
a two-source set on a bumpy square, one on the boundary, 5.5 % (Neumann 9.2 %).

Factorisations
--------------
The first solve (or ``factorise``) factorises :math:`M + t\Delta` (and its
boundary-pinned Dirichlet block) and :math:`\Delta` pinned at one vertex per connected
component through one Poisson backend (option ``poisson``; default
:func:`polarinterp.mesh.factor.default_poisson`, ``scipy-metis`` → ``cholespy`` →
``scipy-direct``). No iterative refinement: the heat method's discretisation error
(~1 %) dwarfs a direct solve's residual. In a run the prepared object is attached to
its mesh (:meth:`_PreparedHeatNative.attach`): the factors then live in the mesh's
factor cache (released after the splatter) and the Poisson step uses the mesh's own
``Δ0`` factor when :math:`\Delta = \Delta_0` (closed mesh, no cotan weight clamped, same
backend) — one factorisation fewer.

Many sources at once
--------------------
:meth:`_PreparedHeatNative.distance_fields` takes ``k`` source sets and solves all
``k`` heat flows as multi-column right-hand sides and all ``k`` Poisson problems as
another, ``columns`` at a time (one backend call each per batch: 16 columns for
``cholespy``, whose solve is natively multi-column, 1 for the SuperLU backends, where
wider blocks measured slower; ``batch_mb`` caps the memory).
:class:`polarinterp.numerics.geodesics.SiteGeodesics` uses it when present, and
:meth:`PreparedGeodesic.path_from_field` to trace paths on its cached fields;
:meth:`PreparedGeodesic.distance_matrix` uses the batch too.

Paths: steepest descent of the source's distance field snapped to vertices and
edges (:func:`~polarinterp.backend_kinds.geodesic.descent_path`), with a Dijkstra fallback,
as for ``heat``. Vertices in a connected component without a source get ``inf``.

One concept — the heat method on one mesh: its operators, its factors (and their
sharing with the mesh's) and its batched solves — hence one module.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from polarinterp.backend_kinds.geodesic import (
    GeodesicSolver,
    PreparedGeodesic,
    _as_index_array,
)
from polarinterp.backend_kinds.poisson import PreparedPoisson
from polarinterp.numerics.geodesics import GEODESIC_FACTOR_PREFIX
from polarinterp.usage import note

__all__ = ["HeatNativeGeodesic", "HeatNativeOptions"]

#: Largest ``‖Δ − Δ0‖_max / ‖Δ0‖_max`` at which the Poisson step refines on ``Δ0``'s factor
#: (:meth:`_PreparedHeatNative.attach`).
SHARE_MAX_DIFFERENCE = 1e-3
#: Componentwise backward error at which that refinement stops (64 eps, the target of
#: :class:`polarinterp.mesh.factor.PinnedFactor`).
SHARE_OMEGA = 64 * float(np.finfo(np.float64).eps)
#: Largest backward error accepted once the refinement stops decreasing it.
SHARE_ACCEPT = 1e-10
#: Refinement steps before the own factor is built instead.
SHARE_MAX_STEPS = 8

#: Memory (bytes) of the per-face gradient block of one chunk of columns in step 2.
_GRADIENT_CHUNK_BYTES = 256 * 2**20


class HeatNativeOptions(BaseModel):
    """Options of :class:`HeatNativeGeodesic`.

    Attributes
    ----------
    t_coef : float
        Heat time as a multiple of the squared mean edge length (dimensionless, > 0).
    boundary : {"average", "neumann"}
        Heat boundary condition on meshes with boundary: the mean of the Neumann and
        Dirichlet solutions (Crane et al. §3.3), or Neumann only.
    poisson : str or None
        Name of the Poisson backend for the three factorisations; ``None``: the
        project default (:func:`polarinterp.mesh.factor.default_poisson`).
    columns : int or None
        Right-hand sides per backend call in :meth:`distance_fields`. ``None``: 16
        for ``cholespy`` (CHOLMOD solves many columns at once: 64 fields in 2.4 s at
        16 columns vs 4.2 s one at a time, 164k vertices), 1 for the other backends
        (the SuperLU backends solve column by column; wider blocks measured 10–45 %
        slower there).
    batch_mb : float
        Memory cap in MiB of one batch of :meth:`distance_fields` (five ``(nV, k)``
        float64 blocks); it can only lower ``columns``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_coef: float = Field(1.0, gt=0, le=1e6, allow_inf_nan=False)
    boundary: Literal["average", "neumann"] = "average"
    poisson: str | None = None
    columns: int | None = Field(None, ge=1)
    batch_mb: float = Field(1024.0, gt=0)

    @field_validator("poisson")
    @classmethod
    def _known_poisson(cls, v: str | None) -> str | None:
        if v is None:
            return v
        from polarinterp.mesh.factor import poisson_backends

        names = [b.name for b in poisson_backends()]
        if v not in names:
            raise ValueError(f"unknown poisson backend {v!r}; choose one of: {', '.join(names)}")
        return v


def heat_operators(
    V: NDArray[np.float64], F: NDArray[np.int64]
) -> tuple[sp.csr_matrix, NDArray[np.float64], sp.csr_matrix, NDArray[np.float64]]:
    r"""Gradient, face areas, cotan Laplacian and lumped mass of a triangle mesh.

    Parameters
    ----------
    V : ndarray, shape (nV, 3)
        Vertex positions (mesh units).
    F : ndarray of int, shape (nF, 3)
        Triangles.

    Returns
    -------
    G : csr_matrix, shape (3 nF, nV)
        Row ``3f + c`` is the ``c``-th coordinate of the gradient on face ``f`` of the
        piecewise-linear interpolant (1 / mesh units). Degenerate faces (zero area)
        get zero rows.
    area3 : ndarray, shape (3 nF,)
        Face areas repeated three times (mesh units²).
    L : csr_matrix, shape (nV, nV)
        :math:`G^\top \mathrm{diag}(area3)\, G`, the PSD cotan Laplacian (dimensionless).
    mass : ndarray, shape (nV,)
        Lumped mass :math:`\sum_{f\ni i} A_f / 3` (mesh units²).
    """
    nV, nF = V.shape[0], F.shape[0]
    x = V[F]  # (nF, 3 corners, 3)
    cr = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    dbl = np.linalg.norm(cr, axis=1)  # twice the area
    ok = dbl > 1e-300
    N = np.zeros_like(cr)
    N[ok] = cr[ok] / dbl[ok, None]
    inv = np.where(ok, 1.0 / np.where(ok, dbl, 1.0), 0.0)
    # gradient of the hat function of corner i: N × e_i / (2A), e_i the opposite edge
    vals = np.empty((nF, 3, 3))  # (face, coordinate, corner)
    for i in range(3):
        e = x[:, (i + 2) % 3] - x[:, (i + 1) % 3]
        vals[:, :, i] = np.cross(N, e) * inv[:, None]
    # CSR directly: three entries per row, the corners in increasing vertex order (the
    # column order scipy's COO -> CSR conversion sorts them into: the same matrix, index
    # dtype included, without the conversion's sort; 71 ms -> 13 ms on 100k faces)
    order = np.argsort(F, axis=1, kind="stable")
    cols = np.repeat(np.take_along_axis(F, order, axis=1)[:, None, :], 3, axis=1).reshape(-1)
    data = np.take_along_axis(vals, order[:, None, :], axis=2).reshape(-1)
    indptr = np.arange(0, 9 * nF + 1, 3, dtype=np.int64)
    G = sp.csr_matrix((data, cols.astype(np.int64), indptr), shape=(3 * nF, nV))
    area = 0.5 * dbl
    area3 = np.repeat(area, 3)
    L = (G.T @ sp.diags(area3) @ G).tocsr()
    L = ((L + L.T) * 0.5).tocsr()
    mass = np.bincount(F.reshape(-1), weights=np.repeat(area / 3.0, 3), minlength=nV)
    return G, area3, L, mass


def _boundary_vertices(F: NDArray[np.int64], n_vertices: int) -> NDArray[np.int64]:
    """Vertices on an edge used by exactly one face, shape (b,)."""
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    key, cnt = np.unique(e[:, 0] * n_vertices + e[:, 1], return_counts=True)
    once = key[cnt == 1]
    return np.unique(np.concatenate([once // n_vertices, once % n_vertices]))


class _PreparedHeatNative(PreparedGeodesic):
    """Factorised heat method on one mesh (see module notes)."""

    #: default right-hand sides per call for backends with a native multi-column solve
    _NATIVE_COLUMNS: ClassVar[dict[str, int]] = {"cholespy": 16}

    def __init__(
        self,
        V: NDArray[np.float64],
        F: NDArray[np.int64],
        solver: str,
        options: HeatNativeOptions,
    ) -> None:
        from scipy.sparse.csgraph import connected_components

        from polarinterp.mesh.factor import resolve_poisson

        super().__init__(V, F, solver)
        self.options = options
        self.G, self.area3, self.L, self.mass = heat_operators(V, F)
        #: mean edge length (mesh units) and heat time (mesh units²)
        self.h = float(self.graph.data.mean())
        self.t = options.t_coef * self.h**2
        n_comp, self.labels = connected_components(self.graph, directed=False)
        self.n_components = int(n_comp)
        _, first = np.unique(self.labels, return_index=True)  # one pin per component
        poisson = resolve_poisson(options.poisson)
        self.poisson = poisson.name
        #: right-hand sides per backend call (option ``columns``)
        self.columns = options.columns or self._NATIVE_COLUMNS.get(poisson.name, 1)
        self._backend = poisson
        self._A = (sp.diags(self.mass) + self.t * self.L).tocsr()
        self._first = first
        self.boundary = _boundary_vertices(F, self.n_vertices)
        self._on_boundary = np.zeros(self.n_vertices, dtype=bool)
        self._on_boundary[self.boundary] = True
        self._dirichlet = bool(
            options.boundary == "average"
            and self.boundary.size
            and self.boundary.size < self.n_vertices
        )
        #: where the factors live: the mesh's factor cache once :meth:`attach` ed, else here
        self._cache: Any = None
        self._own: dict[str, Any] = {}
        # named by what determines the factors (the heat time, the Poisson backend and
        # the boundary rule; the mesh is the cache's own), not by this object: a retained
        # cache (a study's mesh) outlives it, and a later object's id could repeat
        desc = repr((self.t, options.model_dump(mode="json"), self.n_vertices, F.shape[0]))
        digest = hashlib.sha256(desc.encode()).hexdigest()[:16]
        self._key = f"{GEODESIC_FACTOR_PREFIX}heat-native:{digest}."
        #: whether the Poisson step uses the mesh's ``Δ0`` factor (see :meth:`attach`)
        self.shares_laplacian = False
        self._mesh: Any = None
        self._absL: Any = None

    # -- factors ------------------------------------------------------------------------
    def attach(self, mesh: Any) -> None:
        r"""Keep the factors in ``mesh.factors`` and share ``Δ0``'s factor where valid.

        Called by :func:`polarinterp.numerics.geodesics.prepared_geodesic` (this object
        was prepared from ``mesh.V, mesh.F``). The factors built so far move to the
        mesh's cache (names ``geodesic.heat-native:…``; the run releases them after the
        splatter, a later solve rebuilds them). The Poisson step :math:`\Delta\phi = r`
        is then solved with ``mesh.laplacian_factor`` instead of a factorisation of its
        own when ``Δ0`` is this Laplacian up to its clamped weights: no ears (``Δ0``
        pins them), ``‖Δ − Δ0‖_max ≤`` :data:`SHARE_MAX_DIFFERENCE` ``‖Δ0‖_max`` (on a
        mesh with boundary the two differ by the boundary edges' weights, which ``Δ0``
        drops) and the same Poisson backend. ``Δ0`` — a cotan weight clamped up to
        ``1e-5`` where this one is smaller (a right or obtuse angle) — is the
        preconditioner of iterative refinement on ``Δ`` itself, to a componentwise
        backward error of :data:`SHARE_OMEGA` (one or two extra back-substitutions); should that not
        converge, the own factor is built. ``Δ0``'s factor pins one vertex, this one
        another: the solutions differ by a constant, which
        :math:`d = \phi - \min_S \phi` removes.
        """
        self._cache, self._mesh = mesh.factors, mesh
        bind = getattr(self._backend, "use_orderings", None)
        if callable(bind):  # order by the mesh's graphs (those of Δ0's factor)
            bind(mesh.factors.orderings)
        for name, value in self._own.items():
            self._cache.get(self._key + name, lambda v=value: v)
        self._own = {}
        if (
            not mesh.ears.any()
            and mesh.n_vertices == self.n_vertices
            and getattr(mesh.poisson, "name", None) == self.poisson
        ):
            D = mesh.laplacian
            scale = float(abs(D).max())
            if float(abs(self.L - D).max()) <= SHARE_MAX_DIFFERENCE * scale:
                self.shares_laplacian = True
                self._cache.release(self._key + "poisson")
        self.factorise()

    def _get(self, name: str, build: Any) -> Any:
        if self._cache is not None:
            return self._cache.get(self._key + name, build)
        if name not in self._own:
            self._own[name] = build()
        return self._own[name]

    def factorise(self) -> None:
        """Build the factors now (else they are built by the first solve: after
        ``prepare``, or after a release)."""
        _ = self._heat, self._heat_dirichlet, self._poisson_solve  # each built on access
        if self.shares_laplacian:
            _ = self._mesh.laplacian_factor

    @property
    def _heat(self) -> PreparedPoisson:
        return self._get("heat", lambda: self._backend.prepare(self._A))

    @property
    def _heat_dirichlet(self) -> PreparedPoisson | None:
        if not self._dirichlet:
            return None
        return self._get(
            "heat_dirichlet", lambda: self._backend.prepare(self._A, pin=self.boundary)
        )

    @property
    def _poisson_solve(self) -> Any:
        """``R ↦ Φ`` for the Poisson step (its own factor, or ``Δ0``'s; see :meth:`attach`)."""
        if self.shares_laplacian and self._cache is not None:
            return self._shared_solve
        prepared = self._get("poisson", lambda: self._backend.prepare(self.L, pin=self._first))
        return lambda R: prepared.solve(R, checked=False)

    def _shared_solve(self, R: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Δ Φ = R`` by refinement preconditioned with ``Δ0``'s factor (see :meth:`attach`).

        Refines while the componentwise backward error
        ``ω = max_i |R − ΔΦ|_i / (|Δ||Φ| + |R|)_i`` (all columns) is above
        :data:`SHARE_OMEGA` and each step at least halves it — it falls ~1e-5 → 1e-10 →
        the rounding floor (1e-12 at 100k–500k vertices, where a direct solve of ``Δ``
        itself measured 6.5e-12), two steps. Accepted if ``ω ≤`` :data:`SHARE_ACCEPT`
        then; otherwise this Laplacian's own factor is built and used from then on.
        """
        fac = self._mesh.laplacian_factor
        if self._absL is None:
            self._absL = abs(self.L)
        X = fac.solve(R, refine=0)
        last = np.inf
        for step in range(SHARE_MAX_STEPS + 1):
            S = R - self.L @ X
            den = self._absL @ np.abs(X) + np.abs(R)
            num = np.abs(S)
            ratio = np.divide(num, den, out=np.zeros(num.shape), where=den > 0)
            omega = float(ratio.max(initial=0.0))
            if omega <= SHARE_OMEGA:
                return X
            if step == SHARE_MAX_STEPS or omega > 0.5 * last:  # at its floor
                if min(omega, last) <= SHARE_ACCEPT:
                    return X
                break
            last = omega
            X += fac.solve(S, refine=0)
        self.shares_laplacian = False  # not converging: this Laplacian's own factor
        return self._poisson_solve(R)

    def factor_bytes(self) -> int | None:
        """Bytes of the factors this object holds itself (not the mesh's ``Δ0``)."""
        from polarinterp.mesh.factor_cache import factor_bytes

        sizes = [factor_bytes(v) for v in self._own.values()]
        return None if any(x is None for x in sizes) else sum(sizes)

    # -- batched entry point ----------------------------------------------------------
    def distance_fields(
        self, source_sets: Sequence[int | Sequence[int] | NDArray]
    ) -> NDArray[np.float64]:
        """Distance fields of many source sets, all solves batched.

        Parameters
        ----------
        source_sets : sequence of (int or sequence of int), length k
            One source set per field (multi-source: the distance to the nearest).

        Returns
        -------
        D : ndarray, shape (k, nV)
            ``D[j]`` equals ``distances(source_sets[j])`` (mesh units); ``inf`` on
            components without a source of set ``j``.
        """
        sets = [_as_index_array(s, self.n_vertices, "sources") for s in source_sets]
        note("geodesic", self.solver, "distances", len(sets))
        return self._fields(sets)

    def _fields(self, sets: list[NDArray[np.int64]]) -> NDArray[np.float64]:
        k = len(sets)
        out = np.empty((k, self.n_vertices))
        per = max(1, int(self.options.batch_mb * 2**20 / (8.0 * 5 * self.n_vertices)))
        per = min(per, self.columns)
        for j0 in range(0, k, per):
            out[j0 : j0 + per] = self._batch(sets[j0 : j0 + per])
        return out

    def _batch(self, sets: list[NDArray[np.int64]]) -> NDArray[np.float64]:
        nV, k = self.n_vertices, len(sets)
        B = np.zeros((nV, k))
        for j, s in enumerate(sets):
            B[s, j] = 1.0
        U = self._heat.solve(B, checked=False)  # one backend call for all k heat flows
        dirichlet = self._heat_dirichlet
        if dirichlet is not None:
            # Dirichlet: u = 0 on the boundary, except at boundary sources, where u
            # keeps its Neumann value (lifted into the right-hand side)
            lift = np.zeros((nV, k))
            for j, s in enumerate(sets):
                sb = s[self._on_boundary[s]]
                lift[sb, j] = U[sb, j]
            Ud = dirichlet.solve(B - self._A @ lift, checked=False) + lift
            U += Ud
            U *= 0.5
        R = self._divergence_rhs(U)
        del U
        Phi = self._poisson_solve(R)  # one backend call for all k Poisson problems
        del R
        D = np.ascontiguousarray(Phi.T)
        for j, s in enumerate(sets):
            self._shift(D[j], s)
        return D

    def _divergence_rhs(self, U: NDArray[np.float64]) -> NDArray[np.float64]:
        r""":math:`G^\top A X` of the normalised gradients, shape (nV, k)."""
        nF3 = self.G.shape[0]
        nV, k = U.shape
        R = np.empty((nV, k))
        step = max(1, int(_GRADIENT_CHUNK_BYTES / (8.0 * 2 * nF3)))
        for c0 in range(0, k, step):
            Gu = np.asarray(self.G @ U[:, c0 : c0 + step])  # (3nF, c)
            g = Gu.reshape(nF3 // 3, 3, -1)
            norm = np.sqrt(np.einsum("fic,fic->fc", g, g))
            scale = np.divide(-1.0, norm, out=np.zeros_like(norm), where=norm > 0)
            g *= scale[:, None, :]
            Gu *= self.area3[:, None]
            R[:, c0 : c0 + step] = self.G.T @ Gu
        return R

    def _shift(self, d: NDArray[np.float64], sources: NDArray[np.int64]) -> None:
        """In place: ``d -= min over sources`` per component; ``inf`` where no source."""
        if self.n_components == 1:
            d -= d[sources].min()
            return
        lab = self.labels[sources]
        shift = np.full(self.n_components, np.inf)
        np.minimum.at(shift, lab, d[sources])
        d -= shift[self.labels]  # inf - finite -> -inf: fixed next
        d[~np.isfinite(shift[self.labels])] = np.inf

    # -- PreparedGeodesic hooks -------------------------------------------------------
    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        return self._batch([sources])[0]

    def _distance_matrix(
        self, sources: NDArray[np.int64], targets: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        return self._fields([np.array([s], dtype=np.int64) for s in sources])[:, targets]


class HeatNativeGeodesic(GeodesicSolver):
    """Heat method on the project's cotan operators and Poisson backends (module notes).

    Capabilities: ``distances``, ``paths``. The prepared object also has
    ``distance_fields(source_sets) -> (k, nV)`` (batched solves).
    """

    name: ClassVar[str] = "heat-native"
    capabilities: ClassVar[frozenset[str]] = frozenset({"distances", "paths"})
    requires: ClassVar[tuple[str, ...]] = ("scipy",)
    extra: ClassVar[str | None] = "scipy"
    Options: ClassVar[type[BaseModel]] = HeatNativeOptions
    options: HeatNativeOptions

    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> _PreparedHeatNative:
        return _PreparedHeatNative(V, F, self.name, self.options)
