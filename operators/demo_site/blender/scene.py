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
from operators.demo_site import palace, site_meshes, terrain
from operators.demo_site.blender.materials import palace_materials, principled, real_materials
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
    v, f, uv = site_meshes.terrain_mesh(layout, cell)
    mesh_object("real_terrain", v, f, col, materials=[mats["terrain"]], uv=uv, smooth=True)
    mv, mf, muv = site_meshes.mountain_mesh(layout, eye_z)
    mesh_object("real_mountains", mv, mf, col, materials=[mats["terrain"]], uv=muv, smooth=True)
    wv, wf = site_meshes.water_mesh(layout)
    mesh_object("real_water", wv, wf, col, materials=[mats["water"]])
    st = site_meshes.structures_mesh(layout, gate_detail)
    part_object("real_structures", st, col, mats)
    return {"terrain": (v, f), "mountains": (mv, mf), "water": (wv, wf), "structures": (st.vertices, st.faces)}


def build_markers(verts: np.ndarray, faces: np.ndarray, white: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ground-control targets (``gcp.marker_mesh``) as one object in collection ``real``: matte
    white and black quarters; returns (verts, faces) for the truth mesh."""
    mats = [principled("real_target_white", (0.80, 0.80, 0.78), 0.6)[0],
            principled("real_target_black", (0.02, 0.02, 0.02), 0.6)[0]]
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


def export_glb(path: Path, col: bpy.types.Collection, **options) -> Path:
    """Export ``col``'s objects as binary glTF (Y-up, as glTF requires) atomically; ``options`` add to
    (or override) the exporter's settings."""
    gltf_log = logging.getLogger("glTFImporter")  # the add-on's logger; it resets its level per export
    if not any(isinstance(f, _WarningsOnly) for f in gltf_log.filters):
        gltf_log.addFilter(_WarningsOnly())
    for ob in bpy.context.scene.objects:
        ob.select_set(ob.name in col.objects)
    settings = {"export_format": "GLB", "use_selection": True, "export_yup": True, "export_cameras": False,
                "export_lights": False, "export_apply": False, "export_extras": False, **options}
    with atomic_path(path) as tmp:
        os.unlink(tmp)
        with quiet():
            bpy.ops.export_scene.gltf(filepath=str(tmp), **settings)
    return path


def blender_version() -> str:
    return f"Blender {bpy.app.version_string} (bpy module)"
