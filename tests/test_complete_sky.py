"""complete-sky on synthetic projects: Si recovery, fill error, outputs, resume, overrides, bad input."""

import json
import math
import os
import shutil

import numpy as np
import pytest
from PIL import Image

from mrgrid.cli import main
from mrgrid.conventions import decode_srgb8, encode_srgb8, equirect_dirs
from mrgrid.conventions.colour import LUMA
from mrgrid.errors import InputError
from mrgrid.exr import read_exr, read_exr_rgb
from mrgrid.poses import PoseSet
from mrgrid.progress import Progress
from mrgrid.steps import run_step, step
from operators.complete_sky.allsky import allsky_relative_luminance
from operators.complete_sky.complete import UnifiedSky, complete_sky
from operators.complete_sky.options import CompleteSkyOptions
from operators.complete_sky.sky_grid import ColourMode, SkyGrid
from operators.complete_sky.step import complete_sky_status, run_complete_sky
from tests.helpers.synth_sky import SKY_CHROMA, SynthSky, make_project, zenith_cap_mask

SIZE = 256  # sky image side in these tests: half the 512-pixel capture width, the default
OPTS = CompleteSkyOptions()


def _run(project, opts=OPTS):
    return run_step(step("complete-sky"), project, opts, Progress.silent())


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A synthetic project (Si = 1.3) completed once with the default options."""
    project, sky = make_project(tmp_path_factory.mktemp("sky") / "p", si=1.3)
    result = _run(project)
    return project, sky, result


@pytest.fixture
def fresh(tmp_path, done):
    """A copy of the completed project, free to modify."""
    project, sky, _ = done
    shutil.copytree(project.root, tmp_path / "p")
    from mrgrid.project import Project

    return Project(tmp_path / "p"), sky


def _completed(project):
    grid = SkyGrid.make(SIZE)
    ch = read_exr(project.path("sky", "completed.exr"))
    rgb = np.stack([grid.from_image(ch[c]) for c in "RGB"], axis=-1).astype(float)
    return grid, rgb, grid.from_image(ch["model"])


def _rel(a, b):
    return float(np.mean(np.abs(a - b) / b))


def test_si_recovered_exactly_and_fill_error_below_one_percent(done):
    project, sky, result = done
    r = result.report
    assert r["sky_index"]["si_opt"] == 1.3 and r["sky_index"]["per_channel"] == [1.3, 1.3, 1.3]
    grid, rgb, model = _completed(project)
    hole, truth = model >= 1, sky.radiance(grid.dirs)
    assert hole.sum() > 500
    err_lum = _rel(rgb[hole] @ LUMA, truth[hole] @ LUMA)
    err_rgb = [_rel(rgb[hole, c], truth[hole, c]) for c in range(3)]
    print(f"\nSi_opt {r['sky_index']['si_opt']} (true 1.3); fill error in the model region: "
          f"luminance {err_lum:.4%}, R G B {[f'{e:.4%}' for e in err_rgb]}")
    assert err_lum < 0.01 and max(err_rgb) < 0.01
    assert r["zenith_luminance"]["luminance"] == pytest.approx(sky.lz, rel=0.01)


@pytest.mark.parametrize("si", [0.0, 0.6, 2.0])
def test_si_recovered_on_the_sky_image_for_other_indices(si):
    # The same on the sky image directly (8-bit quantised, zenith cap of 25° hidden).
    grid = SkyGrid.make(128)
    sun = np.array([0.5, -0.6, 0.62]) / np.linalg.norm([0.5, -0.6, 0.62])
    truth = SynthSky(si, 0.2, sun).radiance(grid.dirs)
    codes = encode_srgb8(truth)  # what an 8-bit capture records
    seen = decode_srgb8(codes)
    hole = grid.dirs[:, 2] >= math.cos(math.radians(25))
    sat = codes.max(axis=1) >= 250
    u = UnifiedSky(np.where(hole[:, None], 0, seen), (~hole).astype(float), sat & ~hole, 1)
    out = complete_sky(u, grid, sun, mode=ColourMode.PER_CHANNEL, blend_px=0, ring_px=3)
    assert out.fit.luminance.si == si
    assert _rel(out.rgb[hole] @ LUMA, truth[hole] @ LUMA) < 0.01


def test_outputs_are_hdr_exr_and_paste_matches_the_truth(done):
    project, sky, result = done
    sky_dir = project.path("sky")
    for name in ("unified.exr", "completed.exr", "unified.png", "completed.png", "completion.json"):
        assert (sky_dir / name).is_file(), name
    assert sorted(read_exr(sky_dir / "unified.exr")) == ["A", "B", "G", "R", "count"]
    poses = PoseSet.read(project.path("reconstruction", "poses.json"))
    pano = poses.panoramas[0]
    out = read_exr_rgb(sky_dir / "captures" / "c000.exr")
    src = decode_srgb8(np.asarray(Image.open(project.root / pano.image).convert("RGB")))
    assert out.shape == src.shape
    width = src.shape[1]
    dirs_in_world = equirect_dirs(width, width // 2) @ pano.rotation.T
    mask = zenith_cap_mask(width, 30.0)
    filled = mask & (dirs_in_world[..., 2] > 0.02)
    err = _rel(out[filled] @ LUMA, sky.radiance(dirs_in_world[filled]) @ LUMA)
    print(f"\npasted sky vs truth in capture 0's mask: {err:.4%}")
    assert err < 0.01
    far = ~mask & (dirs_in_world[..., 2] < math.cos(math.radians(40)))
    assert np.allclose(out[far], src[far], rtol=2e-3, atol=1e-4)  # half floats of the linearised input


def test_report_keys_and_shares(done):
    project, _, result = done
    report = json.loads(project.report_path("complete-sky").read_text())
    for key in ("sky_index", "zenith_luminance", "solar_position", "missing_area", "sky_image",
                "captures", "colour", "model_gain", "timings", "options"):
        assert key in report, key
    m = report["missing_area"]
    assert m["filled_by_eq1_share"] > 0.1 and m["filled_by_model_share"] > 0.1
    assert m["filled_by_eq1_share"] + m["filled_by_model_share"] == pytest.approx(1.0)
    assert 30 < report["solar_position"]["elevation_deg"] < 80 and "pvlib" in report["solar_position"]["library"]
    assert len(report["captures"]) == 6 and all(c["filled_pixels"] > 0 for c in report["captures"])
    assert len(report["sky_index"]["search"]) == 21 and report["zenith_luminance"]["from"] == "ring"


def test_second_run_skips_and_a_lost_capture_is_redone(fresh):
    project, _ = fresh
    assert complete_sky_status(project, OPTS).complete
    before = {p: p.stat().st_mtime_ns for p in project.path("sky").rglob("*.exr")}
    again = _run(project)
    assert again.report["timings"]["captures_pasted"] == 0
    assert {p: p.stat().st_mtime_ns for p in project.path("sky").rglob("*.exr")} == before
    os.remove(project.path("sky", "captures", "c002.exr"))
    status = complete_sky_status(project, OPTS)
    assert not status.complete and status.detail == "5/6 captures completed"
    assert _run(project).report["timings"]["captures_pasted"] == 1


def test_artist_overrides_fixed_si_and_gain(fresh, done):
    project, _ = fresh
    _, base, model = _completed(done[0])
    opts = CompleteSkyOptions(sky_index=0.5, model_gain=2.0)
    assert not complete_sky_status(project, opts).complete  # other options: outputs are stale
    r = _run(project, opts).report
    assert r["sky_index"]["si_opt"] == 0.5 and r["sky_index"]["source"] == "fixed" and r["model_gain"] == 2.0
    grid, rgb, _ = _completed(project)
    hole = model >= 1
    sun = np.array(r["solar_position"]["direction_enu"])
    shape = allsky_relative_luminance(grid.dirs[hole], sun, 0.5)
    lz = np.array(r["zenith_luminance"]["rgb"])
    assert np.allclose(rgb[hole], 2.0 * lz * shape[:, None], rtol=1e-5)
    assert np.allclose(lz / lz.sum(), SKY_CHROMA / SKY_CHROMA.sum(), atol=0.01)


def test_cli_runs_and_bad_input_is_one_line(fresh, capsys):
    project, _ = fresh
    assert main(["complete-sky", str(project.root), "--progress", "none"]) == 0
    project.path("inputs", "mask.png").unlink()
    assert main(["complete-sky", str(project.root), "--progress", "none"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mask.png: mask not found" in err[0]


def _expect(project, match, opts=OPTS):
    with pytest.raises(InputError, match=match):
        run_complete_sky(project, opts, Progress.silent())


def test_bad_masks(fresh):
    project, _ = fresh
    mask = project.path("inputs", "mask.png")
    Image.new("L", (100, 50)).save(mask)
    _expect(project, r"c000.png: size 512×256 differs from inputs/mask.png 100×50")
    Image.new("L", (512, 256), 255).save(mask)
    _expect(project, "mask.png: the mask covers every pixel")
    mask.write_bytes(b"not a png")
    _expect(project, "mask.png: not a readable image")


def test_unposed_captures_and_missing_poses(fresh):
    project, _ = fresh
    Image.new("RGB", (512, 256)).save(project.path("captures", "extra.png"))
    _expect(project, r"poses.json: 1 capture\(s\) have no pose: inputs/captures/extra.png")
    r = run_complete_sky(project, CompleteSkyOptions(skip_unregistered=True), Progress.silent())
    assert r.report["unregistered"] == ["inputs/captures/extra.png"]
    project.path("reconstruction", "poses.json").unlink()
    _expect(project, "poses.json: .*not found")
    assert not complete_sky_status(project, OPTS).complete


def _set_time(project, value):
    d = json.loads(project.settings_file.read_text())
    d["site"]["capture_time_utc"] = value
    project.settings_file.write_text(json.dumps(d))


def test_capture_time_missing_or_without_zone(fresh):
    project, _ = fresh
    _set_time(project, "2026-05-01T01:30:00")
    _expect(project, r"project.json: site.capture_time_utc: .* has no time zone")
    _set_time(project, None)
    _expect(project, r"project.json: site.capture_time_utc: no capture time")


def test_bad_options_name_the_option(fresh):
    project, _ = fresh
    _expect(project, "option sky_index: expected 0 … 2", CompleteSkyOptions(sky_index=2.5))
    _expect(project, "option model_gain", CompleteSkyOptions(model_gain=0))


def test_bench_against_a_truth_sky(fresh):
    # The demo-site comparison: sky/completed.exr vs truth/sky.exr (an equirect in radiance units).
    from mrgrid.exr import write_exr
    from operators.complete_sky.bench import bench_project

    project, sky = fresh
    dirs = equirect_dirs(512, 256)
    truth = np.where((dirs[..., 2] > 0)[..., None], sky.radiance(dirs), 0.05) * 3.0  # another exposure
    write_exr(project.root / "truth" / "sky.exr", truth.astype(np.float32), half=False)
    r = bench_project(project.root)
    assert r["exposure_scale"] == pytest.approx(3.0, rel=0.01)
    assert r["model_error"] < 0.01 and r["captured_error"] < 0.01


def test_bench_sky_on_the_bundled_hdris(capsys):
    import importlib.util

    if importlib.util.find_spec("bpy") is None:
        pytest.skip("the HDR skies ship inside the bpy wheel")
    skies = ["city", "sunrise", "sunset"]
    assert main(["bench", "sky", "--json", "--sky-size", "128", "--skies", *skies]) == 0
    result = json.loads(capsys.readouterr().out)
    assert sorted(result["skies"]) == sorted(skies)
    for name, e in result["skies"].items():
        assert set(e) == {"model", "mean_fill", "telea"}
        assert e["model"] < e["mean_fill"], name
        if e["telea"] is not None:  # OpenCV installed
            assert e["model"] < e["telea"], name
