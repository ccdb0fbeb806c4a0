"""File formats: meshes (OBJ/OFF/PLY), Directional .rawfield / .sings, and .npz."""

from polarinterp.io.atomic import atomic_output_dir, atomic_write_path
from polarinterp.io.field_npz import FieldNPZ, read_field_npz, write_field_npz
from polarinterp.io.mesh_io import SUPPORTED_MESH_EXTENSIONS, load_mesh, save_mesh
from polarinterp.io.rawfield import RawField, read_rawfield, write_rawfield
from polarinterp.io.sings import Singularities, read_sings, write_sings

__all__ = [
    "SUPPORTED_MESH_EXTENSIONS",
    "FieldNPZ",
    "RawField",
    "Singularities",
    "atomic_output_dir",
    "atomic_write_path",
    "load_mesh",
    "read_field_npz",
    "read_rawfield",
    "read_sings",
    "save_mesh",
    "write_field_npz",
    "write_rawfield",
    "write_sings",
]
