"""The polyscope scene of one mesh, updated frame after frame.

What is drawn (the same look in every frame — one camera, one glyph layout, fixed
sizes, fixed scene extents so polyscope's clip planes never move):

* the surface: flat shading (one normal per face), the light neutral
  :data:`~polarinterp.render.palette.SURFACE`, polyscope's "clay" material;
* the field: glyphs (:mod:`polarinterp.render.glyphs`), flat ribbons in
  :data:`~polarinterp.render.palette.GLYPH`, unlit;
* singular vertices: spheres of :data:`SPHERE_PIXELS` pixels radius (per 1000 rows) in
  their index's palette colour (:func:`~polarinterp.render.palette.index_color`),
  unlit — so their pixels carry exactly that colour;
* boundary loops: closed curves, grey when their index is 0, thicker and in the palette
  colour of their index otherwise;
* optionally trajectories (:mod:`polarinterp.render.trajectories`): polylines in the
  lighter :func:`~polarinterp.render.palette.trajectory_color` of their index.

No ground plane, no shadows, no transparency, no random jitter: polyscope's EGL output
is then bit-identical from run to run (tested). The same class serves the interactive
viewer (a polyscope window instead of EGL; :meth:`Scene.update` without screenshots).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from polarinterp.mesh import TriMesh
from polarinterp.render import palette
from polarinterp.render.camera import Camera
from polarinterp.render.glyphs import GlyphLayout, face_frames, glyph_layout, glyph_mesh

__all__ = ["SPHERE_PIXELS", "SSAA", "Scene", "apply_camera", "settle_buffers", "vertex_normals"]

#: Radius of a singularity's sphere in pixels (at the camera's target) per 1000 rows.
SPHERE_PIXELS = 11.0
#: Default supersampling factor (antialiasing): the picture is drawn at twice the size.
SSAA = 2

Network = tuple[np.ndarray, np.ndarray, list[Fraction]]


def _rgb(c: tuple[int, int, int]) -> tuple[float, float, float]:
    return (c[0] / 255.0, c[1] / 255.0, c[2] / 255.0)


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(|V|, 3)``."""
    P = V[F]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    vn = np.zeros_like(V)
    for j in range(3):
        np.add.at(vn, F[:, j], n)
    ln = np.linalg.norm(vn, axis=1)
    return vn / np.where(ln > 0, ln, 1.0)[:, None]


def settle_buffers(ps: Any, width: int, height: int, ssaa: int = SSAA) -> None:
    """Size polyscope's buffers to ``width × height`` with ``ssaa``, whatever came before.

    Polyscope applies a new supersampling factor only when it reallocates its buffers,
    on a resize that follows a draw; a first scene in a fresh process would otherwise be
    drawn without antialiasing and a later one with it. Setting the factor, drawing,
    resizing to another size, drawing and resizing back brings the buffers to the same
    state from any history (tested: byte-identical pictures in a fresh process and after
    other renders of other sizes).
    """
    ps.set_SSAA_factor(int(ssaa))
    ps.screenshot_to_buffer(transparent_bg=False)
    ps.set_window_size(width + 2, height + 2)
    ps.screenshot_to_buffer(transparent_bg=False)
    ps.set_window_size(width, height)


def apply_camera(ps: Any, camera: Camera) -> None:
    """Point polyscope's view at ``camera`` (perspective, its field of view)."""
    ps.set_view_projection_mode("perspective")
    ps.set_vertical_fov_degrees(camera.fov_deg)
    ps.look_at_dir(camera.eye, camera.target, camera.up, fly_to=False)


