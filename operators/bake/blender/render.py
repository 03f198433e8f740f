"""The bake's renders: six cube faces per grid point, passes read back, MR composited (imports bpy).

``bake_steps`` is a generator that renders one face per step, so the same code runs to
completion headless (``run_bake_headless``, ``operators/bake/blender/batch.py``) and one face per timer
tick inside Blender (the add-on's modal operator, progress in the status bar, Esc to stop).
A point's file is written (atomically) and recorded only when its six faces are done;
cancelling or a crash loses at most the point in hand, and a re-run resumes.
"""

from __future__ import annotations

import logging
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from mrgrid.conventions import (
    cube_face_from_blender_render,
    cube_face_render_dirs_in_cam,
    cube_face_world_from_cam,
    equirect_from_cube,
    radial_from_planar,
)
from mrgrid.errors import InputError
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.quiet import quiet
from mrgrid.steps import StepResult
from operators.bake import exr_io
from operators.bake.blender import markers
from operators.bake.blender import scene as bake_scene
from operators.bake.blender.device import describe
from operators.bake.blender.render_settings import blender_version, configure_render
from operators.bake.blender.signature import scene_signature
from operators.bake.composite import differential_composite
from operators.bake.options import BakeOptions, blend_path
from operators.bake.plan import BakePlan, plan_bake, record_point, report_dict
from operators.bake.sun import SunLamp, resolve_sun

ENV_IMAGE = "mrgrid_real_view"
#: Equirect width of the world light per cube-face texel (4 S × 2 S keeps the cube's angular resolution).
ENV_WIDTH_PER_FACE_TEXEL = 4


log = logging.getLogger("mrgrid.bake")




def set_linear(img: bpy.types.Image) -> None:
    """Mark a float image as scene-linear Rec.709 (named "Linear" before Blender 4)."""
    for name in ("Linear Rec.709", "Linear"):
        try:
            img.colorspace_settings.name = name
            return
        except TypeError:
            continue


@dataclass
class PointPasses:
    """One grid point's passes in the GL cube layout."""

    combined: np.ndarray
    """(6, S, S, 4) premultiplied RGBA of the virtual objects."""
    shadow: np.ndarray
    """(6, S, S, 3) shadow-catcher factor (denoised when denoising is on)."""
    noisy_shadow: np.ndarray
    """(6, S, S, 3) the factor before denoising (the same array without denoising)."""
    z_radial: np.ndarray
    """(6, S, S) radial depth of the first surface (real or virtual)."""


