"""Triangle meshes: validation, topology, geometry and DEC operators."""

from polarinterp.mesh.trimesh import TriMesh

__all__ = ["TriMesh"]
