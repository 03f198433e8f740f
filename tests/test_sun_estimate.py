"""The sun estimated from the captures' shadows (``operators.complete_sky.sun``), the bake's use of
it, and the whole pipeline on the tiny demo site with ``truth/`` moved out of the project.

The synthetic test renders a capture of a ground with fields of two albedos and a building,
lit by a known coloured sun and a uniform blue sky (the image formation model of the module
docstring, per pixel, with the real visibilities), and checks the estimator recovers the sun.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("embreex")
trimesh = pytest.importorskip("trimesh")

from mrgrid.conventions import equirect_dirs  # noqa: E402
from operators.complete_sky import sun as S  # noqa: E402
from operators.complete_sky import sun_light as L  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
E_SUN = np.array([6.0, 5.0, 3.0])  # a low, orange sun
SKY_L = np.array([0.2, 0.3, 0.5])  # uniform blue sky radiance


def _scene():
    ground = trimesh.creation.box(extents=(200.0, 200.0, 1.0))
    ground.apply_translation((0, 0, -0.5))
    house = trimesh.creation.box(extents=(12.0, 8.0, 10.0))
    house.apply_translation((10.0, 0.0, 5.0))
    trees = [trimesh.creation.box(extents=(3.0, 3.0, 8.0)) for _ in range(6)]
    for k, t in enumerate(trees):
        t.apply_translation((-30.0 + 9 * k, 25.0 - 7 * k, 4.0))
    mesh = trimesh.util.concatenate([ground, house, *trees])
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)


def _render(mesh, rays, sky, s, centre, w=1024):
    """A 360° capture at ``centre`` by the module's image formation model (white = missing)."""
    h = w // 2
    d = equirect_dirs(w, h).reshape(-1, 3)
    img = np.ones((h * w, 3))
    loc, ray, tri = rays.intersects_location(np.tile(centre, (len(d), 1)), d, multiple_hits=False)
    n = mesh.face_normals[tri]
    n = np.where(((n * d[ray]).sum(-1) > 0)[:, None], -n, n)
    field = (np.floor(loc[:, 0] / 20.0) + np.floor(loc[:, 1] / 20.0)) % 2
    albedo = np.where(field[:, None] > 0, [0.35, 0.3, 0.2], [0.15, 0.25, 0.1])
    lit = ~rays.intersects_any(loc + S.EPS_M * n, np.tile(s, (len(loc), 1)))
    e = np.clip(n @ s, 0, None)[:, None] * lit[:, None] * E_SUN + sky.irradiance(loc, n)
    img[ray] = albedo / np.pi * e
    return img.reshape(h, w, 3).astype(np.float32)


def test_estimator_recovers_a_known_sun_from_a_synthetic_capture():
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    mesh = _scene()
    rays = RayMeshIntersector(mesh)
    s = np.array([np.cos(np.radians(25)), 0.0, np.sin(np.radians(25))])
    sky = L.SkyLight(np.tile(SKY_L, (64, 64, 1)), np.pi / 2, rays)
    centre = np.array([0.0, -5.0, 40.0])
    img = _render(mesh, rays, sky, s, centre)
    pts = S.cast_capture(rays, mesh.face_normals, centre, np.eye(3), img, np.ones(img.shape[:2], bool), 2)
    label = S.classify(rays, pts, S.sun_ring(s, 1.0), 0.05)
    assert (label == 1).sum() > 1000 and (label == 0).sum() > 100
    u, v = S.find_pairs(pts, label, 3.0)
    est, spread = S.summarise(S.pair_estimates(pts, u, v, sky.irradiance(pts["x"], pts["n"]), s), 30)
    assert est is not None and len(u) > 100
    np.testing.assert_allclose(est, E_SUN, rtol=0.08)
    assert max(spread) < 0.5


def test_pixels_next_to_a_shadow_edge_are_left_out_of_the_pairs():
    """A capture whose pixels mix their neighbours' (a 5 × 5 box: footprint, pixel filter, denoiser) under a
    low sun: pairs taken right at the shadow edges read a weaker sun; a 1-pixel margin recovers it."""
    from scipy import ndimage
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    mesh = _scene()
    rays = RayMeshIntersector(mesh)
    s = np.array([np.cos(np.radians(8)), 0.0, np.sin(np.radians(8))])
    sky = L.SkyLight(np.tile(SKY_L, (64, 64, 1)), np.pi / 2, rays)
    centre = np.array([0.0, -5.0, 40.0])
    img = ndimage.uniform_filter(_render(mesh, rays, sky, s, centre), size=(5, 5, 1), mode="nearest")
    pts = S.cast_capture(rays, mesh.face_normals, centre, np.eye(3), img, np.ones(img.shape[:2], bool), 2)
    found = {}
    for margin in (0.0, 1.0):
        label = S.classify(rays, pts, S.sun_ring(s, 1.0), 0.05, margin)
        u, v = S.find_pairs(pts, label, 3.0)
        found[margin] = S.summarise(S.pair_estimates(pts, u, v, sky.irradiance(pts["x"], pts["n"]), s), 30)[0]
    assert np.all(np.asarray(found[0.0]) / E_SUN < 0.94)  # the edge pixels bias it low
    np.testing.assert_allclose(found[1.0], E_SUN, rtol=0.03)


