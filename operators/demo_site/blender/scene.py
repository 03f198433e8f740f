"""Blender side of the demo site: meshes, materials, world, render settings (imports bpy).

Meshes come from the pure modules as numpy arrays and become objects through
``foreach_set`` (fast for millions of triangles). Real-world materials are procedural
detail on top of the generated ground texture; the palace's materials are plain
Principled BSDFs so that its glTF export carries them.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from mrgrid.atomic import atomic_path
from mrgrid.quiet import quiet
from operators.demo_site import palace, terrain
from operators.demo_site.geometry import PartMesh

CAPTURE_CAMERA = "capture_camera"
REAL = "real"
VIRTUAL = "virtual"


def reset() -> None:
    """An empty Blender session (factory settings, no startup scene, no .blend1 backups)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0


def collection(name: str) -> bpy.types.Collection:
    col = bpy.data.collections.get(name) or bpy.data.collections.new(name)
    if col.name not in bpy.context.scene.collection.children:
        bpy.context.scene.collection.children.link(col)
    return col


def mesh_object(name: str, verts: np.ndarray, faces: np.ndarray, col: bpy.types.Collection, *,
                materials=(), material_index: np.ndarray | None = None, uv: np.ndarray | None = None,
                colors: np.ndarray | None = None, smooth: bool = False) -> bpy.types.Object:
    """An object holding a triangle mesh; ``uv`` and ``colors`` are per vertex."""
    me = bpy.data.meshes.new(name)
    nv, nf = len(verts), len(faces)
    me.vertices.add(nv)
    me.vertices.foreach_set("co", np.asarray(verts, np.float32).ravel())
    me.loops.add(3 * nf)
    me.loops.foreach_set("vertex_index", np.asarray(faces, np.int32).ravel())
    me.polygons.add(nf)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * nf, 3, dtype=np.int32))
    me.update(calc_edges=True)
    for m in materials:
        me.materials.append(m)
    if material_index is not None:
        me.polygons.foreach_set("material_index", np.asarray(material_index, np.int32))
    if uv is not None:
        layer = me.uv_layers.new(name="UVMap")
        layer.uv.foreach_set("vector", np.asarray(uv, np.float32)[np.asarray(faces).ravel()].ravel())
    if colors is not None:
        attr = me.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
        rgba = np.concatenate([np.asarray(colors, np.float32), np.ones((nv, 1), np.float32)], 1)
        attr.data.foreach_set("color", rgba.ravel())
    if smooth:
        me.shade_smooth()
    ob = bpy.data.objects.new(name, me)
    col.objects.link(ob)
    return ob


def part_object(name: str, pm: PartMesh, col, materials: dict, rotation_z: float = 0.0,
                offset=(0.0, 0.0, 0.0)) -> bpy.types.Object:
    """An object from a part-indexed mesh; ``materials`` maps part name → material."""
    used = [p for k, p in enumerate(pm.parts) if np.any(pm.part == k)]
    slot = {p: i for i, p in enumerate(used)}
    remap = np.array([slot.get(p, 0) for p in pm.parts])
    ob = mesh_object(name, pm.vertices, pm.faces, col, materials=[materials[p] for p in used],
                     material_index=remap[pm.part], colors=pm.colors)
    ob.matrix_world = Matrix.Translation(offset) @ Matrix.Rotation(rotation_z, 4, "Z")
    return ob


