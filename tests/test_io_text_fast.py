"""The block reader of plain OBJ/OFF files gives the line parser's arrays, bit for bit, and
hands every other file (errors included) to the line parser."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file

from polarinterp.io.mesh_io import _parse_obj, _parse_off
from polarinterp.io.text_fast import fast_obj, fast_off
from polarinterp.mesh.generate import icosphere, torus


def _mesh() -> tuple[np.ndarray, np.ndarray]:
    V, F = torus(nu=12, nv=7)
    rng = np.random.default_rng(5)
    return V * 10.0 ** rng.integers(-12, 12, size=V.shape), F  # digits of every size


def _obj(V, F, *, fmt: str = "{:.17g}", face: str = "{} {} {}", extra: str = "") -> bytes:
    lines = ["# a comment", "o thing", "mtllib x.mtl"]
    lines += ["v " + " ".join(fmt.format(float(c)) for c in v) + extra for v in V]
    lines += ["vn 0 0 1", "vt 0.5 0.5", "g group", "s off", "usemtl m"]
    lines += ["f " + face.format(*(f + 1)) for f in F]
    return ("\n".join(lines) + "\n").encode()


def _off(V, F, *, counts_inline: bool = False, face_tail: str = "") -> bytes:
    head = [f"OFF {len(V)} {len(F)} 0"] if counts_inline else ["OFF", f"{len(V)} {len(F)} 0"]
    body = [" ".join(f"{c:.17g}" for c in v) for v in V]
    body += [f"3  {f[0]} {f[1]} {f[2]}{face_tail}" for f in F]
    return ("\n".join(head + body) + "\n\n").encode()


OBJ_VARIANTS = {
    "plain": {},
    "repr digits": {"fmt": "{!r}"},
    "slashes": {"face": "{0}/{0}/{0} {1}//{1} {2}/{2}"},
    "trailing comment": {"extra": "  # colour later"},
    "w coordinate": {"extra": " 1.0"},
}


@pytest.mark.parametrize("variant", OBJ_VARIANTS)
@pytest.mark.parametrize("crlf", [False, True])
def test_plain_obj_layouts_read_as_the_line_parser_reads_them(variant: str, crlf: bool) -> None:
    V, F = _mesh()
    data = _obj(V, F, **OBJ_VARIANTS[variant])
    if crlf:
        data = data.replace(b"\n", b"\r\n")
    got = fast_obj(data)
    assert got is not None
    want = _parse_obj("m.obj", data)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_array_equal(got[1], F)


@pytest.mark.parametrize("inline", [False, True])
@pytest.mark.parametrize("tail", ["", " 255 0 0"])
def test_plain_off_layouts_read_as_the_line_parser_reads_them(inline: bool, tail: str) -> None:
    V, F = _mesh()
    data = _off(V, F, counts_inline=inline, face_tail=tail)
    got = fast_off(data)
    assert got is not None
    want = _parse_off("m.off", data)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


OBJ_OTHERS = {  # the line parser's cases: relative indices, or errors it names by line
    "negative indices": lambda d: d.replace(b"f 1 ", b"f -1 ", 1),
    "indented": lambda d: d.replace(b"\nv ", b"\n  v ", 1),
    "tab keyword": lambda d: d.replace(b"\nf ", b"\nf\t", 1),
    "quad": lambda d: d.replace(b"\nf ", b"\nf 4 ", 1),
    "all quads": lambda d: b"\n".join([ln + b" 1" if ln.startswith(b"f ") else ln
                                       for ln in d.split(b"\n")]),
    "index 0": lambda d: d.replace(b"\nf 1 ", b"\nf 0 ", 1),
    "index too large": lambda d: d.replace(b"\nf 1 ", b"\nf 99999 ", 1),
    "nan": lambda d: d.replace(b"\nv ", b"\nv nan ", 1),
    "underscore": lambda d: d.replace(b"\nv ", b"\nv 1_0 ", 1),
    "two coordinates": lambda d: d.replace(b"\nv ", b"\nv 1 2\nv ", 1),
    "float index": lambda d: d.replace(b"\nf 1 ", b"\nf 1.0 ", 1),
    # the line parser reads these differently from loadtxt (a vertex, an error)
    "bare v": lambda d: d + b"v\n",
    "v and a comment": lambda d: d + b"v#x\n",
    "bare f": lambda d: d + b"f\n",
    "comment in a face": lambda d: d.replace(b"\nf 1 ", b"\nf 1/2#c ", 1),
    "slash first": lambda d: d.replace(b"\nf 1 ", b"\nf /1 ", 1),
    "no-break space": lambda d: d.replace(b"\nv ", b"\nv 1\xa0", 1),
    "vertical tab": lambda d: d + b"v\x0b5 5 5\n",
    "form feed first": lambda d: d + b"\x0cv 5 5 5\n",
    "bare carriage return": lambda d: b"# c\rv 5 5 5\n" + d,
}


@pytest.mark.parametrize("variant", OBJ_OTHERS)
def test_other_obj_files_go_to_the_line_parser(variant: str) -> None:
    V, F = icosphere(1)
    assert fast_obj(OBJ_OTHERS[variant](_obj(V, F))) is None


OFF_OTHERS = {
    "comment in the body": lambda d: d.replace(b"\n3 ", b"\n# faces\n3 ", 1),
    "blank line in the body": lambda d: d.replace(b"\n3 ", b"\n\n3 ", 1),
    "quad": lambda d: d.replace(b"\n3  0 ", b"\n4  0 9 ", 1),
    "more lines than declared": lambda d: d + b"3 0 1 2\n",
    "fewer lines than declared": lambda d: d.rsplit(b"\n3 ", 1)[0] + b"\n",
    "index out of range": lambda d: d.replace(b"\n3  0 ", b"\n3  99999 ", 1),
    "float index": lambda d: d.replace(b"\n3  0 ", b"\n3  0.0 ", 1),
    "inf": lambda d: d.replace(d.split(b"\n")[2], b"inf 0 0", 1),  # the first vertex
    "no-break space": lambda d: d.replace(b"\n3  0 ", b"\n3\xa00 ", 1),
    "bare carriage return": lambda d: d.replace(b"\n3  0 ", b"\r3  0 ", 1),
    "counts not integers": lambda d: d.replace(b"OFF\n", b"OFF\n1e3 ", 1),
}


@pytest.mark.parametrize("variant", OFF_OTHERS)
def test_other_off_files_go_to_the_line_parser(variant: str) -> None:
    V, F = icosphere(1)
    assert fast_off(OFF_OTHERS[variant](_off(V, F))) is None


@pytest.mark.parametrize("name", ["beetle.off", "lion.off", "igea.obj", "chinese_lion.obj",
                                  "lilium.obj", "flatmesh.off"])  # fmt: skip
def test_real_meshes_read_the_same_both_ways(name: str) -> None:
    data = shared_file(name).read_bytes()
    data = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    fast = (fast_obj if name.endswith(".obj") else fast_off)(data)
    assert fast is not None
    want = (_parse_obj if name.endswith(".obj") else _parse_off)(name, data)
    np.testing.assert_array_equal(fast[0], want[0])
    np.testing.assert_array_equal(fast[1], want[1])
