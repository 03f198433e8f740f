"""Live objects in the web viewer (docs/live-objects.md) against the desktop viewer.

A synthetic dataset with a sun in ``lighting.json`` and a ``live.json`` placing an animated
box (node animation, ``slide``) and a skinned two-bone strip (``bend``) on a path: the
desktop viewer (EGL) and the web viewer (headless Chromium) draw it at the same cameras and
scene time; they agree to mean |Δ| ≤ 1.5 codes and p99 ≤ 8 over the image, and to a mean
≤ 3 codes over the pixels the live objects and their shadows change. Also: the files reach
the browser through ``mrgrid serve`` and ``export-web``, a dataset without ``live.json``
draws no live objects, and a broken one is a console warning, not a failure.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mrgrid.grid import GridSpec
from online_viewer.camera import Camera
from tests.helpers.synth_dataset import SynthScene, make_dataset
from tests.helpers.synth_gltf import box_glb, two_bone_glb
from tests.test_web_viewer import browser  # noqa: F401 - the fixture (builds the bundle, finds Chromium)

pytestmark = pytest.mark.gl

W, H = 320, 180
GRID = GridSpec((0.0, 0.0), (20.0, 20.0), (3, 3), (50.0,))
SUN = ((0.0, -0.6, 0.8), (2.0, 2.0, 2.0))
T = 0.7
BOX_Y = float(SynthScene.for_grid(GRID).box_lo[1]) - 12.0
SCENE = {
    "format": "mrgrid-live", "version": 1,
    "models": {"box": "live/box.glb", "strip": "live/strip.glb"},
    "objects": [
        {"name": "crate", "model": "box", "animation": "slide", "position": [12.0, BOX_Y, 0.0], "heading_deg": 30.0},
        {"name": "strip", "model": "strip", "animation": "bend", "animation_speed": 0.8, "scale": 5.0,
         "path": {"points": [[24.0, 2.0, 0.5], [24.0, -10.0, 0.5], [34.0, -10.0, 0.5]], "speed_m_s": 2.0,
                  "loop": "pingpong", "start_s": 0.2}},
    ],
}
CAMS = [Camera.looking([18.0, 10.0, 50.0], heading_deg=190.0, pitch_deg=-70.0, fov_y_deg=50.0),  # in the grid
        Camera.looking([21.0, -1.0, 30.0], heading_deg=0.0, pitch_deg=-89.0, fov_y_deg=60.0)]  # straight down


def live_dataset(root, scene=SCENE):
    from mrgrid.dataset.io import read_manifest
    from mrgrid.dataset.lighting import Sun, write_lighting

    make_dataset(root, GRID, face_size=32)
    write_lighting(root, read_manifest(root / "manifest.json"), Sun(*SUN))
    (root / "live").mkdir()
    box_glb(root / "live" / "box.glb", size=(4.0, 6.0, 4.0), colour=(0.9, 0.1, 0.1, 1.0), slide_m=3.0)
    two_bone_glb(root / "live" / "strip.glb")
    if scene is not None:
        (root / "live.json").write_text(json.dumps(scene))
    return root


@pytest.fixture(scope="module")
def live_root(tmp_path_factory):
    return live_dataset(tmp_path_factory.mktemp("web-live") / "ds")


def desktop(root, cams, time_s, live=True):
    """The desktop viewer's frames of ``cams`` at scene time ``time_s`` (EGL), every neighbour resident."""
    from online_viewer.dataset import ViewerDataset
    from online_viewer.gl import offscreen_target, read_rgb
    from online_viewer.headless import create_context
    from online_viewer.options import ViewerOptions
    from online_viewer.renderer import Renderer

    ctx = create_context()
    r = Renderer(ctx, ViewerDataset.open(root), ViewerOptions(width=W, height=H, live=live))
    t = offscreen_target(ctx, (W, H))
    out = []
    try:
        for cam in cams:
            r.render(cam, t, time_s=time_s)
            r.cache.wait_idle()
            r.render(cam, t, time_s=time_s)
            out.append(read_rgb(t))
    finally:
        r.release()
        t.release()
        ctx.release()
    return out