class FaceRenderer:
    """Renders the six faces of one grid point at a time in the current scene."""

    def __init__(self, scene: bpy.types.Scene, face_size: int, options: BakeOptions):
        self.scene, self.size = scene, face_size
        self.camera = bake_scene.ensure_camera(scene)
        scene.camera = self.camera
        configure_render(scene, options, face_size)
        self.env_node = bake_scene.find_env_node(scene.world)
        self._tmp = tempfile.TemporaryDirectory(prefix="mrgrid-bake-")
        self.io = exr_io.backend()
        self._dirs = cube_face_render_dirs_in_cam(face_size)
        self._faces: list[dict[str, np.ndarray]] = []
        self._serial = 0

    def set_environment(self, real_rgb: np.ndarray) -> None:
        """The world light = the real view (6, S, S, 3) as a 4 S × 2 S equirect in ``mrgrid_env``.

        Measured in Blender 5.0.1: with persistent data Cycles keeps an image's pixels even
        when they change and the world is tagged, so each point gets a new image datablock
        (the previous one is removed); and the world's automatic importance map costs
        about 4 s per change, so an automatic map is set to the equirect's width.
        """
        w, h = ENV_WIDTH_PER_FACE_TEXEL * self.size, ENV_WIDTH_PER_FACE_TEXEL * self.size // 2
        eq = equirect_from_cube(np.asarray(real_rgb, np.float32), w, h).astype(np.float32)
        rgba = np.concatenate([eq, np.ones((h, w, 1), np.float32)], axis=-1)[::-1]  # Blender: bottom row first
        self._serial += 1
        img = bpy.data.images.new(f"{ENV_IMAGE}.{self._serial:05d}", w, h, alpha=True, float_buffer=True)
        set_linear(img)
        img.pixels.foreach_set(np.ascontiguousarray(rgba).ravel())
        old, self.env_node.image = self.env_node.image, img
        if old is not None and old.name.startswith(ENV_IMAGE) and old.users == 0:
            bpy.data.images.remove(old)
        wc = self.scene.world.cycles
        if wc.sampling_method == "AUTOMATIC":
            wc.sampling_method = "MANUAL"
            wc.sample_map_resolution = w

    def render_face(self, position: np.ndarray, face: int) -> None:
        """Render cube face ``face`` seen from ``position`` (ENU metres) and keep its passes."""
        m = np.eye(4)
        m[:3, :3] = cube_face_world_from_cam()[face]
        m[:3, 3] = position
        self.camera.matrix_world = Matrix(m.tolist())
        path = Path(self._tmp.name) / f"face{face}.exr"
        self.scene.render.filepath = str(path)
        with quiet():
            bpy.ops.render.render(write_still=True, scene=self.scene.name)
        p = self.io.read_passes(path)
        if face == 0:
            self._faces = []
        self._faces.append(p)

    def passes(self) -> PointPasses:
        """The six faces rendered since face 0, flipped into the GL layout, depth made radial."""
        if len(self._faces) != 6:
            raise RuntimeError(f"{len(self._faces)} faces rendered, expected 6")
        gl = cube_face_from_blender_render
        comb = np.stack([gl(p["Combined"]) for p in self._faces])
        shadow = np.stack([gl(p.get("Shadow Catcher", np.ones(p["Combined"].shape[:2] + (3,), np.float32)))
                           for p in self._faces])
        noisy = np.stack([gl(p["Noisy Shadow Catcher"]) if "Noisy Shadow Catcher" in p else s
                          for p, s in zip(self._faces, shadow, strict=True)])
        z = np.stack([gl(radial_from_planar(p["Depth.Z"], self._dirs)) for p in self._faces])
        return PointPasses(comb, shadow, noisy, z.astype(np.float32))

    def close(self) -> None:
        self.io.close()
        self._tmp.cleanup()


def composite_point(real_rgb: np.ndarray, real_depth: np.ndarray, p: PointPasses):
    """(MR rgb, MR depth, alpha, shadow factor (6, S, S, 3)) of one point (``differential_composite``)."""
    return differential_composite(real_rgb, real_depth, p.combined, p.shadow, p.noisy_shadow, p.z_radial)


def view_extras(alpha: np.ndarray, shadow: np.ndarray) -> dict[str, np.ndarray]:
    """Extra channels of an MR view: ``A``, ``shadow`` (mean factor) and ``shadow.R/G/B`` (the factor used)."""
    out = {"A": alpha, "shadow": shadow.mean(axis=-1)}
    out.update({f"shadow.{c}": shadow[..., i] for i, c in enumerate("RGB")})
    return out


@dataclass
class BakeEvent:
    """One step of ``bake_steps``: a face rendered, or a point written."""

    point: int
    """The grid point."""
    face: int
    """0..5 a face rendered; 6 the point's file written."""
    index: int
    """Position of the point in this run (0-based)."""
    total: int
    """Points to bake in this run."""


