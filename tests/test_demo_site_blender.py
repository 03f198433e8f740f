"""Demo site with Blender: generate the ``tiny`` site once, then check what it wrote.

One session-scoped generation (about 1.5 minutes on 2 idle cores); the determinism test
re-renders captures from ``truth/site.blend`` in a fresh scene and compares pixels.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mrgrid.conventions import decode_srgb8, equirect_dirs, sample_equirect
from mrgrid.images import read_exposures
from mrgrid.poses import PoseSet
from mrgrid.project import Project

pytestmark = pytest.mark.blender


@pytest.fixture
def tiny_site(tiny_site_master):
    """The session's tiny demo site (tests/conftest.py); read-only here."""
    return tiny_site_master


def _png(path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        assert im.mode == "RGB"
        return np.asarray(im)


def test_project_folder_is_complete(tiny_site):
    root = tiny_site.root
    settings = Project(root).load()
    site = json.loads((root / "truth" / "site.json").read_text())
    assert settings.grid.counts == (3, 3) and settings.site.capture_time_utc == site["site"]["capture_time_utc"]
    for rel in ("inputs/gps.csv", "inputs/gcp.csv", "inputs/gcp_observations.csv", "inputs/mask.png", "inputs/real_mesh.ply", "inputs/virtual/palace.blend",
                "inputs/virtual/palace.glb", "truth/poses.json", "truth/real_mesh.ply", "truth/virtual_mesh.ply",
                "truth/sky.exr", "truth/site.blend", "truth/terrain_albedo.png", "truth/figures/contact_sheet.png",
                "truth/figures/top_view.png"):
        assert (root / rel).is_file(), rel
    assert not list(root.rglob("*.mrgrid-tmp-*")) and not list(root.rglob("*.blend1"))
    for fig in ("contact_sheet", "top_view"):
        assert (root / "truth" / "figures" / f"{fig}.png").stat().st_size < 300_000
    err = site["meshes"]["survey_error"]["accuracy_survey_to_truth"]
    assert err["rms_m"] < 0.2 and site["meshes"]["survey_triangles"] < site["meshes"]["truth_real_triangles"]


def test_captures_share_the_vehicle_mask(tiny_site):
    root = tiny_site.root
    poses = PoseSet.read(root / "truth" / "poses.json")
    from PIL import Image

    with Image.open(root / "inputs" / "mask.png") as im:
        mask = np.asarray(im.convert("L")) > 127
    imgs = [_png(root / p.image) for p in poses.panoramas]
    assert len(imgs) == 8 and all(i.shape == (256, 512, 3) for i in imgs)
    assert mask.shape == (256, 512) and 0.1 < mask.mean() < 0.25
    for img in imgs[1:]:
        assert np.array_equal(img[mask], imgs[0][mask])  # the painted vehicle: same pixels everywhere
        assert not np.array_equal(img[~mask], imgs[0][~mask])


def test_gps_is_noisy_wgs84_of_the_true_centres(tiny_site):
    from operators.demo_site.flight import enu_from_wgs84

    root = tiny_site.root
    s = Project(root).load().site
    rows = list(csv.DictReader((root / "inputs" / "gps.csv").open()))
    poses = PoseSet.read(root / "truth" / "poses.json").panoramas
    assert [r["image"] for r in rows] == [p.image for p in poses]
    assert [r["time_utc"] for r in rows] == [p.time_utc for p in poses]
    llh = np.array([[float(r["lat_deg"]), float(r["lon_deg"]), float(r["height_m"])] for r in rows])
    err = enu_from_wgs84(llh, s.lat_deg, s.lon_deg, s.height_m) - np.array([p.centre for p in poses])
    assert np.abs(err[:, :2]).max() < 5 * 2.0 and np.abs(err[:, 2]).max() < 5 * 3.0
    assert np.abs(err).max() > 0.1  # noisy, not the truth


def test_truth_sky_sun_agrees_with_the_capture_time(tiny_site):
    from mrgrid.solar import parse_time, solar_position
    from operators.demo_site import sun

    root = tiny_site.root
    s = Project(root).load().site
    sky = sun.read_rgb_exr(root / "truth" / "sky.exr")
    el, az = sun.elevation_azimuth(sun.sun_direction(sky))
    sp = solar_position(parse_time(s.capture_time_utc), s.lat_deg, s.lon_deg, s.height_m)
    assert abs(np.degrees(el - sp.elevation)) < 0.05
    assert abs((np.degrees(az - sp.azimuth) + 180) % 360 - 180) < 0.25


def test_same_scene_renders_the_same_capture(tiny_site):
    from operators.demo_site.blender.reference import render_capture_again

    root = tiny_site.root
    poses = PoseSet.read(root / "truth" / "poses.json").panoramas
    for i in (0, 5):
        again = render_capture_again(root, i)
        assert np.array_equal(again, _png(root / poses[i].image)), f"capture {i} differs when re-rendered"


def test_truth_poses_mean_what_poses_py_says(tiny_site):
    """A capture equals the world-aligned reference equirect seen through world_from_pano."""
    from operators.demo_site.blender.reference import render_reference

    root = tiny_site.root
    pose = PoseSet.read(root / "truth" / "poses.json").panoramas[3]
    stops = read_exposures(root / "inputs" / "exposure.csv").get(pose.image, 0.0)
    capture = decode_srgb8(_png(root / pose.image)) * 2.0 ** -stops  # radiance, as the pipeline reads it
    from PIL import Image

    with Image.open(root / "inputs" / "mask.png") as im:
        keep = ~(np.asarray(im.convert("L")) > 127)
    ref, depth = render_reference(root, pose.centre, what="real", layout="equirect", size=256, samples=16)
    assert ref.shape == (256, 512, 3) and np.isinf(depth[0]).all() and np.isfinite(depth[-1]).all()
    dirs_in_pano = equirect_dirs(512, 256)

    def error(rot):
        seen = sample_equirect(ref, dirs_in_pano @ rot.T)
        return float(np.abs(np.clip(seen, 0, 1) - np.clip(capture, 0, 1))[keep].mean())

    right, wrong = error(pose.rotation), error(pose.rotation.T)
    assert right < 0.03 and right < 0.5 * wrong, (right, wrong)


def test_reference_cube_and_pinhole(tiny_site):
    from operators.demo_site.blender.reference import render_reference

    root = tiny_site.root
    pos = (0.0, -20.0, 40.0)
    rgb, depth = render_reference(root, pos, what="mr", layout="cube", size=16, samples=4)
    assert rgb.shape == (6, 16, 16, 3) and depth.shape == (6, 16, 16) and rgb.dtype == np.float32
    assert np.isinf(depth[4]).all()  # +Z: sky
    assert depth[5, 8, 8] == pytest.approx(40.0, abs=1.0)  # −Z: the flat ground of the compound
    rgb, depth = render_reference(root, pos, what="virtual", layout="pinhole", size=(32, 16), samples=4,
                                  direction=(0, 1, -0.4), fov_deg=60)
    assert rgb.shape == (16, 32, 3) and np.isfinite(depth).any()


def test_palace_asset_round_trips_through_gltf(tiny_site):
    import trimesh

    root = tiny_site.root
    site = json.loads((root / "truth" / "site.json").read_text())
    glb = trimesh.load(root / "inputs" / "virtual" / "palace.glb", force="scene")
    mesh = glb.to_geometry() if hasattr(glb, "to_geometry") else glb.dump(concatenate=True)
    assert len(mesh.faces) == site["meshes"]["truth_virtual_triangles"]
    truth = trimesh.load(root / "truth" / "virtual_mesh.ply")
    lo, hi = mesh.bounds
    # glTF is Y-up: ENU (x, y, z) is stored as (x, z, −y)
    assert np.allclose([lo[0], -hi[2], lo[1]], truth.bounds[0], atol=1e-3)
    assert np.allclose([hi[0], -lo[2], hi[1]], truth.bounds[1], atol=1e-3)


def test_gcp_targets_are_surveyed_and_clicked_where_they_show(tiny_site):
    """The 5 targets lie in the scene (bright and dark quarters around each click) and in the files."""
    from operators.demo_site.flight import enu_from_wgs84

    root = tiny_site.root
    s = Project(root).load().site
    site = json.loads((root / "truth" / "site.json").read_text())
    true = {t["name"]: np.array(t["true_enu"]) for t in site["gcp"]["targets"]}
    rows = list(csv.DictReader((root / "inputs" / "gcp.csv").open()))
    assert [r["name"] for r in rows] == list(true) == [f"GCP{i}" for i in range(1, 6)]
    llh = np.array([[float(r["lat_deg"]), float(r["lon_deg"]), float(r["height_m"])] for r in rows])
    err = enu_from_wgs84(llh, s.lat_deg, s.lon_deg, s.height_m) - np.array(list(true.values()))
    assert 0 < np.abs(err).max() < 0.1
    obs = list(csv.DictReader((root / "inputs" / "gcp_observations.csv").open()))
    assert len(obs) == site["gcp"]["observations"] >= 30
    contrast = []
    stops = read_exposures(root / "inputs" / "exposure.csv")
    for r in obs:
        img = decode_srgb8(_png(root / r["image"])).mean(-1) * 2.0 ** -stops.get(r["image"], 0.0)
        x, y = int(float(r["x_px"])), int(float(r["y_px"]))
        patch = img[max(y - 2, 0):y + 3, x - 2:x + 3]
        ring = np.concatenate([img[max(y - 6, 0):y + 7, x - 6], img[max(y - 6, 0):y + 7, (x + 6) % img.shape[1]]])
        contrast.append(patch.max() - np.median(ring))
    assert np.median(contrast) > 0.1  # the white quarters stand out of the ground


def test_live_objects_are_written_and_stay_out_of_the_truth_scene(tiny_site):
    """``inputs/live/`` holds the models and the scene file naming them; ``truth/site.blend`` none of them."""
    import bpy

    root = tiny_site.root
    site = json.loads((root / "truth" / "site.json").read_text())
    live = root / "inputs" / "live"
    scene = json.loads((live / "scene.json").read_text())
    assert site["live_objects"]["models"] == scene["models"] and site["live_objects"]["objects"]
    assert site["live_objects"]["scene"] == "inputs/live/scene.json" and (live / "scene.json") in tiny_site.outputs
    for rel in scene["models"].values():
        assert (live / rel).is_file() and f"inputs/live/{rel}" in site["files"] and (live / rel) in tiny_site.outputs
    blend = (root / "truth" / "site.blend").resolve()
    if bpy.data.filepath and Path(bpy.data.filepath).resolve() == blend:  # open already (an earlier test): read it
        d = bpy.data
        names = [x.name for coll in (d.objects, d.meshes, d.armatures, d.actions, d.scenes) for x in coll]
    else:
        with bpy.data.libraries.load(str(blend)) as (src, _):
            names = [*src.objects, *src.meshes, *src.armatures, *src.actions, *src.scenes]
    assert names and not [n for n in names if n.startswith(("walker", "cart", "live_"))]
