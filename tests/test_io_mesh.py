"""Mesh files: real meshes load, broken files are refused with file and line."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from polarinterp.errors import InputError
from polarinterp.io.mesh_io import load_mesh, save_mesh
from polarinterp.mesh.generate import icosphere, torus
from polarinterp.mesh.validate import validate_mesh

# (file, V, F) from ../shared/meshes/SOURCES.md
SHARED_MESHES = [
    ("beetle.off", 19887, 38656),
    ("lion.off", 8356, 16674),
    ("bumpy.off", 1250, 2496),
    ("flatmesh.off", 1936, 3646),
    ("torus.obj", 5485, 10970),
    ("igea.obj", 15002, 30000),
    ("duck.obj", 900, 1682),
    ("moomoo.off", 1045, 2086),
    ("chinese_lion.obj", 29980, 59956),
    ("annulus.obj", 4985, 9724),
    ("lilium.obj", 3389, 6590),
    ("hole3.off", 6652, 13312),
    ("sphere.obj", 642, 1280),
    ("rockerarm.obj", 2500, 5000),
]


@pytest.mark.parametrize(("name", "nv", "nf"), SHARED_MESHES, ids=[m[0] for m in SHARED_MESHES])
def test_shared_meshes_load_and_validate(name: str, nv: int, nf: int) -> None:
    V, F = load_mesh(shared_file(name))
    assert V.shape == (nv, 3) and F.shape == (nf, 3)
    assert V.dtype == np.float64 and F.dtype == np.int64
    validate_mesh(V, F, source=name)


def test_igea_extra_lines_ignored_silently(capfd: pytest.CaptureFixture[str]) -> None:
    path = shared_file("igea.obj")
    text = path.read_text()
    assert "\nc " in text and "\nsm " in text and "\nvt " in text  # the file really has them
    V, F = load_mesh(path)
    assert V.shape == (15002, 3) and F.shape == (30000, 3)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # ignored lines are ignored silently


def _w(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


TRI_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"


def test_obj_with_texture_and_normal_refs(tmp_path: Path) -> None:
    p = _w(tmp_path, "t.obj", TRI_OBJ + "vt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf 2//1 4//1 3//1\n")
    _, F = load_mesh(p)
    np.testing.assert_array_equal(F, [[0, 1, 2], [1, 3, 2]])
    p = _w(tmp_path, "n.obj", TRI_OBJ + "f -4 -3 -2\n")
    np.testing.assert_array_equal(load_mesh(p)[1], [[0, 1, 2]])


@pytest.mark.parametrize(
    ("name", "text", "pattern"),
    [
        (
            "q.obj",
            TRI_OBJ + "f 1 2 3\nf 1 2 4 3\n",
            r"q\.obj: line 6: face has 4 vertices; only triangles",
        ),
        ("e.obj", TRI_OBJ + "f 1 2\nf 1 2 3\n", r"line 5: face has 2 vertices"),
        ("z.obj", TRI_OBJ + "f 0 1 2\n", r"line 5: face vertex index 0 is out of range"),
        (
            "r.obj",
            TRI_OBJ + "f 1 2 9\n",
            r"line 5: face vertex index 9 is out of range \(the file has 4",
        ),
        ("m.obj", TRI_OBJ + "f -5 1 2\n", r"line 5: face vertex index -5 is out of range"),
        ("x.obj", TRI_OBJ + "f 1 b 3\n", r"line 5: bad face vertex reference 'b'"),
        (
            "b.obj",
            "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n",
            r"line 2: vertex coordinates are not numbers",
        ),
        ("s.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", r"line 2: vertex needs 3 coordinates"),
        ("i.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n", r"line 3: vertex has a non-finite"),
        ("nf.obj", TRI_OBJ, r"nf\.obj: no faces"),
        ("nv.obj", "# only a comment\ng group\n", r"no vertices"),
        ("blank.obj", "\n \n", r"blank\.obj: empty file"),
        (
            "q.off",
            "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n4 0 1 3 2\n",
            r"q\.off: line 8: face has 4 vertices",
        ),
        (
            "r.off",
            "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n",
            r"line 6: face vertex index 5 is out of range \[0, 2\]",
        ),
        (
            "t.off",
            "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n",
            r"file ends after 1 of 2 faces",
        ),
        ("v.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n", r"file ends after 2 of 4 vertices"),
        ("h.off", "XOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"line 1: expected 'OFF' header"),
        ("n.off", "OFF\n3 x 0\n", r"line 2: bad face count"),
        ("d.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", r"line 6: face has 2 vertices"),
    ],
)
def test_malformed_text_meshes(tmp_path: Path, name: str, text: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        load_mesh(_w(tmp_path, name, text))


def test_off_counts_on_the_header_line(tmp_path: Path) -> None:
    V, F = load_mesh(_w(tmp_path, "c.off", "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"))
    assert V.shape == (3, 3)
    np.testing.assert_array_equal(F, [[0, 1, 2]])


def test_off_comments_and_blank_lines(tmp_path: Path) -> None:
    p = _w(tmp_path, "c.off", "OFF\n# made by hand\n3 1 0\n\n0 0 0\n1 0 0 # x\n0 1 0\n3 0 1 2\n")
    V, F = load_mesh(p)
    assert V.shape == (3, 3)
    np.testing.assert_array_equal(F, [[0, 1, 2]])


PLY_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
    "property float z\nelement face {nf}\nproperty list uchar int vertex_indices\nend_header\n"
)
PLY_VERTS = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n"


def test_ascii_ply_reads(tmp_path: Path) -> None:
    V, F = load_mesh(
        _w(tmp_path, "a.PLY", PLY_HEAD.format(nf=2) + PLY_VERTS + "3 0 1 2\n3 1 3 2\n")
    )
    assert V.shape == (4, 3)
    np.testing.assert_array_equal(F, [[0, 1, 2], [1, 3, 2]])


@pytest.mark.parametrize(
    ("body", "pattern"),
    [
        (PLY_VERTS + "3 0 1 2\n4 0 1 3 2\n", r"line 15 \(face 1\) has 4 vertices"),
        (PLY_VERTS + "3 0 1 2\n", r"file ends inside the face data \(1 of 2"),
        ("0 0 0\n1 0 0\n", r"file ends inside the vertex data"),
        (PLY_VERTS + "3 0 1 2\n3 0 1 7\n", r"line 15 \(face 1\) has a vertex index out of range"),
    ],
)
def test_malformed_ascii_ply(tmp_path: Path, body: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        load_mesh(_w(tmp_path, "a.ply", PLY_HEAD.format(nf=2) + body))


def _binary_ply(faces: list[list[int]], nf: int | None = None) -> bytes:
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype="<f8")
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\n"
        "property double y\nproperty double z\n"
        f"element face {nf if nf is not None else len(faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    ).encode()
    body = V.tobytes() + b"".join(struct.pack(f"<B{len(f)}i", len(f), *f) for f in faces)
    return head + body


def test_binary_ply(tmp_path: Path) -> None:
    _, F = load_mesh(_w(tmp_path, "b.ply", _binary_ply([[0, 1, 2], [1, 3, 2]])))
    np.testing.assert_array_equal(F, [[0, 1, 2], [1, 3, 2]])
    with pytest.raises(InputError, match=r"face 1 has 4 vertices"):
        load_mesh(_w(tmp_path, "q.ply", _binary_ply([[0, 1, 2], [0, 1, 3, 2]])))
    with pytest.raises(InputError, match=r"file ends inside the face data"):
        load_mesh(_w(tmp_path, "t.ply", _binary_ply([[0, 1, 2]], nf=2)))
    with pytest.raises(InputError, match=r"face 0 has a vertex index out of range"):
        load_mesh(_w(tmp_path, "o.ply", _binary_ply([[0, 1, 9]])))
    with pytest.raises(InputError, match=r"not a PLY file"):
        load_mesh(_w(tmp_path, "n.ply", b"hello\n"))


def _signed_count_ply(counts: list[int], byte_order: str = "<") -> bytes:
    """Faces whose list length is a signed ``char``, each followed by three indices."""
    end = "little" if byte_order == "<" else "big"
    head = (
        f"ply\nformat binary_{end}_endian 1.0\nelement vertex 4\nproperty float x\n"
        f"property float y\nproperty float z\nelement face {len(counts)}\n"
        "property list char int vertex_indices\nend_header\n"
    ).encode()
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=byte_order + "f4")
    rows = b"".join(struct.pack(byte_order + "b3i", k, 1, 3, 2) for k in counts)
    return head + V.tobytes() + rows


@pytest.mark.parametrize("byte_order", ["<", ">"])
@pytest.mark.parametrize(("counts", "bad"), [([3, -1], 1), ([3] * 40 + [-3], 40), ([-1], 0)])
def test_binary_ply_negative_list_length(
    tmp_path: Path, byte_order: str, counts: list[int], bad: int
) -> None:
    # plyfile reads a length of -1 as "the rest": three indices were taken as a face
    message = rf"face {bad} has a negative list length \({counts[bad]}\)"
    with pytest.raises(InputError, match=message):
        load_mesh(_w(tmp_path, "n.ply", _signed_count_ply(counts, byte_order)))
    _, F = load_mesh(_w(tmp_path, "ok.ply", _signed_count_ply([3] * len(counts), byte_order)))
    assert F.shape == (len(counts), 3)


@pytest.mark.parametrize("byte_order", ["<", ">"])
@pytest.mark.parametrize("extras", [False, True])
def test_binary_ply_read_directly_as_plyfile_reads_it(
    tmp_path: Path, byte_order: str, extras: bool
) -> None:
    """The direct read of uniform rows gives plyfile's arrays, whatever the layout."""
    plyfile = pytest.importorskip("plyfile")
    from polarinterp.io import ply, ply_layout

    rng = np.random.default_rng(3)
    nv, nf = 30, 70
    vd = [("x", "f4"), ("y", "f8"), ("z", "f4")] + ([("red", "u1"), ("nx", "f4")] * extras)
    v = np.zeros(nv, [(k, byte_order + t) for k, t in vd])
    for k in "xyz":
        v[k] = rng.random(nv)
    fd = [("flag", "i2")] * extras + [("vertex_indices", object)] + [("q", "f4")] * extras
    f = np.empty(nf, [(k, t if t is object else byte_order + t) for k, t in fd])
    f["vertex_indices"] = list(rng.integers(0, nv, (nf, 3)))
    elements = [
        plyfile.PlyElement.describe(v, "vertex"),
        plyfile.PlyElement.describe(
            f, "face", len_types={"vertex_indices": "i2"}, val_types={"vertex_indices": "u4"}
        ),
    ]
    if extras:  # an element after the faces whose rows differ in size
        e = np.empty(4, [("lst", object)])
        e["lst"] = [np.arange(i, dtype="i4") for i in range(4)]
        elements.append(plyfile.PlyElement.describe(e, "edge"))
    buf = tmp_path / "m.ply"
    plyfile.PlyData(elements, text=False, byte_order=byte_order).write(str(buf))
    data = buf.read_bytes()
    fmt, specs, start = ply.parse_ply_header("m.ply", data)
    layouts = ply_layout.binary_layouts("m.ply", fmt, specs, data, start)
    assert {"vertex", "face"} <= set(layouts)
    V1, F1 = ply_layout.read_uniform(specs, data, layouts)
    V2, F2 = ply._read_plyfile("m.ply", fmt, specs, data, start)
    np.testing.assert_array_equal(V1, V2)
    np.testing.assert_array_equal(F1, F2)
    V3, F3 = load_mesh(buf)
    np.testing.assert_array_equal(V3, V2)
    np.testing.assert_array_equal(F3, F2)