def bake_steps(scene: bpy.types.Scene, project: Project, options: BakeOptions, progress: Progress,
               plan: BakePlan | None = None, seconds: list[float] | None = None) -> Iterator[BakeEvent]:
    """Bake ``plan.todo`` in ``scene``, one face per step; see the module docstring."""
    plan = plan or plan_bake(project, options, scene_key=scene_signature(scene))
    if "scene" not in plan.deps:  # before the bake sets its camera and world image
        plan.deps["scene"] = scene_signature(scene)
    bake_scene.check_scene(scene)
    progress.set_total(len(plan.todo))
    if not plan.todo:
        return
    renderer = FaceRenderer(scene, plan.face_size, options)
    blender = blender_version()
    try:
        for k, n in enumerate(plan.todo):
            t0 = time.perf_counter()
            real_rgb, real_depth, _ = renderer.io.read_view(plan.real.path(n))
            renderer.set_environment(real_rgb)
            pos = plan.grid.position(n)
            for f in range(6):
                progress.check()
                renderer.render_face(pos, f)
                yield BakeEvent(n, f, k, len(plan.todo))
            rgb, depth, alpha, shadow = composite_point(real_rgb, real_depth, renderer.passes())
            renderer.io.write_view(plan.mr.path(n), rgb, depth, extra=view_extras(alpha, shadow),
                       header={"mrgrid": f"MR view of grid point {n} (bake, {blender})"})
            dt = time.perf_counter() - t0
            record_point(plan.mr, n, real_sha256=plan.real.points[n]["sha256"], seconds=round(dt, 3),
                         samples=options.samples, adaptive=options.adaptive, denoise=options.denoise,
                         deps={**plan.deps, "real": plan.real.points[n]["sha256"]},
                         baked_because=plan.reasons.get(n, []))
            if seconds is not None:
                seconds.append(dt)
            yield BakeEvent(n, 6, k, len(plan.todo))
            progress.advance(note=f"p{n:05d}")
    finally:
        renderer.close()


def open_for_bake(project: Project, options: BakeOptions) -> SunLamp | None:
    """Open the project's .blend (None), or the template set up in memory (the sun lamp it was given)."""
    blend = blend_path(project, options)
    if blend.is_file():
        bake_scene.open_blend(blend)
        return None
    if options.blend is not None and str(options.blend):
        raise InputError(blend, "the .blend given with --blend does not exist")
    bake_scene.open_template()
    sun = resolve_sun(project, options)
    if sun.strength == 0 and sun.source.startswith("none:"):
        log.warning("bake: no estimated sun (%s); baking without a sun lamp (set sun_strength to add one)",
                    sun.source[6:])
    markers.setup_project(bpy.context.scene, project, sun_strength=sun.strength, sun_colour=sun.colour,
                          sun_direction=sun.direction)
    return sun


def run_bake_in_scene(scene: bpy.types.Scene, project: Project, options: BakeOptions,
                      progress: Progress) -> StepResult:
    """Bake in the current file's ``scene`` (batch script, add-on's background execute)."""
    plan = plan_bake(project, options, scene_key=scene_signature(scene))
    if not plan.todo and not plan.done:
        raise InputError(project.path("real_views"), "no real view for any selected point "
                         f"({options.points or 'all'}); run `mrgrid resample` first")
    seconds: list[float] = []
    t0 = time.perf_counter()
    for _ in bake_steps(scene, project, options, progress, plan, seconds):
        pass
    baked = [n for n in plan.todo if n in plan.mr.points]
    report = {**report_dict(plan, baked, seconds, options, blender_version()), "cycles_device": describe(scene)}
    return StepResult("bake", outputs=[plan.mr.path(n) for n in plan.selected if n in plan.mr.points],
                      report=report, seconds=time.perf_counter() - t0)


def run_bake_headless(project: Project, options: BakeOptions, progress: Progress) -> StepResult:
    """``mrgrid bake PROJECT``: open the .blend (or the template, set up in memory) and bake."""
    plan_bake(project, options)  # fail on bad input before loading anything
    sun = open_for_bake(project, options)
    result = run_bake_in_scene(bpy.context.scene, project, options, progress)
    result.report["sun"] = {"strength": sun.strength, "colour": list(sun.colour), "source": sun.source} \
        if sun is not None else {"source": f"the artist's scene ({blend_path(project, options).name}): its own lights"}
    if options.save_blend:
        bake_scene.save_blend(blend_path(project, options))
    return result


__all__ = ["FaceRenderer", "bake_steps", "composite_point", "run_bake_headless",
           "run_bake_in_scene"]