def web(root, cams, time_s):
    """The web viewer's frames of ``cams`` at scene time ``time_s``; (frames, what ``ready`` said, console)."""
    from online_viewer.web_browser import web_session

    out = []
    with web_session(root) as s:
        ready = s.open(W, H)
        s.eval("t => window.mrgrid.setTime(t)", time_s)
        for cam in cams:
            h, p, r = cam.hpr_deg()
            s.pose(cam.position, h, p, r, cam.fov_y_deg)
            s.settle()
            out.append(s.pixels())
        assert not s.messages(), s.messages()
        console = list(s.console)
    return out, ready, console


def test_live_objects_agree_with_the_desktop_viewer(browser, live_root):  # noqa: F811
    with_live = desktop(live_root, CAMS, T)
    without = desktop(live_root, CAMS, T, live=False)
    frames, ready, console = web(live_root, CAMS, T)
    assert ready["live"] == {"objects": 2, "models": ["box", "strip"], "sun": True}
    assert not [c for c in console if c.startswith(("warning", "error", "pageerror"))], console
    for a, base, b in zip(with_live, without, frames, strict=True):
        d = np.abs(a.astype(int) - b.astype(int))
        live = np.abs(a.astype(int) - base.astype(int)).max(axis=-1) > 0
        mean, p99, live_mean = float(d.mean()), float(np.percentile(d, 99)), float(d[live].mean())
        print(f"mean |Δ| {mean:.3f}, p99 {p99:.1f}, live pixels {int(live.sum())}: mean {live_mean:.3f}")
        assert live.sum() > 300  # the objects and their shadows are in view
        assert mean <= 1.5 and p99 <= 8 and live_mean <= 3


def spline_glb(path):
    """Two mesh nodes of one indexed (uint16) mesh without normals: a hierarchy whose root has a
    STEP scale and whose child a CUBICSPLINE translation and rotation (``wave``), and a root
    with a fixed matrix."""
    import pygltflib as g

    from tests.helpers.synth_gltf import _doc

    q = [[0, 0, 0, 1], [0, np.sin(0.4), 0, np.cos(0.4)], [np.sin(0.7), 0, 0, np.cos(0.7)]]
    rot = np.array([[np.array(v) * 0.3, v, np.array(v) * -0.2] for v in q], np.float32).reshape(-1, 4)
    move = np.array([[[0.5, 0, 0], [0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 2, 0], [0, 0, 2]],
                     [[1, 1, 1], [0, 1, 3], [0, 0, 0]]], np.float32).reshape(-1, 3)
    arrays = [(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], np.float32), g.FLOAT, "VEC3", g.ARRAY_BUFFER),
              (np.array([0, 1, 2, 2, 1, 3], np.uint16), g.UNSIGNED_SHORT, "SCALAR", g.ELEMENT_ARRAY_BUFFER),
              (np.array([0.0, 1.0, 2.0], np.float32), g.FLOAT, "SCALAR", None), (rot, g.FLOAT, "VEC4", None),
              (move, g.FLOAT, "VEC3", None), (np.array([0.0, 0.5, 1.2], np.float32), g.FLOAT, "SCALAR", None),
              (np.array([[1, 1, 1], [1.5, 1, 1], [1, 2, 1]], np.float32), g.FLOAT, "VEC3", None)]
    doc = _doc(arrays)
    doc.meshes = [g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0), indices=1)])]
    fixed = np.array([[0, -1, 0, 2], [1, 0, 0, 0], [0, 0, 2, 1], [0, 0, 0, 1.0]])
    doc.nodes = [g.Node(name="base", translation=[1.0, 0.0, 0.0], children=[1]), g.Node(name="arm", mesh=0),
                 g.Node(name="fixed", mesh=0, matrix=fixed.T.reshape(-1).tolist())]
    doc.scenes, doc.scene = [g.Scene(nodes=[0, 2])], 0
    smp = [g.AnimationSampler(input=2, output=3, interpolation="CUBICSPLINE"),
           g.AnimationSampler(input=2, output=4, interpolation="CUBICSPLINE"),
           g.AnimationSampler(input=5, output=6, interpolation="STEP")]
    ch = [g.AnimationChannel(sampler=k, target=g.AnimationChannelTarget(node=n, path=p))
          for k, (n, p) in enumerate([(1, "rotation"), (1, "translation"), (0, "scale")])]
    doc.animations = [g.Animation(name="wave", samplers=smp, channels=ch)]
    doc.save_binary(str(path))
    return path


