"""The truth scene's materials (palace, terrain, the real world's parts) and its world from the HDR sky."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from operators.demo_site import palace


# ------------------------------------------------------------------ materials
def principled(name: str, color, roughness: float = 0.7, metallic: float = 0.0):
    m = bpy.data.materials.new(name)
    if m.node_tree is None:  # Blender < 5 creates materials without nodes
        m.use_nodes = True
    bsdf = m.node_tree.nodes.get("Principled BSDF")
    if bsdf is None:
        m.node_tree.nodes.clear()
        bsdf = m.node_tree.nodes.new("ShaderNodeBsdfPrincipled")
        out = m.node_tree.nodes.new("ShaderNodeOutputMaterial")
        m.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    m.diffuse_color = (*color, 1.0)
    return m, m.node_tree, bsdf


def palace_materials() -> dict:
    """Plain Principled materials of the palace (glTF-exportable)."""
    rough = {"gold": 0.3, "tile": 0.5, "ridge": 0.5, "vermilion": 0.6, "plaster": 0.85, "stone": 0.8, "wood_dark": 0.7}
    return {p: principled(f"palace_{p}", c, rough[p], 1.0 if p == "gold" else 0.0)[0]
            for p, c in palace.PART_COLORS.items()}


def _noise(nt, scale: float, detail: float = 4.0, coord=None):
    n = nt.nodes.new("ShaderNodeTexNoise")
    n.inputs["Scale"].default_value = scale
    n.inputs["Detail"].default_value = detail
    if coord is not None:
        nt.links.new(coord, n.inputs["Vector"])
    return n


def _math(nt, op: str, a, b=None):
    n = nt.nodes.new("ShaderNodeMath")
    n.operation = op
    for i, v in enumerate((a, b)):
        if v is None:
            continue
        if isinstance(v, (int, float)):
            n.inputs[i].default_value = v
        else:
            nt.links.new(v, n.inputs[i])
    return n.outputs[0]


def _mix_color(nt, fac, a, b, blend: str = "MIX"):
    n = nt.nodes.new("ShaderNodeMix")
    n.data_type = "RGBA"
    n.blend_type = blend
    for sock, v in ((n.inputs[0], fac), (n.inputs[6], a), (n.inputs[7], b)):
        if isinstance(v, (int, float)):
            sock.default_value = v
        elif isinstance(v, tuple):
            sock.default_value = (*v, 1.0) if len(v) == 3 else v
        else:
            nt.links.new(v, sock)
    return n.outputs[2]


def _detail(nt, coord, scales=((3.0, 0.22), (0.7, 0.18))):
    """A brightness factor around 1 from noise at a few scales (cycles/metre), on object coordinates."""
    out = None
    for scale, amp in scales:
        f = _noise(nt, scale, 3.0, coord).outputs["Fac"]
        term = _math(nt, "MULTIPLY_ADD", f, 2 * amp)
        term.node.inputs[2].default_value = 1.0 - amp
        out = term if out is None else _math(nt, "MULTIPLY", out, term)
    return out


def _bump(nt, bsdf, height, strength: float, distance: float = 0.1):
    b = nt.nodes.new("ShaderNodeBump")
    b.inputs["Strength"].default_value = strength
    b.inputs["Distance"].default_value = distance
    nt.links.new(height, b.inputs["Height"])
    nt.links.new(b.outputs["Normal"], bsdf.inputs["Normal"])


def terrain_material(image: bpy.types.Image):
    """Ground texture × procedural detail inside the texture square; procedural forest outside."""
    m, nt, bsdf = principled("real_terrain", (0.1, 0.15, 0.05), 0.92)
    coord = nt.nodes.new("ShaderNodeTexCoord").outputs["Object"]
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.extension = "CLIP"
    tex.interpolation = "Cubic"
    nt.links.new(nt.nodes.new("ShaderNodeUVMap").outputs["UV"], tex.inputs["Vector"])
    ground = _mix_color(nt, 1.0, tex.outputs["Color"], _detail(nt, coord), "MULTIPLY")
    canopy = _noise(nt, 0.12, 6.0, coord)
    patches = _noise(nt, 0.004, 4.0, coord)
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = 0.3
    ramp.color_ramp.elements[0].color = (0.015, 0.03, 0.012, 1)
    ramp.color_ramp.elements[1].position = 0.7
    ramp.color_ramp.elements[1].color = (0.09, 0.12, 0.045, 1)
    nt.links.new(_math(nt, "ADD", _math(nt, "MULTIPLY", canopy.outputs["Fac"], 0.4),
                       _math(nt, "MULTIPLY", patches.outputs["Fac"], 0.6)), ramp.inputs["Fac"])
    forest = _mix_color(nt, 1.0, ramp.outputs["Color"], _detail(nt, coord, ((1.1, 0.3), (0.25, 0.25))), "MULTIPLY")
    color = _mix_color(nt, tex.outputs["Alpha"], forest, ground)
    nt.links.new(color, bsdf.inputs["Base Color"])
    fine = _noise(nt, 2.5, 2.0, coord)
    _bump(nt, bsdf, _math(nt, "ADD", fine.outputs["Fac"], canopy.outputs["Fac"]), 0.25, 0.2)
    return m


def _attribute_material(name: str, roughness: float, detail_scales, bump: float = 0.0):
    m, nt, bsdf = principled(name, (0.5, 0.5, 0.5), roughness)
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = "Col"
    coord = nt.nodes.new("ShaderNodeTexCoord").outputs["Object"]
    color = _mix_color(nt, 1.0, attr.outputs["Color"], _detail(nt, coord, detail_scales), "MULTIPLY")
    nt.links.new(color, bsdf.inputs["Base Color"])
    if bump:
        _bump(nt, bsdf, _noise(nt, 4.0, 3.0, coord).outputs["Fac"], bump, 0.3)
    return m


def real_materials(image: bpy.types.Image) -> dict:
    """Materials of the real world by part name (``terrain.STRUCTURE_PARTS`` plus terrain, water)."""
    mats = {
        "terrain": terrain_material(image),
        "wall": _attribute_material("real_wall", 0.85, ((1.5, 0.08), (0.2, 0.12))),
        "roof": _attribute_material("real_roof", 0.6, ((2.0, 0.1), (0.3, 0.1))),
        "trunk": _attribute_material("real_trunk", 0.9, ((2.0, 0.2),)),
        "crown": _attribute_material("real_crown", 0.85, ((1.5, 0.35), (0.4, 0.2)), bump=0.8),
    }
    water, _, bsdf = principled("real_water", (0.015, 0.025, 0.025), 0.04)
    bsdf.inputs["IOR"].default_value = 1.333
    mats["water"] = water
    rough = {"gold": 0.35, "tile": 0.55, "ridge": 0.55, "vermilion": 0.65, "plaster": 0.85, "stone": 0.85,
             "wood_dark": 0.75}
    for p, c in palace.PART_COLORS.items():  # the reconstructed gate: the palace's palette, weathered
        weathered = tuple(0.85 * np.asarray(c) + 0.15 * 0.3)
        mats[p] = principled(f"real_gate_{p}", weathered, rough[p], 1.0 if p == "gold" else 0.0)[0]
    return mats


def world_from_sky(path: Path) -> bpy.types.World:
    """A world whose background is the equirect sky image at ``path`` (strength 1, unrotated)."""
    w = bpy.data.worlds.new("sky")
    if w.node_tree is None:
        w.use_nodes = True
    nt = w.node_tree
    nt.nodes.clear()
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(path))
    env.image.colorspace_settings.name = "Linear Rec.709"
    env.interpolation = "Linear"
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Strength"].default_value = 1.0
    out = nt.nodes.new("ShaderNodeOutputWorld")
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    w.cycles.sampling_method = "MANUAL"
    w.cycles.sample_map_resolution = max(env.image.size[0], 512)
    bpy.context.scene.world = w
    return w
