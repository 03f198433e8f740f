"""The renderer: proxy mesh + one-pass blend of the neighbouring views (paper §5, §8).

A frame of the view blend (``Renderer.render``):

1. CPU, once per frame: the cell holding the viewpoint and its 4 (2D) or 8 (3D)
   bilinear/trilinear weights (``GridSpec.cell`` via ``ViewerDataset.blend``), missing or
   unreadable corners dropped and the rest renormalised; the views made resident in GPU
   slots (``online_viewer.slots``), the next ones prefetched.
2. GPU pass 1 (``shaders/depth.glsl``): the proxy mesh, depth only.
3. GPU pass 2 (``shaders/ibr.glsl``): the mesh again with depth test LEQUAL: one shader
   pass blends the views with per-pixel visibility, exactly once per pixel whatever the
   mesh's overdraw.
4. GPU pass 3 (``shaders/sky.glsl``): a full-screen triangle at the far plane fills the
   pixels the mesh left empty with the neighbours' views sampled by direction.

With a live scene (``online_viewer.live.render``), its shadow maps are drawn before pass
2; after it, the proxy mesh is drawn again inside each object's shadow (scissored) to darken
what they shade, then the objects themselves, before pass 4.

The blend programs are compiled per neighbour count (``N_VIEWS`` = 1…8) so their loops
unroll (llvmpipe runs a uniform-bound loop 1.6× slower). ``mode="simple"`` draws the
untextured smooth-shaded mesh (paper §6.2, Table II's "simple" columns). ``render`` always
draws into the framebuffer it is given (an EGL context has no default framebuffer).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from online_viewer.gl import mat_bytes, program, set_uniforms

from .camera import Camera
from .dataset import MeshData, ViewerDataset
from .decode import LOG_CODES
from .gpu_mesh import GpuMesh
from .live.render import live_pass_for
from .options import ViewerOptions
from .residency import Residency
from .slots import ViewSlots
from .streaming import ViewCache, ViewKey, neighbourhood

log = logging.getLogger("mrgrid.viewer")

MAX_VIEWS = 8
SUN_DIRECTION = np.array([0.35, -0.45, 0.82]) / np.linalg.norm([0.35, -0.45, 0.82])


@dataclass
class FrameInfo:
    """What the last frame blended (for the HUD, recordings and tests)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cell: tuple[int, int, int] = (0, 0, 0)
    blend: list[tuple[int, float]] = field(default_factory=list)
    slots: list[int] = field(default_factory=list)
    variant: str = ""
    mode: str = "ibr"
    uploads: int = 0
    waiting: int = 0
    """Views the blend wanted that were not resident (left out; only without wait_for_views)."""


