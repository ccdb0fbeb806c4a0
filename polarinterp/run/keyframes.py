"""The keyframes of a run: read (``rawfield``, ``npz``) or designed (``design``).

:func:`load_keyframe` turns one resolved keyframe spec into an :class:`NRoSyField`;
:func:`keyframe_field` makes the preprocessor's input from it and
:func:`keyframe_indices` the prescribed indices from the preprocessor's output;
:func:`check_keyframes` checks a run's keyframes against each other and the mesh.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.errors import InputError, in_context
from polarinterp.field import NRoSyField
from polarinterp.limits import shown
from polarinterp.mesh import TriMesh
from polarinterp.stages.preprocessor import KeyframeField

__all__ = ["check_keyframes", "keyframe_field", "keyframe_indices", "load_keyframe"]


def load_keyframe(mesh: TriMesh, spec: Any, N: int, seed: int, where: str) -> NRoSyField:
    """One keyframe of a resolved config as an :class:`NRoSyField`.

    Parameters
    ----------
    mesh : TriMesh
    spec : ResolvedKeyframe
    N : int
        The run's symmetry order; a file with another N is an :class:`InputError`.
    seed : int
        Random start of ``smoothest`` designs.
    where : str
        ``keyframes[i]``, for messages.

    Returns
    -------
    NRoSyField

    Raises
    ------
    InputError
        Unreadable file, wrong N, a field of another mesh, a bad design spec.
    """
    from polarinterp.io.fields import load_field

    if spec.source in ("rawfield", "npz"):  # the key says how to read the file: they agree
        path = Path(spec.rawfield if spec.source == "rawfield" else spec.npz)
        other = "npz" if spec.source == "rawfield" else "rawfield"
        if path.suffix.lower() == f".{other}":
            raise InputError(f"{where}.{spec.source}: {path} is not a .{spec.source} file "
                             f"(give it as '{other}:')")  # fmt: skip
    if spec.source == "rawfield":
        f = load_field(mesh, spec.rawfield)
    elif spec.source == "npz":
        f = _load_npz_keyframe(mesh, Path(spec.npz), spec.frame)
    else:
        f = _design_keyframe(mesh, spec.design, N, seed, where)
    if f.N != N:
        raise InputError(f"{where}: keyframe has N={f.N} but the config says N={N}")
    return f


def _load_npz_keyframe(mesh: TriMesh, path: Path, frame: int | None) -> NRoSyField:
    """An ``.npz`` field file, or one frame of a ``polarinterp run`` ``field.npz``."""
    from polarinterp.io.fields import load_field

    return load_field(mesh, path, frame=frame)


def _design_keyframe(
    mesh: TriMesh, design: dict[str, Any], N: int, seed: int, where: str
) -> NRoSyField:
    from polarinterp.config.models import PrescribedDesign, SmoothestDesign
    from polarinterp.field.design import design_from_indices, design_smoothest

    if design["method"] == "prescribed":
        d = PrescribedDesign.model_validate(design)
        for s in d.singularities:
            if not 0 <= s.vertex < mesh.n_vertices:
                raise InputError(
                    f"{where}.design.singularities: vertex {shown(s.vertex)} out of range "
                    f"(the mesh has {mesh.n_vertices} vertices)"
                )
        try:
            return design_from_indices(
                mesh,
                N,
                {s.vertex: s.index for s in d.singularities},
                boundary=d.boundary_indices,
                generators=d.generator_indices,
                theta0=d.theta0,
                verify=d.verify,
                legalize=d.legalize,
                margin=d.margin,
            ).field
        except InputError as err:  # the indices: name the key they come from
            raise in_context(err, f"{where}.design") from None
    sd = SmoothestDesign.model_validate(design)
    align = constraint_angles(mesh, sd.constraints, where)
    return design_smoothest(mesh, N, align or None, seed=seed)


def constraint_angles(mesh: TriMesh, constraints: Any, where: str) -> dict[int, float]:
    """A smoothest design's alignment constraints as ``{face: angle}`` (radians, in the
    face's basis), checked as ``run`` and ``validate`` both check them.

    Raises
    ------
    InputError
        A face out of range or given twice, a zero vector or one normal to its face;
        the message names ``{where}.design.constraints``.
    """
    align: dict[int, float] = {}
    b1, b2 = mesh.face_bases
    key = f"{where}.design.constraints"
    for c in constraints:
        if not 0 <= c.face < mesh.n_faces:
            raise InputError(f"{key}: face {shown(c.face)} out of range (the mesh has "
                             f"{mesh.n_faces} faces)")  # fmt: skip
        if c.face in align:
            raise InputError(f"{key}: face {c.face} is given twice")
        if c.angle is not None:
            align[c.face] = float(c.angle)
            continue
        v = np.asarray(c.vector, dtype=float)
        norm = float(np.linalg.norm(v))
        if not norm > 0.0:
            raise InputError(f"{key}: vector of face {c.face} is zero")
        x, y = float(v @ b1[c.face]), float(v @ b2[c.face])
        if np.hypot(x, y) <= 1e-12 * norm:
            raise InputError(f"{key}: vector of face {c.face} is normal to the face")
        align[c.face] = float(np.arctan2(y, x))
    return align


def keyframe_field(mesh: TriMesh, f: NRoSyField) -> KeyframeField:
    """The preprocessor's input for one keyframe: unit representatives and magnitudes."""
    unit = NRoSyField(f.N, f.angles, np.ones_like(f.magnitudes))
    return KeyframeField(N=f.N, vectors=unit.vectors(mesh), magnitudes=f.magnitudes.copy())


def keyframe_indices(mesh: TriMesh, polar: Any) -> Any:
    """The :class:`~polarinterp.field.matching.Indices` of a preprocessed keyframe.

    Parameters
    ----------
    mesh : TriMesh
    polar : PolarField
        The preprocessor's output (``N``, ``vertex_indices``, ``boundary_indices``,
        ``generator_indices``).
    """
    from polarinterp.field.matching import Indices

    return Indices(
        polar.N,
        np.asarray(polar.vertex_indices),
        np.asarray(polar.boundary_indices),
        np.asarray(polar.generator_indices),
        mesh.chi,
    )


def check_keyframes(
    mesh: TriMesh, keyframes: Sequence[NRoSyField], keyframe_frames: Sequence[int]
) -> list[int]:
    """The keyframe frame numbers, checked against the keyframes and the mesh.

    Raises
    ------
    InputError
        Fewer than two keyframes, not an :class:`NRoSyField`, frames not strictly
        increasing from 0, different N, fields of another mesh.
    """
    if len(keyframes) < 2:
        raise InputError(f"need at least two keyframes, got {len(keyframes)}")
    for i, f in enumerate(keyframes):
        if not isinstance(f, NRoSyField):
            raise InputError(f"keyframe {i} is a {type(f).__name__}, not an NRoSyField")
    kf = [int(k) for k in keyframe_frames]
    if len(kf) != len(keyframes) or kf[0] != 0 or any(b <= a for a, b in itertools.pairwise(kf)):
        raise InputError(
            f"keyframes must fall on strictly increasing frames from 0, got {kf} "
            "(use more frames or fewer keyframes)"
        )
    N = keyframes[0].N
    for i, f in enumerate(keyframes):
        if f.N != N:
            raise InputError(
                f"keyframes have different symmetry orders: keyframe 0 has N={N}, "
                f"keyframe {i} has N={f.N}"
            )
        if f.n_faces != mesh.n_faces:
            raise InputError(
                f"keyframe {i} has {f.n_faces} faces but the mesh has "
                f"{mesh.n_faces} (a field of another mesh?)"
            )
    return kf
