"""A seeded mutation fuzzer over OBJ, OFF, PLY, rawfield, npz and YAML run configs.

Each case is a valid seed file mutated a few times (bytes flipped, inserted, deleted,
duplicated or truncated; lines dropped, swapped or duplicated; number tokens replaced by
hostile values such as ``-5``, ``1e308``, ``nan``, ``99999999999999999999``; YAML values
replaced by ``true``, ``'4'``, ``[]``, ``.inf``, duplicate keys …), written to a file and
fed **in-process** to the same loaders the CLI uses, under the CLI's numerics rules
(numpy overflow / invalid / divide raise, ``RuntimeWarning`` is an error):

- meshes: :meth:`TriMesh.load` (reader + validation), the tree–cotree generators, the
  smoothest field and its indices (``design --smoothest`` + ``analyze``);
- fields (rawfield, npz): :func:`polarinterp.io.fields.load_field` on a fixed mesh and the
  field's indices (``analyze``);
- YAML: :func:`load_config`, :func:`resolve` and :func:`preflight_config` (``validate``).

An outcome is **ok** (success) or **refused** (a :class:`polarinterp.errors.PolarInterpError`);
anything else is a **crash** and is returned with the input bytes so it can become a
regression test. Everything is deterministic in ``seed``.
"""

from __future__ import annotations

import contextlib
import io
import random
import tempfile
import time
import traceback
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from polarinterp.errors import PolarInterpError

FORMATS: tuple[str, ...] = ("obj", "off", "ply", "rawfield", "npz", "yaml")

HOSTILE_NUMBERS = [
    b"0", b"-1", b"-5", b"1", b"2", b"3", b"4", b"65", b"1e308", b"-1e308", b"1e-320",
    b"nan", b"inf", b"-inf", b"99999999999999999999", b"-99999999999999999999", b"3.5",
    b"0x10", b"1_0", b"", b"x", b"1e", b"--1", b"4294967296", b"9223372036854775808",
]  # fmt: skip
HOSTILE_YAML = [
    b"true", b"false", b"null", b"'4'", b"[]", b"{}", b".inf", b"-.inf", b".nan", b"-1",
    b"0", b"18446744073709551616", b"1.0e+300", b"&a [*a]", b"!!binary aGk=", b"~",
    b"[1, 2, 3]", b"{a: 1, a: 2}", b"'../../../../dev/zero'", b"/dev/zero", b"icosphere:99",
]  # fmt: skip


@dataclass
class Crash:
    """A case whose outcome was neither success nor a typed error."""

    fmt: str
    case: int
    error: str
    where: str
    data: bytes = field(repr=False)


@dataclass
class Report:
    """Counts per format and the crashes."""

    ok: dict[str, int] = field(default_factory=dict)
    refused: dict[str, int] = field(default_factory=dict)
    crashes: list[Crash] = field(default_factory=list)
    slowest: tuple[float, str, int] = (0.0, "", -1)
    seconds: float = 0.0


# -- seeds -----------------------------------------------------------------------------------
def _seed_files(tmp: Path) -> dict[str, list[bytes]]:
    """Valid inputs of every format (small, so each case runs in milliseconds)."""
    from polarinterp.field.design import design_smoothest
    from polarinterp.io.fields import save_field
    from polarinterp.io.mesh_io import save_mesh
    from polarinterp.io.ply import write_ply
    from polarinterp.mesh import TriMesh

    mesh = TriMesh.builtin("icosphere:0")
    out: dict[str, list[bytes]] = {f: [] for f in FORMATS}
    for ext in ("obj", "off"):
        p = tmp / f"seed.{ext}"
        save_mesh(p, mesh.V, mesh.F)
        out[ext].append(p.read_bytes())
    buf = io.BytesIO()
    write_ply(buf, mesh.V, mesh.F)  # binary
    out["ply"].append(buf.getvalue())
    lines = [
        "ply", "format ascii 1.0", "comment seed", f"element vertex {mesh.n_vertices}",
        "property float x", "property float y", "property float z",
        f"element face {mesh.n_faces}", "property list uchar int vertex_indices", "end_header",
    ]  # fmt: skip
    lines += [" ".join(f"{x:.6g}" for x in v) for v in mesh.V]
    lines += ["3 " + " ".join(str(i) for i in f) for f in mesh.F]
    out["ply"].append(("\n".join(lines) + "\n").encode())
    for N in (1, 4):
        field_ = design_smoothest(mesh, N)
        for ext in ("rawfield", "npz"):
            p = tmp / f"seed{N}.{ext}"
            save_field(mesh, field_, p)
            out[ext].append(p.read_bytes())
    out["yaml"] = [
        b"mesh: icosphere:1\nN: 4\nframes: 4\nseed: 0\nkeyframes:\n"
        b"  - design: {method: smoothest}\n"
        b"  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n",
        b"version: 1\nmesh: {name: icosphere, options: {subdivisions: 0}}\nN: 4\nframes: 6\n"
        b"keyframes:\n  - rawfield: k.rawfield\n    t: 0\n  - npz: k.npz\n    t: 1\n"
        b"stages:\n  synchronizer: {name: sdp, options: {accept_inaccurate: false}}\n"
        b"backends:\n  lp: highs-lp\noutput: {rawfield: false, baseline: true}\n",
        b"mesh: disk\nN: 1\nframes: 3\nkeyframes:\n  - design:\n      method: prescribed\n"
        b"      singularities: [{vertex: 0, index: 1}]\n      boundary_indices: {0: 0}\n"
        b"  - design: {method: prescribed, singularities: [], theta0: 0.25}\n",
    ]
    return out


