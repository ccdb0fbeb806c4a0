"""The built-in generated meshes, registered as a plugin (``mesh: torus`` in a config).

Each is a :func:`polarinterp.mesh.generate.builtin_mesh` spelling with one integer option,
and ``genus`` (options ``genus`` and ``resolution``) the ``genusG[:RES]`` spelling of any
genus; the meshes are built lazily, only when a config names them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from polarinterp.hookspecs import hookimpl
from polarinterp.records import MeshRecord

__all__ = ["MESHES", "polarinterp_register_meshes"]


class _Subdivisions(BaseModel):
    """Options of ``icosphere``."""

    model_config = ConfigDict(extra="forbid")
    subdivisions: int = Field(default=2, ge=0, le=8)


class _TorusOptions(BaseModel):
    """Options of ``torus`` (``nv = nu // 2``)."""

    model_config = ConfigDict(extra="forbid")
    nu: int = Field(default=48, ge=6)


class _Rings(BaseModel):
    """Options of ``disk`` and ``annulus``."""

    model_config = ConfigDict(extra="forbid")
    rings: int = Field(default=8, ge=1)


class _DiskRings(_Rings):
    rings: int = Field(default=10, ge=1)


class _Resolution(BaseModel):
    """Options of ``genus2`` / ``genus3``."""

    model_config = ConfigDict(extra="forbid")
    resolution: int = Field(default=4, ge=2)


class _GenusOptions(BaseModel):
    """Options of ``genus``: any genus (``mesh: genus5`` or ``"genus5:6"`` in a config
    is ``{name: genus, options: {genus: 5, resolution: 6}}``)."""

    model_config = ConfigDict(extra="forbid")
    genus: int = Field(default=2, ge=2, le=256)
    resolution: int = Field(default=4, ge=2)


def _genus_factory(options: BaseModel) -> Any:
    from polarinterp.mesh import TriMesh

    return TriMesh.builtin(f"genus{options.genus}:{options.resolution}")  # type: ignore[attr-defined]


_genus_factory.target = "polarinterp.mesh.generate:genus_surface"  # type: ignore[attr-defined]


def _mesh_factory(name: str, param: str) -> Callable[[BaseModel], Any]:
    def build(options: BaseModel) -> Any:
        from polarinterp.mesh import TriMesh

        return TriMesh.builtin(f"{name}:{getattr(options, param)}")

    generator = "genus_surface" if name.startswith("genus") else name
    build.target = f"polarinterp.mesh.generate:{generator}"  # type: ignore[attr-defined]
    return build


#: Built-in generated meshes: (name, options model, parameter field, description).
MESHES: tuple[tuple[str, type[BaseModel], str, str], ...] = (
    ("icosphere", _Subdivisions, "subdivisions", "subdivided icosahedron (genus 0)"),
    ("torus", _TorusOptions, "nu", "torus of revolution (genus 1)"),
    ("disk", _DiskRings, "rings", "flat disk (one boundary loop)"),
    ("annulus", _Rings, "rings", "flat annulus (two boundary loops)"),
    ("genus2", _Resolution, "resolution", "smoothed slab with two holes (genus 2)"),
    ("genus3", _Resolution, "resolution", "smoothed slab with three holes (genus 3)"),
)


@hookimpl
def polarinterp_register_meshes() -> Iterator[MeshRecord]:
    """Yield the generated meshes of :mod:`polarinterp.mesh.generate` (built lazily).

    In a config, ``mesh: icosphere`` uses the defaults; ``mesh: "icosphere:3"`` or
    ``mesh: {name: icosphere, options: {subdivisions: 3}}`` sets the parameter.
    """
    for name, model, param, text in MESHES:
        yield MeshRecord(
            name=name, factory=_mesh_factory(name, param), options_model=model, description=text
        )
    yield MeshRecord(name="genus", factory=_genus_factory, options_model=_GenusOptions,
                     description="smoothed slab with G holes (genus G >= 2; "
                                 "'genusG' in a config)")  # fmt: skip
