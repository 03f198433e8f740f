"""What the influence test (``operators.bake.influence``) needs of the live bake scene (imports bpy).

The triangles of every object instance the depsgraph renders from the ``Virtual``
collection (evaluated and placed by its world matrix, so modifiers, instancing and geometry
nodes count) are split into boxes (``split_boxes``); every rendered light becomes a sun (direction, angle) or a local lamp
(position, radius: a point or spot lamp's soft radius, half an area lamp's diagonal).
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from operators.bake.blender.scene import VIRTUAL, collection
from operators.bake.influence import Box, InfluenceScene, LocalLight, Sun
from operators.bake.influence_types import split_boxes

#: Boxes the virtual objects are split into, in all (``split_boxes``): tighter regions, slower tests.
BOX_BUDGET = 128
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


def _local_triangles(ob) -> np.ndarray | None:
    """Object-space triangles (T, 3, 3) of an evaluated object; None when it has no mesh (a volume)."""
    try:
        mesh = ob.to_mesh()
    except RuntimeError:
        return None
    if mesh is None:
        return None
    try:
        mesh.calc_loop_triangles()
        n_v, n_t = len(mesh.vertices), len(mesh.loop_triangles)
        if not n_t:
            return None
        co = np.empty(n_v * 3, np.float64)
        mesh.vertices.foreach_get("co", co)
        idx = np.empty(n_t * 3, np.int64)
        mesh.loop_triangles.foreach_get("vertices", idx)
    finally:
        ob.to_mesh_clear()
    return co.reshape(-1, 3)[idx.reshape(-1, 3)]


def _bounds_box(ob, matrix: np.ndarray) -> Box | None:
    corners = np.array([tuple(c) for c in ob.bound_box], dtype=float)
    if not corners.size or not np.isfinite(corners).all():
        return None
    return Box.from_corners(corners.min(axis=0), corners.max(axis=0), matrix)


def _boxes(parts: list[tuple[object, np.ndarray]], budget: int) -> tuple[list[Box], list[Box]]:
    """(fine, coarse) boxes of the evaluated objects ``parts`` (object, world matrix): their triangles split
    into at most about ``budget`` boxes in all, shared by triangle count (``split_boxes``), and one box per
    object (its triangles' bounds); bounds where there are no triangles."""
    local: dict[str, np.ndarray | None] = {}
    for ob, _ in parts:  # an instanced object's mesh once
        if ob.name not in local:
            local[ob.name] = _local_triangles(ob)
    tris = [(ob, m, None if local[ob.name] is None else local[ob.name] @ m[:3, :3].T + m[:3, 3]) for ob, m in parts]
    total = sum(len(t) for _, _, t in tris if t is not None) or 1
    fine: list[Box] = []
    coarse: list[Box] = []
    for ob, m, t in tris:
        if t is None:
            box = _bounds_box(ob, m)
            fine += [box] if box is not None else []
            coarse += [box] if box is not None else []
        else:
            fine += split_boxes(t, max(1, round(budget * len(t) / total)))
            coarse.append(Box.from_corners(t.min(axis=(0, 1)), t.max(axis=(0, 1))))
    return fine, coarse


def influence_scene(scene: bpy.types.Scene, budget: int = BOX_BUDGET) -> InfluenceScene:
    """The virtual objects' boxes and the lamps of ``scene`` (``InfluenceScene.lit_by`` adds the world light).

    Lamps are every light object that renders (``hide_render`` off); boxes split the
    triangles of every instance the depsgraph evaluates from the Virtual collection, plus
    any of its render-visible objects the depsgraph left out (hidden in the viewport only).
    """
    virtual = _virtual_objects(scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    parts: list[tuple[object, np.ndarray]] = []
    seen: set[str] = set()
    for inst in depsgraph.object_instances:
        ob = inst.object
        source = inst.parent.original if inst.is_instance and inst.parent is not None else ob.original
        if source.name in virtual and ob.type in GEOMETRY and not source.hide_render:
            parts.append((ob, np.array(inst.matrix_world, dtype=float)))
            seen.add(source.name)
    for name in virtual - seen:
        ob = bpy.data.objects[name]
        if ob.type in GEOMETRY and not ob.hide_render:
            parts.append((ob.evaluated_get(depsgraph), np.array(ob.matrix_world, dtype=float)))
    suns: list[Sun] = []
    lights: list[LocalLight] = []
    for ob in scene.objects:
        if ob.type == "LIGHT" and not ob.hide_render and ob.data.energy > 0:
            item = _light(ob, np.array(ob.matrix_world, dtype=float))
            (suns if isinstance(item, Sun) else lights).append(item)
    fine, coarse = _boxes(parts, budget)
    return InfluenceScene(fine, suns, lights, near_boxes=coarse)


__all__ = ["influence_scene"]
