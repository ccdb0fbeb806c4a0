r"""Geodesic distances and vertex paths between matching sites (§5, §6.1).

The pipeline only needs two operations, which every
:class:`polarinterp.backend_kinds.geodesic.PreparedGeodesic` provides:

* ``distances(sources) -> (|V|,)`` — distance from the nearest source vertex;
* ``path(source, target) -> (k,)`` — a vertex path, consecutive vertices adjacent.

:func:`default_geodesics` is the fallback used when no geodesic backend is passed: the
``dijkstra`` backend (:mod:`polarinterp.backends.geodesic_dijkstra`, shortest paths
along mesh edges, an upper bound on the geodesic distance, typically 5–15 % long),
prepared once per mesh (:meth:`TriMesh.cached`). :func:`site_geodesics` wraps any
geodesic backend, prepared once per mesh and backend choice, in a
:class:`SiteGeodesics`. Loops are handled here: the distance to a loop is the distance
to its nearest vertex (§5).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from polarinterp.backend_kinds.base import is_builtin_code
from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh

__all__ = [
    "GEODESIC_FACTOR_PREFIX",
    "GeodesicOracle",
    "Site",
    "SiteGeodesics",
    "default_geodesics",
    "has_capability",
    "prepared_geodesic",
    "site_geodesics",
]

#: Name prefix of geodesic backends' factors in ``mesh.factors``: the run releases them
#: after its last splatter (``heat-native``; a later solve rebuilds them).
GEODESIC_FACTOR_PREFIX = "geodesic."

#: A matching site: ``("vertex", v)`` or ``("loop", b)``.
Site = tuple[str, int]


class GeodesicOracle(Protocol):
    """What the pipeline needs from a geodesic backend (a ``PreparedGeodesic``)."""

    def distances(self, sources: int | list[int] | np.ndarray) -> np.ndarray:
        """``(|V|,)`` distance from the nearest of ``sources``."""
        ...

    def path(self, source: int, target: int) -> np.ndarray:
        """Vertex path ``source → target`` ``(k,)``."""
        ...


def _backend_key(backend: Any) -> str:
    """Class and options of a backend: equal choices share one per-mesh preparation."""
    cls = type(backend)
    opts = getattr(backend, "options", None)
    try:
        text = opts.model_dump_json() if opts is not None else ""
    except AttributeError:  # options that are not a pydantic model: this instance only
        text = f"id={id(backend)}"
    return f"{cls.__module__}.{cls.__qualname__}:{getattr(backend, 'name', '')}:{text}"


def prepared_geodesic(mesh: TriMesh, backend: Any) -> Any:
    """``backend.prepare(V, F)`` once per mesh and backend choice (class and options).

    Parameters
    ----------
    mesh : TriMesh
    backend : GeodesicSolver
        An unprepared geodesic backend instance.

    Returns
    -------
    PreparedGeodesic
        Attached to ``mesh`` when it has an ``attach(mesh)`` method (its factors then
        live in ``mesh.factors``).
    """

    def build() -> Any:
        prepared = backend.prepare(mesh.V, mesh.F)
        use_edges = getattr(prepared, "use_edges", None)
        if callable(use_edges):  # its edge graph from the mesh's edges (the same matrix)
            use_edges(mesh.topology.edges)
        attach = getattr(prepared, "attach", None)
        if callable(attach):  # its factors go to mesh.factors (heat-native)
            attach(mesh)
        return prepared

    return mesh.cached(f"polarinterp.geodesic.prepared:{_backend_key(backend)}", build)


def default_geodesics(mesh: TriMesh) -> Any:
    """The fallback oracle: the ``dijkstra`` backend prepared once per mesh."""
    from polarinterp.backends.geodesic_dijkstra import DijkstraGeodesic

    return prepared_geodesic(mesh, DijkstraGeodesic())


def has_capability(backend: Any, capability: str) -> bool:
    """Whether a backend instance's class declares ``capability``."""
    return capability in frozenset(getattr(backend, "capabilities", ()) or ())


