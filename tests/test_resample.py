"""resample on the GPU (llvmpipe through EGL is enough): views of the synthetic site vs its ray-traced truth,
the step's files, resume, and bad input. Faces are 32² so the module stays quick."""

from __future__ import annotations

import dataclasses
import json
import shutil
import threading

import numpy as np
import pytest

from mrgrid.conventions import cube_dirs
from mrgrid.errors import InputError
from mrgrid.progress import Cancelled, Progress
from mrgrid.views import read_view
from operators.resample.accuracy import display, evaluate, synthetic_truth
from operators.resample.captures import CaptureSource
from operators.resample.options import ResampleOptions
from operators.resample.session import Resampler
from operators.resample.step import resample_status, run_resample
from tests.helpers.synth_scene import GRID, Box, SynthSite, make_project, truth_view

pytestmark = pytest.mark.gl

S = 32
SETTINGS = ResampleOptions(face_size=S, k_best=8, depth_size=64)
OPTS = ResampleOptions(face_size=S, k_best=8, depth_size=64)


@pytest.fixture(scope="module")
def gl_ok():
    pytest.importorskip("moderngl")
    from operators.resample.gl import create_context

    try:
        create_context().release()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"no OpenGL 4.3 context: {exc}")


@pytest.fixture(scope="module")
def site(tmp_path_factory, gl_ok):
    return make_project(tmp_path_factory.mktemp("rs") / "site")


@pytest.fixture(scope="module")
def views(site):
    """Point 4's view (grid centre) at k = 8 and k = 1, and every point's at k = 8."""
    project, _ = site
    out = {}
    for k in (8, 1):
        with Resampler(project, dataclasses.replace(SETTINGS, k_best=k)) as rs:
            out[k] = [rs.render(GRID.position(n)) for n in range(GRID.n_points)]
    return out


@pytest.fixture(scope="module")
def truths(site):
    """(rgb, depth) of the ray-traced truth at every grid point."""
    _, world = site
    return [truth_view(world, GRID.position(n), S) for n in range(GRID.n_points)]


def _within_mesh(point, depth):
    """Texels whose true ray hits the ground inside the test mesh's extent (±400 m)."""
    hit = point + cube_dirs(S) * np.where(np.isfinite(depth), depth, 0)[..., None]
    return np.isfinite(depth) & (np.abs(hit[..., :2]).max(axis=-1) < 390)


def test_each_texel_sees_exactly_its_cube_direction(views, truths):
    for v, (_, depth) in zip(views[8], truths, strict=True):
        inside = _within_mesh(v.point, depth)
        rel = np.abs(v.faces.depth[inside] / depth[inside] - 1)
        assert np.mean(rel < 1e-4) > 0.99, np.percentile(rel, [50, 99])
        above = cube_dirs(S)[..., 2] > 0.02
        assert np.all(~np.isfinite(v.faces.depth[above & ~np.isfinite(depth)]))


def test_colour_matches_the_ray_traced_truth(views, truths):
    errs = []
    for v, (rgb, depth) in zip(views[8], truths, strict=True):
        e = np.abs(display(v.faces.rgb) - display(rgb)).mean(axis=-1)
        errs.append(e[_within_mesh(v.point, depth) | ~np.isfinite(depth)].mean())
    assert np.mean(errs) < 0.035, errs


def test_blending_sees_what_the_nearest_capture_cannot(views, truths):
    """Disocclusions: texels the nearest capture does not see are seen by one of the k best."""
    unseen_1 = np.mean([v.stats.unseen_fraction for v in views[1]])
    unseen_8 = np.mean([v.stats.unseen_fraction for v in views[8]])
    assert unseen_8 < 0.5 * unseen_1 and unseen_1 > 0.005
    e = {k: [] for k in views}
    for n, (rgb, _) in enumerate(truths):
        mask = views[1][n].faces.unseen
        for k in views:
            e[k].append(np.abs(display(views[k][n].faces.rgb) - display(rgb))[mask].mean() if mask.any() else 0)
    assert np.mean(e[8]) < np.mean(e[1])


def test_stats_per_point(views):
    st = views[8][4].stats
    assert len(st.cameras) == 8 and 0.3 < st.sky_fraction < 0.7
    assert st.back_facing_fraction == 0 and st.nearest_surface_m > 5 and st.warnings == []


# ----------------------------------------------------------------------------- the step


