"""The benchmark cases: meshes and keyframe recipes, shared by every benchmark script.

A :class:`CaseSpec` names a mesh (a file of ``../shared/meshes`` or a built-in spec) and
two keyframe recipes; :func:`make_keyframes` turns it into two keyframe fields (not
timed). :func:`shared_cases` are the Fig. 16 meshes (present only where ``../shared``
is), :func:`quick_cases` two small ones.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = (
    Path(os.environ["POLARINTERP_SHARED"]) / "meshes"
    if os.environ.get("POLARINTERP_SHARED")
    else ROOT.parent / "shared" / "meshes"
)

__all__ = [
    "ROOT",
    "SHARED",
    "CaseSpec",
    "case_by_name",
    "farthest_points",
    "free_vertices",
    "load_mesh_arrays",
    "make_keyframes",
    "quick_cases",
    "shared_cases",
]


@dataclass
class CaseSpec:
    """A mesh and two keyframe recipes.

    ``mesh`` is a file path or a built-in spec (``icosphere:5``). A keyframe recipe is
    ``{"rawfield": path}``, ``{"smoothest": True}`` or
    ``{"auto": [(count, index), ...]}`` (singularities of those integer index
    numerators, placed by farthest-point sampling on interior vertices away from the
    boundary; keyframe 0 and 1 take alternate samples so they never coincide), with
    optional ``"boundary"`` (loop indices; default: chosen by the design).
    """

    name: str
    mesh: str
    N: int
    key0: dict[str, Any]
    key1: dict[str, Any]
    note: str = ""


def shared_cases(shared: Path = SHARED) -> list[CaseSpec]:
    """The Fig. 16 meshes of ``shared`` (files that are missing are left out)."""
    s = shared
    plus8 = {"auto": [(8, 1)]}  # eight +1/4: a smooth-looking cross field on a sphere
    specs = [
        CaseSpec("beetle", str(s / "beetle.off"), 4, {"auto": [(6, 1)]}, {"auto": [(3, -1)]},
                 "6 × +1/4 → 3 × −1/4 elsewhere; the 11 loops take the rest (merge/split)"),
        CaseSpec("lion", str(s / "lion.off"), 4, {"auto": [(3, 1)]}, {"auto": [(3, -1)]},
                 "3 × +1/4 → 3 × −1/4: index exchanged with the loop (Fig. 13 style)"),
        CaseSpec("bumpy", str(s / "bumpy.off"), 4, {"rawfield": str(s / "bumpy.rawfield")},
                 plus8, "Directional's 4-RoSy → 8 × +1/4 designed"),
        CaseSpec("flatmesh", str(s / "flatmesh.off"), 4, {"auto": [(4, 1)]},
                 {"auto": [(2, -1)]}, "4 × +1/4 → 2 × −1/4; the 5 loops take the rest"),
        CaseSpec("torus", str(s / "torus.obj"), 4, {"auto": [(2, 1), (2, -1)]},
                 {"smoothest": True}, "two ±1/4 pairs → smoothest (pair annihilation)"),
        CaseSpec("igea", str(s / "igea.obj"), 4, {"auto": [(10, 1), (2, -1)]},
                 {"smoothest": True}, "10 × +1/4, 2 × −1/4 → smoothest"),
        CaseSpec("duck", str(s / "duck.obj"), 4, {"auto": [(3, 1)]}, {"auto": [(1, -1)]},
                 "3 × +1/4 → 1 × −1/4; the loop takes the rest"),
        CaseSpec("moomoo", str(s / "moomoo.off"), 4, plus8, {"auto": [(9, 1), (1, -1)]},
                 "8 × +1/4 → 9 × +1/4, 1 × −1/4 designed"),
        CaseSpec("chinese_lion", str(s / "chinese_lion.obj"), 4, {"auto": [(10, 1), (2, -1)]},
                 {"smoothest": True}, "10 × +1/4, 2 × −1/4 → smoothest"),
        CaseSpec("annulus", str(s / "annulus.obj"), 4, {"auto": [(2, 1)]}, {"auto": [(2, -1)]},
                 "2 × +1/4 → 2 × −1/4: merge into / split from the loops (Fig. 12)"),
        CaseSpec("lilium", str(s / "lilium.obj"), 4, {"rawfield": str(s / "lilium.rawfield")},
                 {"auto": []}, "Directional's 4-RoSy → no interior singularity (Fig. 13)"),
        CaseSpec("hole3", str(s / "hole3.off"), 1, {"auto": [(4, -1)]}, {"auto": [(4, -1)]},
                 "N = 1, 4 × −1 → 4 × −1 elsewhere (genus 3: generators active)"),
        CaseSpec("sphere", str(s / "sphere.obj"), 4, plus8, {"smoothest": True},
                 "8 × +1/4 → smoothest"),
        CaseSpec("rockerarm", str(s / "rockerarm.obj"), 1,
                 {"rawfield": str(s / "rockerarm.rawfield")}, {"auto": [(2, 1), (2, -1)]},
                 "Directional's vector field → two ±1 pairs (genus 1; not in Fig. 16)"),
    ]  # fmt: skip
    return [c for c in specs if Path(c.mesh).exists()]


def quick_cases() -> list[CaseSpec]:
    """Two small meshes for ``--quick``: the shared sphere and lilium, or built-ins."""
    shared = {c.name: c for c in shared_cases()}
    if "sphere" in shared and "lilium" in shared:
        return [shared["sphere"], shared["lilium"]]
    return [
        CaseSpec("icosphere:4", "icosphere:4", 4, {"auto": [(8, 1)]}, {"smoothest": True}),
        CaseSpec("annulus:8", "annulus:8", 4, {"auto": [(2, 1)]}, {"auto": [(2, -1)]}),
    ]


def load_mesh_arrays(spec: str) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` of a mesh file or a built-in spec."""
    if Path(spec).suffix.lower() in {".obj", ".off", ".ply"}:
        from polarinterp.io.mesh_io import load_mesh

        return load_mesh(spec)
    from polarinterp.mesh.generate import builtin_mesh

    return builtin_mesh(spec)