def site_geodesics(mesh: TriMesh, backend: Any | None) -> SiteGeodesics:
    """Site distances and paths through ``backend`` (cached on the mesh).

    Distances come from ``backend`` when it has the ``"distances"`` capability, else
    from shortest edge paths (:func:`default_geodesics`); paths always come from
    ``backend`` when given (e.g. ``edge-flip``). The backend is prepared when the first
    distance or path is needed (or by :meth:`SiteGeodesics.prepare`), not here.

    Parameters
    ----------
    mesh : TriMesh
    backend : GeodesicSolver or None
        ``None``: edge Dijkstra for both.

    Returns
    -------
    SiteGeodesics
    """

    def build() -> SiteGeodesics:
        if backend is None:
            return SiteGeodesics(mesh)

        def prepare() -> tuple[Any, Any]:
            prepared = prepared_geodesic(mesh, backend)
            distances = has_capability(backend, "distances")
            return (prepared if distances else default_geodesics(mesh)), prepared

        return SiteGeodesics(mesh, prepare=prepare)

    key = "none" if backend is None else _backend_key(backend)
    return mesh.cached(f"polarinterp.geodesic.sites:{key}", build)


class SiteGeodesics:
    """Distances and paths between matching sites (singular vertices and boundary loops).

    Distance fields are computed once per site and cached. When the oracle has a
    batched ``distance_fields(source_sets) -> (k, |V|)`` (e.g. ``heat-native``),
    :meth:`distance_matrix` computes the missing fields of its sources in one call
    (:meth:`prefetch`); other oracles get one ``distances`` call per site. When the
    path oracle is the distance oracle and its paths descend distance fields
    (``paths_from_fields``: ``heat``, ``heat-igl``, ``heat-native``), :meth:`path`
    traces on the cached field of its start (``path_from_field``) instead of
    recomputing it.

    Parameters
    ----------
    mesh : TriMesh
    oracle : GeodesicOracle, optional
        A prepared geodesic backend for distances; default :func:`default_geodesics`.
    paths : GeodesicOracle, optional
        A prepared backend for the vertex paths (default: ``oracle``), e.g. an
        edge-flip backend that traces paths but has no distance fields.
    prepare : callable, optional
        ``prepare() -> (oracle, paths)``, called once when the first field or path is
        needed (or by :meth:`prepare`) instead of passing prepared backends: the
        preparation (a factorisation per mesh for the heat methods) is paid only by runs
        that measure a distance.
    """

    def __init__(
        self,
        mesh: TriMesh,
        oracle: GeodesicOracle | None = None,
        paths: GeodesicOracle | None = None,
        *,
        prepare: Callable[[], tuple[GeodesicOracle, GeodesicOracle]] | None = None,
    ) -> None:
        self.mesh = mesh
        self._oracle = oracle
        self._paths = paths if paths is not None else oracle
        self._prepare = prepare
        self._fields: dict[Site, np.ndarray] = {}

    @property
    def prepared(self) -> bool:
        """Whether the backends are prepared (:meth:`prepare` ran or a field was needed)."""
        return self._oracle is not None

    def prepare(self) -> None:
        """Prepare the distance and path backends now (idempotent; else on first use).

        Without ``oracle`` and ``prepare``: :func:`default_geodesics`.
        """
        if self._oracle is not None:
            if self._paths is None:  # a distance backend set by hand traces the paths too
                self._paths = self._oracle
            return
        if self._prepare is not None:
            oracle, paths = self._prepare()
            self._prepare = None
        else:
            oracle, paths = default_geodesics(self.mesh), None
        self._oracle = oracle
        if self._paths is None:
            self._paths = paths if paths is not None else oracle

    @property
    def oracle(self) -> GeodesicOracle:
        """The prepared distance backend (prepared on first use)."""
        self.prepare()
        assert self._oracle is not None
        return self._oracle

    @oracle.setter
    def oracle(self, oracle: GeodesicOracle) -> None:
        self._oracle = oracle

    @property
    def paths(self) -> GeodesicOracle:
        """The prepared path backend (prepared on first use)."""
        self.prepare()
        assert self._paths is not None
        return self._paths

    @paths.setter
    def paths(self, paths: GeodesicOracle) -> None:
        self._paths = paths

    @staticmethod
    def needs_fields(sources: list[Site], targets: list[Site]) -> bool:
        """Whether a matching between these sites needs any distance field or path.

        Only pairs of distinct sites do (:meth:`distance` and :meth:`path` of a site to
        itself are free): a run whose keyframes have no singularity and at most the
        same loops on both sides prepares no geodesic backend.
        """
        return any(a != b for a in sources for b in targets)

    def _vertices(self, site: Site) -> np.ndarray:
        kind, i = site
        if kind == "vertex":
            return np.array([i], dtype=np.int64)
        if kind == "loop":
            return np.asarray(self.mesh.boundary_loops[i], dtype=np.int64)
        raise InputError(f"unknown site kind {kind!r} (expected 'vertex' or 'loop')")

    def field(self, site: Site) -> np.ndarray:
        """``(|V|,)`` distance to ``site`` (to a loop: to its nearest vertex)."""
        f = self._fields.get(site)
        if f is None:
            f = np.asarray(self.oracle.distances(self._vertices(site)), dtype=float)
            self._fields[site] = f
        return f

    def prefetch(self, sites: list[Site]) -> None:
        """Compute and cache the fields of ``sites`` not cached yet, batched if possible.

        Uses the oracle's ``distance_fields`` (one batched call) when it has one; a
        no-op for oracles without it (their fields are computed on first use).
        """
        missing = list(dict.fromkeys(s for s in sites if s not in self._fields))
        if len(missing) < 2:
            return
        batched = getattr(self.oracle, "distance_fields", None)
        if batched is None:
            return
        D = batched([self._vertices(s) for s in missing])
        checked = getattr(self.oracle, "checked_fields", None)
        if checked is not None and not is_builtin_code(self.oracle):  # a plugin's: named
            D = checked(D, (len(missing), self.mesh.n_vertices), "distance fields")
        D = np.asarray(D, dtype=float)
        for s, row in zip(missing, D, strict=True):
            self._fields[s] = row

    def distance(self, a: Site, b: Site) -> float:
        """Distance between two sites (a loop to itself: 0)."""
        if a == b:
            return 0.0
        return float(self.field(a)[self._vertices(b)].min())

    def distance_matrix(self, sources: list[Site], targets: list[Site]) -> np.ndarray:
        """``(len(sources), len(targets))`` site distances.

        Entry ``(i, j)`` is :meth:`distance` ``(sources[i], targets[j])``: the row of a
        source is read from its field at all vertex targets at once (one field per
        source with a target other than itself; the same values as pair by pair).
        """
        self.prefetch([a for a in sources if any(b != a for b in targets)])
        D = np.zeros((len(sources), len(targets)))
        at_vertex = [j for j, b in enumerate(targets) if b[0] == "vertex"]
        at_loop = [j for j, b in enumerate(targets) if b[0] != "vertex"]
        tv = np.array([targets[j][1] for j in at_vertex], dtype=np.int64)
        loops = [self._vertices(targets[j]) for j in at_loop]
        for i, a in enumerate(sources):
            if not any(b != a for b in targets):
                continue  # only itself: distance 0, no field
            f = self.field(a)
            D[i, at_vertex] = f[tv]
            for j, vb in zip(at_loop, loops, strict=True):
                D[i, j] = f[vb].min()
            D[i, [j for j, b in enumerate(targets) if b == a]] = 0.0  # a site to itself
        return D

    def path(self, a: Site, b: Site) -> np.ndarray:
        """Vertex path from site ``a`` to site ``b`` (between the nearest vertices)."""
        va, vb = self._vertices(a), self._vertices(b)
        if a == b:
            return va[:1]
        # nearest vertex of b to site a, then nearest vertex of a to that vertex
        end = int(vb[np.argmin(self.field(a)[vb])])
        if va.size == 1:
            start = int(va[0])
        else:
            d_end = self.field(("vertex", end))
            start = int(va[np.argmin(d_end[va])])
        from_field = getattr(self.paths, "path_from_field", None)
        if (
            from_field is not None
            and self.paths is self.oracle
            and getattr(self.paths, "paths_from_fields", False)
        ):
            d_start = self.field(a if va.size == 1 else ("vertex", start))
            return np.asarray(from_field(d_start, start, end), dtype=np.int64)
        return np.asarray(self.paths.path(start, end), dtype=np.int64)