@pytest.mark.parametrize("change_at", [1, 15, 16, 17, 48, 112])
@pytest.mark.parametrize("count_type", ["u1", "i1"])
def test_binary_ply_lists_changing_length_read_as_plyfile_reads_them(
    tmp_path: Path, change_at: int, count_type: str
) -> None:
    """List lengths changing at a window boundary of the strided check (16, 48, 112: the
    windows double) were taken as uniform: garbage coordinates, or a traceback."""
    plyfile = pytest.importorskip("plyfile")
    nv = 130
    rng = np.random.default_rng(1)
    v = np.zeros(nv, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("tags", object)])
    for k in "xyz":
        v[k] = rng.random(nv)
    v["tags"] = [np.arange(2 if i < change_at else 1, dtype="i4") for i in range(nv)]
    f = np.empty(nv - 2, [("vertex_indices", object), ("texcoord", object)])
    f["vertex_indices"] = [np.array([i, i + 1, i + 2]) for i in range(nv - 2)]
    f["texcoord"] = [np.zeros(6 if i < change_at else 0, "f4") for i in range(nv - 2)]
    p = tmp_path / "var.ply"
    plyfile.PlyData([
        plyfile.PlyElement.describe(v, "vertex", len_types={"tags": count_type}),
        plyfile.PlyElement.describe(f, "face", len_types={"vertex_indices": "u1",
                                                          "texcoord": count_type}),
    ], text=False).write(str(p))  # fmt: skip
    V, F = load_mesh(p)
    np.testing.assert_array_equal(V, np.stack([v[k] for k in "xyz"], axis=1).astype(float))
    np.testing.assert_array_equal(F, np.stack(f["vertex_indices"]))