def free_vertices(mesh: Any) -> np.ndarray:
    """Interior vertices whose one-ring touches no boundary vertex."""
    import scipy.sparse as sp

    nv = mesh.n_vertices
    interior = np.zeros(nv, dtype=bool)
    interior[np.asarray(mesh.interior_vertices)] = True
    if interior.all():
        return np.arange(nv)
    E = np.vstack([mesh.F[:, [0, 1]], mesh.F[:, [1, 2]], mesh.F[:, [2, 0]]])
    A = sp.csr_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(nv, nv))
    A = A + A.T
    near = (A @ (~interior).astype(float)) > 0
    return np.flatnonzero(interior & ~near)


def farthest_points(mesh: Any, k: int, seed: int = 0) -> list[int]:
    """``k`` free, nearly flat vertices by farthest-point sampling in edge-graph distance.

    Candidates are free vertices (:func:`free_vertices`) whose angle defect is in the
    flattest 40 %: tips and creases of a coarse mesh cannot hold a singularity (the
    design would rotate by ≥ π/N across an edge there).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    if k == 0:
        return []
    cand = free_vertices(mesh)
    K = np.abs(np.asarray(mesh.angle_defect))[cand]
    cand = cand[K <= np.quantile(K, 0.4)]
    if cand.size < k:
        raise ValueError(f"{mesh.source}: only {cand.size} free vertices for {k} singularities")
    V, F = mesh.V, mesh.F
    E = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    G = sp.csr_matrix((w, (E[:, 0], E[:, 1])), shape=(len(V), len(V)))
    G = G.maximum(G.T)
    rng = np.random.default_rng(seed)
    picked = [int(cand[rng.integers(cand.size)])]
    d = dijkstra(G, indices=picked[0])
    while len(picked) < k:
        v = int(cand[np.argmax(d[cand])])
        picked.append(v)
        d = np.minimum(d, dijkstra(G, indices=v))
    return picked


def make_keyframes(mesh: Any, spec: CaseSpec, tries: int = 6) -> list[Any]:
    """The two keyframe fields of ``spec`` (not timed), every designed one verified.

    Designs are legalised (``design_from_indices``: the smallest correction that keeps
    every edge rotation under π/N) and verified by principal matching. Vertices that
    cannot be regular at this N (sharp cones of a coarse mesh,
    :func:`~polarinterp.field.realisable.forced_indices`) get the admissible index nearest
    0, in place of one auto-placed singularity of that index when the recipe has one.
    Auto-placed singularities are re-sampled (another seed) only when the design
    refuses them (:class:`~polarinterp.errors.UnrealisableError`); after ``tries`` seeds
    the error propagates. ``spec.note`` records forced cones, re-sampling and the
    corrections' size.
    """
    from polarinterp.errors import UnrealisableError
    from polarinterp.field.design import design_from_indices, design_smoothest
    from polarinterp.field.realisable import forced_indices
    from polarinterp.io.fields import load_field

    recipes = [spec.key0, spec.key1]
    forced = forced_indices(mesh, spec.N)
    counts = [sum(c for c, _ in r.get("auto", [])) for r in recipes]
    notes: list[str] = []
    if forced and any("auto" in r for r in recipes):
        cones = ", ".join(f"vertex {v} takes {i:+d}/{spec.N}" for v, i in forced.items())
        notes.append(f"cones that cannot be regular at N={spec.N}: {cones}")
    last: Exception | None = None
    for seed in range(1, tries + 1):
        pts = farthest_points(mesh, 2 * max(counts) + len(forced), seed=seed) if max(counts) else []
        pts = [v for v in pts if v not in forced]
        out, fixes = [], []
        try:
            for i, r in enumerate(recipes):
                if "rawfield" in r:
                    f = load_field(mesh, r["rawfield"])
                elif r.get("smoothest"):
                    f = design_smoothest(mesh, spec.N, seed=i)
                else:
                    mine = iter(pts[i::2])
                    todo = [index for count, index in r.get("auto", []) for _ in range(count)]
                    for idx in forced.values():
                        if idx in todo:
                            todo.remove(idx)
                    sing = {next(mine): index for index in todo}
                    sing.update(forced)
                    res = design_from_indices(mesh, spec.N, sing, boundary=r.get("boundary"))
                    f = res.field
                    c = res.correction
                    fixes.append(
                        f"key {i}: corrected, {c.faces} faces by ≤ {c.max_angle:.3f} rad "
                        f"(edges {c.max_rotation_before:.2f} → {c.max_rotation_after:.2f} π/N)"
                        if c.applied else f"key {i}: no correction"
                    )
                if f.N != spec.N:
                    raise ValueError(f"{spec.name}: keyframe {i} has N={f.N}, expected {spec.N}")
                out.append(f)
        except UnrealisableError as exc:
            last = exc
            notes.append(f"seed {seed} refused ({exc}); re-sampled")
            continue
        notes += fixes
        if notes:
            spec.note += " (" + "; ".join(notes) + ")"
        return out
    raise RuntimeError(f"{spec.name}: no realisable keyframes in {tries} seeds") from last


def case_by_name(name: str) -> CaseSpec:
    """A shared or quick case by its name."""
    for c in [*shared_cases(), *quick_cases()]:
        if c.name == name:
            return c
    raise SystemExit(f"unknown case {name!r}")
