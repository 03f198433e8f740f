"""Blender/Cycles proves the conventions: renders whose emission codes the view direction.

Scene: the camera at the centre of a closed cube room (walls at +-ROOM_HALF metres);
the walls and the world emit their own view direction (-Incoming), so every pixel's
colour is the world direction Cycles traced through the pixel centre (1 sample, pixel
filter width 0.01).  One equirect render (panoramic camera, ``equirect_world_from_cam``)
and six 90-degree face renders (``cube_face_world_from_cam``) are compared with the
module; the Z pass is compared with the room's analytic depth.  A second scene lights
the faces with an Environment Texture whose texels code their own (col, row).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import mrgrid.conventions as mc

pytestmark = pytest.mark.blender

ROOM_HALF = 2.0
EQ_W, EQ_H = 128, 64
FACE = 32
ENV_W, ENV_H = 64, 32
MAX_MEAN_ERROR_TEXELS = 0.25


def _direction_emitter(nodes, links):
    geo = nodes.new("ShaderNodeNewGeometry")
    neg = nodes.new("ShaderNodeVectorMath")
    neg.operation = "SCALE"
    neg.inputs["Scale"].default_value = -1.0
    links.new(geo.outputs["Incoming"], neg.inputs[0])
    return neg.outputs["Vector"]


def _build_scene(bpy):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01
    scene.cycles.max_bounces = 0
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.render.resolution_percentage = 100
    scene.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.image_settings.color_depth = "32"
    scene.view_layers[0].use_pass_z = True

    world = bpy.data.worlds.new("direction_world")
    scene.world = world
    nt = world.node_tree
    nt.nodes.clear()
    bg = nt.nodes.new("ShaderNodeBackground")
    nt.links.new(_direction_emitter(nt.nodes, nt.links), bg.inputs["Color"])
    out = nt.nodes.new("ShaderNodeOutputWorld")
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])

    mat = bpy.data.materials.new("direction_emission")
    mt = mat.node_tree
    mt.nodes.clear()
    em = mt.nodes.new("ShaderNodeEmission")
    mt.links.new(_direction_emitter(mt.nodes, mt.links), em.inputs["Color"])
    mout = mt.nodes.new("ShaderNodeOutputMaterial")
    mt.links.new(em.outputs["Emission"], mout.inputs["Surface"])
    bpy.ops.mesh.primitive_cube_add(size=2 * ROOM_HALF, location=(0, 0, 0))
    room = bpy.context.active_object
    room.name = "room"
    room.data.materials.append(mat)

    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    return scene, cam, room


def _render(bpy, scene, path: Path) -> dict[str, np.ndarray]:
    """Render to a multilayer EXR; return {'rgba': (H,W,4), 'z': (H,W)}, row 0 = top."""
    import OpenEXR

    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    # Blender 5.0 writes multilayer EXR as multi-part files: one part per pass.
    channels = {}
    with OpenEXR.File(str(path)) as exr:
        for part in exr.parts:
            channels.update({k: np.array(v.pixels) for k, v in part.channels.items()})
    return {"rgba": channels["ViewLayer.Combined"], "z": channels["ViewLayer.Depth.Z"]}


def _set_camera(cam, world_from_cam):
    from mathutils import Matrix

    cam.matrix_world = Matrix(np.asarray(world_from_cam).tolist()).to_4x4()


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _room_radial(dirs_in_world: np.ndarray) -> np.ndarray:
    return ROOM_HALF / np.abs(dirs_in_world).max(axis=-1)


def _report(record_property, name: str, value: str) -> None:
    print(f"{name}: {value}")
    record_property(name, value)


@pytest.fixture(scope="module")
def blender(tmp_path_factory):
    bpy = pytest.importorskip("bpy")
    scene, cam, room = _build_scene(bpy)
    out = tmp_path_factory.mktemp("conventions_renders")
    print(f"renders under {out}")
    return bpy, scene, cam, room, out


@pytest.fixture(scope="module")
def face_renders(blender):
    bpy, scene, cam, room, out = blender
    room.hide_render = False
    cam.data.type = "PERSP"
    cam.data.angle = math.pi / 2
    cam.data.sensor_fit = "AUTO"
    scene.render.resolution_x = scene.render.resolution_y = FACE
    renders = []
    for f, world_from_cam in enumerate(mc.cube_face_world_from_cam()):
        _set_camera(cam, world_from_cam)
        renders.append(_render(bpy, scene, out / f"face{f}.exr"))
    return renders


def test_equirect_camera_matches_module(blender, record_property):
    bpy, scene, cam, room, out = blender
    room.hide_render = False
    cam.data.type = "PANO"
    cam.data.panorama_type = "EQUIRECTANGULAR"
    scene.render.resolution_x, scene.render.resolution_y = EQ_W, EQ_H
    _set_camera(cam, mc.equirect_world_from_cam())
    r = _render(bpy, scene, out / "equirect.exr")
    expected = mc.equirect_dirs(EQ_W, EQ_H)
    err = _angles(r["rgba"][..., :3].astype(np.float64), expected) / (2 * math.pi / EQ_W)
    _report(
        record_property,
        "equirect_direction_error_texels",
        f"mean {err.mean():.5f}, max {err.max():.5f}",
    )
    assert err.mean() <= MAX_MEAN_ERROR_TEXELS
    assert err.max() <= 1.0
    # Known directions: the centre pixel looks east, the top row at the zenith.
    assert r["rgba"][EQ_H // 2, EQ_W // 2, 0] > 0.99 and r["rgba"][0, :, 2].min() > 0.99
    # The panoramic camera's Z pass is radial: it equals the room's analytic distance.
    rel = np.abs(r["z"] / _room_radial(expected) - 1)
    _report(record_property, "equirect_zpass_vs_radial_rel_error", f"max {rel.max():.2e}")
    assert rel.max() < 1e-3


def test_cube_faces_match_module(face_renders, record_property):
    expected = mc.cube_dirs(FACE)
    errors = []
    for f, r in enumerate(face_renders):
        got = mc.cube_face_from_blender_render(r["rgba"][..., :3]).astype(np.float64)
        errors.append(_angles(got, expected[f]) / (math.pi / 2 / FACE))
    err = np.stack(errors)
    per_face = ", ".join(
        f"{n} {e.mean():.5f}" for n, e in zip(mc.CUBE_FACE_NAMES, err, strict=True)
    )
    _report(
        record_property,
        "face_direction_error_texels",
        f"mean {err.mean():.5f}, max {err.max():.5f} ({per_face})",
    )
    assert err.mean() <= MAX_MEAN_ERROR_TEXELS
    assert err.max() <= 1.0


def test_perspective_zpass_is_planar(face_renders, record_property):
    dirs_in_cam = mc.cube_face_render_dirs_in_cam(FACE)
    worst_planar = worst_radial = 0.0
    for f, r in enumerate(face_renders):
        # each face sees exactly the wall facing it, at planar distance ROOM_HALF
        worst_planar = max(worst_planar, np.abs(r["z"] - ROOM_HALF).max())
        radial = mc.cube_face_from_blender_render(mc.radial_from_planar(r["z"], dirs_in_cam))
        analytic = _room_radial(mc.cube_dirs(FACE)[f])
        worst_radial = max(worst_radial, np.abs(radial / analytic - 1).max())
    _report(
        record_property,
        "face_zpass",
        f"max |Z - planar| {worst_planar:.2e} m; radial_from_planar rel error {worst_radial:.2e}",
    )
    assert worst_planar < 1e-3 * ROOM_HALF
    assert worst_radial < 1e-3


def test_environment_texture_matches_module(blender, record_property):
    bpy, scene, cam, room, out = blender
    room.hide_render = True
    code = np.zeros((ENV_H, ENV_W, 4), np.float32)  # row 0 = top row of the file
    code[..., 0] = np.arange(ENV_W)[None, :]
    code[..., 1] = np.arange(ENV_H)[:, None]
    code[..., 3] = 1
    img = bpy.data.images.new("code", ENV_W, ENV_H, alpha=True, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(code[::-1].ravel())  # Blender images are stored bottom row first
    img.filepath_raw = str(out / "env_code.exr")
    img.file_format = "OPEN_EXR"
    img.save()
    nt = scene.world.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    env.interpolation = "Closest"
    nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])

    cam.data.type = "PERSP"
    cam.data.angle = math.pi / 2
    scene.render.resolution_x = scene.render.resolution_y = FACE
    expected = mc.sample_equirect(code[..., :2], mc.cube_dirs(FACE), "nearest")
    got = []
    for f, world_from_cam in enumerate(mc.cube_face_world_from_cam()):
        _set_camera(cam, world_from_cam)
        r = _render(bpy, scene, out / f"env_face{f}.exr")
        got.append(mc.cube_face_from_blender_render(r["rgba"][..., :2]))
        background_z = float(np.median(r["z"]))
    got = np.round(np.stack(got)).astype(int)
    exact = np.all(got == expected.astype(int), axis=-1)
    # Face diagonals (|d_x| = |d_y|) fall exactly on texel boundaries: ties either way.
    px = mc.equirect_px_from_dirs(mc.cube_dirs(FACE), ENV_W, ENV_H)
    on_boundary = np.any(np.abs(px - np.round(px)) < 1e-4, axis=-1)
    _report(
        record_property,
        "environment_texture_texel_agreement",
        f"{exact.sum()}/{exact.size} face pixels read the module's equirect texel "
        f"({100 * exact.mean():.2f} %), {(~exact & on_boundary).sum()} mismatches on "
        f"exact texel boundaries, {(~exact & ~on_boundary).sum()} others; "
        f"background Z pass = {background_z:.3g}",
    )
    assert exact.mean() >= 0.99
    assert not np.any(~exact & ~on_boundary)
