"""The demo site's live objects as animated glTF (imports bpy): skinned walkers with a ``walk`` cycle and a
hand cart whose wheels ``roll`` (docs/live-objects.md; geometry and motion in ``live_models``).

Each model is built in a scratch scene of its own, exported, and deleted with every datablock it made,
so whatever scene the session holds (the truth scene, a test's) is left exactly as it was.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix, Vector

from operators.demo_site import live_models as lm
from operators.demo_site.blender import scene
from operators.demo_site.blender.materials import principled

#: Frames per second of the animations; one loop is ``PERIOD_S`` long (frames 0 … FPS · PERIOD_S).
FPS = 24
#: The datablock kinds a model adds (removed again after its export).
_KINDS = ("objects", "meshes", "armatures", "materials", "actions", "collections")
#: Exporter settings of every live model: its own scene, skins and actions as glTF animations.
EXPORT = {"use_active_scene": True, "export_animations": True, "export_animation_mode": "ACTIONS",
          "export_skins": True, "export_force_sampling": True, "export_morph": False, "export_def_bones": False}


def build_live_assets(folder: str | Path) -> list[Path]:
    """Write ``walker_a.glb`` … (``live_models.WALKER_VARIANTS``) and ``cart.glb`` into ``folder``;
    the session's current scene and data are left as they were."""
    folder = Path(folder)
    import addon_utils  # Blender's own module, beside bpy

    if not addon_utils.check("io_scene_gltf2")[1]:  # (enabled in the preferences, loaded)
        addon_utils.enable("io_scene_gltf2", default_set=False)
    out = []
    for name, colours in lm.WALKER_VARIANTS.items():
        with scratch_scene(name) as sc:
            build_walker(name, colours)
            out.append(scene.export_glb(folder / f"{name}.glb", sc.collection, **EXPORT))
    with scratch_scene("cart") as sc:
        build_cart("cart")
        out.append(scene.export_glb(folder / "cart.glb", sc.collection, **EXPORT))
    return out


@contextlib.contextmanager
def scratch_scene(name: str):
    """A new empty scene made current for the block (0 … FPS · PERIOD_S frames at FPS), then deleted with
    every object, mesh, armature, material, action and collection made meanwhile; the old scene is current again."""
    window = bpy.context.window
    keep = window.scene
    before = {kind: set(getattr(bpy.data, kind).keys()) for kind in _KINDS}
    sc = bpy.data.scenes.new(f"live_{name}")
    sc.render.fps, sc.render.fps_base = FPS, 1.0
    sc.frame_start, sc.frame_end = 0, round(FPS * lm.PERIOD_S)
    window.scene = sc
    try:
        yield sc
    finally:
        if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        window.scene = keep
        made = [d for kind in _KINDS for k, d in getattr(bpy.data, kind).items() if k not in before[kind]]
        bpy.data.batch_remove(made)
        bpy.data.scenes.remove(sc)


def _materials(name: str, colours: dict, parts, roughness: float = 0.8) -> list:
    return [principled(f"{name}_{p}", colours[p], roughness, 0.5 if p == "iron" else 0.0)[0] for p in parts]


def _frames():
    """(frame, time in seconds) of one loop, both ends included."""
    n = round(FPS * lm.PERIOD_S)
    return [(f, f / FPS) for f in range(n + 1)]


def build_walker(name: str, colours: dict) -> list[bpy.types.Object]:
    """The walker in the current scene: its armature (``live_models.BONES``) with the ``walk`` action and
    the mesh skinned to it (an Armature modifier, one vertex group per bone); returns [armature, mesh]."""
    col = bpy.context.scene.collection
    rig = _armature(f"{name}_rig", col)
    v, f, part, weights = lm.walker_mesh()
    mats = _materials(name, {**colours, "skin": lm.SKIN, "shoes": lm.SHOES}, lm.WALKER_PARTS)
    body = scene.mesh_object(name, v, f, col, materials=mats, material_index=part, smooth=True)
    for i, bone in enumerate(lm.BONE_NAMES):
        group = body.vertex_groups.new(name=bone)
        w = np.round(weights[:, i], 4)
        for value in np.unique(w[w > 0]):
            group.add(np.flatnonzero(w == value).tolist(), float(value), "REPLACE")
    body.parent = rig
    body.modifiers.new("skin", "ARMATURE").object = rig
    _walk_action(rig, "walk")
    return [rig, body]


def _armature(name: str, col) -> bpy.types.Object:
    data = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, data)
    col.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    for bone, parent, head, tail in lm.BONES:
        eb = data.edit_bones.new(bone)
        eb.head, eb.tail, eb.roll = head, tail, 0.0
        if parent:
            eb.parent = data.edit_bones[parent]
    bpy.ops.object.mode_set(mode="OBJECT")
    return rig


def _walk_action(rig: bpy.types.Object, action: str) -> None:
    """Key ``live_models.walk_pose`` on every frame of one loop (so the exported samples are exact)."""
    rest = {b.name: b.matrix_local.to_3x3() for b in rig.data.bones}
    for pb in rig.pose.bones:
        pb.rotation_mode = "QUATERNION"
    for frame, t in _frames():
        rotations, hips_offset = lm.walk_pose(t)
        for pb in rig.pose.bones:
            b = rest[pb.name]
            r = Matrix(rotations[pb.name].tolist()) if pb.name in rotations else Matrix.Identity(3)
            pb.rotation_quaternion = (b.inverted() @ r @ b).to_quaternion()
            pb.keyframe_insert("rotation_quaternion", frame=frame)
        hips = rig.pose.bones["hips"]
        hips.location = rest["hips"].inverted() @ Vector(hips_offset.tolist())
        hips.keyframe_insert("location", frame=frame)
    rig.animation_data.action.name = action


def build_cart(name: str) -> list[bpy.types.Object]:
    """The cart in the current scene: its body, and its wheels as children turning about their axles, all
    of them keyed by one ``roll`` action (a full turn per loop); returns [body, wheels…]."""
    col = bpy.context.scene.collection
    mats = _materials(name, lm.CART_COLORS, lm.CART_PARTS)
    v, f, part = lm.cart_body()
    body = scene.mesh_object(name, v, f, col, materials=mats, material_index=part)
    wv, wf, wp = lm.wheel_mesh()
    wheels = []
    for side, centre in zip("LR", lm.WHEEL_CENTRES, strict=True):
        wheel = scene.mesh_object(f"{name}_wheel_{side}", wv, wf, col, materials=mats, material_index=wp)
        wheel.parent = body
        wheel.location = centre
        wheel.rotation_mode = "XYZ"
        wheels.append(wheel)
    first = wheels[0]
    for frame, t in _frames():
        first.rotation_euler[0] = 2 * math.pi * t / lm.PERIOD_S  # rolling towards −Y turns the top forward
        first.keyframe_insert("rotation_euler", index=0, frame=frame)
    act = first.animation_data.action
    act.name = "roll"
    for wheel in wheels[1:]:
        wheel.animation_data_create()
        wheel.animation_data.action = act
        if wheel.animation_data.action_slot is None:
            wheel.animation_data.action_slot = first.animation_data.action_slot
    return [body, *wheels]
