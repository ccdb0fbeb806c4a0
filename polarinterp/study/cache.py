"""The per-process mesh cache of a study: prepared meshes keyed by content and Poisson backend.

A :class:`~polarinterp.mesh.TriMesh` caches its operators, its factorisations (through
its Poisson backend) and, via :meth:`~polarinterp.mesh.TriMesh.cached`, the prepared
geodesic solvers and site distance fields of every geodesic backend used on it. Keeping
the mesh object therefore keeps all of that: :class:`MeshCache` keeps up to ``size``
meshes (least recently used dropped first), keyed by the SHA-256 of their vertex and face
arrays and by the Poisson backend's class and options, and hands them to
:func:`polarinterp.run.run_config` as its ``mesh_factory``. A file is read again only
when its size or modification time changed.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from polarinterp.config.resolved import ResolvedMesh
from polarinterp.mesh import TriMesh

__all__ = ["MeshCache", "mesh_content_key", "poisson_key"]


def mesh_content_key(mesh: TriMesh) -> str:
    """SHA-256 of a mesh's ``V`` (float64) and ``F`` (int64) arrays."""
    h = hashlib.sha256()
    h.update(mesh.V.tobytes())
    h.update(mesh.F.tobytes())
    return h.hexdigest()


def poisson_key(backend: Any) -> str:
    """Class, name and options of a Poisson backend instance (``"default"`` for ``None``)."""
    if backend is None:
        return "default"
    cls = type(backend)
    opts = getattr(backend, "options", None)
    dump = getattr(opts, "model_dump", None)
    text = json.dumps(dump(mode="json"), sort_keys=True) if dump else repr(opts)
    return f"{cls.__module__}.{cls.__qualname__}:{getattr(backend, 'name', '')}:{text}"


def _spec_key(spec: ResolvedMesh) -> str:
    data = spec.model_dump(mode="json", exclude={"provider"})
    if spec.path is not None:
        try:
            st = Path(spec.path).stat()
            data["stat"] = [st.st_size, st.st_mtime_ns]
        except OSError:
            data["stat"] = None
    return json.dumps(data, sort_keys=True)


@dataclass
class Lookup:
    """What the last :meth:`MeshCache.get` did.

    Attributes
    ----------
    hit : bool
        The mesh came from the cache (its preparation is not part of this run).
    key : str
        The mesh content key (first 16 hex digits).
    cached_objects : int
        Operators and prepared objects the mesh already held when it was handed out.
    """

    hit: bool
    key: str
    cached_objects: int


def _n_cached(mesh: TriMesh) -> int:
    extra = mesh.__dict__.get("_extra_cache", {})
    props = [k for k in mesh.__dict__ if k not in ("V", "F", "source", "_poisson",
                                                   "_extra_cache")]
    return len(props) + len(extra)


class MeshCache:
    """Up to ``size`` prepared meshes of this process (``size = 0``: no caching).

    Parameters
    ----------
    size : int
    """

    def __init__(self, size: int = 4) -> None:
        self.size = int(size)
        self._meshes: OrderedDict[tuple[str, str], TriMesh] = OrderedDict()
        self._content: dict[tuple[str, str], str] = {}  # (spec, poisson) → content key
        self.hits = 0
        self.misses = 0
        self.last: Lookup | None = None

    def __len__(self) -> int:
        return len(self._meshes)

    def resize(self, size: int) -> None:
        """Keep at most ``size`` meshes from now on."""
        self.size = int(size)
        self._trim()

    def _trim(self) -> None:
        while len(self._meshes) > self.size:
            self._meshes.popitem(last=False)

    def get(self, spec: ResolvedMesh, pm: Any, poisson: Any = None) -> TriMesh:
        """The mesh of ``spec`` prepared with ``poisson``: cached, else built and kept.

        The signature of :func:`polarinterp.run.assembly.build_mesh`, so that
        ``run_config(..., mesh_factory=cache.get)`` works.
        """
        from polarinterp.run.assembly import build_mesh

        pkey = poisson_key(poisson)
        skey = (_spec_key(spec), pkey)
        content = self._content.get(skey)
        if content is not None and (content, pkey) in self._meshes:
            mesh = self._meshes[(content, pkey)]
            self._meshes.move_to_end((content, pkey))
            self.hits += 1
            self.last = Lookup(True, content[:16], _n_cached(mesh))
            return mesh
        mesh = build_mesh(spec, pm, poisson)
        content = mesh_content_key(mesh)
        self._content[skey] = content
        if (content, pkey) in self._meshes:  # the same mesh by another name or path
            mesh = self._meshes[(content, pkey)]
            self._meshes.move_to_end((content, pkey))
            self.hits += 1
            self.last = Lookup(True, content[:16], _n_cached(mesh))
            return mesh
        self.misses += 1
        self.last = Lookup(False, content[:16], 0)
        if self.size > 0:
            mesh.factors.retain = True  # later cells reuse the factors a run would release
            self._meshes[(content, pkey)] = mesh
            self._trim()
        return mesh
