"""Preview one grid point's MR view inside Blender without writing anything (imports bpy)."""

from __future__ import annotations

import dataclasses

import bpy
import numpy as np

from mrgrid.conventions import equirect_from_cube
from mrgrid.errors import InputError
from mrgrid.project import Project
from operators.bake.blender import scene as bake_scene
from operators.bake.blender.faces import FaceRenderer, set_linear
from operators.bake.blender.influence_scene import influence_scene
from operators.bake.blender.render import composite_point, render_point
from operators.bake.options import BakeOptions
from operators.bake.plan import open_real_index

PREVIEW_IMAGE = "mrgrid_preview"


def preview_point(scene: bpy.types.Scene, project: Project, options: BakeOptions, index: int,
                  samples: int = 8) -> bpy.types.Image:
    """Bake point ``index`` at ``samples`` spp and show it as the equirect image ``mrgrid_preview``."""
    grid = project.load().grid
    if not 0 <= index < grid.n_points:
        raise InputError(None, f"grid point {index} outside 0-{grid.n_points - 1}", "preview_point")
    real = open_real_index(project, grid)
    if not real.is_done(index):
        raise InputError(real.path(index), "no valid real view for this point; run `mrgrid resample` first")
    bake_scene.check_scene(scene)
    renderer = FaceRenderer(scene, real.face_size, dataclasses.replace(options, samples=samples))
    try:
        real_rgb, real_depth, _ = renderer.io.read_view(real.path(index))
        influence = None if options.full_frame else influence_scene(scene)
        for _ in render_point(renderer, influence, grid.position(index), real_rgb, real_depth, options):
            pass
        rgb, _, _, _ = composite_point(real_rgb, real_depth, renderer.passes())
    finally:
        renderer.close()
    s = real.face_size
    eq = equirect_from_cube(rgb, 4 * s, 2 * s).astype(np.float32)
    img = bpy.data.images.get(PREVIEW_IMAGE)
    if img is None or tuple(img.size) != (4 * s, 2 * s):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(PREVIEW_IMAGE, 4 * s, 2 * s, alpha=True, float_buffer=True)
        set_linear(img)
    rgba = np.concatenate([eq, np.ones(eq.shape[:2] + (1,), np.float32)], axis=-1)[::-1]
    img.pixels.foreach_set(np.ascontiguousarray(rgba).ravel())
    img.update()
    return img