@pytest.fixture
def fresh(tmp_path, site):
    project, _ = site
    shutil.copytree(project.root, tmp_path / "p", ignore=shutil.ignore_patterns("real_views", "reports"))
    from mrgrid.project import Project

    return Project(tmp_path / "p")


def test_step_writes_every_point_and_resumes(fresh):
    res = run_resample(fresh, OPTS, Progress.silent())
    assert res.report["points_rendered_now"] == 9 and res.report["source"] == "completed"
    index = json.loads(fresh.path("real_views", "views.json").read_text())
    assert sorted(index["points"]) == [str(n) for n in range(9)]
    rgb, depth, extra = read_view(fresh.path("real_views", "p00004.exr"))
    assert rgb.shape == (6, S, S, 3) and np.isinf(depth).any() and (extra["cameras"] >= 1).mean() > 0.9
    rec = res.report["points"][4]
    for key in ("seconds", "cameras", "sky_fraction", "unseen_fraction", "back_facing_fraction", "warnings"):
        assert key in rec
    assert resample_status(fresh, OPTS).complete
    assert run_resample(fresh, OPTS, Progress.silent()).report["points_rendered_now"] == 0
    fresh.path("real_views", "p00002.exr").unlink()
    assert not resample_status(fresh, OPTS).complete
    assert run_resample(fresh, OPTS, Progress.silent()).report["points_rendered_now"] == 1
    changed = dataclasses.replace(OPTS, epsilon=0.5, points=(0, 1))
    assert run_resample(fresh, changed, Progress.silent()).report["points_rendered_now"] == 2


def test_cancel_keeps_finished_points(fresh):
    stop = threading.Event()
    prog = Progress("resample", 0, mode="none", cancel_event=stop)
    prog.callback = lambda done, total: stop.set()
    with pytest.raises(Cancelled):
        run_resample(fresh, OPTS, prog)
    assert len(json.loads(fresh.path("real_views", "views.json").read_text())["points"]) == 1
    assert run_resample(fresh, OPTS, Progress.silent()).report["points_rendered_now"] == 8


def test_missing_capture_fails_before_any_view(fresh):
    (fresh.path("sky", "captures") / "c003.exr").unlink()
    with pytest.raises(InputError, match="c003.exr"):
        run_resample(fresh, OPTS, Progress.silent())
    assert not fresh.path("real_views", "p00000.exr").exists()
    run = run_resample(fresh, dataclasses.replace(OPTS, source=CaptureSource.RAW, points=(4,)), Progress.silent())
    assert run.report["source"] == "raw" and any("raw" in w for w in run.report["warnings"])
    assert run.report["points"][0]["sky_unseen_fraction"] > 0.01  # the vehicle's cap over the zenith
    assert any("shown by no capture" in w for w in run.report["points"][0]["warnings"])


