"""File formats: meshes (OBJ/OFF/PLY), Directional .rawfield / .sings, and .npz."""
