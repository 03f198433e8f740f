"""GPU rendering of one grid point's real view by VDTM (paper §4.3, Eq. 5; docs/conventions.md §3.3).

Per grid point ``g`` and cube face: (1) a depth pre-pass of the mesh, (2) the mesh again
with depth test ≤, shading each covered texel once: blend the k cameras' captures with
``1 / (penalty + ε)``, each camera only where its own depth map says it sees the point,
(3) a far-plane quad that shades the texels no triangle covered: the sky (infinite
background sphere), blended by direction. Outputs: linear RGB, radial distance from
``g`` (sky = +inf) and per-texel flags (cameras used, back-facing, unseen). With
``supersample`` k > 1 each face is shaded again at k × k samples a texel and the samples'
colours averaged (a box filter over the texel that keeps every sample's own visibility);
depth and flags stay those of the render at the face size (the texel's centre).

Captures and per-camera depth maps live in two texture arrays with ``cache_cameras``
slots (least recently used slots are reused), so the GPU memory is fixed at start and a
camera is uploaded and its depth map rendered once while it stays in use by nearby points.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrgrid.conventions import SKY_DEPTH, cube_face_axes
from operators.resample import gl
from operators.resample.geometry import face_clip_from_world
from operators.resample.options import CaptureFilter, ResampleOptions

#: Depth-map value where a camera sees no mesh (``VDTM_NO_HIT`` in shaders/common.glsl).
NO_HIT = 1.0e30
_MASK_ON = ((True,) * 4, (True,) * 4)
_MASK_OFF = ((False,) * 4, (False,) * 4)


@dataclass
class Camera:
    """One capture as the renderer needs it."""

    key: Hashable
    """Identifies the capture across grid points (its image path)."""
    centre: np.ndarray
    """(3,) ENU metres."""
    world_from_pano: np.ndarray
    """(3, 3)."""
    load: Callable[[], np.ndarray]
    """Returns the RGBA float16 image (H, W, 4) at ``VdtmRenderer.image_size``."""


@dataclass
class FaceSet:
    """A grid point's cube as rendered (every array indexed [face, row, col])."""

    rgb: np.ndarray
    """(6, S, S, 3) float32 linear."""
    depth: np.ndarray
    """(6, S, S) float32 radial metres from the grid point, +inf = sky."""
    cameras: np.ndarray
    """(6, S, S) float32: cameras that contributed (0 on an unseen texel)."""
    back_facing: np.ndarray
    """(6, S, S) bool: the first surface along the ray faces away from the grid point."""
    unseen: np.ndarray
    """(6, S, S) bool: no camera passed the visibility test; blended without it."""
    rejected: np.ndarray
    """(6, S, S) float32: share of the blend's weight the robust vote left out (0 with it off)."""


class SlotCache:
    """Least-recently-used assignment of keys to ``capacity`` slots."""

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        self._slots: OrderedDict[Hashable, int] = OrderedDict()

    def place(self, keys: Sequence[Hashable]) -> tuple[list[int], list[tuple[Hashable, int]]]:
        """(slot of each key, [(key, slot) to fill]): keys already held keep their slot."""
        if len(set(keys)) > self.capacity:
            raise ValueError(f"{len(set(keys))} keys but only {self.capacity} slots")
        fill = []
        for k in keys:
            if k in self._slots:
                self._slots.move_to_end(k)
        for k in keys:
            if k not in self._slots:
                free = set(range(self.capacity)) - set(self._slots.values())
                if free:
                    slot = min(free)
                else:
                    victim = next(v for v in self._slots if v not in keys)
                    slot = self._slots.pop(victim)
                self._slots[k] = slot
                fill.append((k, slot))
        return [self._slots[k] for k in keys], fill