# -- mutation --------------------------------------------------------------------------------
def _mutate(data: bytes, rng: random.Random, fmt: str) -> bytes:
    b = bytearray(data)
    gentle = rng.random() < 0.5  # half the cases: token-level edits only (stay near-valid)
    for _ in range(rng.choice((1, 1, 2, 3, 5))):
        op = rng.choice((5, 6, 7, 8, 9)) if gentle else rng.randrange(10)
        if not b:
            b = bytearray(rng.randbytes(rng.randrange(1, 16)))
        i = rng.randrange(len(b))
        if op == 0:
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1:
            b[i:i] = rng.randbytes(rng.randrange(1, 8))
        elif op == 2:
            del b[i : i + rng.randrange(1, 32)]
        elif op == 3:
            j = rng.randrange(i, min(len(b), i + 64) + 1)
            b[j:j] = b[i:j]
        elif op == 4:
            del b[rng.randrange(len(b)) :]
        else:
            lines = bytes(b).split(b"\n")
            k = rng.randrange(len(lines))
            if op == 5 and len(lines) > 1:
                del lines[k]
            elif op == 6:
                lines.insert(rng.randrange(len(lines) + 1), lines[k])
            elif op == 7 and len(lines) > 1:
                m = rng.randrange(len(lines))
                lines[k], lines[m] = lines[m], lines[k]
            else:
                toks = lines[k].split(b" ")
                t = rng.randrange(len(toks))
                pool = HOSTILE_YAML if fmt == "yaml" and rng.random() < 0.7 else HOSTILE_NUMBERS
                toks[t] = rng.choice(pool)
                lines[k] = b" ".join(toks)
            b = bytearray(b"\n".join(lines))
    return bytes(b)


def _mutate_npz(data: bytes, rng: random.Random) -> bytes:
    """Byte mutations of the archive, or valid archives with hostile arrays."""
    if rng.random() < 0.4:
        return _mutate(data, rng, "npz")
    with np.load(io.BytesIO(data)) as z:
        arrays = {k: z[k] for k in z.files}
    key = rng.choice([*sorted(arrays), "N", "vectors", "extra", "magnitudes"])
    hostile: list[object] = [
        np.array(np.inf), np.array(np.nan), np.array(-5), np.array(2.5), np.array([4, 4]),
        np.array(1e308), np.zeros((0, 3)), np.full((20, 3), 1e308), np.zeros((20, 3)),
        np.ones((20, 2)), np.ones((3, 20, 3)), np.ones((20,), dtype=complex),
        np.array(["a"]), np.full((20, 3), np.nan), -np.ones(20), np.ones((20, 3), dtype=bool),
    ]  # fmt: skip
    arrays[key] = hostile[rng.randrange(len(hostile))]
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


# -- targets ---------------------------------------------------------------------------------
@contextlib.contextmanager
def _cli_numerics() -> Iterator[None]:
    """The numerics rules of :func:`polarinterp.cli.main`."""
    with warnings.catch_warnings(), np.errstate(
        over="raise", invalid="raise", divide="raise", under="ignore"
    ):
        warnings.simplefilter("ignore")
        warnings.filterwarnings("error", category=RuntimeWarning)
        yield


