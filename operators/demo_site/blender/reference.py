"""The reference renderer: the truth scene rendered by Cycles from any viewpoint (imports bpy).

``render_reference`` opens ``truth/site.blend`` of a demo project and renders the real
world, the virtual palace, or both together ("mr": the palace standing in the real
world, with true shadows and occlusions — the "0 m grid" reference that evaluation
compares the pipeline's views against). Layouts:

- ``"cube"``: six S × S faces, (6, S, S, 3) colour and (6, S, S) depth, in the GL face
  order and per-face orientation of ``mrgrid.conventions`` (90° perspective renders
  oriented by ``cube_face_world_from_cam``, flipped by ``cube_face_from_blender_render``);
- ``"equirect"``: (S, 2S, 3) and (S, 2S), world-aligned (pano frame = world);
- ``"pinhole"``: a perspective view along ``direction`` with ``up`` and a horizontal
  field of view ``fov_deg``; ``size`` = (width, height).

Colour is linear scene-referred RGB float32 (no vehicle, no tone mapping); depth is the
radial distance in metres from ``position`` (``mrgrid.conventions`` depth), +inf for sky.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from pathlib import Path

import bpy
import numpy as np

from mrgrid.conventions import (
    SKY_DEPTH,
    cube_face_from_blender_render,
    cube_face_render_dirs_in_cam,
    cube_face_world_from_cam,
    equirect_world_from_cam,
    radial_from_planar,
)
from mrgrid.errors import InputError
from operators.demo_site.blender import scene

WHAT = ("real", "virtual", "mr")
LAYOUTS = ("cube", "equirect", "pinhole")
#: Cycles reports background depth as a huge finite value; anything beyond this is sky.
_SKY_Z = 1.0e8


def open_truth_scene(project_root: Path) -> None:
    """Load ``truth/site.blend`` of a demo project (unless it is the open file already)."""
    blend = (project_root / "truth" / "site.blend").resolve()
    if not blend.is_file():
        raise InputError(blend, "no truth scene (generate the project with `mrgrid demo-site`)")
    if Path(bpy.data.filepath or "/nonexistent").resolve() != blend:
        with scene.quiet():
            bpy.ops.wm.open_mainfile(filepath=str(blend), load_ui=False)
    bpy.context.preferences.filepaths.save_version = 0


def _show(what: str) -> None:
    bpy.data.collections[scene.REAL].hide_render = what == "virtual"
    bpy.data.collections[scene.VIRTUAL].hide_render = what == "real"


def look_at(direction, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``world_from_cam`` of a Blender camera looking along ``direction`` with ``up`` towards the image top."""
    fwd = np.asarray(direction, float)
    fwd = fwd / np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(up, float))
    if np.linalg.norm(right) < 1e-9:
        raise ValueError(f"{direction=} is parallel to {up=}")
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, fwd)
    return np.stack([right, cam_up, -fwd], axis=-1)


def _pinhole_dirs(width: int, height: int, fov: float) -> np.ndarray:
    """dirs_in_cam (H, W, 3) of a perspective render's pixel centres, row 0 = top."""
    tx = math.tan(fov / 2)
    ty = tx * height / width
    x = ((np.arange(width) + 0.5) / width * 2 - 1) * tx
    y = (1 - (np.arange(height) + 0.5) / height * 2) * ty
    gx, gy = np.meshgrid(x, y)
    return np.stack([gx, gy, -np.ones_like(gx)], -1)


def _depth(z: np.ndarray, dirs_in_cam: np.ndarray | None) -> np.ndarray:
    sky = z > _SKY_Z
    d = z.astype(np.float32) if dirs_in_cam is None else radial_from_planar(z, dirs_in_cam).astype(np.float32)
    d[sky] = SKY_DEPTH
    return d


def render_reference(project_root: str | Path, position, what: str = "mr", layout: str = "cube",
                     size: int | tuple[int, int] = 256, samples: int = 128, direction=(1.0, 0.0, 0.0),
                     up=(0.0, 0.0, 1.0), fov_deg: float = 90.0, denoise: bool = True,
                     threads: int | None = None, seed: int | None = None,
                     camera_sky: Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(rgb_linear float32, radial_depth float32) of the truth scene seen from ``position`` (ENU metres).

    ``seed``: Cycles' sampling seed (None keeps the scene's); two seeds give the render's own noise.
    ``camera_sky``: an equirect EXR that camera rays see instead of the world (the scene is still
    lit by the world), e.g. the sky without the sun's disc."""
    if what not in WHAT:
        raise ValueError(f"{what=} but expected one of {WHAT}")
    if layout not in LAYOUTS:
        raise ValueError(f"{layout=} but expected one of {LAYOUTS}")
    open_truth_scene(Path(project_root))
    with _camera_sky(camera_sky):
        return _render_reference(project_root, position, what, layout, size, samples, direction, up, fov_deg,
                                 denoise, threads, seed)


