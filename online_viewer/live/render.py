"""The live-object pass of the desktop viewer (docs/live-objects.md).

Per frame (``LivePass``, driven by ``online_viewer.renderer.Renderer.render``):

1. CPU: every object placed at the scene time (``LiveObject.placement``) and posed
   (``pose.pose``: node animation, skins); the posed vertices are uploaded, once.
2. The sun's orthographic frustum is fitted round the objects' world bounds (with a margin,
   so it moves only when an object leaves it); when it moves, the proxy mesh is drawn into
   the static shadow map. The live objects are drawn into the live shadow map every frame.
3. After the view blend, ``live_receive.glsl`` draws the proxy mesh again inside a scissor
   round each object's shadow (its box and the box swept along the sun, on screen) and
   multiplies the frame by the shadow catcher's factor where the live map shades it; then
   ``live.glsl`` draws the objects with depth test LESS against the proxy mesh's depth,
   lit by the frame's blended irradiance probe and the sun. (Testing the shadow map in the
   blend shader itself, for every pixel, tripled an llvmpipe frame.)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrgrid.dataset.lighting import Lighting, Sun
from mrgrid.irradiance import COSINE_LOBE
from online_viewer.gl import mat_bytes, program, set_uniforms

from .gltf import Model, load_scene_models
from .pose import pose, world_box
from .receivers import Receivers, footprints
from .scene import LiveScene
from .shadows import light_basis, light_from_world, screen_rects

log = logging.getLogger("mrgrid.viewer")

#: Metres of slack round the objects' bounds in the sun's frustum (it moves less often).
FRUSTUM_MARGIN_M = 12.0
#: Shadow-map texture units (the views use unit 1).
LIVE_UNIT, STATIC_UNIT, TEXTURE_UNIT = 3, 4, 5


@dataclass
class _GpuPrimitive:
    vbo: object
    uvo: object
    ibo: object
    material: tuple[tuple[float, float, float, float], object | None]
    vaos: dict[int, object]


class LivePass:
    """Live objects of one scene on one GL context (see the module docstring)."""

    def __init__(self, ctx, scene: LiveScene, lighting: Lighting | None, static_positions: np.ndarray | None,
                 shadow_size: int = 2048, flat: bool = False, exact_srgb: bool = False):
        self.ctx, self.scene, self.lighting = ctx, scene, lighting
        self.sun: Sun | None = lighting.sun if lighting is not None else None
        if lighting is None:
            log.warning("live objects: the dataset has no lighting.json; ambient light only, no shadows")
        self.models: dict[str, Model] = load_scene_models(scene)  # an unknown animation fails here, naming the file
        srgb = {"EXACT_SRGB": 1} if exact_srgb else {}
        self.prog = program(ctx, "live", {"N_VIEWS": 1, **srgb, **({"LIVE_FLAT": 1} if flat else {})})
        self.receive_prog = program(ctx, "live_receive", srgb)
        self.shadow_prog = program(ctx, "live_shadow")
        self.gpu: dict[tuple[int, int, int], _GpuPrimitive] = {}
        self._textures: dict[tuple[str, int], object] = {}
        self.size = shadow_size
        self.live_map = ctx.depth_texture((shadow_size, shadow_size))
        self.static_map = ctx.depth_texture((shadow_size, shadow_size))
        for tex in (self.live_map, self.static_map):
            tex.compare_func = "<="
            tex.repeat_x = tex.repeat_y = False
            tex.filter = (ctx.LINEAR, ctx.LINEAR)  # hardware 2 × 2 PCF
        self.live_fbo = ctx.framebuffer(depth_attachment=self.live_map)
        self.static_fbo = ctx.framebuffer(depth_attachment=self.static_map)
        self._static = static_positions
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        self.light = np.eye(4)
        self.texel_m = 0.1
        self.drawn: list[tuple[int, str, np.ndarray, list]] = []
        """(object index, model, world_from_model, posed primitives) of this frame."""
        self.boxes: list[np.ndarray] = []
        """Each drawn object's world box corners (8, 4), this frame."""
        self.receivers: Receivers | None = None
        """The proxy triangles the receiver pass draws (made on first use)."""
        self.order: dict[int, int] = {}
        """Grid index → the manifest's point order (the probes' order)."""

    # ------------------------------------------------------------------ frame
    def update(self, t: float, static_vao_draw) -> None:
        """Pose every object at scene time ``t`` and render the shadow maps (``static_vao_draw(prog)``
        draws the proxy mesh with a program)."""
        self.drawn, self.boxes = [], []
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for i, o in enumerate(self.scene.objects):
            world, at = o.placement(t)
            model = self.models[o.model]
            posed = pose(model, model.animation(o.animation), at)
            for p in posed:  # uploaded once, into the object's own buffers: both passes draw them
                self._primitive(i, o.model, p.mesh, p.primitive).vbo.write(
                    np.hstack([p.positions, p.normals]).astype("f4").tobytes())
            self.drawn.append((i, o.model, world, posed))
            corners = world_box(posed, world)
            lo, hi = np.minimum(lo, corners[:, :3].min(0)), np.maximum(hi, corners[:, :3].max(0))
            self.boxes.append(corners)
        if self.sun is not None and self.drawn:
            self._fit_frustum(lo, hi, static_vao_draw)
            self._draw_shadow(self.live_fbo, lambda: self._draw_objects(self.shadow_prog))

    def _fit_frustum(self, lo: np.ndarray, hi: np.ndarray, static_vao_draw) -> None:
        s = np.asarray(self.sun.direction, float)  # type: ignore[union-attr]
        u, v = light_basis(s)
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        xy = np.stack([pts @ u, pts @ v], axis=1)
        need_lo, need_hi = xy.min(0), xy.max(0)
        if self._box is not None and np.all(need_lo >= self._box[0]) and np.all(need_hi <= self._box[1]):
            return
        box_lo, box_hi = need_lo - FRUSTUM_MARGIN_M, need_hi + FRUSTUM_MARGIN_M
        side = float(max(box_hi - box_lo))
        centre = 0.5 * (box_lo + box_hi)
        box_lo, box_hi = centre - side / 2, centre + side / 2
        stat = self._static if self._static is not None and len(self._static) else pts
        depths = -(np.vstack([stat, pts]) @ s)
        self.light = light_from_world(s, box_lo, box_hi, float(depths.min()) - 10.0, float(depths.max()) + 10.0, (u, v))
        self._box, self.texel_m = (box_lo, box_hi), side / self.size
        if static_vao_draw is not None:
            def draw_static() -> None:
                self.shadow_prog["u_world_from_model"].write(mat_bytes(np.eye(4)))
                static_vao_draw(self.shadow_prog)

            self._draw_shadow(self.static_fbo, draw_static)

    def _draw_shadow(self, fbo, draw) -> None:
        fbo.use()
        fbo.clear(depth=1.0)
        self.ctx.enable_only(self.ctx.DEPTH_TEST)
        self.shadow_prog["u_light_from_world"].write(mat_bytes(self.light))
        draw()

    def _draw_objects(self, prog) -> None:
        for i, name, world, posed in self.drawn:
            prog["u_world_from_model"].write(mat_bytes(world))
            for p in posed:
                gp = self._primitive(i, name, p.mesh, p.primitive)
                if prog is self.prog:
                    self._set_material(name, gp)
                self._vao(gp, prog).render()

    # ------------------------------------------------------------ resources
    def _primitive(self, obj: int, name: str, mesh: int, k: int) -> _GpuPrimitive:
        """Object ``obj``'s buffers of primitive ``k`` of ``name``'s ``mesh`` (objects sharing a model pose apart)."""
        key = (obj, mesh, k)
        gp = self.gpu.get(key)
        if gp is None:
            model = self.models[name]
            prim = model.meshes[mesh][k]
            uv = prim.uvs if prim.uvs is not None else np.zeros((len(prim.positions), 2), np.float32)
            mat = model.materials[prim.material] if prim.material is not None else None
            tex = self._texture(name, prim.material, mat.texture) if mat is not None and mat.texture is not None else None
            gp = self.gpu[key] = _GpuPrimitive(
                self.ctx.buffer(reserve=len(prim.positions) * 24, dynamic=True), self.ctx.buffer(uv.astype("f4").tobytes()),
                self.ctx.buffer(prim.indices.astype("u4").tobytes()),
                (mat.base_colour if mat is not None else (0.8, 0.8, 0.8, 1.0), tex), {})
        return gp

    def _texture(self, name: str, index: int, image: np.ndarray):
        key = (name, index)
        if key not in self._textures:
            # glTF UV (0, 0) is the image's top-left: rows go up top first, so t = 0 is the top row
            tex = self.ctx.texture((image.shape[1], image.shape[0]), 4, np.ascontiguousarray(image).tobytes())
            tex.build_mipmaps()
            self._textures[key] = tex
        return self._textures[key]

    def _vao(self, gp: _GpuPrimitive, prog):
        vao = gp.vaos.get(prog.glo)
        if vao is None:
            content = [(gp.vbo, "3f 3f", "in_position", "in_normal")] if "in_normal" in prog else \
                [(gp.vbo, "3f 12x", "in_position")]
            if "in_uv" in prog:
                content.append((gp.uvo, "2f", "in_uv"))
            vao = gp.vaos[prog.glo] = self.ctx.vertex_array(prog, content, gp.ibo, 4)
        return vao

    def _set_material(self, name: str, gp: _GpuPrimitive) -> None:
        colour, tex = gp.material
        set_uniforms(self.prog, u_base_colour=tuple(float(c) for c in colour), u_has_texture=tex is not None)
        if tex is not None:
            tex.use(TEXTURE_UNIT)

    # ---------------------------------------------------------------- drawing
    def light_uniforms(self, prog, sh: np.ndarray) -> None:
        """The lighting uniforms of ``live_light.glsl`` on ``prog`` (``sh``: the frame's (9, 3) probe)."""
        sun = self.sun
        lobe = np.asarray(sh, float).reshape(9, 3) * COSINE_LOBE[:, None]
        set_uniforms(prog, u_sh=[tuple(float(x) for x in row) for row in lobe],
                     u_sun_rgb=tuple(float(x) for x in sun.irradiance_rgb) if sun is not None else (0.0, 0.0, 0.0),
                     u_sun_dir=tuple(float(x) for x in sun.direction) if sun is not None else (0.0, 0.0, 1.0),
                     u_live_depth=LIVE_UNIT, u_static_depth=STATIC_UNIT, u_texture=TEXTURE_UNIT,
                     u_shadow_texel_m=float(self.texel_m))
        if "u_light_from_world" in prog:
            prog["u_light_from_world"].write(mat_bytes(self.light))
        self.live_map.use(LIVE_UNIT)
        self.static_map.use(STATIC_UNIT)

    def shade_receivers(self, clip_from_world: np.ndarray, eye, probe: np.ndarray, gpu_mesh,
                        size: tuple[int, int]) -> None:
        """Darken the bound frame where live objects shade the proxy mesh ``gpu_mesh`` (``receivers``)."""
        if self.sun is None or not self.drawn or gpu_mesh is None:
            return
        if self.receivers is None or self.receivers.gpu_mesh is not gpu_mesh:
            if self.receivers is not None:
                self.receivers.release()
            self.receivers = Receivers(self.ctx, gpu_mesh)
        if not self.receivers.select(self.light, footprints(self.boxes, self.light, 2.0 / self.size)):
            return
        prog, ctx = self.receive_prog, self.ctx
        self.light_uniforms(prog, probe)
        prog["u_clip_from_world"].write(mat_bytes(clip_from_world))
        set_uniforms(prog, u_eye=tuple(float(x) for x in eye))
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.blend_func = ctx.DST_COLOR, ctx.ZERO
        ctx.depth_func = "<="
        try:
            for rect in screen_rects(self.boxes, np.asarray(self.sun.direction, float), clip_from_world, size):
                ctx.scissor = rect
                self.receivers.draw(prog)
        finally:
            ctx.scissor = None
            ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
            ctx.enable_only(ctx.DEPTH_TEST)

    def frame_probe(self, blend: list[tuple[int, float]], variant: str) -> np.ndarray:
        """The (9, 3) irradiance probe of a frame (``frame_probe``)."""
        return frame_probe(self.lighting, self.order, blend, variant)

    def draw(self, clip_from_world: np.ndarray, sh: np.ndarray) -> None:
        """Draw the posed objects into the bound target (depth test LESS against what is there)."""
        self.light_uniforms(self.prog, sh)
        self.prog["u_clip_from_world"].write(mat_bytes(clip_from_world))
        self.ctx.enable_only(self.ctx.DEPTH_TEST)
        self.ctx.depth_func = "<"
        self._draw_objects(self.prog)

    def release(self) -> None:
        if self.receivers is not None:
            self.receivers.release()
        for gp in self.gpu.values():
            for obj in (*gp.vaos.values(), gp.vbo, gp.uvo, gp.ibo):
                obj.release()
        for obj in (*self._textures.values(), self.live_fbo, self.static_fbo, self.live_map, self.static_map,
                    self.prog, self.shadow_prog, self.receive_prog):
            obj.release()