def test_cli_runs_the_step_and_reports_bad_input_in_one_line(fresh, capsys):
    from mrgrid.cli import main

    assert main(["resample", str(fresh.root), "--face-size", "16", "--k-best", "4", "--points", "0",
                 "--progress", "none"]) == 0
    (fresh.root / "inputs/real_mesh.ply").unlink()
    assert main(["resample", str(fresh.root), "--face-size", "16", "--progress", "none"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "real_mesh" in err and "Traceback" not in err


# ----------------------------------------------------------------------------- bad scenes


def test_point_inside_geometry_is_warned(tmp_path, gl_ok):
    boxes = (Box((-6.0, -6.0, 0.0), (6.0, 6.0, 45.0), (0.6, 0.6, 0.6)),)  # holds grid point 4 (0, 0, 30)
    project, _ = make_project(tmp_path / "p", site=SynthSite(boxes), n_captures=6, width=64)
    res = run_resample(project, dataclasses.replace(OPTS, k_best=4, points=(4, 0)), Progress.silent())
    by_index = {p["index"]: p for p in res.report["points"]}
    assert any("inside geometry" in w for w in by_index[4]["warnings"])
    assert by_index[4]["back_facing_fraction"] > 0.9
    assert not any("inside geometry" in w for w in by_index[0]["warnings"])


def test_view_the_mesh_does_not_cover_falls_back_to_the_sky_sphere(tmp_path, gl_ok):
    project, world = make_project(tmp_path / "p", mesh_extent_m=35.0, n_captures=8, width=128)
    res = run_resample(project, dataclasses.replace(OPTS, points=(4,)), Progress.silent())
    rec = res.report["points"][0]
    assert rec["uncovered_below_horizon"] > 0.2
    assert any("does not cover" in w for w in rec["warnings"])
    rgb, depth, _ = read_view(project.path("real_views", "p00004.exr"))
    true_rgb, _ = truth_view(world, GRID.position(4), S)
    below = (cube_dirs(S)[..., 2] < -0.3) & np.isinf(depth)
    assert below.sum() > 100
    # The fallback samples the captures by direction: ground colours, not the sky's.
    err_fallback = np.abs(display(rgb[below]) - display(true_rgb[below])).mean()
    err_if_sky = np.abs(display(world.sky(np.abs(cube_dirs(S)[below]))) - display(true_rgb[below])).mean()
    assert err_fallback < 0.5 * err_if_sky


@pytest.mark.slow
def test_vdtm_beats_the_nearest_capture_on_a_noisy_mesh(tmp_path, gl_ok):
    """The must-show on the synthetic site (``mrgrid bench resample`` runs it at 128²)."""
    project, world = make_project(tmp_path / "p", n_captures=16, width=256, mesh_noise_m=0.5, area_m=60.0)
    res = evaluate(project, ResampleOptions(face_size=64, k_best=16, depth_size=128), synthetic_truth(world, 64))
    assert res["mean"]["vdtm"]["flip"] < res["mean"]["nearest"]["flip"]
    assert res["mean"]["vdtm"]["psnr"] > res["mean"]["nearest"]["psnr"]
    assert res["mean"]["nearest"]["flip"] < res["mean"]["nearest_pano"]["flip"]


def test_bench_quick_prints_the_headline_numbers(tmp_path, capsys, gl_ok):
    from mrgrid.cli import main

    report = tmp_path / "bench.json"
    assert main(["bench", "resample", "--quick", "--k-best", "4", "--json", "--report", str(report)]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("seconds_per_point", "vdtm_flip_mean", "nearest_flip_mean", "vdtm_psnr_mean"):
        assert out[key] > 0
    assert out["speed"]["k_best"] == 4 and len(out["quality"]["points"]) == 9
    assert json.loads(report.read_text())["seconds_per_point"] == out["seconds_per_point"]


def test_robust_blending_removes_cars_that_moved_between_captures(tmp_path, gl_ok):
    """A red car parked in a third of the captures, a blue one elsewhere in another third (#22): robust
    blending leaves them out of the views; texels away from them are unchanged."""
    red, blue = (-1.0, -3.0), (6.0, 7.0)

    def car(xy, colour):  # a van: 6 × 2.5 × 2.5 m
        return Box((xy[0] - 3.0, xy[1] - 1.25, 0.0), (xy[0] + 3.0, xy[1] + 1.25, 2.5), colour)

    cars = {n: (car(red, (0.9, 0.1, 0.1)),) if n % 3 == 0 else (car(blue, (0.1, 0.2, 0.9)),) if n % 3 == 1 else ()
            for n in range(12)}
    project, world = make_project(tmp_path / "p", transients=cars, width=256)
    point, s = GRID.position(4), 2 * S
    rgb, depth = truth_view(world, point, s)
    hit = point + cube_dirs(s) * np.where(np.isfinite(depth), depth, 0)[..., None]
    near_car = np.isfinite(depth) & (np.min([np.abs(hit[..., :2] - xy).max(-1) for xy in (red, blue)], axis=0) < 5.0)
    assert near_car.sum() > 20
    got = {}
    for tol in (0.0, 0.35):
        with Resampler(project, dataclasses.replace(SETTINGS, face_size=s, robust_tolerance=tol)) as rs:
            got[tol] = rs.render(point)
    err = {tol: np.abs(display(v.faces.rgb) - display(rgb)).max(-1)[near_car] for tol, v in got.items()}
    ghost = err[0.0] > 0.1  # texels near the cars where the plain blend shows a car
    print(f"texels near the cars off by > 0.1: plain {ghost.sum()}, robust {(err[0.35] > 0.1).sum()}; on the plain "
          f"ghost's texels mean error {err[0.0][ghost].mean():.3f} → {err[0.35][ghost].mean():.3f}; "
          f"rejected share {got[0.35].stats.rejected_fraction:.4f}")
    assert ghost.sum() >= 10 and (err[0.35] > 0.1).sum() <= 0.25 * ghost.sum()
    assert err[0.35][ghost].mean() < 0.5 * err[0.0][ghost].mean()
    assert got[0.0].stats.rejected_fraction == 0 < got[0.35].stats.rejected_fraction
    static = np.isfinite(depth) & ~near_car
    change = np.abs(display(got[0.35].faces.rgb) - display(got[0.0].faces.rgb))[static].mean()
    assert change < 0.004, change


def test_supersample_resolves_from_the_captures_density():
    o = ResampleOptions(face_size=64)
    assert [o.supersample_for(w) for w in (128, 256, 512, 1024, 4096)] == [1, 1, 2, 4, 4]
    assert ResampleOptions(face_size=64, supersample=3).supersample_for(128) == 3
    with pytest.raises(InputError, match="supersample"):
        ResampleOptions(face_size=4096, supersample=4).validate()


def test_supersampling_captures_denser_than_the_faces_is_closer_to_the_truth(tmp_path, gl_ok):
    """Captures 8 × the face size wide: auto = 2 samples a texel axis, the captures read at full width.
    Depth and flags are the texel centre's either way; the colour is nearer the (box-filtered) truth."""
    project, world = make_project(tmp_path / "dense", width=8 * S)
    rendered = {}
    for ss in (1, 0):
        with Resampler(project, dataclasses.replace(SETTINGS, supersample=ss)) as rs:
            rendered[ss] = (rs.supersample, rs.image_size, [rs.render(GRID.position(n)) for n in (0, 4, 8)])
    assert rendered[1][:2] == (1, (4 * S, 2 * S)) and rendered[0][:2] == (2, (8 * S, 4 * S))
    err = {ss: [] for ss in rendered}
    for i, n in enumerate((0, 4, 8)):
        rgb, depth = truth_view(world, GRID.position(n), S)
        one, two = rendered[1][2][i].faces, rendered[0][2][i].faces
        np.testing.assert_array_equal(one.depth, two.depth)
        np.testing.assert_array_equal(one.unseen, two.unseen)
        inside = _within_mesh(GRID.position(n), depth) | ~np.isfinite(depth)
        for ss, f in ((1, one), (0, two)):
            err[ss].append(np.abs(display(f.rgb) - display(rgb)).mean(axis=-1)[inside].mean())
    assert np.mean(err[0]) < 0.9 * np.mean(err[1]), err


@pytest.mark.parametrize("capture_filter", ["catmull-rom", "bilinear"])
def test_each_texel_reads_its_capture_as_sample_equirect_does(site, capture_filter):
    """One camera a texel (k = 1): the GLSL colour is numpy's ``sample_equirect`` of that capture along the
    texel's hit point with the same filter (catmull-rom clamped to the inner 2 × 2), and not the other one's."""
    from mrgrid.conventions import sample_equirect
    from operators.resample.captures import load_capture
    from operators.resample.geometry import select_cameras

    project, _ = site
    options = dataclasses.replace(SETTINGS, k_best=1, capture_filter=capture_filter, robust_tolerance=0.0)
    other = {"catmull-rom": "bilinear", "bilinear": "catmull-rom"}[capture_filter]
    diffs = {capture_filter: [], other: []}
    with Resampler(project, options) as rs:
        for n in (0, 4, 8):
            point = GRID.position(n)
            view = rs.render(point)
            ref = rs.captures.captures[select_cameras(rs.captures.centres, point, 1)[0]]
            img = load_capture(ref, rs.captures, rs.image_size[0]).astype(np.float32)
            seen = np.isfinite(view.faces.depth) & ~view.faces.unseen
            hit = point + cube_dirs(S)[seen] * view.faces.depth[seen][:, None]
            dirs = (hit - ref.centre) @ ref.world_from_pano
            valid = sample_equirect(img[..., 3], dirs, "bilinear") > 0.999
            for mode in diffs:
                want = sample_equirect(img[..., :3], dirs, mode, clamp=True)
                diffs[mode].append(np.abs(view.faces.rgb[seen][valid] - want[valid]).max(axis=-1))
    same, wrong = np.concatenate(diffs[capture_filter]), np.concatenate(diffs[other])
    assert len(same) > 1000 and same.max() < 1e-3, np.percentile(same, [50, 99, 100])
    assert np.median(wrong) > 100 * np.median(same), (np.median(wrong), np.median(same))