@contextlib.contextmanager
def _camera_sky(path: Path | None):
    """Within: camera rays that miss the scene see ``path`` (Light Path "Is Camera Ray" in the world)."""
    if path is None:
        yield
        return
    nt = bpy.context.scene.world.node_tree
    bg = next(n for n in nt.nodes if n.type == "BACKGROUND")
    old = bg.inputs["Color"].links[0].from_socket
    img = bpy.data.images.load(str(path), check_existing=False)
    img.colorspace_settings.name = "Linear Rec.709"
    added = [nt.nodes.new("ShaderNodeTexEnvironment"), nt.nodes.new("ShaderNodeLightPath"),
             nt.nodes.new("ShaderNodeMix")]
    env, light_path, mix = added
    env.image, env.interpolation = img, "Linear"
    mix.data_type = "RGBA"
    colour = {s.name: s for s in mix.inputs if s.type == "RGBA"}  # the float and vector sockets share the names
    nt.links.new(light_path.outputs["Is Camera Ray"], mix.inputs["Factor"])
    nt.links.new(old, colour["A"])
    nt.links.new(env.outputs["Color"], colour["B"])
    nt.links.new(next(s for s in mix.outputs if s.type == "RGBA"), bg.inputs["Color"])
    try:
        yield
    finally:
        nt.links.new(old, bg.inputs["Color"])
        for n in added:
            nt.nodes.remove(n)
        bpy.data.images.remove(img)


def _render_reference(project_root, position, what, layout, size, samples, direction, up, fov_deg, denoise,
                      threads, seed) -> tuple[np.ndarray, np.ndarray]:
    pos = np.asarray(position, float).reshape(3)
    _show(what)
    sc = bpy.context.scene
    sc.cycles.samples = int(samples)
    sc.cycles.use_denoising = bool(denoise)
    if seed is not None:
        sc.cycles.seed = int(seed)
    if threads is not None:
        sc.render.threads_mode, sc.render.threads = "FIXED", int(threads)
    bpy.context.view_layer.use_pass_z = True
    cam = scene.camera("reference_camera")
    with tempfile.TemporaryDirectory(prefix="mrgrid-ref-") as tmp:
        if layout == "equirect":
            h = int(size if np.isscalar(size) else size[1])
            sc.render.resolution_x, sc.render.resolution_y = 2 * h, h
            scene.set_equirect(cam)
            scene.place(cam, equirect_world_from_cam(), pos)
            r = scene.render_exr(Path(tmp) / "eq.exr")
            return r["rgba"][..., :3].copy(), _depth(r["z"], None)
        cam.data.type = "PERSP"
        cam.data.sensor_fit = "HORIZONTAL" if layout == "pinhole" else "AUTO"
        if layout == "pinhole":
            w, h = (int(size), int(size)) if np.isscalar(size) else (int(size[0]), int(size[1]))
            fov = math.radians(fov_deg)
            cam.data.angle = fov
            sc.render.resolution_x, sc.render.resolution_y = w, h
            scene.place(cam, look_at(direction, up), pos)
            r = scene.render_exr(Path(tmp) / "pin.exr")
            return r["rgba"][..., :3].copy(), _depth(r["z"], _pinhole_dirs(w, h, fov))
        s = int(size if np.isscalar(size) else size[0])
        cam.data.angle = math.pi / 2
        sc.render.resolution_x = sc.render.resolution_y = s
        dirs = cube_face_render_dirs_in_cam(s)
        rgb, depth = [], []
        for f, world_from_cam in enumerate(cube_face_world_from_cam()):
            scene.place(cam, world_from_cam, pos)
            r = scene.render_exr(Path(tmp) / f"face{f}.exr")
            rgb.append(cube_face_from_blender_render(r["rgba"][..., :3]))
            depth.append(cube_face_from_blender_render(_depth(r["z"], dirs)))
        return np.stack(rgb), np.stack(depth)


def render_capture_again(project_root: str | Path, index: int) -> np.ndarray:
    """Capture ``index`` rendered again from ``truth/site.blend`` and ``truth/poses.json``: sRGB uint8 (H, W, 3).

    For checking determinism: it should equal ``inputs/captures/c<index>.png``.
    """
    import json

    from mrgrid.poses import PoseSet
    from operators.demo_site.blender import capture

    root = Path(project_root)
    open_truth_scene(root)
    _show("real")
    site = json.loads((root / "truth" / "site.json").read_text(encoding="utf-8"))
    o = site["options"]
    sc = bpy.context.scene
    scene.configure_render(o["samples"], o["threads"], o["seed"], o["width"], o["height"])
    pose = PoseSet.read(root / "truth" / "poses.json").panoramas[index]
    lin = capture.render_linear_capture(pose.rotation, pose.centre, f"again{index}")
    sc.camera = bpy.data.objects[scene.CAPTURE_CAMERA]
    stops = capture.auto_stops(lin, o.get("exposure_percentile", 95.0)) if o.get("auto_exposure", False) else 0.0
    return capture.finish_capture(lin, o["mask_elevation_deg"], stops)