class Renderer:
    """Draws a dataset from any camera into a given framebuffer (see the module docstring)."""

    def __init__(self, ctx, dataset: ViewerDataset, options: ViewerOptions | None = None,
                 mesh: MeshData | None = None, cache: ViewCache | None = None):
        self.ctx = ctx
        self.dataset = dataset
        self.options = (options or ViewerOptions()).checked()
        self.variant = dataset.variant_or_default(self.options.variant)
        self.visibility = self.options.visibility
        self.nearest_only = self.options.nearest_only
        self.cache = cache or ViewCache(dataset, int(self.options.cache_mb * 2**20),
                                        tuple(self.options.depth_range_m), self.options.decode_workers,
                                        processes=not self.options.wait_for_views,
                                        checksums=self.options.verify_checksums)
        n_slots = self.options.gpu_slots or (32 if dataset.grid.is_3d else 16)
        self.slots = ViewSlots(ctx, self.cache, n_slots, unit=1)
        self.residency = Residency(dataset, self.cache, self.slots, self.options.fade_s,
                                   self.options.uploads_per_frame)
        self.depth_prog = program(ctx, "depth")
        self.simple_prog = program(ctx, "simple")
        self._blend_progs: dict[tuple[str, int], object] = {}
        self._sky_vaos: dict[int, object] = {}
        self.meshes: dict[str, GpuMesh] = {}
        if mesh is None:
            mesh = dataset.load_mesh(self.options.verify_checksums)
        if mesh is not None:
            self.add_mesh("simplified", mesh)
        self._last_pos: np.ndarray | None = None
        self._velocity = np.zeros(3)
        self._wanted: list[ViewKey] = []
        self._wanted_key: tuple | None = None
        self._uploaded_at, self._uploads_key = -1, None
        self.frame = FrameInfo()
        self.live = live_pass_for(ctx, dataset, self.options, mesh)
        self.live_time = 0.0
        """Scene time of the live objects, seconds (``render``'s ``time_s``, else summed ``dt``)."""
        self._set_static_uniforms()

    # ----------------------------------------------------------------- setup
    def add_mesh(self, name: str, mesh: MeshData) -> None:
        """Upload ``mesh`` under ``name`` (``simplified`` is the dataset's; ``full`` for the bench)."""
        if name in self.meshes:
            self.meshes[name].release()
        self.meshes[name] = GpuMesh(self.ctx, mesh)

    def _set_static_uniforms(self) -> None:
        set_uniforms(self.simple_prog, u_sun=tuple(SUN_DIRECTION), u_albedo=(0.72, 0.70, 0.66))

    def blend_program(self, kind: str, n: int):
        """The ``ibr`` or ``sky`` program for ``n`` neighbours (compiled on first use)."""
        key = (kind, n)
        prog = self._blend_progs.get(key)
        if prog is None:
            defines: dict[str, object] = {"N_VIEWS": n}
            if self.options.exact_srgb:
                defines["EXACT_SRGB"] = 1
            if self.options.view_filter == "catmull-rom":
                defines["CUBIC_VIEWS"] = 1
            prog = self._blend_progs[key] = program(self.ctx, kind, defines)
            near, far = self.options.depth_range_m
            set_uniforms(prog, u_views=self.slots.unit, u_log_near=math.log2(near),
                 u_log_scale=math.log2(far / near) / LOG_CODES)
        return prog

    def warm_up(self) -> None:
        """Compile every blend program this grid can need (1 … 4 or 8 neighbours)."""
        for n in range(1, self.dataset.grid.n_neighbours + 1):
            self.blend_program("ibr", n)
            self.blend_program("sky", n)

    # ------------------------------------------------------------ per frame
    def prepare(self, position: np.ndarray, dt: float | None = None) -> FrameInfo:
        """CPU part of a frame: neighbours, weights, residency and prefetch (no drawing)."""
        pos = np.asarray(position, float)
        if self._last_pos is not None and dt:
            self._velocity = 0.7 * self._velocity + 0.3 * (pos - self._last_pos) / dt
        self._last_pos = pos.copy()
        waiting = 0
        if self.options.wait_for_views or self.slots.count == 0:  # streaming, the first frame still waits
            blend, slots = self._resident_blend(pos)
        else:
            sb = self.residency.blend(pos, self.variant, self.nearest_only)
            blend, slots, waiting = sb.blend, sb.slots, sb.waiting
        grid = self.dataset.grid
        cell = grid.cell(pos)
        ahead = grid.cell(pos + self._velocity * self.options.lookahead_s).base
        key = (cell.base, ahead, self.variant)
        if key != self._wanted_key:  # the wish list changes only when the cells do
            self._wanted_key = key
            self._wanted = neighbourhood(self.dataset, pos, self._velocity, self.variant, self.options.lookahead_s)
            self.cache.prefetch(self._wanted)
        uploads = 0
        if self.cache.stats.decoded != self._uploaded_at or key != self._uploads_key:
            keep = [ViewKey(i, self.variant) for i, _ in blend]
            uploads = self.slots.prefetch(self._wanted, keep, self.options.uploads_per_frame)
            if uploads < self.options.uploads_per_frame:  # all decoded wishes are resident
                self._uploaded_at, self._uploads_key = self.cache.stats.decoded, key
        self.frame = FrameInfo(pos, cell.base, blend, slots, self.variant, self.frame.mode, uploads, waiting)
        return self.frame

    def _resident_blend(self, pos: np.ndarray) -> tuple[list[tuple[int, float]], list[int]]:
        def usable(i: int) -> bool:
            return not self.cache.is_bad(ViewKey(i, self.variant))

        for _ in range(len(self.dataset.manifest.points) + 1):
            blend = self.dataset.blend(pos, usable)
            if self.nearest_only and blend:
                blend = [(blend[0][0], 1.0)]
            keys = [ViewKey(i, self.variant) for i, _ in blend]
            slots = [self.slots.ensure(k, keys) for k in keys]
            if all(s is not None for s in slots):
                return blend, slots  # type: ignore[return-value]
        return [], []

    def render(self, camera: Camera, target, mode: str = "ibr", mesh: str = "simplified",
               dt: float | None = None, time_s: float | None = None) -> FrameInfo:
        """Draw one frame of ``camera`` into ``target`` (a framebuffer with a depth buffer).

        ``mode``: ``ibr`` (the view blend) or ``simple``; ``mesh``: which uploaded mesh;
        ``time_s``: the live objects' scene time (default: the last one plus ``dt``).
        """
        width, height = target.size
        clip_from_world = (camera.projection(width / height, self.options.near_m, self.options.far_m)
                           @ camera.view_matrix())
        gpu_mesh = self.meshes.get(mesh)
        if mode == "simple":
            self.frame.mode = "simple"
            return self._render_simple(gpu_mesh, clip_from_world, target)
        info = self.prepare(camera.position, dt)
        info.mode = "ibr"
        live = self.live
        if live is not None:
            self.live_time = time_s if time_s is not None else self.live_time + (dt or 0.0)
            live.update(self.live_time, (lambda p: gpu_mesh.vao(p).render()) if gpu_mesh is not None else None)
            probe = live.frame_probe(info.blend, self.variant)
        target.use()
        target.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        n = min(len(info.blend), MAX_VIEWS)
        if n == 0:
            return info
        ctx = self.ctx
        self.slots.bind()
        ctx.enable_only(ctx.DEPTH_TEST)
        mvp = mat_bytes(clip_from_world)
        if gpu_mesh is not None:
            ctx.depth_func = "<"
            if self.options.depth_prepass:
                target.color_mask = (False, False, False, False)
                self.depth_prog["u_clip_from_world"].write(mvp)
                gpu_mesh.vao(self.depth_prog).render()
                target.color_mask = (True, True, True, True)
                ctx.depth_func = "<="
            ibr = self.blend_program("ibr", n)
            self._set_blend_uniforms(ibr, info, n)
            ibr["u_clip_from_world"].write(mvp)
            gpu_mesh.vao(ibr).render()
            if live is not None:
                live.shade_receivers(clip_from_world, camera.position, probe, gpu_mesh, target.size)
        if live is not None:
            live.draw(clip_from_world, probe)
        ctx.depth_func = "<="
        sky = self.blend_program("sky", n)
        self._set_blend_uniforms(sky, info, n)
        sky["u_world_from_clip"].write(mat_bytes(np.linalg.inv(clip_from_world)))
        sky["u_eye"].value = tuple(float(x) for x in camera.position)
        self._sky_vao(sky).render(vertices=3)
        ctx.depth_func = "<"
        self.dataset.opened.set()
        return info

    def _sky_vao(self, prog):
        vao = self._sky_vaos.get(prog.glo)
        if vao is None:
            vao = self._sky_vaos[prog.glo] = self.ctx.vertex_array(prog, [])
        return vao

    def _set_blend_uniforms(self, prog, info: FrameInfo, n: int) -> None:
        centres = [tuple(float(x) for x in self.dataset.grid.position(i)) for i, _ in info.blend[:n]]
        set_uniforms(prog, u_centre=centres, u_weight=[w for _, w in info.blend[:n]],
             u_layer=[6.0 * s for s in info.slots[:n]], u_visibility=bool(self.visibility),
             u_rel_tol=self.options.rel_tol, u_abs_tol=self.options.abs_tol)

    def _render_simple(self, gpu_mesh: GpuMesh | None, clip_from_world: np.ndarray, target) -> FrameInfo:
        target.use()
        target.clear(0.55, 0.68, 0.85, 1.0, depth=1.0)
        if gpu_mesh is not None:
            self.ctx.enable_only(self.ctx.DEPTH_TEST)
            self.ctx.depth_func = "<"
            self.simple_prog["u_clip_from_world"].write(mat_bytes(clip_from_world))
            gpu_mesh.vao(self.simple_prog).render()
        return self.frame

    # -------------------------------------------------------------- toggles
    def set_variant(self, name: str) -> None:
        self.variant = self.dataset.variant_or_default(name)

    def next_variant(self) -> str:
        names = self.dataset.variants
        self.set_variant(names[(names.index(self.variant) + 1) % len(names)])
        return self.variant

    def release(self) -> None:
        self.cache.close()
        self.slots.release()
        for m in self.meshes.values():
            m.release()
        for vao in self._sky_vaos.values():
            vao.release()
        for prog in (*self._blend_progs.values(), self.depth_prog, self.simple_prog):
            prog.release()
        if self.live is not None:
            self.live.release()