class _Targets:
    def __init__(self, tmp: Path) -> None:
        from polarinterp.field.design import design_smoothest
        from polarinterp.io.fields import save_field
        from polarinterp.mesh import TriMesh
        from polarinterp.registry import get_plugin_manager

        self.tmp = tmp
        self.mesh = TriMesh.builtin("icosphere:0")
        self.pm = get_plugin_manager()
        # keyframe files the YAML seeds refer to
        save_field(self.mesh, design_smoothest(self.mesh, 4), tmp / "k.rawfield")
        save_field(self.mesh, design_smoothest(self.mesh, 4, {0: 0.5}), tmp / "k.npz")

    def mesh_case(self, path: Path) -> None:
        from polarinterp.field import field_indices
        from polarinterp.field.design import design_smoothest
        from polarinterp.mesh import TriMesh

        mesh = TriMesh.load(path)
        if mesh.n_faces > 2000:
            return  # a mutation that happened to produce a big valid mesh: loading is the test
        mesh.generators  # noqa: B018 - tree–cotree (analyze, design)
        f = design_smoothest(mesh, 2)
        field_indices(mesh, f)

    def field_case(self, path: Path) -> None:
        from polarinterp.field import field_indices
        from polarinterp.io.fields import load_field

        field_indices(self.mesh, load_field(self.mesh, path))

    def yaml_case(self, path: Path) -> None:
        from polarinterp.config import ConfigValidationError, load_config, resolve
        from polarinterp.config.errors import ConfigIssue
        from polarinterp.run.preflight import preflight_config

        issues: list[ConfigIssue] = preflight_config(resolve(load_config(path), self.pm), self.pm)
        if issues:
            raise ConfigValidationError(issues)

    def run(self, fmt: str, path: Path) -> None:
        if fmt in ("obj", "off", "ply"):
            self.mesh_case(path)
        elif fmt in ("rawfield", "npz"):
            self.field_case(path)
        else:
            self.yaml_case(path)


def fuzz(
    cases_per_format: int = 400,
    *,
    seed: int = 0,
    formats: tuple[str, ...] = FORMATS,
    on_case: Callable[[str, int, str], None] | None = None,
) -> Report:
    """Run the fuzzer; returns counts and crashes (never raises for a crash).

    Parameters
    ----------
    cases_per_format : int
    seed : int
        The whole run is a function of it.
    formats : tuple of str
        Subset of :data:`FORMATS`.
    on_case : callable, optional
        ``on_case(fmt, i, outcome)`` after each case (``"ok"``, ``"refused"``, ``"crash"``).
    """
    rep = Report()
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="polarinterp-fuzz-") as d:
        tmp = Path(d)
        seeds = _seed_files(tmp)
        targets = _Targets(tmp)
        for fmt in formats:
            rng = random.Random(f"{seed}:{fmt}")
            rep.ok[fmt] = rep.refused[fmt] = 0
            for i in range(cases_per_format):
                base = rng.choice(seeds[fmt])
                data = _mutate_npz(base, rng) if fmt == "npz" else _mutate(base, rng, fmt)
                path = tmp / f"case.{fmt}"
                path.write_bytes(data)
                t0 = time.perf_counter()
                outcome = "ok"
                try:
                    with _cli_numerics():
                        targets.run(fmt, path)
                except PolarInterpError:
                    outcome = "refused"
                except Exception as exc:  # a crash: what we are looking for
                    outcome = "crash"
                    tb = traceback.extract_tb(exc.__traceback__)[-1]
                    rep.crashes.append(Crash(
                        fmt, i, f"{type(exc).__name__}: {exc}"[:300],
                        f"{Path(tb.filename).name}:{tb.lineno}", data,
                    ))
                dt = time.perf_counter() - t0
                if dt > rep.slowest[0]:
                    rep.slowest = (dt, fmt, i)
                if outcome == "ok":
                    rep.ok[fmt] += 1
                elif outcome == "refused":
                    rep.refused[fmt] += 1
                if on_case is not None:
                    on_case(fmt, i, outcome)
    rep.seconds = time.perf_counter() - t_all
    return rep
