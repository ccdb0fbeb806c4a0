"""Legal designs: the smallest correction of a prescribed-index design, and its refusals.

Cases where the plain trivial connection rotates by ≥ π/N across an edge (principal
matching then sees other indices): a half-index singularity next to the boundary of a
coarse disk / annulus, a sharp one-ring (a spike vertex), four ±1/4 on a coarse torus.
Every corrected design is checked by principal matching against the prescribed
indices; refusals are checked for the vertex they name and the reason they give.
"""

from __future__ import annotations

import numpy as np
import pytest
from meshes import generated

from polarinterp.errors import InputError, TopologyError, UnrealisableError
from polarinterp.field import field_indices, principal_matching
from polarinterp.field.design import design_from_indices
from polarinterp.field.realisable import admissible_indices, forced_indices
from polarinterp.mesh import TriMesh
from polarinterp.mesh.generate import builtin_mesh
from polarinterp.numerics.legalize import legal_correction
from polarinterp.testing import separated_indices, separated_vertices

LIM4 = np.pi / 4


def assert_verified(m: TriMesh, res, sing: dict[int, int]) -> None:
    """Principal matching of the designed field finds exactly the prescribed indices."""
    theta, got = field_indices(m, res.field)
    assert {s["vertex"]: s["index"] for s in got.singularities()} == {
        v: i for v, i in sing.items() if i
    }
    np.testing.assert_array_equal(got.boundary, res.indices.boundary)
    np.testing.assert_array_equal(got.generator, res.indices.generator)
    assert got.theorem_holds
    # the returned connection is the field's principal matching: legal everywhere
    np.testing.assert_allclose(theta, res.theta, atol=1e-9)
    assert res.correction.max_rotation_after < 1.0
    assert np.abs(theta[m.interior_edges]).max() < np.pi / res.indices.N


def next_to_boundary(m: TriMesh) -> list[int]:
    t = m.topology
    bnd = t.boundary_vertex_mask
    near = np.zeros(m.n_vertices, dtype=bool)
    near[t.edges[bnd[t.edges].any(axis=1)].reshape(-1)] = True
    return [int(v) for v in np.flatnonzero(near & ~bnd)]


def spike_sphere(lift: float = 0.3, v: int = 0) -> TriMesh:
    """icosphere:3 with vertex ``v`` pushed outward: a sharp cone (angle defect ≈ 3.9)."""
    V, F = builtin_mesh("icosphere:3")
    V = V.copy()
    V[v] *= 1.0 + lift
    return TriMesh(V, F, source=f"spike-icosphere:3:{v}")


def needle_sphere() -> TriMesh:
    """icosphere:2 with one face split by a tall valence-3 vertex (a needle).

    Its angle defect exceeds 3·π/4: at N = 4 its three edges cannot carry index 0.
    """
    V, F = builtin_mesh("icosphere:2")
    f = F[0]
    c = V[f].mean(axis=0)
    tip = c / np.linalg.norm(c) * 2.5
    n = V.shape[0]
    F2 = np.vstack([F[1:], [[f[0], f[1], n], [f[1], f[2], n], [f[2], f[0], n]]])
    return TriMesh(np.vstack([V, tip]), F2, source="needle-icosphere:2")


# -- corrections where the plain design fails ---------------------------------------------
@pytest.mark.parametrize("spec", ["disk:4", "annulus:3"])
@pytest.mark.parametrize("index", [2, -2])
def test_half_index_next_to_the_boundary_is_corrected(spec, index):
    m = generated(spec)
    v = next_to_boundary(m)[0]
    with pytest.raises(TopologyError, match=r"too coarse .* legalize=True"):
        design_from_indices(m, 4, {v: index}, legalize=False)
    res = design_from_indices(m, 4, {v: index})
    assert_verified(m, res, {v: index})
    c = res.correction
    assert c.applied and c.illegal_edges >= 1 and c.max_rotation_before >= 1.0
    assert v in c.vertices or set(c.vertices) & set(m.vertex_adjacency[v].indices)
    # the corrected edges end under (1 − margin) π/N, the others no worse than before
    plain = design_from_indices(m, 4, {v: index}, legalize=False, verify=False)
    illegal = m.interior_edges & (np.abs(plain.theta) >= LIM4 * (1 - 1e-3))
    assert np.abs(res.theta[illegal]).max() <= 0.95 * LIM4 + 1e-6
    rest = m.interior_edges & ~illegal
    cap = np.maximum(0.95 * LIM4, np.abs(plain.theta[rest]))
    assert np.all(np.abs(res.theta[rest]) <= cap + 1e-6)
    # the size reported is the size of the change: face angles turn by -ψ_f
    d = np.angle(np.exp(4j * (res.field.angles - plain.field.angles + res.psi_f))) / 4
    assert np.abs(d - d[0]).max() < 1e-9
    assert c.max_angle == pytest.approx(np.abs(res.psi_f).max())
    assert c.faces == np.count_nonzero(np.abs(res.psi_f) > 1e-12)
    a = m.face_areas
    assert c.rms_angle == pytest.approx(np.sqrt((a * res.psi_f**2).sum() / a.sum()))
    # local: a few faces around the offending edges
    assert 0 < c.faces <= 30


