"""A signature of what the bake's pixels depend on in the live Blender scene (``operators.bake.staleness``).

SHA-256 over: every light object (type, colour, energy, size or angle, shadow flags, world
matrix, render visibility); the world's node tree (every node's type and unlinked input
values, the links, images by file path) except the environment texture's image, which the
bake sets per point; every mesh-like object in the Real and Virtual collections (world
matrix, render visibility, shadow-catcher flag, vertex positions and faces, materials'
node trees); and the Cycles settings the options do not set (bounces, clamping,
caustics, filter width, colour management). The camera, resolution, samples, denoiser,
seed and device are the bake's own (its options, compared separately).
"""

from __future__ import annotations

import hashlib
from typing import Any

import bpy
import numpy as np

from operators.bake.blender.scene import ENV_NODE, REAL, VIRTUAL, collection

CYCLES_KEYS = ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces", "volume_bounces",
               "transparent_max_bounces", "sample_clamp_direct", "sample_clamp_indirect", "caustics_reflective",
               "caustics_refractive", "filter_width", "blur_glossy")


def _value(v: Any) -> Any:
    if hasattr(v, "__len__") and not isinstance(v, str):
        try:
            return [round(float(x), 6) for x in v]
        except (TypeError, ValueError):
            return str(v)
    return round(v, 6) if isinstance(v, float) else v


def _tree(nt: Any, skip_image_of: str | None = None) -> list[Any]:
    if nt is None:
        return []
    out: list[Any] = []
    for node in sorted(nt.nodes, key=lambda n: n.name):
        item = [node.bl_idname, node.name]
        for sock in node.inputs:
            if not sock.is_linked and hasattr(sock, "default_value"):
                item.append([sock.identifier, _value(sock.default_value)])
        image = getattr(node, "image", None)
        if image is not None and node.name != skip_image_of:
            item.append(["image", image.filepath or image.name])
        for attr in ("blend_type", "operation", "interpolation", "projection"):
            if hasattr(node, attr):
                item.append([attr, str(getattr(node, attr))])
        out.append(item)
    out.append(sorted([link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier]
                      for link in nt.links))
    return out


def _mesh(ob: Any, h: Any) -> None:
    data = ob.data
    if getattr(data, "vertices", None) is not None:
        co = np.empty(len(data.vertices) * 3, np.float32)
        data.vertices.foreach_get("co", co)
        h.update(co.tobytes())
        loops = np.empty(len(data.loops), np.int32)
        data.loops.foreach_get("vertex_index", loops)
        h.update(loops.tobytes())
    for slot in ob.material_slots:
        mat = slot.material
        h.update(repr(_tree(mat.node_tree) if mat is not None and mat.node_tree else mat and mat.name).encode())


def scene_signature(scene: bpy.types.Scene) -> str:
    """The live scene's signature (module docstring)."""
    h = hashlib.sha256()
    for ob in sorted((o for o in scene.objects if o.type == "LIGHT"), key=lambda o: o.name):
        light = ob.data
        h.update(repr([ob.name, light.type, _value(light.color), _value(light.energy),
                       _value(getattr(light, "angle", 0.0)), _value(getattr(light, "shadow_soft_size", 0.0)),
                       _value([list(r) for r in ob.matrix_world]), ob.hide_render,
                       _tree(light.node_tree) if light.use_nodes else None]).encode())
    world = scene.world
    h.update(repr([world.name if world else None, _tree(world.node_tree if world else None, ENV_NODE)]).encode())
    for name in (REAL, VIRTUAL):
        col = collection(scene, name)
        for ob in sorted(col.all_objects if col is not None else [], key=lambda o: o.name):
            h.update(repr([name, ob.name, ob.type, _value([list(r) for r in ob.matrix_world]), ob.hide_render,
                           getattr(ob, "is_shadow_catcher", False)]).encode())
            _mesh(ob, h)
    h.update(repr([_value(getattr(scene.cycles, k, None)) for k in CYCLES_KEYS]).encode())
    h.update(repr([scene.view_settings.view_transform, scene.view_settings.look,
                   _value(scene.view_settings.exposure), _value(scene.view_settings.gamma)]).encode())
    return h.hexdigest()