def test_the_web_viewer_places_and_poses_as_the_desktop(browser, tmp_path):  # noqa: F811
    """Paths (cycle, pingpong, once), headings, scale and the animation clock; STEP, LINEAR,
    CUBICSPLINE, slerp, the hierarchy, a fixed matrix and skinning: the world-space vertices."""
    from online_viewer.live.gltf import load_model
    from online_viewer.live.pose import pose
    from online_viewer.live.scene import read_scene
    from online_viewer.web_browser import web_session

    scene = {**SCENE, "models": {**SCENE["models"], "spline": "live/spline.glb"}, "objects": [
        *SCENE["objects"],
        {"model": "spline", "animation": "wave", "animation_speed": 1.3, "position": [3.0, 4.0, 5.0], "heading_deg": 250.0,
         "scale": 2.0},
        {"model": "box", "animation": "slide", "path": {"points": [[0, 0, 0], [10, 0, 1], [10, 10, 0]], "speed_m_s": 3.0,
                                                          "loop": "cycle", "start_s": 0.5}},
        {"model": "strip", "path": {"points": [[0, 0, 0], [5, 5, 0]], "speed_m_s": 1.5, "loop": "once"}},
    ]}
    root = live_dataset(tmp_path / "ds", scene)
    spline_glb(root / "live" / "spline.glb")
    live = read_scene(root / "live.json")
    models = {name: load_model(live.model_path(name)) for name in live.models}
    times = [0.0, 0.35, 0.9, 1.7, 3.3, 7.1, 12.9]
    with web_session(root) as s:
        s.open(W, H)
        got = [s.eval("t => window.mrgrid.livePositions(t)", t) for t in times]
        s.open(W, H, auto=1, time=5)  # the frame loop: the scene clock runs from ?time=
        s.page.wait_for_function("window.mrgrid.app.viewer.liveTime > 5.3")
        assert not s.messages(), s.messages()
    for t, objects in zip(times, got, strict=True):
        for o, pts in zip(live.objects, objects, strict=True):
            world, at = o.placement(t)
            model = models[o.model]
            local = np.concatenate([p.positions for p in pose(model, model.animation(o.animation), at)]).astype(float)
            want = local @ world[:3, :3].T + world[:3, 3]
            assert np.allclose(np.array(pts), want, atol=1e-5), (t, o.name)


def textured_glb(path):
    """A 10 m square (glTF XZ plane, facing +Y: up in ENU) textured red in the image's top half,
    blue in its bottom half; uv v = 0 (the image's top, glTF's convention) at glTF −Z (north)."""
    import io

    import pygltflib as g
    from PIL import Image

    from tests.helpers.synth_gltf import _doc

    img = np.zeros((8, 8, 3), np.uint8)
    img[:4] = (230, 20, 20)
    img[4:] = (20, 20, 230)
    png = io.BytesIO()
    Image.fromarray(img).save(png, format="PNG")
    arrays = [(np.array([[-5, 0, -5], [5, 0, -5], [-5, 0, 5], [5, 0, 5]], np.float32), g.FLOAT, "VEC3", g.ARRAY_BUFFER),
              (np.tile(np.array([0, 1, 0], np.float32), (4, 1)), g.FLOAT, "VEC3", g.ARRAY_BUFFER),
              (np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float32), g.FLOAT, "VEC2", g.ARRAY_BUFFER),
              (np.array([0, 2, 1, 1, 2, 3], np.uint32), g.UNSIGNED_INT, "SCALAR", g.ELEMENT_ARRAY_BUFFER),
              (np.frombuffer(png.getvalue(), np.uint8), g.UNSIGNED_BYTE, "SCALAR", None)]
    doc = _doc(arrays)
    doc.meshes = [g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0, NORMAL=1, TEXCOORD_0=2),
                                                 indices=3, material=0)])]
    doc.images = [g.Image(bufferView=4, mimeType="image/png")]
    doc.textures = [g.Texture(source=0)]
    doc.materials = [g.Material(pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorTexture=g.TextureInfo(index=0)))]
    doc.nodes = [g.Node(mesh=0)]
    doc.scenes, doc.scene = [g.Scene(nodes=[0])], 0
    doc.save_binary(str(path))
    return path