def test_summarise_needs_enough_pairs_and_drops_non_finite():
    assert S.summarise(np.ones((5, 3)), 30) == (None, None)
    est, spread = S.summarise(np.vstack([np.full((40, 3), 2.0), [[np.inf, 1, 1]]]), 30)
    assert est == [2.0, 2.0, 2.0] and spread == [0.0, 0.0, 0.0]
    e = S.SunEstimate([0, 0, 1], 90.0, [4.0, 2.0, 1.0], [0.1] * 3, 50, {})
    assert e.strength == 4.0 and e.colour == [1.0, 0.5, 0.25]
    assert S.SunEstimate([0, 0, 1], 90.0, None, None, 0, {}).colour == [1.0, 1.0, 1.0]


def test_bake_resolves_the_estimated_sun_unless_the_artist_sets_one(tmp_path):
    from mrgrid.grid import GridSpec
    from mrgrid.project import Project, ProjectSettings, Site
    from operators.bake.options import BakeOptions
    from operators.bake.sun import resolve_sun

    p = Project(tmp_path / "p").create(ProjectSettings("t", Site(34.7, 135.8, 0.0, None), GridSpec.centred((10, 10), 1, 5.0)))
    none = resolve_sun(p, BakeOptions())
    assert none.strength == 0 and "no sky/sun.json" in none.source
    p.path("sky").mkdir(exist_ok=True)
    p.path("sky", "sun.json").write_text(json.dumps({"direction": [0, 0.6, 0.8], "irradiance_rgb": [6.0, 5.0, 3.0],
                                                     "strength": 6.0, "colour": [1.0, 5 / 6, 0.5], "pairs": 99}))
    est = resolve_sun(p, BakeOptions())
    assert est.strength == 6.0 and est.colour == (1.0, 5 / 6, 0.5) and est.direction == (0, 0.6, 0.8)
    assert "estimated" in est.source
    art = resolve_sun(p, BakeOptions(sun_strength=2.0, sun_colour=(1.0, 1.0, 1.0)))
    assert (art.strength, art.colour) == (2.0, (1.0, 1.0, 1.0))
    assert resolve_sun(p, BakeOptions(sun_strength=0.0)).strength == 0.0


@pytest.mark.blender
@pytest.mark.gl
def test_whole_pipeline_without_truth_estimates_the_sun_and_bakes_with_it(tiny_demo_run):
    """No pipeline step reads ``truth/``: the session's tiny run ran every step with it moved out
    of the project, the bake's sun came from the captures, and the estimate compares with the
    truth as the captured sky does (the evaluation's ``sun_check``, with ``truth/`` back)."""
    project = tiny_demo_run.project
    settings = json.loads((project / "project.json").read_text())
    assert "sun_strength" not in json.dumps(settings), "the demo must not write the true sun into project.json"
    assert tiny_demo_run.run_out.count(" ran ") == 6, tiny_demo_run.run_out
    sun = json.loads((project / "sky" / "sun.json").read_text())
    assert sun["irradiance_rgb"] and sun["pairs"] >= 30
    bake = json.loads((project / "reports" / "bake.json").read_text())
    assert bake["sun"]["strength"] == pytest.approx(sun["strength"]) and "estimated" in bake["sun"]["source"]

    from mrgrid.project import Project
    from operators.evaluate.sun import sun_check

    check = sun_check(Project(project))
    print(json.dumps(check, indent=1))
    truth = np.asarray(check["truth_rgb"])
    assert np.argmax(truth) == np.argmax(sun["irradiance_rgb"])  # the same dominant colour
    ratio, sky_ratio = np.asarray(check["ratio_rgb"]), np.asarray(check["sky_ratio_rgb"])
    np.testing.assert_allclose(ratio, sky_ratio, rtol=0.35)


def test_sky_light_integrates_a_small_bright_patch_whatever_the_rays():
    """Each ray carries its cell's mean radiance: an open point's E_sky is the sky image's own integral,
    also for a bright aureole a few pixels wide that point samples would count or miss."""
    import math

    from mrgrid.conventions import skyimg_dirs, skyimg_pixel_solid_angle

    size = 128
    dirs, valid = skyimg_dirs(size, math.pi / 2)
    sun = np.array([np.cos(np.radians(10)), 0.0, np.sin(np.radians(10))])
    img = np.where((dirs @ sun > np.cos(np.radians(3)))[..., None], 50.0, 0.2) * np.ones(3)
    img = np.where((valid & (dirs[..., 2] >= 0))[..., None], img, 0.0)
    exact = (img[..., 0] * np.clip(dirs[..., 2], 0, None)).sum() * skyimg_pixel_solid_angle(size, math.pi / 2)

    class Open:  # nothing blocks any ray
        def intersects_any(self, origins, directions):
            return np.zeros(len(origins), bool)

    got = L.SkyLight(img.astype(np.float32), math.pi / 2, Open()).irradiance(np.zeros((1, 3)), np.array([[0.0, 0, 1]]))
    np.testing.assert_allclose(got[0], exact, rtol=0.03)
