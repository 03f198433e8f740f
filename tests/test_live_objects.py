"""Live objects (docs/live-objects.md): irradiance probes, glTF loading, animation and skinning,
the scene file, and — on the GPU (EGL) — objects drawn into the IBR frame: hidden behind the
proxy mesh, lit by the probe and the sun, and casting the shadow-catcher factor on the ground."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mrgrid.conventions.cube import cube_dirs
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.irradiance import irradiance, project_cube, shadow_factor
from online_viewer.live.gltf import load_model
from online_viewer.live.pose import pose
from online_viewer.live.scene import parse_scene, snap_to_ground
from tests.helpers.synth_gltf import box_glb, two_bone_glb


def test_irradiance_of_known_skies():
    dirs = cube_dirs(32)
    uniform = np.ones((6, 32, 32, 3))
    for n in ([0, 0, 1], [1, 0, 0], [0.6, 0, -0.8]):
        assert irradiance(project_cube(uniform), np.array(n, float)) == pytest.approx([math.pi] * 3, rel=0.01)
    lobe = np.repeat(np.maximum(dirs[..., 2:3], 0.0), 3, axis=-1)  # L = max(0, z)
    sh = project_cube(lobe)
    assert irradiance(sh, np.array([0.0, 0, 1]))[0] == pytest.approx(2 * math.pi / 3, rel=0.03)
    assert irradiance(sh, np.array([0.0, 0, -1]))[0] == pytest.approx(0.0, abs=0.05)
    assert shadow_factor(np.array([1.0, 1, 1]), np.array([3.0, 3, 3]), 0.5)[0] == pytest.approx(0.4)


def test_a_box_model_loads_and_a_node_animation_moves_it(tmp_path):
    model = load_model(box_glb(tmp_path / "box.glb", size=(2, 3, 1), slide_m=4.0))
    anim = model.animation("slide")
    assert anim.duration == pytest.approx(2.0)
    at0, at_half = pose(model, anim, 0.0)[0], pose(model, anim, 0.5)[0]
    assert at0.positions.min(0) == pytest.approx([-1, 0, -0.5])
    assert at0.positions.max(0) == pytest.approx([1, 3, 0.5])
    assert (at_half.positions - at0.positions)[:, 0] == pytest.approx(2.0)  # LINEAR, half-way to 4 m
    assert pose(model, anim, 2.5)[0].positions[:, 0] == pytest.approx(pose(model, anim, 0.5)[0].positions[:, 0])
    with pytest.raises(InputError, match="no animation 'walk'"):
        model.animation("walk")


def test_linear_blend_skinning_follows_the_joints(tmp_path):
    model = load_model(two_bone_glb(tmp_path / "strip.glb"))
    anim = model.animation("bend")
    rest = pose(model, anim, 0.0)[0].positions
    assert rest[4] == pytest.approx([2, 0, 0], abs=1e-6)
    bent = pose(model, anim, 0.999999)[0].positions  # the tip turned 90° about +Y
    assert bent[4] == pytest.approx([1, 0, -1], abs=1e-4)
    assert bent[2] == pytest.approx([1, 0, 0], abs=1e-4)  # the joint itself stays
    half = pose(model, anim, 0.5)[0].positions  # slerp: 45°
    c = math.cos(math.pi / 4)
    assert half[4] == pytest.approx([1 + c, 0, -c], abs=1e-4)


def _scene(objects):
    return {"format": "mrgrid-live", "version": 1, "models": {"box": "box.glb"}, "objects": objects}


def test_scene_paths_loops_and_headings():
    scene = parse_scene(_scene([
        {"model": "box", "path": {"points": [[0, 0, 0], [10, 0, 0]], "speed_m_s": 2, "loop": "pingpong"}},
        {"model": "box", "path": {"points": [[0, 0, 0], [10, 0, 0], [10, 10, 0]], "speed_m_s": 1, "loop": "cycle",
                                  "start_s": 5}},
        {"model": "box", "position": [3, 4, 5], "heading_deg": 90, "scale": 2},
    ]), "live.json")
    ping, cyc, fixed = scene.objects
    pos, heading = ping.position_heading(2.5)
    assert pos == pytest.approx([5, 0, 0]) and heading == pytest.approx(90.0)  # faces east going east
    pos, heading = ping.position_heading(7.5)
    assert pos == pytest.approx([5, 0, 0]) and heading == pytest.approx(270.0)  # on its way back
    assert cyc.position_heading(0.0)[0] == pytest.approx([0, 0, 0])  # waits until start_s
    assert cyc.position_heading(5 + 15)[0] == pytest.approx([10, 5, 0])
    total = 20 + math.hypot(10, 10)
    assert cyc.position_heading(5 + total + 3)[0] == pytest.approx([3, 0, 0])
    world, _ = fixed.placement(0.0)
    # glTF +Z (the model's front) → ENU −Y, turned 90° anticlockwise → east; scaled 2, placed at (3, 4, 5)
    assert (world @ [0, 0, 1, 1])[:3] == pytest.approx([3 + 2, 4, 5])
    assert (world @ [0, 1, 0, 1])[:3] == pytest.approx([3, 4, 7])  # glTF up is ENU up


@pytest.mark.parametrize("bad, match", [
    ({"format": "x"}, "not a live scene"),
    ({**_scene([]), "version": 2}, "version 2"),
    (_scene([{"model": "car", "position": [0, 0, 0]}]), r"objects\[0\].model"),
    (_scene([{"model": "box"}]), "needs a 'position' or a 'path'"),
    (_scene([{"model": "box", "path": {"points": [[0, 0, 0]]}}]), r"path.points"),
    (_scene([{"model": "box", "path": {"points": [[0, 0, 0], [1, 0, 0]], "loop": "spin"}}]), "loop"),
    (_scene([{"model": "box", "position": [0, 0, 0], "scale": 0}]), "scale"),
])
def test_bad_scene_files_name_the_field(bad, match):
    with pytest.raises(InputError, match=match) as err:
        parse_scene(bad, "/data/live.json")
    assert "/data/live.json" in str(err.value)


def test_snap_to_ground_drops_points_onto_the_mesh():
    verts = np.array([[0, 0, 1.0], [10, 0, 1.0], [0, 10, 3.0], [10, 10, 3.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    out = snap_to_ground(np.array([[5.0, 5, 0], [2, 8, 50], [20, 20, 7]]), verts, faces)
    assert out[:, 2] == pytest.approx([2.0, 2.6, 7.0])


# ---------------------------------------------------------------- on the GPU
GRID = GridSpec((0.0, 0.0), (20.0, 20.0), (3, 3), (50.0,))
W, H = 240, 160
SUN = {"direction": [0.0, -0.6, 0.8], "irradiance_rgb": [2.0, 2.0, 2.0], "source": "test"}


@pytest.fixture(scope="module")
def ctx(egl_ctx):
    return egl_ctx


@pytest.fixture(scope="module")
def live_ds(tmp_path_factory):
    from mrgrid.dataset.io import read_manifest
    from mrgrid.dataset.lighting import Sun, write_lighting
    from tests.helpers.synth_dataset import make_dataset

    root = tmp_path_factory.mktemp("live") / "ds"
    make_dataset(root, GRID, face_size=32)
    write_lighting(root, read_manifest(root / "manifest.json"), Sun(tuple(SUN["direction"]), tuple(SUN["irradiance_rgb"])))
    (root / "live").mkdir()
    box_glb(root / "live" / "box.glb", size=(4, 6, 4), colour=(0.9, 0.1, 0.1, 1))
    return root


def _render(ctx, root, objects, cam, live=True):
    from online_viewer.dataset import ViewerDataset
    from online_viewer.gl import offscreen_target, read_rgb
    from online_viewer.options import ViewerOptions
    from online_viewer.renderer import Renderer

    (root / "live.json").write_text(json.dumps({"format": "mrgrid-live", "version": 1,
                                                "models": {"box": "live/box.glb"}, "objects": objects}))
    r = Renderer(ctx, ViewerDataset.open(root), ViewerOptions(width=W, height=H, live=live))
    target = offscreen_target(ctx, (W, H))
    r.render(cam, target, time_s=0.0)
    img = read_rgb(target).astype(float)
    probe = r.live.frame_probe(r.frame.blend, r.variant) if r.live is not None else None
    r.release()
    return img, probe


def test_a_live_object_is_drawn_lit_and_hidden_behind_the_proxy_mesh(ctx, live_ds):
    from online_viewer.camera import Camera
    from tests.helpers.synth_dataset import SynthScene

    box = SynthScene.for_grid(GRID)
    cam = Camera.looking([20.0, -40.0, 8.0], heading_deg=0.0, pitch_deg=-8.0, fov_y_deg=50.0)
    base, _ = _render(ctx, live_ds, [], cam, live=False)
    in_front, _ = _render(ctx, live_ds, [{"model": "box", "position": [20.0, box.box_lo[1] - 12.0, 0.0]}], cam)
    changed = np.abs(in_front - base).max(axis=-1) > 8
    assert changed.sum() > 150  # the red box (and its shadow)
    red = in_front[changed]
    assert (red[:, 0] > red[:, 1] + 30).sum() > 100
    behind, _ = _render(ctx, live_ds, [{"model": "box", "position": [20.0, box.box_hi[1] + 5.0, 0.0]}], cam)
    assert np.abs(behind - base).max() <= 2  # the building hides it and its shadow


def test_a_live_objects_shadow_keeps_the_shadow_catchers_factor(ctx, live_ds):
    from online_viewer.camera import Camera

    cam = Camera.looking([20.0, -12.0, 30.0], heading_deg=0.0, pitch_deg=-89.0, fov_y_deg=60.0)
    obj = [{"model": "box", "position": [20.0, -14.0, 0.0]}]  # the sun is south and high: the shadow falls north
    base, _ = _render(ctx, live_ds, [], cam, live=False)
    lit, probe = _render(ctx, live_ds, obj, cam)
    ratio = (lit / np.maximum(base, 1)) ** 2  # gamma-2 framebuffer: codes² ∝ light
    shade = (np.abs(lit - base).max(axis=-1) > 8) & (lit[..., 0] < base[..., 0])
    assert shade.sum() > 100
    n = np.array([0.0, 0, 1])
    want = shadow_factor(irradiance(probe, n), np.array(SUN["irradiance_rgb"]), float(np.dot(n, SUN["direction"])))
    got = np.median(ratio[shade], axis=0)
    assert got == pytest.approx(want, rel=0.08)


# ------------------------------------------------------------- the package step
def test_package_writes_lighting_and_the_live_scene_snapped_to_the_mesh(tmp_path):
    from mrgrid.dataset.lighting import read_lighting
    from mrgrid.progress import Progress
    from operators.package.options import PackageOptions
    from operators.package.step import package_status, run_package
    from operators.simplify.options import SimplifyOptions
    from operators.simplify.step import run_simplify
    from tests.helpers.synth_views import make_project

    project = make_project(tmp_path / "p", face_size=16)
    run_simplify(project, SimplifyOptions(target_triangles=400, error_samples=200), Progress.silent())
    live = project.path("live")
    live.mkdir(parents=True, exist_ok=True)
    box_glb(live / "box.glb", slide_m=2.0)
    scene = _scene([{"name": "b", "model": "box", "animation": "slide", "snap_to_ground": True,
                     "path": {"points": [[1.0, 2.0, 40.0], [6.0, 2.0, 40.0]]}}])
    (live / "scene.json").write_text(json.dumps(scene))
    run_package(project, PackageOptions(), Progress.silent())
    out = project.path("online")
    lighting = read_lighting(out / "lighting.json")
    assert len(lighting.probes["mr"]) == len(read_manifest_points(out)) and all(p is not None for p in lighting.probes["mr"])
    assert lighting.probe("mr", 0)[0].min() > 0  # band 0: the mean radiance, positive
    assert lighting.probe("mr", -1) is None and lighting.probe("mr", len(lighting.probes["mr"])) is None
    written = json.loads((out / "live.json").read_text())
    assert written["models"] == {"box": "live/box.glb"} and (out / "live" / "box.glb").is_file()
    pts = np.array(written["objects"][0]["path"]["points"])
    assert "snap_to_ground" not in written["objects"][0]
    assert np.all(np.abs(pts[:, 2]) < 5.0)  # dropped from 40 m onto the synthetic ground
    assert package_status(project, PackageOptions()).complete
    scene["objects"][0]["animation"] = "walk"
    (live / "scene.json").write_text(json.dumps(scene))
    assert not package_status(project, PackageOptions()).complete  # the scene changed
    with pytest.raises(InputError, match="no animation 'walk'") as err:
        run_package(project, PackageOptions(), Progress.silent())
    assert "box.glb" in str(err.value)


def read_manifest_points(out):
    from mrgrid.dataset.io import read_manifest

    return read_manifest(out / "manifest.json").points


def test_check_dataset_names_a_broken_live_scene_or_lighting_file(live_ds, tmp_path):
    import shutil

    from mrgrid.dataset import check_dataset

    ds = tmp_path / "ds"
    shutil.copytree(live_ds, ds)
    (ds / "live.json").write_text(json.dumps(_scene([{"model": "box", "animation": "walk", "position": [0, 0, 0]}])
                                             | {"models": {"box": "live/box.glb"}}))
    issues = check_dataset(ds).issues
    assert any("no animation 'walk'" in i.message and "box.glb" in i.source for i in issues), issues
    lighting = json.loads((ds / "lighting.json").read_text())
    lighting["variants"]["mr"] = lighting["variants"]["mr"][:3]
    (ds / "lighting.json").write_text(json.dumps(lighting))
    assert any(i.field == "variants.mr" and "3 probes" in i.message for i in check_dataset(ds).issues)