def test_sharp_one_ring_is_corrected():
    m = spike_sphere()
    corrected = 0
    for seed in range(4):
        sing = separated_indices(m, 4, 8, seed=seed)
        res = design_from_indices(m, 4, sing)
        assert_verified(m, res, sing)
        if res.correction.applied:
            corrected += 1
            with pytest.raises(TopologyError, match="too coarse"):
                design_from_indices(m, 4, sing, legalize=False)
            near = set(m.vertex_adjacency[0].indices) | {0}
            assert set(res.correction.vertices) & near  # at the spike
    assert corrected >= 3


def test_four_quarter_singularities_on_a_coarse_torus():
    """Generator holonomies are held: the generator indices are those of the plain design."""
    m = generated("torus:16")
    corrected = 0
    for seed in range(6):
        sing = separated_indices(m, 4, 4, seed=seed, min_hops=3)
        res = design_from_indices(m, 4, sing)
        assert_verified(m, res, sing)
        plain = design_from_indices(m, 4, sing, legalize=False, verify=False)
        np.testing.assert_array_equal(res.indices.generator, plain.indices.generator)
        np.testing.assert_allclose(
            m.generators @ res.theta, m.generators @ plain.theta, atol=1e-9
        )
        corrected += res.correction.applied
    assert corrected >= 2


def test_correction_is_the_smallest_on_the_whole_mesh():
    """The patch QP's correction costs what the whole-mesh QP's does (the optimum is local)."""
    m = generated("annulus:3")
    v = next_to_boundary(m)[0]
    res = design_from_indices(m, 4, {v: 2})
    plain = design_from_indices(m, 4, {v: 2}, legalize=False, verify=False)
    illegal = m.interior_edges & (np.abs(plain.theta) >= LIM4 * (1 - 1e-3))
    bound = np.where(illegal, 0.95 * LIM4, np.maximum(0.95 * LIM4, np.abs(plain.theta)))
    whole = legal_correction(m, plain.theta, bound, rings=(), whole_mesh=True)
    a = m.face_areas
    e_patch, e_whole = (a * res.psi_f**2).sum(), (a * whole**2).sum()
    assert e_whole <= e_patch * (1 + 1e-6)
    assert e_patch == pytest.approx(e_whole, rel=1e-3)
    # and a smaller correction is not legal: shrinking it leaves an edge over the bound
    th = plain.theta + 0.9 * (res.theta - plain.theta)
    assert np.any(np.abs(th[illegal]) > 0.95 * LIM4 + 1e-9)


def test_legal_designs_are_not_changed():
    m = generated("icosphere:3")
    sing = separated_indices(m, 4, 8, seed=0)
    res = design_from_indices(m, 4, sing)
    assert not res.correction.applied and res.correction.faces == 0
    assert np.all(res.psi_f == 0.0)
    plain = design_from_indices(m, 4, sing, legalize=False)
    np.testing.assert_array_equal(res.field.angles, plain.field.angles)
    assert res.correction.max_rotation_before == res.correction.max_rotation_after < 1.0
    assert res.correction.to_dict()["applied"] is False


