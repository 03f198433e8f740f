"""Live objects on the tiny demo site after its main job (``tiny_demo_run``): the walkers and the
cart reach the dataset snapped onto its mesh, lit by the bake's sun; a walker behind a palace
wall is hidden; a live object's shadow darkens the ground by the factor the baked shadows give
there (± 10 %)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mrgrid.conventions.cube import cube_dirs
from mrgrid.dataset.lighting import read_lighting
from mrgrid.irradiance import irradiance, shadow_factor
from mrgrid.views import read_view
from online_viewer.live.scene import read_scene, snap_to_ground
from tests.helpers.synth_gltf import box_glb

pytestmark = [pytest.mark.gl, pytest.mark.blender]
W, H = 320, 200


@pytest.fixture(scope="module")
def ctx(egl_ctx):
    return egl_ctx


def _render(ctx, online, cam, t=3.0, live=True):
    from online_viewer.dataset import ViewerDataset
    from online_viewer.gl import offscreen_target, read_rgb
    from online_viewer.options import ViewerOptions
    from online_viewer.renderer import Renderer

    r = Renderer(ctx, ViewerDataset.open(online), ViewerOptions(width=W, height=H, live=live))
    target = offscreen_target(ctx, (W, H))
    r.render(cam, target, time_s=t)
    img = read_rgb(target).astype(float)
    r.release()
    return img


def _copy_with_scene(online, tmp_path, objects, models=None):
    dst = tmp_path / "online"
    shutil.copytree(online, dst)
    scene = json.loads((dst / "live.json").read_text())
    scene["objects"] = objects
    scene["models"].update(models or {})
    (dst / "live.json").write_text(json.dumps(scene))
    return dst


def test_the_demo_dataset_has_its_live_objects_snapped_and_the_bakes_sun(tiny_demo_run):
    from online_viewer.dataset import ViewerDataset

    online = tiny_demo_run.project / "online"
    scene = read_scene(online / "live.json")
    lighting = read_lighting(online / "lighting.json")
    assert {o.model for o in scene.objects} >= {"cart"} and len(scene.objects) >= 5
    assert lighting.sun is not None and "estimated from the captures" in lighting.sun.source
    bake = json.loads((tiny_demo_run.project / "reports" / "bake.json").read_text())  # the lamp the bake set up
    assert lighting.sun.irradiance_rgb == pytest.approx(bake["sun_lamps"][0]["irradiance_rgb"], rel=1e-5)
    assert lighting.sun.direction == pytest.approx(bake["sun_lamps"][0]["direction"], abs=1e-5)
    mesh = ViewerDataset.open(online).load_mesh()  # the geometry the viewer draws
    for o in scene.objects:
        assert o.points[:, 2] == pytest.approx(snap_to_ground(o.points, mesh.positions, mesh.faces)[:, 2], abs=1e-6)


def test_walkers_show_in_the_courtyard_and_hide_behind_its_corridor(ctx, tiny_demo_run, tmp_path):
    import trimesh

    from online_viewer.camera import Camera
    from online_viewer.dataset import ViewerDataset

    online = tiny_demo_run.project / "online"
    above = Camera.looking([0.0, -75.0, 35.0], heading_deg=0.0, pitch_deg=-28.0, fov_y_deg=35.0)
    assert (np.abs(_render(ctx, online, above) - _render(ctx, online, above, live=False)).max(-1) > 8).sum() > 30
    mesh = ViewerDataset.open(online).load_mesh()
    walker = json.loads((online / "live.json").read_text())["objects"][0]
    walker.pop("path", None)
    ground = snap_to_ground(np.array([[-20.0, -20.0, 0.0]]), mesh.positions, mesh.faces)[0]
    ds = _copy_with_scene(online, tmp_path, [{**walker, "position": ground.tolist(), "heading_deg": 180.0}])
    eye = np.array([-20.0, -60.0, ground[2] + 2.0])
    tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    for top in (ground + [0, 0, 1.8], ground + [0.4, 0, 1.0], ground + [-0.4, 0, 1.0]):  # the corridor is in the way
        hits, _, _ = tm.ray.intersects_location([eye], [(top - eye) / np.linalg.norm(top - eye)])
        assert len(hits) and np.linalg.norm(hits - eye, axis=1).min() < 0.9 * np.linalg.norm(top - eye)
    low = Camera.looking(eye, heading_deg=0.0, pitch_deg=0.0, fov_y_deg=30.0)
    assert np.abs(_render(ctx, ds, low) - _render(ctx, ds, low, live=False)).max() <= 2
    over = Camera.looking(eye + [0, 0, 30.0], heading_deg=0.0, pitch_deg=-35.0, fov_y_deg=30.0)
    assert (np.abs(_render(ctx, ds, over) - _render(ctx, ds, over, live=False)).max(-1) > 8).sum() > 5  # seen from above


def cam_probe(online, cam) -> np.ndarray:
    """The irradiance probe the viewer blends for ``cam``."""
    from online_viewer.dataset import ViewerDataset
    from online_viewer.live.render import frame_probe

    ds = ViewerDataset.open(online)
    order = {p.index: k for k, p in enumerate(ds.manifest.points)}
    return frame_probe(read_lighting(online / "lighting.json"), order, ds.blend(cam.position), ds.manifest.views.default)


def _baked_shadow_factor(project) -> np.ndarray:
    """Median MR / real over ground texels the palace shadows, every grid point (per channel)."""
    ratios = []
    for path in sorted((project / "mr_views").glob("p*.exr")):
        mr, d_mr, _ = read_view(path)
        real, d_real, _ = read_view(project / "real_views" / path.name)
        dirs = cube_dirs(mr.shape[1])
        with np.errstate(invalid="ignore"):
            ground = np.isfinite(d_real) & (np.abs(d_mr - d_real) < 0.01 * d_real) & (dirs[..., 2] < -0.3)
        ratio = mr / np.maximum(real, 1e-6)
        ratios.append(ratio[ground & (real.min(-1) > 1e-3) & (ratio.max(-1) < 0.8)])
    return np.median(np.concatenate(ratios), axis=0)


def test_a_live_objects_shadow_darkens_the_ground_as_the_baked_shadows_do(ctx, tiny_demo_run, tmp_path):
    from online_viewer.camera import Camera

    project = tiny_demo_run.project
    online = project / "online"
    lighting = read_lighting(online / "lighting.json")
    baked = _baked_shadow_factor(project)
    cart = read_scene(online / "live.json").objects[-1].points[0]  # open ground
    box_glb(tmp_path / "box.glb", size=(3.0, 3.0, 3.0))
    ds = _copy_with_scene(online, tmp_path, [{"model": "box", "position": cart.tolist()}], {"box": "live/box.glb"})
    shutil.copy(tmp_path / "box.glb", ds / "live" / "box.glb")
    s = np.asarray(lighting.sun.direction)
    centre = cart - s / np.linalg.norm(s[:2]) * 10.0 * np.array([1, 1, 0])  # over the shadow, which falls away from the sun
    cam = Camera.looking(centre + [0, 0, 40.0], heading_deg=0.0, pitch_deg=-89.9, fov_y_deg=40.0)
    with_box, without = _render(ctx, ds, cam), _render(ctx, ds, cam, live=False)
    shade = (np.abs(with_box - without).max(-1) > 8) & np.all(with_box < without, axis=-1)
    assert shade.sum() > 200
    got = np.median((with_box[shade] / np.maximum(without[shade], 1)) ** 2, axis=0)  # gamma-2 frame: codes² ∝ light
    probe, sun_rgb = cam_probe(ds, cam), np.asarray(lighting.sun.irradiance_rgb)
    # The render keeps E_sky(n) / (E_sky(n) + E_sun n·s) for the proxy's smooth normals n along the shadow
    away = -s * np.array([1.0, 1.0, 0.0]) / np.linalg.norm(s[:2])
    normals = [_proxy_normal(online, cart + k * away) for k in range(3, 20, 2)]
    local = np.median([shadow_factor(irradiance(probe, n), sun_rgb, float(n @ s)) for n in normals], axis=0)
    assert got == pytest.approx(local, rel=0.1)
    # … the formula the baked shadows follow: on level ground, against the palace's shadows in every view
    up = np.array([0.0, 0.0, 1.0])
    assert shadow_factor(irradiance(probe, up), sun_rgb, s[2]) == pytest.approx(baked, rel=0.1)


def _proxy_normal(online, xy) -> np.ndarray:
    """The proxy mesh's smooth normal under ``xy`` (vertex normals interpolated, as the blend shader has them)."""
    import trimesh

    from online_viewer.dataset import ViewerDataset

    mesh = ViewerDataset.open(online).load_mesh()
    tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    hit, _, face = tm.ray.intersects_location([[xy[0], xy[1], 1000.0]], [[0.0, 0.0, -1.0]], multiple_hits=False)
    tri = mesh.positions[mesh.faces[face[0]]].astype(float)
    bary = trimesh.triangles.points_to_barycentric(tri[None], hit[:1])[0]
    n = bary @ mesh.vertex_normals()[mesh.faces[face[0]]].astype(float)
    n /= np.linalg.norm(n)
    return n if n[2] > 0 else -n