class VdtmRenderer:
    """Holds the GL objects for one mesh; ``render_point`` renders one grid point."""

    def __init__(self, ctx: Any, vertices: np.ndarray, faces: np.ndarray, options: ResampleOptions, *,
                 max_cameras: int, cache_cameras: int, image_size: tuple[int, int], supersample: int = 1):
        import moderngl

        if cache_cameras < max_cameras:
            raise ValueError(f"{cache_cameras=} but expected ≥ {max_cameras=}")
        self.ctx, self.s = ctx, options
        self.max_cameras, self.cache_cameras, self.image_size = max_cameras, cache_cameras, image_size
        self.lo, self.hi = vertices.min(axis=0).astype(float), vertices.max(axis=0).astype(float)
        self.n_triangles = len(faces)
        self.blend = max_cameras if options.blend_cameras <= 0 else min(options.blend_cameras, max_cameras)
        extra = options.robust_voters if options.robust_tolerance > 0 else 0
        self.voters = min(self.blend + 1 + extra, max_cameras)
        defines = {"VDTM_MAX_K": max_cameras, "VDTM_MAX_BLEND": self.blend, "VDTM_VOTERS": extra}
        if options.capture_filter == CaptureFilter.CATMULL_ROM:
            defines["VDTM_CUBIC_CAPTURES"] = 1
        mesh_stages = ("vertex_shader", "geometry_shader", "fragment_shader")
        self.depth_prog = gl.program(ctx, "depth_map", ("vertex_shader", "fragment_shader"), defines)
        self.pre_prog = gl.program(ctx, "surface", mesh_stages, {**defines, "VDTM_DEPTH_ONLY": 1})
        self.surf_prog = gl.program(ctx, "surface", mesh_stages, defines)
        self.sky_prog = gl.program(ctx, "sky", ("vertex_shader", "fragment_shader"), defines)
        self.vbo = ctx.buffer(np.ascontiguousarray(vertices, dtype="f4").tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(faces, dtype="u4").tobytes())
        self.quad = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], dtype="f4").tobytes())
        vaos = {}
        for name, prog in (("depth", self.depth_prog), ("pre", self.pre_prog), ("surf", self.surf_prog)):
            vaos[name] = ctx.vertex_array(prog, [(self.vbo, "3f", "in_position")],
                                          index_buffer=self.ibo, index_element_size=4)
        vaos["sky"] = ctx.vertex_array(self.sky_prog, [(self.quad, "2f", "in_ndc")])
        self.vaos = vaos
        w, h = image_size
        self.images = ctx.texture_array((w, h, cache_cameras), 4, dtype="f2")
        self.images.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.images.repeat_x, self.images.repeat_y = True, False
        d = options.depth_size
        self.depth_maps = ctx.texture_array((d, d, 6 * cache_cameras), 1, dtype="f4")
        self.depth_maps.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.depth_fbo = ctx.framebuffer([ctx.texture((d, d), 1, dtype="f4")], ctx.depth_renderbuffer((d, d)))
        self.depth_pbo = ctx.buffer(reserve=d * d * 4)
        s = options.face_size
        self.colour_tex = ctx.texture((s, s), 4, dtype="f4")
        self.aux_tex = ctx.texture((s, s), 4, dtype="f4")
        self.face_fbo = ctx.framebuffer([self.colour_tex, self.aux_tex], ctx.depth_renderbuffer((s, s)))
        self.supersample = int(supersample)
        self.fine_fbo = None
        if self.supersample > 1:  # the same shading at k × k samples a texel; only its colour is kept
            f = s * self.supersample
            self.fine_fbo = ctx.framebuffer([ctx.texture((f, f), 4, dtype="f4"), ctx.texture((f, f), 4, dtype="f4")],
                                            ctx.depth_renderbuffer((f, f)))
        self.cache = SlotCache(cache_cameras)
        self.uploads = 0
        self._set_constants()

    # ------------------------------------------------------------------ uniforms
    @staticmethod
    def _set(prog: Any, name: str, value: Any) -> None:
        if name not in prog:
            return  # optimised out of this program
        if isinstance(value, (bytes, bytearray)):
            prog[name].write(value)
        else:
            prog[name].value = value

    def _set_constants(self) -> None:
        s = self.s
        for prog in (self.surf_prog, self.sky_prog):
            self._set(prog, "u_images", 0)
            self._set(prog, "u_depth_maps", 1)
            self._set(prog, "u_depth_size", s.depth_size)
            self._set(prog, "u_epsilon", float(s.epsilon))
        self._set(self.surf_prog, "u_tol_m", float(s.visibility_tolerance_m))
        self._set(self.surf_prog, "u_tol_rel", float(s.visibility_tolerance_rel))
        self._set(self.surf_prog, "u_tol_slope", float(s.visibility_slope_texels))
        self._set(self.surf_prog, "u_blend", self.blend)
        self._set(self.surf_prog, "u_smooth", int(s.smooth_blend))
        self._set(self.surf_prog, "u_voters", self.voters)
        self._set(self.surf_prog, "u_robust", float(s.robust_tolerance))

    def _far(self, point: np.ndarray) -> float:
        corners = np.array(np.meshgrid(*zip(self.lo, self.hi, strict=True))).reshape(3, -1).T
        return float(np.linalg.norm(corners - point, axis=1).max()) * 1.01 + 10.0 * self.s.near_m

    # ------------------------------------------------------------------ cameras
    def prepare(self, cameras: Sequence[Camera]) -> list[int]:
        """Give every camera a slot, uploading its capture and rendering its depth map if new."""
        slots, fill = self.cache.place([c.key for c in cameras])
        by_key = {c.key: c for c in cameras}
        for key, slot in fill:
            cam = by_key[key]
            img = np.ascontiguousarray(cam.load(), dtype=np.float16)
            w, h = self.image_size
            if img.shape != (h, w, 4):
                raise ValueError(f"{img.shape=} but expected {(h, w, 4)} for {key}")
            self.images.write(img.tobytes(), viewport=(0, 0, slot, w, h, 1))
            self._render_depth_map(np.asarray(cam.centre, float), slot)
            self.uploads += 1
        return slots

    def _render_depth_map(self, centre: np.ndarray, slot: int) -> None:
        import moderngl

        ctx, d = self.ctx, self.s.depth_size
        far = self._far(centre)
        self.depth_fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        ctx.depth_func = "<"
        self._set(self.depth_prog, "u_camera", tuple(centre))
        for face in range(6):
            m = face_clip_from_world(face, centre, self.s.near_m, far)
            self._set(self.depth_prog, "u_clip_from_world", m.T.astype("f4").tobytes())
            self.depth_fbo.clear(NO_HIT, 0.0, 0.0, 0.0, depth=1.0)
            self.vaos["depth"].render(moderngl.TRIANGLES)
            self.depth_fbo.color_attachments[0].read_into(self.depth_pbo)
            self.depth_maps.write(self.depth_pbo, viewport=(0, 0, 6 * slot + face, d, d, 1))

    def _set_cameras(self, point: np.ndarray, cameras: Sequence[Camera], slots: list[int]) -> None:
        k = self.max_cameras
        centres = np.zeros((k, 3), "f4")
        rots = np.tile(np.eye(3, dtype="f4"), (k, 1, 1))
        slot_arr = np.zeros(k, "i4")
        for n, (cam, slot) in enumerate(zip(cameras, slots, strict=True)):
            centres[n], rots[n], slot_arr[n] = cam.centre, cam.world_from_pano, slot
        # GLSL mat3 is column-major: the bytes of R (row-major) are the columns of R^T.
        for prog in (self.surf_prog, self.sky_prog):
            self._set(prog, "u_count", len(cameras))
            self._set(prog, "u_centre", centres.tobytes())
            self._set(prog, "u_pano_from_world", rots.tobytes())
            self._set(prog, "u_slot", slot_arr.tobytes())
            self._set(prog, "u_grid_point", tuple(float(x) for x in point))

    # ------------------------------------------------------------------ a grid point
    def render_point(self, point: np.ndarray, cameras: Sequence[Camera]) -> FaceSet:
        """Render the six faces of grid point ``point`` from ``cameras`` (≤ max_cameras)."""
        if not 0 < len(cameras) <= self.max_cameras:
            raise ValueError(f"{len(cameras)} cameras but expected 1..{self.max_cameras}")
        point = np.asarray(point, float).reshape(3)
        slots = self.prepare(cameras)
        self._set_cameras(point, cameras, slots)
        self.images.use(0)
        self.depth_maps.use(1)
        far = self._far(point)
        s = self.s.face_size
        colour = np.empty((6, s, s, 4), np.float32)
        aux = np.empty((6, s, s, 4), np.float32)
        for face in range(6):
            self._render_face(face, point, far, self.face_fbo)
            colour[face] = np.frombuffer(self.colour_tex.read(), np.float32).reshape(s, s, 4)
            aux[face] = np.frombuffer(self.aux_tex.read(), np.float32).reshape(s, s, 4)
            if self.fine_fbo is not None:
                self._render_face(face, point, far, self.fine_fbo)
                colour[face, ..., :3] = gl.read_box_average(self.fine_fbo.color_attachments[0], self.supersample)
        sky = aux[..., 0] < 0
        depth = np.where(sky, SKY_DEPTH, aux[..., 0]).astype(np.float32)
        return FaceSet(colour[..., :3].copy(), depth, colour[..., 3].copy(), aux[..., 1] > 0.5, aux[..., 2] > 0.5,
                       aux[..., 3].copy())

    def _render_face(self, face: int, point: np.ndarray, far: float, fbo: Any) -> None:
        import moderngl

        ctx = self.ctx
        m = face_clip_from_world(face, point, self.s.near_m, far).T.astype("f4").tobytes()
        fbo.use()
        fbo.depth_mask = True
        fbo.color_mask = _MASK_ON
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        if self.s.depth_prepass:
            ctx.depth_func = "<"
            self._set(self.pre_prog, "u_clip_from_world", m)
            fbo.color_mask = _MASK_OFF
            self.vaos["pre"].render(moderngl.TRIANGLES)
            fbo.color_mask = _MASK_ON
            fbo.depth_mask = False
            ctx.depth_func = "<="
        else:
            ctx.depth_func = "<"
        self._set(self.surf_prog, "u_clip_from_world", m)
        self.vaos["surf"].render(moderngl.TRIANGLES)
        ctx.depth_func = "<="
        fbo.depth_mask = False
        sc, tc, ma = (a[face] for a in cube_face_axes())
        for name, v in (("u_sc", sc), ("u_tc", tc), ("u_ma", ma)):
            self._set(self.sky_prog, name, tuple(float(x) for x in v))
        self.vaos["sky"].render(moderngl.TRIANGLE_STRIP)
        ctx.finish()

    def release(self) -> None:
        """Free the GL objects (the context stays)."""
        for obj in (*self.vaos.values(), self.vbo, self.ibo, self.quad, self.images, self.depth_maps,
                    self.depth_fbo, self.depth_pbo, self.colour_tex, self.aux_tex, self.face_fbo,
                    self.depth_prog, self.pre_prog, self.surf_prog, self.sky_prog):
            obj.release()
        if self.fine_fbo is not None:
            for obj in (*self.fine_fbo.color_attachments, self.fine_fbo.depth_attachment, self.fine_fbo):
                obj.release()

