"""What the influence test (``operators.bake.influence``) needs of the live bake scene (imports bpy).

Every object instance the depsgraph renders from the ``Virtual`` collection becomes a box
(its evaluated bounds placed by its world matrix, so modifiers, instancing and geometry
nodes count); every rendered light becomes a sun (direction, angle) or a local lamp
(position, radius: a point or spot lamp's soft radius, half an area lamp's diagonal).
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from operators.bake.blender.scene import VIRTUAL, collection
from operators.bake.influence import Box, InfluenceScene, LocalLight, Sun

#: Object types whose bounds can hide, shade or light the real mesh.
GEOMETRY = ("MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME")


def _virtual_objects(scene: bpy.types.Scene) -> set[str]:
    col = collection(scene, VIRTUAL)
    return {ob.name for ob in col.all_objects} if col is not None else set()


def _light(ob: bpy.types.Object, matrix: np.ndarray) -> Sun | LocalLight:
    light = ob.data
    if light.type == "SUN":
        z = matrix[:3, 2]
        return Sun(z / np.linalg.norm(z), float(light.angle))
    scale = float(np.abs(np.linalg.det(matrix[:3, :3]))) ** (1 / 3)
    if light.type == "AREA":
        sx = float(light.size)
        sy = float(light.size_y) if light.shape in ("RECTANGLE", "ELLIPSE") else sx
        radius = 0.5 * math.hypot(sx, sy) * scale
    else:
        radius = float(getattr(light, "shadow_soft_size", 0.0)) * scale
    return LocalLight(matrix[:3, 3].copy(), radius)


def _box(ob, matrix) -> Box | None:
    corners = np.array([tuple(c) for c in ob.bound_box], dtype=float)
    if not corners.size or not np.isfinite(corners).all():
        return None
    return Box.from_corners(corners.min(axis=0), corners.max(axis=0), matrix)


def influence_scene(scene: bpy.types.Scene) -> InfluenceScene:
    """The virtual objects' boxes and the lamps of ``scene`` (``InfluenceScene.lit_by`` adds the world light).

    Lamps are every light object that renders (``hide_render`` off); boxes every instance
    the depsgraph evaluates from the Virtual collection, plus any of its render-visible
    objects the depsgraph left out (hidden in the viewport only).
    """
    virtual = _virtual_objects(scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    boxes: list[Box | None] = []
    seen: set[str] = set()
    for inst in depsgraph.object_instances:
        ob = inst.object
        source = inst.parent.original if inst.is_instance and inst.parent is not None else ob.original
        if source.name in virtual and ob.type in GEOMETRY and not source.hide_render:
            boxes.append(_box(ob, np.array(inst.matrix_world, dtype=float)))
            seen.add(source.name)
    for name in virtual - seen:
        ob = bpy.data.objects[name]
        if ob.type in GEOMETRY and not ob.hide_render:
            boxes.append(_box(ob, np.array(ob.matrix_world, dtype=float)))
    suns: list[Sun] = []
    lights: list[LocalLight] = []
    for ob in scene.objects:
        if ob.type == "LIGHT" and not ob.hide_render and ob.data.energy > 0:
            item = _light(ob, np.array(ob.matrix_world, dtype=float))
            (suns if isinstance(item, Sun) else lights).append(item)
    return InfluenceScene([b for b in boxes if b is not None], suns, lights)


__all__ = ["influence_scene"]