def test_binary_ply_truncated_after_the_faces_is_refused(tmp_path: Path) -> None:
    head = _binary_ply([[0, 1, 2], [1, 3, 2]]).replace(
        b"end_header\n", b"element extra 3\nproperty list uchar int ids\nend_header\n"
    )
    with pytest.raises(InputError, match="file ends inside the extra data"):
        load_mesh(_w(tmp_path, "t.ply", head + struct.pack("<B2i", 2, 7, 8)))


def test_binary_ply_with_both_index_lists_reads_vertex_indices(tmp_path: Path) -> None:
    plyfile = pytest.importorskip("plyfile")
    v = np.zeros(4, [("x", "f4"), ("y", "f4"), ("z", "f4")])
    v["x"], v["y"] = [0, 1, 0, 1], [0, 0, 1, 1]
    f = np.empty(2, [("vertex_index", object), ("vertex_indices", object)])
    f["vertex_index"] = [np.array([3, 2, 1]), np.array([0, 0, 0])]
    f["vertex_indices"] = [np.array([0, 1, 2]), np.array([1, 3, 2])]
    p = tmp_path / "both.ply"
    elements = [plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")]
    plyfile.PlyData(elements, text=False).write(str(p))
    np.testing.assert_array_equal(load_mesh(p)[1], [[0, 1, 2], [1, 3, 2]])


def test_ascii_ply_errors_name_the_line_of_the_file(tmp_path: Path) -> None:
    head = PLY_HEAD.format(nf=3).replace("format ascii 1.0\n", "format ascii 1.0\ncomment hi\n")
    body = PLY_VERTS + "3 0 1 2\n4 0 1 3 2\n3 1 3 2\n"
    with pytest.raises(InputError, match=r"line 16 \(face 1\) has 4 vertices"):
        load_mesh(_w(tmp_path, "c.ply", head + body))
    with pytest.raises(InputError, match=r"line 16 \(face 1\) has 4 vertices"):
        load_mesh(_w(tmp_path, "r.ply", (head + body).replace("\n", "\r\n")))


def test_binary_ply_rows_of_varying_size_before_the_faces(tmp_path: Path) -> None:
    """A vertex element with a list of varying length: read by plyfile, the same mesh."""
    plyfile = pytest.importorskip("plyfile")
    v = np.zeros(4, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("tags", object)])
    v["x"], v["y"] = [0, 1, 0, 1], [0, 0, 1, 1]
    v["tags"] = [np.arange(i, dtype="i4") for i in range(4)]
    f = np.empty(2, [("vertex_indices", object)])
    f["vertex_indices"] = [np.array([0, 1, 2]), np.array([1, 3, 2])]
    p = tmp_path / "tags.ply"
    elements = [plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")]
    plyfile.PlyData(elements, text=False).write(str(p))
    V, F = load_mesh(p)
    np.testing.assert_array_equal(F, [[0, 1, 2], [1, 3, 2]])
    np.testing.assert_array_equal(V[:, :2], [[0, 0], [1, 0], [0, 1], [1, 1]])


def test_ply_element_with_rows_but_no_properties_is_refused(tmp_path: Path) -> None:
    # plyfile loops once per row of no bytes: 10^12 of them hung the process
    head = PLY_HEAD.format(nf=2).replace("element face", "element junk 999999999999\nelement face")
    with pytest.raises(InputError, match=r"element 'junk' declares 999999999999 rows but no "
                       "properties"):  # fmt: skip
        load_mesh(_w(tmp_path, "j.ply", head + PLY_VERTS + "3 0 1 2\n3 1 3 2\n"))


@pytest.mark.parametrize("variant", ["crlf", "blanks", "utf8-comment"])
def test_ply_header_variants_plyfile_refuses_are_read(tmp_path: Path, variant: str) -> None:
    text = PLY_HEAD.format(nf=2) + PLY_VERTS + "3 0 1 2\n3 1 3 2\n"
    if variant == "crlf":
        text = text.replace("\n", "\r\n")
    elif variant == "blanks":
        text = text.replace("end_header\n", "end_header  \n").replace("ply\n", "ply \n", 1)
    else:
        text = text.replace("format ascii 1.0\n", "format ascii 1.0\ncomment by Zoë\n")
    _, F = load_mesh(_w(tmp_path, "h.ply", text))
    np.testing.assert_array_equal(F, [[0, 1, 2], [1, 3, 2]])
    bad = PLY_HEAD.format(nf=2).replace("property float z", "property float zé")
    with pytest.raises(InputError, match=r"header line 6 contains non-ASCII characters"):
        load_mesh(_w(tmp_path, "n.ply", bad + PLY_VERTS + "3 0 1 2\n3 1 3 2\n"))


def test_file_level_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.obj: file not found"):
        load_mesh(tmp_path / "nope.obj")
    with pytest.raises(
        InputError, match=r"unsupported mesh format '\.stl'; supported: \.obj, \.off, \.ply"
    ):
        load_mesh(_w(tmp_path, "m.stl", "solid x\n"))
    with pytest.raises(InputError, match=r"unsupported mesh format '\(no extension\)'"):
        load_mesh(_w(tmp_path, "mesh", "v 0 0 0\n"))
    with pytest.raises(InputError, match=r"empty\.off: empty file"):
        load_mesh(_w(tmp_path, "empty.off", ""))
    (tmp_path / "dir.obj").mkdir()
    with pytest.raises(InputError, match=r"not a regular file"):
        load_mesh(tmp_path / "dir.obj")


@pytest.mark.parametrize("ext", [".obj", ".off", ".ply", ".OBJ"])
def test_save_load_round_trip_exact(tmp_path: Path, ext: str) -> None:
    V, F = torus(nu=10, nv=6)
    V = V + 1e-9 * np.random.default_rng(0).normal(size=V.shape)  # full-precision digits
    p = tmp_path / f"m{ext}"
    save_mesh(p, V, F)
    V2, F2 = load_mesh(p)
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(F2, F)
    assert [q.name for q in tmp_path.iterdir()] == [p.name]


def test_save_refuses_bad_input_and_writes_nothing(tmp_path: Path) -> None:
    V, F = icosphere(0)
    with pytest.raises(InputError, match=r"unsupported mesh format '\.stl'"):
        save_mesh(tmp_path / "m.stl", V, F)
    bad = V.copy()
    bad[3, 0] = np.nan
    with pytest.raises(InputError, match=r"vertex 3 is not finite"):
        save_mesh(tmp_path / "m.obj", bad, F)
    with pytest.raises(InputError, match=r"out of range"):
        save_mesh(tmp_path / "m.off", V, F + 1)
    with pytest.raises(InputError, match=r"need V \(nV, 3\) and F \(nF, 3\)"):
        save_mesh(tmp_path / "m.ply", V[:, :2], F)
    assert list(tmp_path.iterdir()) == []
