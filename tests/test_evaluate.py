"""``mrgrid evaluate``: metrics, viewpoints, study grids, report; and the tiny demo site end to end."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from mrgrid import metrics
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.point_ranges import format_points
from operators.evaluate.grids import make_subproject, needed_points, study_grid, subproject_name
from operators.evaluate.options import EvaluateOptions
from operators.evaluate.report import _finite, findings, summarise
from operators.evaluate.viewpoints import horizontal_fov_deg, make_views

GRID = GridSpec(origin=(-40.0, -40.0), spacing=(40.0, 40.0), counts=(3, 3), levels=(50.0,))


# ----------------------------------------------------------------------------- metrics
def _noisy(seed: int = 0, sigma: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    ref = rng.random((48, 64, 3)).astype(np.float32)
    return ref, np.clip(ref + sigma * rng.standard_normal(ref.shape), 0, 1).astype(np.float32)


def test_identical_images_score_perfectly():
    ref, _ = _noisy()
    assert metrics.flip_mean(ref, ref) == 0.0
    assert metrics.psnr_db(ref, ref) is None  # +inf is not strict JSON
    assert metrics.ssim(ref, ref) == pytest.approx(1.0)


def test_more_noise_scores_worse_on_every_metric():
    ref, a = _noisy(sigma=0.02)
    _, b = _noisy(sigma=0.10)
    assert metrics.flip_mean(ref, a) < metrics.flip_mean(ref, b)
    assert metrics.psnr_db(ref, a) > metrics.psnr_db(ref, b)
    assert metrics.ssim(ref, a) > metrics.ssim(ref, b)


def test_psnr_of_a_known_error():
    ref = np.full((8, 8, 3), 0.5, np.float32)
    assert metrics.psnr_db(ref, ref + 0.1) == pytest.approx(20.0, abs=1e-4)


def test_masked_metrics_see_only_their_region():
    ref, test = _noisy(sigma=0.0)
    test = test.copy()
    test[:24] = 1.0 - test[:24]  # damage the top half only
    top = np.zeros(ref.shape[:2], bool)
    top[:24] = True
    r = metrics.region_metrics(ref, test, {"all": None, "top": top, "bottom": ~top, "none": np.zeros_like(top)})
    assert r["bottom"]["psnr_db"] is None  # untouched: identical there
    assert r["top"]["flip"] > r["all"]["flip"] > r["bottom"]["flip"]
    assert r["none"] == {"flip": None, "psnr_db": None, "ssim": None, "pixels": 0}
    assert r["top"]["pixels"] == 24 * 64


def test_metrics_accept_8_bit_images_and_refuse_mismatched_shapes():
    ref, test = _noisy()
    r8, t8 = (np.round(x * 255).astype(np.uint8) for x in (ref, test))
    assert metrics.flip_mean(r8, t8) == pytest.approx(metrics.flip_mean(r8 / 255.0, t8 / 255.0), abs=1e-6)
    with pytest.raises(ValueError, match="must both be"):
        metrics.flip_mean(ref, test[:10])
    with pytest.raises(ValueError, match="mask shape"):
        metrics.psnr_db(ref, test, np.ones((3, 3), bool))


# -------------------------------------------------------------------------- viewpoints
def test_viewpoints_are_seeded_inside_the_grid_and_look_where_asked():
    o = EvaluateOptions(viewpoints=5, seed=3)
    views = make_views(GRID, np.array([0.0, 40.0, 10.0]), o)
    assert views == make_views(GRID, np.array([0.0, 40.0, 10.0]), o)
    assert views != make_views(GRID, np.array([0.0, 40.0, 10.0]), EvaluateOptions(viewpoints=5, seed=4))
    assert len(views) == 10 and [v.direction for v in views[:2]] == ["downward", "horizontal"]
    for v in views:
        p, f = np.array(v.position), np.array(v.forward)
        assert -40 <= p[0] <= 40 and -40 <= p[1] <= 40 and p[2] == 50.0
        assert np.linalg.norm(f) == pytest.approx(1.0)
        want = o.downward_pitch_deg if v.direction == "downward" else o.horizontal_pitch_deg
        assert math.degrees(math.asin(f[2])) == pytest.approx(want)
        to = np.array([0.0, 40.0]) - p[:2]
        off = math.degrees(math.atan2(to[0], to[1])) - v.heading_deg
        assert abs((off + 180) % 360 - 180) <= o.heading_jitter_deg + 1e-6
        r = v.world_from_cam()
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-12) and np.allclose(-r[:, 2], f)
        assert r[2, 1] > 0  # image top towards +Z


def test_the_viewer_camera_and_the_reference_look_at_share_every_ray():
    """The viewer's pixel rays equal the reference renderer's pinhole rays (same rotation, FOV convention)."""
    pytest.importorskip("bpy")
    from online_viewer.camera import Camera
    from operators.demo_site.blender.reference import _pinhole_dirs, look_at

    o = EvaluateOptions(viewpoints=1)
    view = make_views(GRID, np.zeros(3), o)[0]
    w, h = 64, 36
    cam = Camera(np.array(view.position), view.world_from_cam(), o.fov_y_deg)
    assert np.allclose(look_at(view.forward), view.world_from_cam(), atol=1e-12)
    ref_dirs = _pinhole_dirs(w, h, math.radians(horizontal_fov_deg(o.fov_y_deg, w, h))) @ look_at(view.forward).T
    ref_dirs /= np.linalg.norm(ref_dirs, axis=-1, keepdims=True)
    assert np.abs(cam.pixel_dirs(w, h) - ref_dirs).max() < 1e-9


# ------------------------------------------------------------------------ study grids
@pytest.mark.parametrize("spacing", [10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 33.0])
def test_a_study_grid_covers_the_project_grid_centred(spacing):
    g = study_grid(GRID, spacing)
    lo, hi = g.bounds()
    assert lo[0] <= -40 and hi[0] >= 40 and lo[1] <= -40 and hi[1] >= 40
    assert (lo[0] + hi[0]) / 2 == pytest.approx(0.0) and (lo[1] + hi[1]) / 2 == pytest.approx(0.0)
    assert g.spacing == (spacing, spacing) and g.levels == GRID.levels and min(g.counts) >= 2
    assert hi[0] - lo[0] < 80 + 2 * spacing  # no more points than needed


def test_needed_points_are_exactly_the_corners_the_viewer_blends():
    g = study_grid(GRID, 20.0)
    rng = np.random.default_rng(1)
    pos = np.column_stack([rng.uniform(-40, 40, (6, 2)), np.full(6, 50.0)])
    pts = needed_points(g, pos)
    for p in pos:
        blend = [i for i, w in zip(g.cell(p).indices, g.cell(p).weights, strict=True) if w > 0]
        assert set(blend) <= set(pts)
    assert pts == sorted(set(pts)) and len(pts) <= 4 * len(pos)


def test_point_ranges_round_trip_through_the_bake_parser():
    from mrgrid.point_ranges import parse_points

    for pts in ([0], [0, 1, 2, 5, 7, 8], [3, 9, 10, 11, 24], list(range(25))):
        assert parse_points(format_points(pts), 25) == pts
    assert subproject_name(20.0) == "s020m" and subproject_name(12.5) == "s012_5m"


def test_a_subproject_shares_the_inputs_and_has_its_own_grid(tmp_path):
    from mrgrid.project import Project, ProjectSettings, Site

    parent = tmp_path / "p"
    Project(parent).create(ProjectSettings(name="x", site=Site(34.0, 135.0), grid=GRID))
    for name in ("inputs", "reconstruction", "sky", "truth"):
        (parent / name).mkdir(exist_ok=True)
        (parent / name / "marker").write_text(name)
    g = study_grid(GRID, 20.0)
    sub = make_subproject(parent, tmp_path / "e" / "s020m", g, {"bake": {"points": "0-3"}})
    p = Project(sub)
    assert p.load().grid == g and p.load().steps["bake"]["points"] == "0-3"
    assert (sub / "truth" / "marker").read_text() == "truth" and (sub / "inputs").is_symlink()
    before = (sub / "project.json").stat().st_mtime_ns
    make_subproject(parent, sub, g, {"bake": {"points": "0-3"}})  # unchanged: not rewritten
    assert (sub / "project.json").stat().st_mtime_ns == before
    (sub / "sky").unlink()
    (sub / "sky").mkdir()
    (sub / "sky" / "x").write_text("user data")
    with pytest.raises(FileExistsError, match="not the link"):
        make_subproject(parent, sub, g, {})


# ------------------------------------------------------------------------- options / report
@pytest.mark.parametrize(("change", "flag"), [
    ({"viewpoints": 0}, "--viewpoints"), ({"spacings_m": (20.0, float("nan"))}, "--spacings-m"),
    ({"spacings_m": ()}, "--spacings-m"), ({"directions": ("sideways",)}, "--directions"),
    ({"baselines": ("magic",)}, "--baselines"), ({"downward_pitch_deg": -95.0}, "--downward-pitch-deg"),
    ({"width": 4}, "--width"), ({"reference_samples": 0}, "--reference-samples"),
    ({"view_filter": "bicubic"}, "--view-filter"),
])
def test_bad_options_are_named(change, flag):
    with pytest.raises(InputError, match=flag):
        EvaluateOptions(**change).validate()


def test_summaries_average_over_the_views_that_have_the_region():
    row = lambda f, vf: {"all": {"flip": f, "psnr_db": 20.0, "ssim": 0.5},  # noqa: E731
                         "virtual": {"flip": vf, "psnr_db": None if vf is None else 10.0, "ssim": vf},
                         "real": {"flip": f, "psnr_db": 20.0, "ssim": 0.5}}
    s = summarise({"v00-downward": row(0.1, 0.3), "v00-horizontal": row(0.3, None)})
    assert s["flip_mean"] == pytest.approx(0.2) and s["virtual"]["flip"] == pytest.approx(0.3)
    assert s["by_direction"]["downward"]["flip"] == pytest.approx(0.1)
    assert json.dumps(_finite({"a": [float("inf"), np.float32(1.5)], "b": float("nan")}), allow_nan=False)


def test_findings_name_the_spacings_and_baselines_that_break_the_expected_order():
    study = [{"spacing_m": s, "flip_mean": f} for s, f in ((20, 0.20), (40, 0.19), (80, 0.30))]
    base = {"method": {"flip_mean": 0.2}, "nearest": {"flip_mean": 0.3, "beats_method_on_flip": False},
            "no_visibility": {"flip_mean": 0.1, "beats_method_on_flip": True}}
    f = findings(study, base)
    assert f["flip_rises_with_spacing"] is False and f["spacings_better_than_the_next_smaller"] == [40]
    assert f["method_beats_every_baseline_on_flip"] is False
    assert f["baselines_beating_the_method_on_flip"] == ["no_visibility"]
    assert findings(study[::2], {"method": {"flip_mean": 0.2}})["flip_rises_with_spacing"] is True
    one = findings(study[:1], {"method": {"flip_mean": 0.2}})  # one spacing: no trend, and the report says so
    assert one["flip_rises_with_spacing"] is False and one["spacings_compared"] == 1
    assert not one["spacings_better_than_the_next_smaller"]


# ------------------------------------------------------------------ the tiny demo, end to end
def _check_report(report: dict, spacings: list[float], baselines: list[str]) -> None:
    assert [r["spacing_m"] for r in report["grid_study"]] == spacings
    assert report["findings"]["method_beats_every_baseline_on_flip"], report["findings"]
    for r in report["grid_study"]:
        assert 0 < r["flip_mean"] < 1 and r["psnr_db"] > 10 and r["bytes_full_grid"] > 0
        assert r["points_rendered"] <= r["points_in_grid"]
    flips = [r["flip_mean"] for r in report["grid_study"]]
    assert flips[0] < flips[-1], f"quality should fall from {spacings[0]} m to {spacings[-1]} m: {flips}"
    base = report["baselines"]
    assert set(base) == {"method", *baselines}
    for name in baselines:
        assert base[name]["flip_mean"] > base["method"]["flip_mean"], (name, base)
    assert {"resample", "bake", "simplify", "package"} <= set(report["stage_seconds"])
    assert report["viewer_fps"]["ibr_simplified_fps"] > 0
    assert report["data_amounts"]["paper_area_table"][0]["points"] == 1681
    virtual = [v["metrics"]["method"]["virtual"]["pixels"] for v in report["views"]]
    assert all(n > 0 for n in virtual), "every view should see the virtual model"


@pytest.mark.blender
def test_evaluate_the_tiny_demo_site_in_one_command(tiny_run_project, capsys):
    from mrgrid.cli import main

    args = ["evaluate", str(tiny_run_project), "--progress", "none", "--viewpoints", "2", "--spacings-m", "20", "80",
            "--reference-samples", "16", "--fps-frames", "4", "--texture-size", "512", "--face-size", "32",
            "--bake-samples", "8", "--live", "--live-views", "2"]
    assert main(args) == 0
    out = tiny_run_project / "evaluation"
    report = json.loads((out / "report.json").read_text())
    _check_report(report, [20.0, 80.0], ["nearest", "no_visibility", "textured_mesh"])
    live = report["live"]["views"]  # the live objects against Cycles (docs/live-objects.md)
    assert len(live) == 2 and all(r["pixels"] >= 20 for r in live)
    assert np.mean([r["lit"]["flip"] for r in live]) < np.mean([r["flat"]["flip"] for r in live])
    assert all(r["lit"]["halves"] > r["flat"]["halves"] for r in live if r["lit"]["halves"] and r["flat"]["halves"])
    assert "Live objects against Cycles" in (out / "report.md").read_text()
    for name in ("report.md", "quality_vs_spacing.png", "data_vs_spacing.png", "views_downward.png",
                 "views_horizontal.png", "textured/atlas.png"):
        assert (out / name).stat().st_size > 100, name
    assert "Grid-size study" in (out / "report.md").read_text()
    capsys.readouterr()
    refs = {p: p.stat().st_mtime_ns for p in (out / "reference").glob("*.npz")}
    assert len(refs) == 4
    assert main(args) == 0  # resumes: the references and the study's steps are reused
    assert {p: p.stat().st_mtime_ns for p in (out / "reference").glob("*.npz")} == refs
    assert json.loads((out / "report.json").read_text())["live"] == report["live"]  # cached references
    assert json.loads((out / "report.json").read_text())["grid_study"] == report["grid_study"]


@pytest.mark.blender
@pytest.mark.slow
def test_evaluate_the_tiny_demo_site_with_the_defaults(tiny_project):
    """The README's evaluation command on tiny: 6 viewpoints × 2 directions, the paper's six spacings."""
    from mrgrid.cli import main

    assert main(["evaluate", str(tiny_project), "--progress", "none"]) == 0
    report = json.loads((tiny_project / "evaluation" / "report.json").read_text())
    _check_report(report, [10.0, 20.0, 40.0, 60.0, 80.0, 100.0], ["nearest", "no_visibility", "textured_mesh"])


def test_the_study_bakes_with_the_projects_blend_made_absolute(tmp_path):
    from mrgrid.project import Project, ProjectSettings, Site
    from operators.evaluate.grids import artist_blend

    root = tmp_path / "p"
    project = Project(root).create(ProjectSettings(name="x", site=Site(34.0, 135.0), grid=GRID))
    assert artist_blend(project) is None  # the template
    (root / "project.blend").write_bytes(b"BLENDER")
    assert artist_blend(project) == root / "project.blend"
    project.save(ProjectSettings(name="x", site=Site(34.0, 135.0), grid=GRID,
                                 steps={"bake": {"blend": "scenes/artist.blend"}}), overwrite=True)
    assert artist_blend(Project(root)) == root / "scenes" / "artist.blend"


def test_sub_project_links_can_be_overridden_per_file(tmp_path):
    from mrgrid.project import Project, ProjectSettings, Site

    root = tmp_path / "p"
    Project(root).create(ProjectSettings(name="x", site=Site(34.0, 135.0), grid=GRID))
    for name in ("inputs", "reconstruction", "sky", "truth"):
        (root / name).mkdir(exist_ok=True)
    (root / "truth" / "poses.json").write_text("{}")
    sub = make_subproject(root, tmp_path / "sub", study_grid(GRID, 20.0), {},
                          {"reconstruction": None, "reconstruction/poses.json": root / "truth" / "poses.json"})
    assert (sub / "inputs").is_symlink() and (sub / "sky").is_symlink()
    assert not (sub / "reconstruction").is_symlink() and (sub / "reconstruction").is_dir()
    assert (sub / "reconstruction" / "poses.json").resolve() == (root / "truth" / "poses.json").resolve()
    make_subproject(root, tmp_path / "sub", study_grid(GRID, 20.0), {}, {"reconstruction": None, "sky": None})
    assert (sub / "sky").is_dir() and not (sub / "sky").is_symlink()  # a link became a folder
    with pytest.raises(FileExistsError, match="is not the link"):  # a folder is never replaced by a link
        make_subproject(root, tmp_path / "sub", study_grid(GRID, 20.0), {})


def test_a_view_moved_onto_its_nearest_grid_point_keeps_its_direction():
    view = make_views(GRID, np.array([0.0, 40.0, 10.0]), EvaluateOptions(viewpoints=1))[0]
    g = study_grid(GRID, 20.0)
    at = view.at_grid_point(g)
    assert at.forward == view.forward and at.direction == view.direction
    assert np.allclose(at.position, g.position(g.nearest(view.position)))
    assert at.name == f"v00@20m-{view.direction}" and at.name != view.name
    assert np.linalg.norm(np.subtract(at.position, view.position)[:2]) <= 20.0 * math.sqrt(0.5) + 1e-9


@pytest.mark.blender
def test_the_error_budget_on_the_tiny_demo_site(tiny_run_project):
    """``evaluate --budget``: every row computed, rows differ where their stages differ, and at the
    grid points the all-truth row T0 has the smallest error of the T rows (only R0, the reference's
    own noise, is below it)."""
    from mrgrid.cli import main
    from mrgrid.jsonio import read_json

    settings = read_json(tiny_run_project / "project.json")
    settings["steps"]["package"] = {"lossless": False}  # lossy colour: the encoding row (T2) has a cost to show
    (tiny_run_project / "project.json").write_text(json.dumps(settings))
    args = ["evaluate", str(tiny_run_project), "--progress", "none", "--viewpoints", "1", "--directions", "downward",
            "--spacings-m", "40", "--baselines", "nearest", "--no-viewer-fps", "--width", "96", "--height", "64",
            "--reference-samples", "16", "--budget", "--budget-spacings-m", "40", "--face-size", "32",
            "--bake-samples", "8", "--budget-samples", "8"]
    assert main(args) == 0
    out = tiny_run_project / "evaluation"
    budget = json.loads((out / "report.json").read_text())["budget"]
    (sp,) = budget["spacings"]
    rows = {r["name"]: r for r in sp["rows"]}
    assert list(rows) == ["R0", "T0", "T1", "T2", "T3", "T4", "T5", "T6", "T7"]
    flip = {s: {n: r[s]["flip_mean"] for n, r in rows.items()} for s in ("inside", "at_points")}
    names = list(rows)[1:]
    for a, b in itertools.pairwise(names):
        assert flip["inside"][a] != pytest.approx(flip["inside"][b], abs=1e-6), (a, b)
        assert rows[b]["delta"]["inside"]["flip_mean"] == pytest.approx(flip["inside"][b] - flip["inside"][a])
    at = flip["at_points"]
    assert at["T0"] <= min(at[n] for n in names) + 1e-9
    assert at["T0"] == pytest.approx(at["T1"], abs=1e-6)  # at a grid point the proxy does not matter
    assert flip["inside"]["R0"] < flip["inside"]["T0"] and at["R0"] < at["T0"]
    assert flip["inside"]["T0"] < flip["inside"]["T7"]
    views = sp["views"]  # the rows' own grid-point views against the truth's
    assert all(views[n] == {"real": None, "mr": None} for n in ("T0", "T1", "T2"))
    assert views["T3"]["real"] is None and views["T3"]["mr"] > 0
    for n in ("T4", "T5", "T6", "T7"):
        assert 0 < views[n]["real"] < 1 and 0 < views[n]["mr"] < 1, (n, views[n])
    assert views["T4"]["real"] != pytest.approx(views["T7"]["real"], abs=1e-6)
    md = (out / "report.md").read_text()
    assert "Error budget" in md and "+ reconstructed poses (today)" in md and "grid-point views themselves" in md
    for name in ("budget_waterfall.png", "budget_40m_v00-downward.png", "budget_40m_v00_at40m-downward.png"):
        assert (out / name).stat().st_size > 100, name
    for row in ("T0", "T3", "T7"):
        assert (out / "budget" / "s040m" / row / "online" / "manifest.json").is_file()


def test_the_budget_splits_the_true_sun_from_its_sky_without_counting_it_twice(tmp_path):
    from mrgrid.conventions import equirect_dirs
    from mrgrid.exr import write_exr
    from operators.evaluate.budget_truth import split_sun, true_sun

    h, w = 64, 128
    dirs = equirect_dirs(w, h)
    sun = np.array([0.6, 0.0, 0.8])
    sky = np.ones((h, w, 3), np.float32) * np.array([0.5, 0.7, 1.0], np.float32)
    disc = dirs @ sun > np.cos(np.radians(4.0))
    sky[disc] = [900.0, 800.0, 500.0]
    (tmp_path / "truth").mkdir()
    write_exr(tmp_path / "truth" / "sky.exr", sky, half=False)
    without, e_sun, direction = split_sun(tmp_path)
    d_omega = (2 * np.pi / w) * (np.pi / h) * np.cos(np.arcsin(dirs[..., 2]))
    assert np.allclose(without[disc], [0.5, 0.7, 1.0])  # the disc's texels take the sky around it
    assert np.allclose(without[~disc], sky[~disc])
    expected = ((sky[disc] - [0.5, 0.7, 1.0]) * d_omega[disc, None]).sum(0)
    assert np.allclose(e_sun, expected, rtol=1e-6)  # what the disc held above the sky: nothing twice
    assert np.degrees(np.arccos(direction @ sun)) < 1.0
    j = true_sun(tmp_path)
    assert j["strength"] == pytest.approx(expected.max()) and max(j["colour"]) == pytest.approx(1.0)


def test_a_live_objects_camera_moves_round_it_when_the_truth_hides_it():
    """The first camera place square to the sun from which the object is not hidden; the least hidden
    one when every place is; the first place when nothing is checked."""
    from operators.evaluate.live import CAMERA_PLACES, _camera

    v = {"centre": np.array([10.0, 5.0, 1.0]), "size": 2.0}
    sun = np.array([0.0, -0.6, 0.8])
    opts = EvaluateOptions()
    seen = []

    def hidden(eye, obj):
        seen.append(eye)
        return 1.0 if eye[0] > obj["centre"][0] else 0.0  # a wall east of the object

    cam, place = _camera(v, sun, opts, hidden)
    assert place == {"side": -1.0, "elevation_deg": 20.0, "hidden_share": 0.0} and len(seen) == 2
    assert cam.position[0] < v["centre"][0] and cam.position[2] > v["centre"][2]
    np.testing.assert_allclose(np.linalg.norm(cam.position - v["centre"]), opts.live_distance * v["size"])
    _, worst = _camera(v, sun, opts, lambda eye, obj: 0.9 - 0.1 * (eye[2] > 5))
    assert worst["hidden_share"] == pytest.approx(0.8) and worst["elevation_deg"] == CAMERA_PLACES[2][1]
    _, first = _camera(v, sun, opts)
    assert first == {"side": 1.0, "elevation_deg": 20.0, "hidden_share": 0.0}