class Scene:
    """Polyscope structures of one mesh; :meth:`draw` renders one frame.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    camera : Camera
    width, height : int
        Size of the rendered view in pixels.
    glyphs : "density", "all" or int
        Glyph density (:func:`polarinterp.render.glyphs.parse_glyphs`).
    trajectories : dict, optional
        Per series label, ``(nodes, edges, indices)`` of
        :func:`polarinterp.render.trajectories.trajectory_network`.
    ps : module, optional
        An initialised polyscope (default: :func:`~polarinterp.render.backend.polyscope_offscreen`).
    ssaa : int
        Supersampling factor (antialiasing; the draw costs about ``ssaa²``).
    """

    def __init__(
        self,
        mesh: TriMesh,
        N: int,
        camera: Camera,
        width: int,
        height: int,
        *,
        glyphs: str | int = "density",
        trajectories: dict[str, Network] | None = None,
        ps: Any = None,
        ssaa: int = SSAA,
    ) -> None:
        if ps is None:
            from polarinterp.render.backend import polyscope_offscreen

            ps = polyscope_offscreen()
        self.ps = ps
        self.mesh, self.N, self.camera = mesh, int(N), camera
        self.width, self.height = int(width), int(height)
        self.visible = {"glyphs": True, "singularities": True, "loops": True}
        V, F = mesh.V, mesh.F
        lo, hi = V.min(axis=0), V.max(axis=0)
        self.length_scale = float(np.linalg.norm(hi - lo)) or 1.0
        ps.remove_all_structures()
        ps.set_ground_plane_mode("none")
        ps.set_transparency_mode("none")
        ps.set_background_color(_rgb(palette.BACKGROUND))
        settle_buffers(ps, self.width, self.height, ssaa)
        ps.set_automatically_compute_scene_extents(False)
        ps.set_length_scale(self.length_scale)
        ps.set_bounding_box(lo, hi)
        apply_camera(ps, camera)
        dist = float(np.linalg.norm(np.asarray(camera.eye) - np.asarray(camera.target)))
        self.pixel = camera.pixel_size(dist, self.height)
        mean_edge = float(np.mean(np.linalg.norm(V[F] - V[np.roll(F, 1, axis=1)], axis=2)))
        ps.register_surface_mesh(
            "surface",
            V,
            F,
            color=_rgb(palette.SURFACE),
            smooth_shade=False,
            material="clay",
            edge_width=0.0,
            back_face_policy="identical",
        )
        self.layout: GlyphLayout = glyph_layout(V, F, glyphs, self.pixel, mean_edge)
        c, n, _ = face_frames(V, F)
        self._gc, self._gn = c[self.layout.faces], n[self.layout.faces]
        self._glyph_mask: np.ndarray | None = None
        self.sphere_radius = max(
            SPHERE_PIXELS * self.height / 1000.0 * self.pixel, 0.6 * self.layout.half_length
        )
        self._vn = vertex_normals(V, F)
        self.n_loops = mesh.n_boundary_loops
        for b, lp in enumerate(mesh.boundary_loops):
            k = len(lp)
            edges = np.c_[np.arange(k), (np.arange(k) + 1) % k]
            net = ps.register_curve_network(
                f"loop{b}",
                V[np.asarray(lp)],
                edges,
                color=_rgb(palette.LOOP_ZERO),
                material="flat",
            )
            net.set_radius(1.5 * self.layout.radius, relative=False)
        self.trajectory_labels: list[str] = []
        for label, (nodes, edges, idx) in (trajectories or {}).items():
            if not len(edges):
                continue
            # lifted off the surface along the vertex normals
            net = ps.register_curve_network(
                f"trajectories {label}",
                nodes + self._lift_at(nodes),
                edges,
                color=_rgb(palette.LOOP_ZERO),
                material="flat",
                enabled=False,
            )
            net.set_radius(2.0 * self.layout.radius, relative=False)
            cols = np.array([_rgb(palette.trajectory_color(i)) for i in idx])
            net.add_color_quantity("index", cols, defined_on="edges", enabled=True)
            self.trajectory_labels.append(label)

    def _lift_at(self, nodes: np.ndarray) -> np.ndarray:
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(self.mesh.V).query(nodes)
        return 1.5 * self.layout.lift * self._vn[nearest]

    # -- per frame --------------------------------------------------------------------
    def _set_glyphs(self, vectors: np.ndarray, magnitudes: np.ndarray) -> None:
        ps, lay = self.ps, self.layout
        if len(lay.faces) == 0:
            return
        mask = magnitudes[lay.faces] > 0
        verts, tris = glyph_mesh(
            self.N, self._gc, self._gn, vectors[lay.faces], lay, None if mask.all() else mask
        )
        if self._glyph_mask is not None and np.array_equal(mask, self._glyph_mask):
            if len(tris):
                ps.get_surface_mesh("glyphs").update_vertex_positions(verts)
            return
        if ps.has_surface_mesh("glyphs"):
            ps.remove_surface_mesh("glyphs")
        self._glyph_mask = mask
        if len(tris):
            ps.register_surface_mesh(
                "glyphs",
                verts,
                tris,
                color=_rgb(palette.GLYPH),
                material="flat",
                smooth_shade=False,
                edge_width=0.0,
                back_face_policy="identical",
                enabled=self.visible["glyphs"],
            )

    def _set_singularities(self, sings: dict[int, int]) -> None:
        ps = self.ps
        if ps.has_point_cloud("singularities"):
            ps.remove_point_cloud("singularities")
        if not sings:
            return
        verts = sorted(sings)
        cols = np.array(
            [_rgb(palette.index_color(palette.index_value(sings[v], self.N))) for v in verts]
        )
        pc = ps.register_point_cloud(
            "singularities",
            self.mesh.V[verts],
            material="flat",
            point_render_mode="sphere",
            enabled=self.visible["singularities"],
        )
        pc.set_radius(self.sphere_radius, relative=False)
        pc.add_color_quantity("index", cols, enabled=True)

    def _set_loops(self, loop_indices: np.ndarray) -> None:
        for b, I in enumerate(np.asarray(loop_indices).tolist()):
            net = self.ps.get_curve_network(f"loop{b}")
            net.set_enabled(self.visible["loops"])
            if I == 0:
                net.set_color(_rgb(palette.LOOP_ZERO))
                net.set_radius(1.5 * self.layout.radius, relative=False)
            else:
                net.set_color(_rgb(palette.index_color(palette.index_value(I, self.N))))
                net.set_radius(3.0 * self.layout.radius, relative=False)

    def update(
        self,
        vectors: np.ndarray,
        magnitudes: np.ndarray,
        singularities: dict[int, int],
        loop_indices: np.ndarray,
        *,
        trajectories: str | None = None,
    ) -> None:
        """Show one frame (without rendering it).

        Parameters
        ----------
        vectors : (|F|, 3) float
            Unit representative vectors.
        magnitudes : (|F|,) float
            Faces with magnitude 0 get no glyph.
        singularities : dict
            ``{vertex: I}`` (integer numerators).
        loop_indices : (|B|,) int
        trajectories : str, optional
            Show the trajectories registered under this label (none if ``None``).
        """
        self._set_glyphs(vectors, magnitudes)
        self._set_singularities(singularities)
        self._set_loops(loop_indices)
        for label in self.trajectory_labels:
            self.ps.get_curve_network(f"trajectories {label}").set_enabled(label == trajectories)

    def set_visible(self, what: str, on: bool) -> None:
        """Show or hide ``glyphs``, ``singularities`` or ``loops``."""
        self.visible[what] = bool(on)
        ps = self.ps
        if what == "glyphs" and ps.has_surface_mesh("glyphs"):
            ps.get_surface_mesh("glyphs").set_enabled(bool(on))
        elif what == "singularities" and ps.has_point_cloud("singularities"):
            ps.get_point_cloud("singularities").set_enabled(bool(on))
        elif what == "loops":
            for b in range(self.n_loops):
                ps.get_curve_network(f"loop{b}").set_enabled(bool(on))

    def screenshot(self) -> np.ndarray:
        """The current view, ``(height, width, 3)`` uint8 (no GUI)."""
        img = self.ps.screenshot_to_buffer(transparent_bg=False, include_UI=False)
        return np.ascontiguousarray(img[:, :, :3])

    def draw(self, *args: Any, **kwargs: Any) -> np.ndarray:
        """:meth:`update` then :meth:`screenshot`."""
        self.update(*args, **kwargs)
        return self.screenshot()

    def close(self) -> None:
        """Remove every structure (polyscope itself stays initialised)."""
        self.ps.remove_all_structures()