def open_live(dataset_root: Path, enabled: bool = True) -> tuple[LiveScene | None, Lighting | None]:
    """The dataset's live scene and lighting, where present (``enabled`` False: neither)."""
    from mrgrid.dataset.lighting import FILE, read_lighting

    from .scene import read_scene

    if not enabled or not (dataset_root / "live.json").is_file():
        return None, None
    lighting = read_lighting(dataset_root / FILE) if (dataset_root / FILE).is_file() else None
    return read_scene(dataset_root / "live.json"), lighting


def live_pass_for(ctx, dataset, options, mesh) -> LivePass | None:
    """The ``LivePass`` of an opened ``ViewerDataset`` (None: no live scene, or ``options.live`` off)."""
    scene, lighting = open_live(dataset.root, options.live)
    if scene is None:
        return None
    live = LivePass(ctx, scene, lighting, mesh.positions if mesh is not None else None, options.live_shadow_px,
                    options.live_flat, options.exact_srgb)
    live.order = {p.index: k for k, p in enumerate(dataset.manifest.points)}
    return live


def frame_probe(lighting: Lighting | None, order: dict[int, int], blend: list[tuple[int, float]],
                variant: str) -> np.ndarray:
    """The (9, 3) irradiance probe of a frame: its neighbours' probes with its blend weights
    (``order``: grid index → manifest point order); no lighting: a uniform sky of radiance 0.5."""
    from mrgrid.irradiance import blend as blend_sh

    if lighting is None:
        return np.array([[0.5 / 0.282095] * 3] + [[0.0] * 3] * 8)
    got = [(lighting.probe(variant, order.get(i, -1)), w) for i, w in blend]
    got = [(c, w) for c, w in got if c is not None]
    total = sum(w for _, w in got)
    return blend_sh([c for c, _ in got], [w / total for _, w in got]) if total > 0 else np.zeros((9, 3))
