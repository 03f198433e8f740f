"""Cycles references of live objects: a glTF model in the demo's truth scene at a given pose.

``render_live_reference`` opens ``truth/site.blend`` (real world, palace, true sky and sun),
imports the model with Blender's glTF importer, places its root at ``world_from_model`` (our
``live.json`` placement without the glTF → ENU turn, which the importer applies itself) raised
or lowered onto the truth's ground under it (the dataset snaps objects onto its proxy), sets the
scene to the animation time, and renders a pinhole view twice: everything at ``samples``
(denoised), and the model alone at 1 sample for its depth, so a pixel is the model's where it is
what the full render sees. The model is removed afterwards (the truth file is never saved).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from mrgrid.errors import InputError
from online_viewer.live.scene import GLTF_TO_ENU4  # what the importer applies to a model

from . import scene
from .reference import _depth, _pinhole_dirs, look_at, open_truth_scene


def _import(glb: Path, world_from_model: np.ndarray) -> tuple[bpy.types.Collection, list[bpy.types.Object]]:
    import addon_utils

    addon_utils.enable("io_scene_gltf2", default_set=False)
    before = set(bpy.data.objects)
    with scene.quiet():
        if "FINISHED" not in bpy.ops.import_scene.gltf(filepath=str(glb)):
            raise InputError(glb, "Blender's glTF importer could not read it")
    new = [o for o in bpy.data.objects if o not in before]
    shapes = {pb.custom_shape for o in new if o.type == "ARMATURE" for pb in o.pose.bones if pb.custom_shape}
    for ob in shapes:  # the importer's bone display shape (an icosphere): not part of the model
        ob.hide_render = ob.hide_viewport = True
    col = bpy.data.collections.new("mrgrid_live_reference")
    bpy.context.scene.collection.children.link(col)
    root = bpy.data.objects.new("mrgrid_live_root", None)
    col.objects.link(root)
    root.matrix_world = Matrix((world_from_model @ np.linalg.inv(GLTF_TO_ENU4)).tolist())
    for ob in new:
        for c in list(ob.users_collection):
            c.objects.unlink(ob)
        col.objects.link(ob)
        if ob.parent is None:
            ob.parent = root
    return col, [root, *new]


def _set_time(seconds: float) -> None:
    sc = bpy.context.scene
    frame = seconds * sc.render.fps / sc.render.fps_base
    sc.frame_set(int(math.floor(frame)), subframe=float(frame - math.floor(frame)))


def _pinhole(cam, size: tuple[int, int], fov_deg: float, direction, up, position, tmp: Path, name: str):
    sc = bpy.context.scene
    cam.data.type, cam.data.sensor_fit, cam.data.angle = "PERSP", "HORIZONTAL", math.radians(fov_deg)
    sc.render.resolution_x, sc.render.resolution_y = size
    scene.place(cam, look_at(direction, up), np.asarray(position, float))
    r = scene.render_exr(tmp / f"{name}.exr")
    return r["rgba"][..., :3].copy(), _depth(r["z"], _pinhole_dirs(size[0], size[1], math.radians(fov_deg)))


def true_ground_lift(world_from_model: np.ndarray, max_m: float = 5.0) -> float:
    """Metres from the placement's height up to the truth scene's highest surface under it (0 when
    none lies within ``max_m``): the dataset snaps objects onto its proxy, the truth has its own ground."""
    x, y, z = (float(v) for v in np.asarray(world_from_model)[:3, 3])
    dg = bpy.context.evaluated_depsgraph_get()
    hit, loc, *_ = bpy.context.scene.ray_cast(dg, (x, y, z + max_m), (0.0, 0.0, -1.0), distance=2 * max_m)
    return float(loc[2] - z) if hit else 0.0


def render_live_reference(project_root: str | Path, glb: str | Path, world_from_model: np.ndarray,
                          animation_time_s: float, position, direction, fov_deg: float, size: tuple[int, int],
                          samples: int = 64, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(linear RGB (H, W, 3), radial depth (H, W), the model's visible pixels (H, W) bool, the lift onto the
    true ground in metres); see the module. The model stands on the truth's ground (``true_ground_lift``)."""
    open_truth_scene(Path(project_root))
    placed = np.array(world_from_model, float)
    lift = true_ground_lift(placed)
    placed[2, 3] += lift
    col, added = _import(Path(glb), placed)
    sc = bpy.context.scene
    hidden = {c: c.hide_render for c in bpy.data.collections if c is not col}
    try:
        _set_time(animation_time_s)
        sc.cycles.samples, sc.cycles.use_denoising = int(samples), True
        bpy.context.view_layer.use_pass_z = True
        cam = scene.camera("reference_camera")
        with tempfile.TemporaryDirectory(prefix="mrgrid-live-ref-") as tmp:
            bpy.data.collections[scene.REAL].hide_render = False
            bpy.data.collections[scene.VIRTUAL].hide_render = False
            rgb, depth = _pinhole(cam, size, fov_deg, direction, up, position, Path(tmp), "mr")
            bpy.data.collections[scene.REAL].hide_render = True
            bpy.data.collections[scene.VIRTUAL].hide_render = True
            sc.cycles.samples, sc.cycles.use_denoising = 1, False
            _, model_depth = _pinhole(cam, size, fov_deg, direction, up, position, Path(tmp), "model")
    finally:
        for c, h in hidden.items():
            c.hide_render = h
        for ob in added:
            bpy.data.objects.remove(ob, do_unlink=True)
        bpy.data.collections.remove(col)
        _set_time(0.0)
    mask = np.isfinite(model_depth) & (model_depth < 1e6) & (model_depth <= depth * 1.01 + 0.05)
    return np.asarray(rgb, np.float32), np.asarray(depth, np.float32), mask, lift