def test_a_base_colour_texture_follows_gltfs_uv_convention(browser, tmp_path):  # noqa: F811
    root = live_dataset(tmp_path / "ds", {"format": "mrgrid-live", "version": 1, "models": {"tile": "live/tile.glb"},
                                          "objects": [{"model": "tile", "position": [21.0, -1.0, 0.3]}]})
    textured_glb(root / "live" / "tile.glb")
    frame = web(root, CAMS[1:], 0.0)[0][0].astype(int)
    tile = np.abs(frame - desktop(root, CAMS[1:], 0.0, live=False)[0]).max(axis=-1) > 30
    red, blue = tile & (frame[..., 0] > frame[..., 2] + 60), tile & (frame[..., 2] > frame[..., 0] + 60)
    rows = np.arange(H)[:, None].repeat(W, 1)
    assert red.sum() > 500 and blue.sum() > 500
    assert rows[red].mean() < rows[blue].mean() - 20  # red (v < 0.5) to the north: the image's top
    on_desktop = desktop(root, CAMS[1:], 0.0)[0].astype(int)  # the desktop viewer follows the same convention
    assert np.abs(on_desktop[tile] - frame[tile]).mean() <= 3


def test_serve_and_export_ship_the_live_files(live_root, tmp_path):
    from online_viewer.web_export import export_web, live_files

    want = ["lighting.json", "live.json", "live/box.glb", "live/strip.glb"]
    assert live_files(live_root) == want
    out = export_web(live_root, tmp_path / "site", assets=_fake_assets(tmp_path))
    assert all((out / "data" / p).read_bytes() == (live_root / p).read_bytes() for p in want)
    assert live_files(live_dataset(tmp_path / "plain", scene=None)) == ["lighting.json"]


def _fake_assets(tmp_path):
    assets = tmp_path / "assets"
    assets.mkdir()
    (assets / "index.html").write_text("<!doctype html>")
    return assets


def test_without_or_with_a_broken_live_json_the_frame_is_as_before(browser, live_root, tmp_path):  # noqa: F811
    plain = live_dataset(tmp_path / "plain", scene=None)
    base = desktop(plain, CAMS[:1], T, live=False)[0]
    frames, ready, _ = web(plain, CAMS[:1], T)
    assert ready["live"] is None
    assert np.abs(frames[0].astype(int) - base.astype(int)).mean() <= 1.5
    broken = tmp_path / "broken"
    shutil.copytree(live_root, broken)
    (broken / "live.json").write_text(json.dumps({**SCENE, "models": {**SCENE["models"], "box": "live/nothing.glb"}}))
    frames_b, ready, console = web(broken, CAMS[:1], T)
    assert ready["live"] is None
    assert any("live objects: " in c and "nothing.glb" in c for c in console if c.startswith("warning")), console
    assert np.array_equal(frames_b[0], frames[0])


@pytest.mark.blender
def test_the_demo_sites_walkers_and_cart_agree_with_the_desktop_viewer(browser, tiny_demo_run):  # noqa: F811
    """The tiny demo's Blender-made GLBs (skinned walkers, a cart with rolling wheels), each seen
    from 7 m behind and above at t = 7.5 s."""
    import math

    from online_viewer.live.scene import read_scene

    online = tiny_demo_run.project / "online"
    objects = read_scene(online / "live.json").objects
    cams = [Camera.looking(o.position_heading(7.5)[0] + [0.0, -7.0, 3.5], 0.0, -math.degrees(math.atan2(2.6, 7.0)),
                           fov_y_deg=40.0) for o in (objects[0], objects[1], objects[-1])]
    with_live, without = desktop(online, cams, 7.5), desktop(online, cams, 7.5, live=False)
    for a, base, b in zip(with_live, without, web(online, cams, 7.5)[0], strict=True):
        d = np.abs(a.astype(int) - b.astype(int))
        live = np.abs(a.astype(int) - base.astype(int)).max(axis=-1) > 0
        print(f"mean |Δ| {d.mean():.3f}, p99 {np.percentile(d, 99):.1f}, live pixels {live.sum()}: mean {d[live].mean():.3f}")
        assert live.sum() > 150 and d.mean() <= 1.5 and np.percentile(d, 99) <= 8 and d[live].mean() <= 3
