"""Hostile input files: every reader refuses them with one typed error, nothing native runs.

Classes covered: PLY headers that used to abort or hang libigl, OBJ/OFF counts and
indices, non-regular files (FIFO, /dev/zero, directories), oversized files, zip bombs and
non-finite values in .npz, huge field values, and degenerate-but-valid tiny meshes.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from polarinterp.errors import InputError, PolarInterpError
from polarinterp.io.field_npz import read_field_npz
from polarinterp.io.fields import load_field
from polarinterp.io.mesh_io import load_mesh
from polarinterp.io.rawfield import read_rawfield
from polarinterp.io.sings import read_sings
from polarinterp.mesh import TriMesh

PLY_V3 = (
    "ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
    "property float z\n{extra}element face {nf}\nproperty list uchar int vertex_indices\n"
    "end_header\n"
)
BODY = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"


def _w(tmp_path: Path, name: str, data: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data.encode() if isinstance(data, str) else data)
    return p


@pytest.mark.parametrize(
    ("head", "pattern"),
    [
        (PLY_V3.format(nv=-5, nf=1, extra=""), r"element count '-5' must be a non-negative"),
        (PLY_V3.format(nv=3, nf=-5, extra=""), r"element count '-5' must be a non-negative"),
        (
            PLY_V3.format(nv=3, nf=1, extra="element edge -3\nproperty int vertex1\n"),
            r"element count '-3'",
        ),
        (PLY_V3.format(nv=10**11, nf=1, extra=""), r"file ends inside the vertex data"),
        (PLY_V3.format(nv="3x", nf=1, extra=""), r"element count '3x'"),
        (PLY_V3.format(nv=3, nf=1, extra="").replace("float z", "list uchar float z"),
         r"lacks a scalar 'z'"),
        (PLY_V3.format(nv=3, nf=1, extra="").replace("uchar int", "float int"),
         r"bad list types"),
        (PLY_V3.format(nv=3, nf=1, extra="").replace("ascii 1.0", "ascii 2.0"),
         r"unsupported PLY version"),
        (PLY_V3.format(nv=3, nf=1, extra="").replace("property float y\n", "property qq y\n"),
         r"bad property line"),
    ],
)
def test_hostile_ply_headers_are_refused(tmp_path: Path, head: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        load_mesh(_w(tmp_path, "h.ply", head + BODY))


def test_binary_ply_huge_count_does_not_allocate(tmp_path: Path) -> None:
    head = PLY_V3.format(nv=10**11, nf=1, extra="").replace("ascii", "binary_little_endian")
    with pytest.raises(InputError, match=r"file ends inside the vertex data"):
        load_mesh(_w(tmp_path, "b.ply", head.encode() + b"\0" * 64))


def test_ply_with_extra_elements_and_properties_reads(tmp_path: Path) -> None:
    head = PLY_V3.format(
        nv=3, nf=1, extra="element edge 1\nproperty int vertex1\nproperty int vertex2\n"
    ).replace("property float z\n", "property float z\nproperty uchar red\n")
    body = "0 0 0 9\n1 0 0 9\n0 1 0 9\n0 1\n3 0 1 2\n"
    V, F = load_mesh(_w(tmp_path, "e.ply", head + body))
    assert V.shape == (3, 3) and F.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize(
    ("name", "text", "pattern"),
    [
        ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n", r"out of range"),
        ("b.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", r"out of range"),
        ("c.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", r"bad face vertex reference"),
        ("d.off", "OFF\n99999999999 1 0\n0 0 0\n", r"exceed what a \d+-byte file can hold"),
        ("e.off", "OFF\n-1 1 0\n", r"negative counts"),
        ("f.off", "OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\nx 0 1 2\n", r"bad face size"),
        ("g.off", "OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999999999999\n", r"out of range"),
        ("h.off", "OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n",
         r"line 7: data after the 3 vertices and 1 faces the header declares"),
        ("i.obj", "v 0 0 0\nv 1_0 0 0\nv 0 1 0\nf 1 2 3\n",
         r"line 2: vertex coordinates are not numbers: '1_0 0 0'"),
        ("j.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0_3\n", r"bad face vertex reference '0_3'"),
    ],
)
def test_obj_off_counts_and_indices(tmp_path: Path, name: str, text: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        load_mesh(_w(tmp_path, name, text))


@pytest.mark.parametrize("ext", [".obj", ".off"])
def test_a_utf8_byte_order_mark_is_text_as_usual(tmp_path: Path, ext: str) -> None:
    """A BOM before the first record: the same mesh as without it (the OBJ reader used
    to skip the BOM-prefixed first line, so its faces pointed at other vertices)."""
    text = ("v 9 9 9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 2 3 4\nf 1 2 3\n" if ext == ".obj"
            else "OFF\n4 2 0\n9 9 9\n0 0 0\n1 0 0\n0 1 0\n3 1 2 3\n3 0 1 2\n")  # fmt: skip
    V, F = load_mesh(_w(tmp_path, "plain" + ext, text))
    Vb, Fb = load_mesh(_w(tmp_path, "bom" + ext, b"\xef\xbb\xbf" + text.encode()))
    assert np.array_equal(V, Vb) and np.array_equal(F, Fb) and V[0].tolist() == [9, 9, 9]


def test_rawfield_numbers_with_underscores_are_refused(tmp_path: Path) -> None:
    p = _w(tmp_path, "u.rawfield", "1 1\n1_0 0 0\n")
    with pytest.raises(InputError, match=r"u.rawfield: line 2: '1_0' is not a number"):
        read_rawfield(p)
    p = _w(tmp_path, "c.rawfield", "1 1\n# a comment\n1 0 0\n")
    with pytest.raises(InputError, match=r"c.rawfield: line 2: a comment; Directional's rawfield "
                                         r"format has none"):  # fmt: skip
        read_rawfield(p)


def test_obj_negative_indices_count_back(tmp_path: Path) -> None:
    _, F = load_mesh(_w(tmp_path, "n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"))
    assert F.tolist() == [[0, 1, 2]]


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    p = tmp_path / "pipe.obj"
    os.mkfifo(p)
    return p


READERS = {
    "mesh": lambda p: load_mesh(p),
    "rawfield": lambda p: read_rawfield(p),
    "npz": lambda p: read_field_npz(p),
    "sings": lambda p: read_sings(p),
}


@pytest.mark.parametrize("reader", sorted(READERS))
def test_fifo_is_refused_without_blocking(fifo: Path, reader: str) -> None:
    # reading a FIFO with no writer would block forever: it must be refused before open
    target = fifo.with_suffix({"mesh": ".obj", "rawfield": ".rawfield", "npz": ".npz",
                               "sings": ".sings"}[reader])
    fifo.rename(target)
    with pytest.raises(InputError, match=r"a FIFO \(named pipe\), not a regular file"):
        READERS[reader](target)


@pytest.mark.parametrize("reader", sorted(READERS))
def test_char_device_and_directory_are_refused(tmp_path: Path, reader: str) -> None:
    ext = {"mesh": ".obj", "rawfield": ".rawfield", "npz": ".npz", "sings": ".sings"}[reader]
    if Path("/dev/zero").exists():  # would be read until memory runs out
        link = tmp_path / f"zero{ext}"
        link.symlink_to("/dev/zero")
        with pytest.raises(InputError, match=r"zero\.\w+: a character device"):
            READERS[reader](link)
    d = tmp_path / f"dir{ext}"
    d.mkdir()
    with pytest.raises(InputError, match=r"a directory, not a regular file"):
        READERS[reader](d)


def test_size_limit_is_enforced_and_configurable(tmp_path: Path, monkeypatch) -> None:
    p = _w(tmp_path, "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n" + "# pad\n" * 100)
    monkeypatch.setenv("POLARINTERP_MAX_INPUT_BYTES", "100")
    with pytest.raises(InputError, match=r"larger than the limit of 100 bytes"):
        load_mesh(p)
    monkeypatch.setenv("POLARINTERP_MAX_INPUT_BYTES", "lots")
    with pytest.raises(InputError, match=r"must be a positive integer"):
        load_mesh(p)
    monkeypatch.delenv("POLARINTERP_MAX_INPUT_BYTES")
    assert load_mesh(p)[1].shape == (1, 3)


def _npz_bytes(**arrays: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


@pytest.mark.parametrize("value", [np.inf, -np.inf, np.nan, 1e300, 65])
def test_npz_nonfinite_or_huge_N(tmp_path: Path, value: float) -> None:
    p = _w(tmp_path, "f.npz", _npz_bytes(N=np.array(value), vectors=np.ones((2, 3))))
    with pytest.raises(InputError, match=r"key 'N' must be an integer in \[1, 64\]"):
        read_field_npz(p)


def test_npz_zip_bomb_is_refused_before_decompressing(tmp_path: Path, monkeypatch) -> None:
    big = np.zeros((400, 400))  # 1.28 MB of zeros compress to a few KB
    buf = io.BytesIO()
    np.savez_compressed(buf, N=np.array(4), vectors=big)
    p = _w(tmp_path, "bomb.npz", buf.getvalue())
    assert p.stat().st_size < 100_000
    monkeypatch.setenv("POLARINTERP_MAX_INPUT_BYTES", "100000")
    with pytest.raises(InputError, match=r"declares \d+ bytes of arrays, more than the limit"):
        read_field_npz(p)


def test_npz_foreign_member_and_npy(tmp_path: Path) -> None:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("N.txt", "4")
    with pytest.raises(InputError, match=r"member 'N.txt' is not a .npy array"):
        read_field_npz(_w(tmp_path, "x.npz", buf.getvalue()))
    npy = io.BytesIO()
    np.save(npy, np.ones(3))
    with pytest.raises(InputError, match=r"not an .npz archive \(a single .npy array\)"):
        read_field_npz(_w(tmp_path, "y.npz", npy.getvalue()))


def test_huge_field_values_are_refused(tmp_path: Path) -> None:
    mesh = TriMesh.builtin("icosphere:1")
    vec = np.cross(mesh.face_normals, [0.3, 0.5, 0.7])
    p = _w(tmp_path, "h.npz", _npz_bytes(N=np.array(1), vectors=vec * 1e308 / 2))
    with pytest.raises(InputError, match=r"beyond 1e\+100 in absolute value"):
        load_field(mesh, p)
    rows = "\n".join(" ".join(f"{x:.17g}" for x in v * 1e200) for v in vec)
    r = _w(tmp_path, "h.rawfield", f"1 {mesh.n_faces}\n{rows}\n")
    with pytest.raises(InputError, match=r"line 2 has a component beyond 1e\+100"):
        load_field(mesh, r)


def test_non_utf8_text_inputs_name_the_line(tmp_path: Path) -> None:
    p = _w(tmp_path, "b.rawfield", b"1 1\n\xff\xfe 0 0\n")
    with pytest.raises(InputError, match=r"line 2: not UTF-8 text"):
        read_rawfield(p)
    with pytest.raises(InputError, match=r"line 1: not UTF-8 text"):
        read_sings(_w(tmp_path, "b.sings", b"\x80"))


def test_every_reader_error_is_typed(tmp_path: Path) -> None:
    """Random bytes under every extension: a typed error, never anything else."""
    rng = np.random.default_rng(7)
    for ext in (".obj", ".off", ".ply", ".rawfield", ".npz", ".sings"):
        for k in range(20):
            p = _w(tmp_path, f"r{k}{ext}", rng.bytes(int(rng.integers(1, 400))))
            try:
                {".rawfield": read_rawfield, ".npz": read_field_npz, ".sings": read_sings}.get(
                    ext, load_mesh
                )(p)
            except PolarInterpError:
                pass


@pytest.mark.parametrize("ext", [".obj", ".off"])
def test_binary_data_in_a_text_mesh_format_says_so(tmp_path: Path, ext: str) -> None:
    p = _w(tmp_path, "g" + ext, b"v 0 0 0\n\x00\x01\x02garbage")
    with pytest.raises(InputError, match=rf"g\{ext}: not a text {ext[1:].upper()} file "
                       r"\(binary byte 0x00 at offset 8\)"):  # fmt: skip
        load_mesh(p)


def test_a_non_zip_npz_never_suggests_pickles(tmp_path: Path) -> None:
    """A field.npz that is not an archive: 'not a zip file', not numpy's allow_pickle hint."""
    from polarinterp.render.inputs import read_frames_npz

    p = _w(tmp_path, "field.npz", bytes(range(256)) * 4)
    with pytest.raises(InputError) as exc:
        read_frames_npz(p)
    assert "field.npz" in str(exc.value) and "pickle" not in str(exc.value)


