"""One camera for every frame: fitted to the mesh, a preset, or a camera file.

A :class:`Camera` is a perspective pinhole: ``eye``, ``target``, ``up`` and a vertical
field of view. Its :meth:`~Camera.view_matrix` is ``glm::lookAt`` and its
:meth:`~Camera.projection_matrix` ``glm::perspective`` — the matrices polyscope renders
with — so :meth:`~Camera.project` gives the pixel of a world point in a rendered picture
(row 0 at the top).

Camera files (``render --camera CAMERA.json``, written by ``polarinterp view``'s "save
camera")::

    {"format": "polarinterp-camera", "version": 1,
     "eye": [x, y, z], "target": [x, y, z], "up": [x, y, z], "fov_deg": 30.0}

A polyscope view JSON (``polyscope.get_view_as_json()``: ``viewMat``, ``fov``) is read
too. The camera does not store an aspect ratio: it comes from the picture size.

Presets (:data:`PRESETS`) look at the centre of the mesh's bounding box along a world
axis (``front`` looks along −z, ``top`` along −y, y up); ``auto`` looks along the mesh's
thinnest principal axis with its second axis up (the widest view of the surface, the
longest extent horizontal), falling back to a front view from 20° above when the shape
has no clear thin axis. Every fit puts the whole mesh inside the picture with a margin.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from polarinterp.errors import InputError
from polarinterp.limits import is_finite_number

__all__ = ["CAMERA_FORMAT", "PRESETS", "Camera", "fit_camera", "load_camera", "resolve_camera"]

CAMERA_FORMAT = "polarinterp-camera"
#: Names accepted by ``--camera`` besides a file.
PRESETS: tuple[str, ...] = ("auto", "front", "back", "left", "right", "top")
#: Default vertical field of view (degrees): little perspective distortion.
DEFAULT_FOV = 30.0
#: Fraction of the picture the fitted mesh may fill (per axis).
FILL = 0.9
#: Polyscope's default clip planes, relative to the scene's length scale.
NEAR_RATIO, FAR_RATIO = 0.005, 20.0

# preset: (direction from the target to the eye, up)
_PRESET_DIRS = {
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "left": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "right": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
}


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


#: Largest camera coordinate: the view matrices reach the GPU as float32 (a 1e40 eye
#: overflowed in the cast, a message that named no file).
MAX_COORDINATE = 1e30


@dataclass(frozen=True)
class Camera:
    """A perspective camera.

    Attributes
    ----------
    eye, target, up : tuple of float
        World position of the eye, the point looked at, and the up direction (any
        vector not parallel to the view direction).
    fov_deg : float
        Vertical field of view, degrees, in (0, 180).
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_deg: float = DEFAULT_FOV

    def __post_init__(self) -> None:
        e, t, u = (np.asarray(x, dtype=float) for x in (self.eye, self.target, self.up))
        if not (e.shape == t.shape == u.shape == (3,)):
            raise InputError("camera: eye, target and up must be 3 numbers each")
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
            raise InputError("camera: eye, target and up must be finite")
        if max(np.abs(e).max(), np.abs(t).max(), np.abs(u).max()) > MAX_COORDINATE:
            # the view matrices reach the GPU as float32 (at most 3.4e38)
            raise InputError(f"camera: eye, target and up must be at most {MAX_COORDINATE:g} in "
                             "absolute value (the GPU's float32)")  # fmt: skip
        d = t - e
        if np.linalg.norm(d) == 0:
            raise InputError("camera: eye and target coincide")
        if np.linalg.norm(np.cross(d, u)) <= 1e-9 * np.linalg.norm(d) * np.linalg.norm(u):
            raise InputError("camera: up is zero or parallel to the view direction")
        if not 0 < float(self.fov_deg) < 180:
            raise InputError(f"camera: fov_deg must be in (0, 180), got {self.fov_deg}")
        for name, x in (("eye", e), ("target", t), ("up", u)):
            object.__setattr__(self, name, tuple(float(c) for c in x))
        object.__setattr__(self, "fov_deg", float(self.fov_deg))

    # -- matrices ---------------------------------------------------------------------
    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orthonormal ``(right, up, back)`` of the camera (``back`` points to the eye)."""
        e, t = np.asarray(self.eye), np.asarray(self.target)
        back = _unit(e - t)
        right = _unit(np.cross(np.asarray(self.up), back))
        return right, np.cross(back, right), back

    def view_matrix(self) -> np.ndarray:
        """World → camera ``(4, 4)`` (``glm::lookAt``; the camera looks along −z)."""
        r, u, b = self.frame()
        e = np.asarray(self.eye)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, b
        m[:3, 3] = -m[:3, :3] @ e
        return m

    def projection_matrix(self, aspect: float, near: float, far: float) -> np.ndarray:
        """Camera → clip ``(4, 4)`` (``glm::perspective``), ``aspect`` = width / height."""
        f = 1.0 / math.tan(math.radians(self.fov_deg) / 2)
        p = np.zeros((4, 4))
        p[0, 0], p[1, 1] = f / aspect, f
        p[2, 2] = (far + near) / (near - far)
        p[2, 3] = 2 * far * near / (near - far)
        p[3, 2] = -1.0
        return p

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates ``(k, 2)`` (column, row; row 0 at the top) of ``points`` (k, 3).

        Pixel ``(c, r)`` covers ``[c, c+1) × [r, r+1)``; points behind the eye get NaN.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        hom = np.c_[p, np.ones(len(p))] @ self.view_matrix().T
        clip = hom @ self.projection_matrix(width / height, 1e-3, 1e3).T
        w = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :2] / w[:, None]
        ndc[w <= 0] = np.nan
        return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Distance along the view direction from the eye to ``points`` (k, 3)."""
        _, _, b = self.frame()
        return (np.asarray(self.eye) - np.atleast_2d(points)) @ b

    def pixel_size(self, distance: float, height: int) -> float:
        """World length of one pixel at ``distance`` from the eye in a ``height``-row picture."""
        return 2 * distance * math.tan(math.radians(self.fov_deg) / 2) / height

    # -- files ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The camera file's content."""
        return {
            "format": CAMERA_FORMAT,
            "version": 1,
            "eye": list(self.eye),
            "target": list(self.target),
            "up": list(self.up),
            "fov_deg": self.fov_deg,
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the camera file atomically."""
        from polarinterp.io.atomic import atomic_write_path

        with atomic_write_path(path) as tmp:
            items = self.to_dict().items()
            body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in items)
            tmp.write_text("{\n" + body + "\n}\n", encoding="utf-8")

    @classmethod
    def from_dict(cls, d: object, where: str = "camera") -> Camera:
        """From a camera file's content (ours, or polyscope's view JSON)."""
        if not isinstance(d, dict):
            raise InputError(f"{where}: a camera file holds one JSON object")
        if "viewMat" in d:
            return cls._from_polyscope(d, where)
        if d.get("format") != CAMERA_FORMAT:
            raise InputError(
                f"{where}: key 'format' must be {CAMERA_FORMAT!r} (or a polyscope view "
                "JSON with 'viewMat')"
            )
        if d.get("version") != 1:
            raise InputError(f"{where}: key 'version' must be 1, got {d.get('version')!r}")
        vals = {}
        for key in ("eye", "target", "up"):
            v = d.get(key)
            if not (isinstance(v, list) and len(v) == 3 and all(is_finite_number(c) for c in v)):
                raise InputError(f"{where}: key {key!r} must be a list of 3 numbers")
            vals[key] = tuple(float(c) for c in v)
        fov = d.get("fov_deg", DEFAULT_FOV)
        if not is_finite_number(fov):
            raise InputError(f"{where}: key 'fov_deg' must be a number")
        unknown = set(d) - {"format", "version", "eye", "target", "up", "fov_deg"}
        if unknown:
            raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r}")
        try:
            return cls(vals["eye"], vals["target"], vals["up"], float(fov))
        except InputError as err:
            raise InputError(f"{where}: {str(err).removeprefix('camera: ')}") from None

    @classmethod
    def _from_polyscope(cls, d: dict, where: str) -> Camera:
        m = d.get("viewMat")
        if not (isinstance(m, list) and len(m) == 16 and all(is_finite_number(c) for c in m)):
            raise InputError(f"{where}: key 'viewMat' must be a list of 16 numbers")
        fov = d.get("fov", DEFAULT_FOV)
        if not is_finite_number(fov):
            raise InputError(f"{where}: key 'fov' must be a number")
        if str(d.get("projectionMode", "Perspective")).lower() != "perspective":
            raise InputError(f"{where}: only perspective cameras are supported")
        mat = np.asarray(m, dtype=float).reshape(4, 4)
        R = mat[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-4):
            raise InputError(f"{where}: key 'viewMat' is not a rigid view matrix")
        eye = -R.T @ mat[:3, 3]
        center = d.get("viewCenter")
        dist = 1.0
        if (isinstance(center, list) and len(center) == 3
                and all(is_finite_number(c) for c in center)):  # fmt: skip
            dist = max(float(np.linalg.norm(np.asarray(center, dtype=float) - eye)), 1e-6)
        try:
            return cls(tuple(eye), tuple(eye - dist * R[2]), tuple(R[1]), float(fov))
        except InputError as err:
            raise InputError(f"{where}: {str(err).removeprefix('camera: ')}") from None


def load_camera(path: str | os.PathLike[str]) -> Camera:
    """Read a camera file (errors name the file and key)."""
    from polarinterp.io.files import read_json_file

    p = Path(path)
    if not p.exists() and not p.is_symlink():
        raise InputError(f"{p}: camera file not found")
    d = read_json_file(p, kind="config")  # a regular file of at most a config's size
    return Camera.from_dict(d, str(p))


def _axes(V: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """View direction (target → eye) and up of a preset or of ``auto``."""
    if name in _PRESET_DIRS:
        d, u = _PRESET_DIRS[name]
        return np.asarray(d), np.asarray(u)
    X = V - V.mean(axis=0)
    evals, evecs = np.linalg.eigh(X.T @ X)  # ascending
    if evals[0] > 0.5 * evals[1]:  # no clear thin axis: front view from 20 deg above
        a = math.radians(20)
        return np.array([0.0, math.sin(a), math.cos(a)]), np.array([0.0, 1.0, 0.0])
    view, up = evecs[:, 0], evecs[:, 1]
    # deterministic signs: look from the side of (+z, +y, +x); up towards (+y, +z, +x)
    for ref in (np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0, 0])):
        if abs(view @ ref) > 1e-6:
            view = view * np.sign(view @ ref)
            break
    for ref in (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0, 0])):
        if abs(up @ ref) > 1e-6:
            up = up * np.sign(up @ ref)
            break
    return view, up


def fit_camera(
    V: np.ndarray,
    width: int,
    height: int,
    preset: str = "auto",
    fov_deg: float = DEFAULT_FOV,
    *,
    direction: np.ndarray | None = None,
    up: np.ndarray | None = None,
) -> Camera:
    """A camera of ``preset`` that shows every vertex of ``V`` in a ``width × height`` view.

    The target is the centre of the bounding box of the projected mesh (so it sits in
    the middle of the picture); the distance is the smallest at which every vertex is
    inside :data:`FILL` of the picture.

    Parameters
    ----------
    V : (|V|, 3) float
    width, height : int
        The view's size in pixels (its aspect ratio matters).
    preset : str
        One of :data:`PRESETS`.
    fov_deg : float
    direction, up : (3,) float, optional
        Instead of the preset: the direction from the mesh to the eye, and the up vector
        (default +y, or +z when ``direction`` is along y).

    Returns
    -------
    Camera
    """
    if preset not in PRESETS:
        raise InputError(f"unknown camera preset {preset!r}; use one of {', '.join(PRESETS)}")
    V = np.asarray(V, dtype=float)
    if direction is not None:
        view = np.asarray(direction, dtype=float)
        if up is None:
            up = np.array([0.0, 1.0, 0.0])
            if abs(_unit(view) @ up) > 0.95:
                up = np.array([0.0, 0.0, -1.0])
        up = np.asarray(up, dtype=float)
    else:
        view, up = _axes(V, preset)
    back = _unit(view)
    right = _unit(np.cross(up, back))
    up = np.cross(back, right)
    x, y, z = V @ right, V @ up, V @ back
    cx, cy = (x.min() + x.max()) / 2, (y.min() + y.max()) / 2
    ty = math.tan(math.radians(fov_deg) / 2) * FILL
    tx = ty * width / height
    # eye at c + D·back with c = cx·right + cy·up + z0·back; a vertex is visible when
    # |x - cx| <= tx·(D + z0 - z) and |y - cy| <= ty·(D + z0 - z)
    z0 = float(z.max())
    need = np.maximum(np.abs(x - cx) / tx, np.abs(y - cy) / ty) + (z - z0)
    span = float(np.ptp(V, axis=0).max()) or 1.0
    D = max(float(need.max()), 0.05 * span)  # at least 5 % of the mesh size in front of it
    zt = float((z.min() + z.max()) / 2)
    target = cx * right + cy * up + zt * back
    eye = cx * right + cy * up + (z0 + D) * back
    return Camera(tuple(eye), tuple(target), tuple(up), fov_deg)


def resolve_camera(spec: str, V: np.ndarray, width: int, height: int) -> Camera:
    """``--camera`` value → :class:`Camera` (a preset name, else a camera file)."""
    if spec in PRESETS:
        return fit_camera(V, width, height, spec)
    if not Path(spec).exists() and not spec.lower().endswith(".json"):
        raise InputError(
            f"--camera: {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a camera file"
        )
    return load_camera(spec)