# ------------------------------------------------------------------ materials
def _principled(name: str, color, roughness: float = 0.7, metallic: float = 0.0):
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
    return {p: _principled(f"palace_{p}", c, rough[p], 1.0 if p == "gold" else 0.0)[0]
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
    m, nt, bsdf = _principled("real_terrain", (0.1, 0.15, 0.05), 0.92)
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
    m, nt, bsdf = _principled(name, (0.5, 0.5, 0.5), roughness)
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
    water, _, bsdf = _principled("real_water", (0.015, 0.025, 0.025), 0.04)
    bsdf.inputs["IOR"].default_value = 1.333
    mats["water"] = water
    rough = {"gold": 0.35, "tile": 0.55, "ridge": 0.55, "vermilion": 0.65, "plaster": 0.85, "stone": 0.85,
             "wood_dark": 0.75}
    for p, c in palace.PART_COLORS.items():  # the reconstructed gate: the palace's palette, weathered
        weathered = tuple(0.85 * np.asarray(c) + 0.15 * 0.3)
        mats[p] = _principled(f"real_gate_{p}", weathered, rough[p], 1.0 if p == "gold" else 0.0)[0]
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


# --------------------------------------------------------------------- scenes
def build_palace(detail: float) -> bpy.types.Collection:
    """The virtual palace as one collection of per-building objects (site ENU)."""
    col = collection("palace")
    mats = palace_materials()
    for name, pm, rot, (x, y) in palace.buildings(detail):
        part_object(f"palace_{name}", pm, col, mats, rot, (x, y, 0.0))
    return col


def build_real(layout: terrain.SiteLayout, cell: float, texture_png: Path, gate_detail: float,
               eye_z: float) -> dict:
    """The real world's objects in collection ``real``; returns the numpy meshes too (for truth files)."""
    col = collection(REAL)
    image = bpy.data.images.load(str(texture_png))
    image.colorspace_settings.name = "sRGB"
    mats = real_materials(image)
    v, f, uv = terrain.terrain_mesh(layout, cell)
    mesh_object("real_terrain", v, f, col, materials=[mats["terrain"]], uv=uv, smooth=True)
    mv, mf, muv = terrain.mountain_mesh(layout, eye_z)
    mesh_object("real_mountains", mv, mf, col, materials=[mats["terrain"]], uv=muv, smooth=True)
    wv, wf = terrain.water_mesh(layout)
    mesh_object("real_water", wv, wf, col, materials=[mats["water"]])
    st = terrain.structures_mesh(layout, gate_detail)
    part_object("real_structures", st, col, mats)
    return {"terrain": (v, f), "mountains": (mv, mf), "water": (wv, wf), "structures": (st.vertices, st.faces)}


def build_markers(verts: np.ndarray, faces: np.ndarray, white: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ground-control targets (``gcp.marker_mesh``) as one object in collection ``real``: matte
    white and black quarters; returns (verts, faces) for the truth mesh."""
    mats = [_principled("real_target_white", (0.80, 0.80, 0.78), 0.6)[0],
            _principled("real_target_black", (0.02, 0.02, 0.02), 0.6)[0]]
    mesh_object("real_gcp_targets", verts, faces, collection(REAL), materials=mats,
                material_index=np.where(white, 0, 1))
    return verts, faces


def append_collection(blend: Path, name: str, rename: str) -> bpy.types.Collection:
    """Append collection ``name`` from ``blend`` (as a user would) and link it to the scene as ``rename``."""
    with bpy.data.libraries.load(str(blend), link=False) as (src, dst):
        if name not in src.collections:
            raise RuntimeError(f"{blend} has no collection {name!r}")
        dst.collections = [name]
    col = dst.collections[0]
    col.name = rename
    bpy.context.scene.collection.children.link(col)
    return col


def configure_render(samples: int, threads: int, seed: int, width: int, height: int) -> bpy.types.Scene:
    """Cycles on the CPU, fixed seed and threads, OpenImageDenoise, EXR output of the combined pass."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.samples = samples
    c.use_adaptive_sampling = False
    c.use_denoising = True
    c.denoiser = "OPENIMAGEDENOISE"
    c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
    c.denoising_prefilter = "ACCURATE"
    c.seed = seed
    c.use_animated_seed = False
    c.max_bounces, c.diffuse_bounces, c.glossy_bounces = 6, 3, 3
    c.transmission_bounces, c.volume_bounces, c.transparent_max_bounces = 4, 0, 8
    c.sample_clamp_indirect = 10.0
    scene.render.threads_mode = "FIXED"
    scene.render.threads = threads
    scene.render.use_persistent_data = True
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    im = scene.render.image_settings
    im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"
    return scene


def camera(name: str = CAPTURE_CAMERA) -> bpy.types.Object:
    """The scene camera (created once): far clipping for a kilometre-wide site."""
    ob = bpy.data.objects.get(name)
    if ob is None:
        ob = bpy.data.objects.new(name, bpy.data.cameras.new(name))
        bpy.context.scene.collection.objects.link(ob)
    ob.data.clip_start = 0.05
    ob.data.clip_end = 20000.0
    bpy.context.scene.camera = ob
    return ob


def set_equirect(cam: bpy.types.Object) -> None:
    cam.data.type = "PANO"
    cam.data.panorama_type = "EQUIRECTANGULAR"
    cam.data.latitude_min, cam.data.latitude_max = -np.pi / 2, np.pi / 2
    cam.data.longitude_min, cam.data.longitude_max = -np.pi, np.pi


def place(cam: bpy.types.Object, world_from_cam: np.ndarray, centre) -> None:
    m = np.eye(4)
    m[:3, :3] = world_from_cam
    m[:3, 3] = centre
    cam.matrix_world = Matrix(m.tolist())


def render_exr(path: Path) -> dict[str, np.ndarray]:
    """Render the scene to a multilayer EXR at ``path``; {'rgba': (H, W, 4), 'z': (H, W) or absent}, row 0 = top."""
    import OpenEXR

    scene = bpy.context.scene
    scene.render.filepath = str(path)
    with quiet():
        bpy.ops.render.render(write_still=True)
    channels: dict[str, np.ndarray] = {}
    with OpenEXR.File(str(path)) as exr:
        for part in exr.parts:
            channels.update({k: np.array(v.pixels) for k, v in part.channels.items()})
    out = {"rgba": np.asarray(channels["ViewLayer.Combined"], np.float32)}
    if "ViewLayer.Depth.Z" in channels:
        out["z"] = np.asarray(channels["ViewLayer.Depth.Z"], np.float32)
    return out


def save_blend(path: Path) -> Path:
    """Save the session as ``path`` atomically (relative paths to images beside it), compressed."""
    with atomic_path(path) as tmp:
        os.unlink(tmp)
        with quiet():
            bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, compress=True, relative_remap=True)
    return path


class _WarningsOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING


def export_glb(path: Path, col: bpy.types.Collection) -> Path:
    """Export ``col``'s objects as binary glTF (Y-up, as glTF requires) atomically."""
    gltf_log = logging.getLogger("glTFImporter")  # the add-on's logger; it resets its level per export
    if not any(isinstance(f, _WarningsOnly) for f in gltf_log.filters):
        gltf_log.addFilter(_WarningsOnly())
    for ob in bpy.context.scene.objects:
        ob.select_set(ob.name in col.objects)
    with atomic_path(path) as tmp:
        os.unlink(tmp)
        with quiet():
            bpy.ops.export_scene.gltf(filepath=str(tmp), export_format="GLB", use_selection=True,
                                      export_yup=True, export_cameras=False, export_lights=False,
                                      export_apply=False, export_extras=False)
    return path


def blender_version() -> str:
    return f"Blender {bpy.app.version_string} (bpy module)"