def test_adjacent_singularities_are_not_refused_by_themselves():
    m = generated("icosphere:3")
    e = m.topology.edges[np.flatnonzero(m.interior_edges)[100]]
    a, b = int(e[0]), int(e[1])
    far = separated_vertices(m, 6, seed=2, avoid=(a, b))
    for pair, extra in (((1, 1), 6), ((2, 2), 4)):
        sing = {a: pair[0], b: pair[1], **dict.fromkeys(far[:extra], 1)}
        assert_verified(m, design_from_indices(m, 4, sing), sing)


def test_margin_falls_back_when_the_requested_one_is_infeasible():
    """Three +2/4 on a triangle of valence-6 vertices need 99 % of the edges around them."""
    m = generated("icosphere:3")
    A = m.vertex_adjacency
    v = 100
    u = int(A[v].indices[0])
    w = int(np.intersect1d(A[v].indices, A[u].indices)[0])
    tri = {v: 2, u: 2, w: 2}
    far = separated_vertices(m, 1, seed=3, avoid=tuple(tri))
    sing = {**tri, far[0]: 2}
    res = design_from_indices(m, 4, sing)
    assert_verified(m, res, sing)
    assert 0 < res.correction.margin < 0.05


# -- refusals -------------------------------------------------------------------------------
def test_index_too_large_for_the_valence_is_refused_up_front():
    m = generated("icosphere:3")
    v, w = separated_vertices(m, 2, seed=1)
    with pytest.raises(UnrealisableError, match=rf"^vertex {v} \(index \+6/4, 6 edges\).*"
                       r"too coarse.*indices in -2/4 … \+3/4 fit there") as err:  # fmt: skip
        design_from_indices(m, 4, {v: 6, w: 2})
    assert err.value.vertices == (v,)


def test_cone_that_cannot_be_regular_is_named_and_forced_indices_fix_it():
    m = needle_sphere()
    tip = m.n_vertices - 1
    lo, _ = admissible_indices(m, 4)
    assert lo[tip] > 0
    assert forced_indices(m, 4) == {tip: int(lo[tip])}
    sing = separated_indices(m, 4, 8 - int(lo[tip]), seed=0)  # includes the forced cone
    assert sing[tip] == lo[tip]
    plain = {v: i for v, i in sing.items() if v != tip}
    plain[next(iter(plain))] += int(lo[tip])  # same sum, nothing at the needle
    with pytest.raises(UnrealisableError, match=rf"vertex {tip} \(index \+0/4, 3 edges\).*"
                       r"cone of angle defect .* cannot be regular at N=4: prescribe an index "
                       rf"in \+{lo[tip]}/4") as err:  # fmt: skip
        design_from_indices(m, 4, plain)
    assert err.value.vertices == (tip,)
    assert_verified(m, design_from_indices(m, 4, sing), sing)


def test_adjacent_pair_beyond_its_edges_is_refused():
    m = generated("icosphere:3")
    e = m.topology.edges[np.flatnonzero(m.interior_edges)[100]]
    a, b = int(e[0]), int(e[1])
    far = separated_vertices(m, 2, seed=4, avoid=(a, b))
    sing = {a: 3, b: 3, far[0]: 1, far[1]: 1}
    pat = rf"adjacent vertices {min(a, b)} and {max(a, b)} .*10 edges around them.*move one"
    with pytest.raises(UnrealisableError, match=pat) as err:
        design_from_indices(m, 4, sing)
    assert set(err.value.vertices) == {a, b}


def test_cluster_of_adjacent_singularities_is_refused():
    m = generated("icosphere:3")
    A = m.vertex_adjacency
    v = 100
    u = int(A[v].indices[0])
    rh = [v, u, *(int(w) for w in np.intersect1d(A[v].indices, A[u].indices))]
    with pytest.raises(UnrealisableError, match=r"the 4 vertices around vertex .*14 edges "
                       "around them") as err:  # fmt: skip
        design_from_indices(m, 4, dict.fromkeys(rh, 2))
    assert set(err.value.vertices) == set(rh)


def test_blocking_set_found_by_the_minimum_cut():
    """A ring of +2/4 around a regular vertex: every vertex, pair and the ring itself pass;
    the ring with its centre does not (the maximum-flow diagnosis names it)."""
    m = generated("icosphere:3")
    A = m.vertex_adjacency
    c = 300
    ring = [int(w) for w in A[c].indices]
    block = set(ring) | {c}
    far = separated_vertices(m, 4, seed=1, avoid=tuple(block))
    sing = {**dict.fromkeys(ring, 2), **dict.fromkeys(far, -1)}
    with pytest.raises(UnrealisableError, match=r"the 7 vertices around vertex .*18 edges") as err:
        design_from_indices(m, 4, sing)
    assert set(err.value.vertices) == block


