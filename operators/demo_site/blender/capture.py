"""Blender side of the generation: the palace asset, the truth scene, captures, top view (imports bpy)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import bpy
import numpy as np

from mrgrid.conventions import encode_srgb8, equirect_world_from_cam
from mrgrid.project import Project
from operators.demo_site import figures, flight, gcp
from operators.demo_site.blender import materials, scene

PALACE_COLLECTION = "palace"


def build_palace_asset(project: Project, plan) -> list[Path]:
    """The virtual palace alone, saved as a user's asset: ``inputs/virtual/palace.blend`` and ``.glb``."""
    scene.reset()
    col = scene.build_palace(plan.options.palace_detail)
    folder = project.path("virtual")
    folder.mkdir(parents=True, exist_ok=True)
    blend = scene.save_blend(folder / "palace.blend")
    glb = scene.export_glb(folder / "palace.glb", col)
    return [blend, glb]


def build_site(project: Project, plan) -> tuple[dict, list[Path]]:
    """The truth scene: real world + the palace appended from its asset + the sky; saved as ``truth/site.blend``.

    The virtual collection is hidden from renders in the saved file (the captures see the
    real world only); ``render_reference`` switches it on for "virtual" and "mr".
    """
    o = plan.options
    scene.reset()
    scene.configure_render(o.samples, o.threads, o.seed, o.width, o.height)
    truth = project.path("truth")
    materials.world_from_sky(truth / "sky.exr")
    meshes = scene.build_real(plan.layout, o.terrain_cell_m, truth / "terrain_albedo.png", gate_detail=0.5,
                               eye_z=o.altitude_m)
    if o.n_gcps:
        meshes["markers"] = scene.build_markers(*gcp.marker_mesh(plan.layout, plan.gcps, o.gcp_marker_m))
    virtual = scene.append_collection(project.path("virtual", "palace.blend"), PALACE_COLLECTION, scene.VIRTUAL)
    virtual.hide_render = True
    cam = scene.camera()
    scene.set_equirect(cam)
    scene.place(cam, plan.flight.world_from_pano[0] @ equirect_world_from_cam(), plan.flight.centres[0])
    return meshes, [scene.save_blend(truth / "site.blend")]


_TMP: tempfile.TemporaryDirectory | None = None


def _tmp() -> Path:
    global _TMP
    if _TMP is None:
        _TMP = tempfile.TemporaryDirectory(prefix="mrgrid-demo-")
    return Path(_TMP.name)


def render_linear_capture(world_from_pano: np.ndarray, centre: np.ndarray, name: str = "capture") -> np.ndarray:
    """Render the current scene's real world as an equirect capture: linear RGB (H, W, 3) float32."""
    cam = scene.camera()
    scene.set_equirect(cam)
    scene.place(cam, np.asarray(world_from_pano) @ equirect_world_from_cam(), centre)
    bpy.context.view_layer.use_pass_z = False
    return scene.render_exr(_tmp() / f"{name}.exr")["rgba"][..., :3]


def finish_capture(linear: np.ndarray, mask_elevation_deg: float, stops: float = 0.0) -> np.ndarray:
    """The 8-bit sRGB capture at ``stops`` of exposure: the vehicle painted over its mask, then ``encode_srgb8``."""
    h, w = linear.shape[:2]
    mask = flight.vehicle_mask(w, h, mask_elevation_deg)
    return encode_srgb8(flight.paint_vehicle(np.asarray(linear) * 2.0 ** stops, mask, mask_elevation_deg))


def auto_stops(linear: np.ndarray, percentile: float = 99.9, white: float = 0.95) -> float:
    """Whole stops (≤ 0) that bring the ``percentile`` of the upper half's brightest channel to at most
    ``white``: a camera's auto exposure that keeps the sky from clipping (the sun's disc still does)."""
    sky = np.asarray(linear)[: linear.shape[0] // 2].max(axis=-1)
    q = float(np.percentile(sky, percentile))
    return float(min(0, np.floor(np.log2(white / q)))) if q > white else 0.0


def render_capture(project: Project, plan, i: int, image: str) -> tuple[Path, float]:
    """Render capture ``i`` and write it to ``image`` (project-relative PNG path); returns it and its stops."""
    lin = render_linear_capture(plan.flight.world_from_pano[i], plan.flight.centres[i], f"c{i:03d}")
    stops = auto_stops(lin, plan.options.exposure_percentile) if plan.options.auto_exposure else 0.0
    png = finish_capture(lin, plan.options.mask_elevation_deg, stops)
    return figures.write_png(project.root / image, png), stops


TRANSIENTS_COLLECTION = "transients"


def place_transients(positions: np.ndarray) -> None:
    """Put the transient vehicles (``operators.demo_site.transients``) where ``positions`` (vehicles, 4) says
    (each call makes their boxes anew); ``remove_transients`` deletes them."""
    from operators.demo_site.transients import COLOURS, vehicle_box

    col = scene.collection(TRANSIENTS_COLLECTION)
    for k, pos in enumerate(positions):
        name = f"transient_vehicle_{k:02d}"
        _remove_object(bpy.data.objects.get(name))
        mat = bpy.data.materials.get(f"{name}_paint") or materials.principled(f"{name}_paint", COLOURS[k % len(COLOURS)],
                                                                                 0.35)[0]
        verts, faces = vehicle_box(pos)
        scene.mesh_object(name, verts, faces, col, materials=[mat])


def remove_transients() -> None:
    """Delete the transient vehicles: what is rendered next (figures, references) is the site without them."""
    col = bpy.data.collections.get(TRANSIENTS_COLLECTION)
    if col is None:
        return
    for obj in list(col.objects):
        _remove_object(obj)
    bpy.data.collections.remove(col)


def _remove_object(obj) -> None:
    if obj is None:
        return
    mesh = obj.data
    bpy.data.objects.remove(obj, do_unlink=True)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)


def render_top_view(half: float, px: int, samples: int = 16) -> np.ndarray:
    """sRGB uint8 (px, px, 3) orthographic view straight down on the real world, ±``half`` metres."""
    sc = bpy.context.scene
    keep = (sc.render.resolution_x, sc.render.resolution_y, sc.cycles.samples)
    cam = scene.camera("top_camera")
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 2 * half
    scene.place(cam, np.eye(3), (0.0, 0.0, 800.0))
    sc.render.resolution_x = sc.render.resolution_y = px
    sc.cycles.samples = samples
    try:
        rgb = scene.render_exr(_tmp() / "top.exr")["rgba"][..., :3]
    finally:
        sc.render.resolution_x, sc.render.resolution_y, sc.cycles.samples = keep
        sc.camera = bpy.data.objects[scene.CAPTURE_CAMERA]
    return encode_srgb8(rgb)