def test_messages_name_the_dtype_and_never_leak_python_objects(tmp_path: Path) -> None:
    import struct

    np.savez(tmp_path / "nbool.npz", N=np.array(True), vectors=np.ones((3, 3)))
    with pytest.raises(InputError, match=r"key 'N' must be one integer, got shape \(\) dtype bool"):
        read_field_npz(tmp_path / "nbool.npz")
    np.savez(tmp_path / "mstr.npz", N=np.array(1), vectors=np.ones((3, 3)),
             magnitudes=np.array(["a", "b", "c"]))  # fmt: skip
    with pytest.raises(InputError, match=r"'magnitudes' must be a real \(3,\) array, got shape "
                                         r"\(3,\) dtype <U1"):  # fmt: skip
        read_field_npz(tmp_path / "mstr.npz")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:  # a header whose descr is a bare name
        hdr = b"{'descr': x, 'fortran_order': False, 'shape': (3,), }"
        hdr = hdr + b" " * (118 - len(hdr)) + b"\n"
        zf.writestr("N.npy", b"\x93NUMPY\x01\x00" + len(hdr).to_bytes(2, "little") + hdr
                    + b"\0" * 24)  # fmt: skip
    p = _w(tmp_path, "hdr.npz", buf.getvalue())
    with pytest.raises(InputError) as err:
        read_field_npz(p)
    assert "object at 0x" not in str(err.value) and "cannot read as .npz" in str(err.value)
    ply = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
           b"property float y\nproperty float z\nelement face 1\n"
           b"property list uchar float vertex_indices\nend_header\n")
    body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3f", 3, 0, 1, 2.7)
    with pytest.raises(InputError, match=r"'vertex_indices' holds float numbers; vertex indices "
                                         r"are integers"):  # fmt: skip
        load_mesh(_w(tmp_path, "f.ply", ply + body))


def test_an_npz_field_of_another_mesh_is_refused(tmp_path: Path) -> None:
    """Same face count, another mesh (rotated, renumbered): the stored V/F say so (the
    field was projected onto the wrong faces: 77 singularities instead of 8)."""
    from polarinterp.field.design import design_smoothest
    from polarinterp.io.fields import save_field

    m = TriMesh.builtin("icosphere:2")
    f = design_smoothest(m, 4)
    p = tmp_path / "k.npz"
    save_field(m, f, p)
    assert load_field(m, p).N == 4  # its own mesh
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rotated = TriMesh(m.V @ R.T, m.F, source="rot.obj")
    with pytest.raises(InputError, match=r"k.npz: the field was stored with another mesh than "
                                         r"rot.obj: its vertices differ"):  # fmt: skip
        load_field(rotated, p)
    shuffled = TriMesh(m.V, m.F[np.random.default_rng(0).permutation(m.n_faces)], source="s.obj")
    with pytest.raises(InputError, match=r"its faces differ \(face \d+ differs\)"):
        load_field(shuffled, p)