def test_boundary_loop_index_beyond_its_edges_is_refused():
    m = generated("annulus:3")
    with pytest.raises(UnrealisableError, match=r"boundary loop 0 \(index \+60/4"):
        design_from_indices(m, 4, {}, boundary=[60, -60])


def test_generator_index_no_legal_field_carries_is_refused():
    m = generated("torus")
    with pytest.raises(UnrealisableError, match=r"generator indices \[100, 0\]") as err:
        design_from_indices(m, 4, {}, generators=[100, 0])
    assert err.value.vertices == ()


def test_margin_is_checked():
    m = generated("icosphere:3")
    for bad in (0.0, 1.0, -0.1):
        with pytest.raises(InputError, match="margin"):
            design_from_indices(m, 4, separated_indices(m, 4, 8), margin=bad)


def test_principal_matching_of_unlegalized_design_is_reported():
    m = generated("disk:4")
    v = next_to_boundary(m)[0]
    res = design_from_indices(m, 4, {v: 2}, legalize=False, verify=False)
    assert res.correction.max_rotation_before >= 1.0 and not res.correction.applied
    assert np.abs(principal_matching(m, res.field) - res.theta).max() > 1.0


# -- the shared real meshes -----------------------------------------------------------------
# (file, N, count, seed, whether the plain design fails there: a correction is expected)
SHARED_CASES = [
    ("rockerarm.obj", 4, 4, 7, True),  # genus-1 scan: four ±1/4
    ("torus.obj", 4, 4, 7, False),
    ("lion.off", 4, 6, 7, True),  # one long loop
    ("beetle.off", 4, 6, 1, True),  # eleven loops
    ("duck.obj", 2, 4, 7, False),
    ("moomoo.off", 4, 8, 2, True),
    ("chinese_lion.obj", 4, 7, 0, True),  # + the valence-3 cone that cannot be regular at N=4
    ("hole3.off", 1, 4, 7, False),  # genus 3
]


@pytest.mark.parametrize(
    "name, N, count, seed, fails_plain", SHARED_CASES, ids=[c[0] for c in SHARED_CASES]
)
def test_random_separated_indices_on_shared_meshes(name, N, count, seed, fails_plain):
    from conftest import shared_file

    m = TriMesh.from_file(shared_file(name))
    sing = separated_indices(m, N, count, seed=seed, min_hops=4)
    res = design_from_indices(m, N, sing)
    assert_verified(m, res, sing)
    c = res.correction
    assert c.applied == fails_plain
    if fails_plain:
        assert c.max_rotation_before >= 1.0 - 1e-3 and c.faces > 0 and c.max_angle > 0
        with pytest.raises(TopologyError, match="too coarse"):
            design_from_indices(m, N, sing, legalize=False)


def test_run_config_designs_legal_keyframes():
    """A config's prescribed keyframes are corrected too (``legalize``, on by default)."""
    from polarinterp.config import parse_config
    from polarinterp.config.errors import ConfigValidationError
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run import run_config

    m = generated("disk:4")
    v = next_to_boundary(m)[0]
    w = next_to_boundary(m)[6]

    def key(u: int, **kw: object) -> dict:
        return {"design": {"method": "prescribed", "singularities": [{"vertex": u, "index": 2}],
                           **kw}}  # fmt: skip

    data = {"mesh": "disk:4", "N": 4, "frames": 2, "keyframes": [key(v), key(w)]}
    pm = get_plugin_manager(autoload=False)
    res = run_config(parse_config(data), pm=pm, baseline=False)
    assert res.metrics["singularities_match"] and res.metrics["index_theorem"]
    off = dict(data, keyframes=[key(v, legalize=False), key(w)])
    with pytest.raises(TopologyError, match="too coarse"):
        run_config(parse_config(off), pm=pm, baseline=False)
    with pytest.raises(ConfigValidationError, match=r"keyframes\[0\]\.design\.margin"):
        parse_config(dict(data, keyframes=[key(v, margin=1.5), key(w)]))
