"""The bake step without Blender: compositing maths, point ranges, planning/resume, options, CLI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrgrid.errors import InputError
from mrgrid.options import field_docs
from mrgrid.point_ranges import expand_ranges, format_points, parse_points
from mrgrid.project import Project
from mrgrid.views import read_view, write_view
from operators.bake import composite as mc
from operators.bake.options import BakeOptions
from operators.bake.plan import plan_bake
from operators.bake.step import bake_status

S = 8


def _cube(*tail, value=0.0):
    return np.full((6, S, S, *tail), value, np.float32)


# ----------------------------------------------------------------- compositing
def test_composite_is_real_times_shadow_times_one_minus_alpha_plus_virtual():
    rng = np.random.default_rng(0)
    real = rng.uniform(0, 4, (6, S, S, 3)).astype(np.float32)
    real_d = rng.uniform(1, 100, (6, S, S)).astype(np.float32)
    comb = rng.uniform(0, 1, (6, S, S, 4)).astype(np.float32)
    comb[..., :3] *= comb[..., 3:]  # premultiplied
    shadow = rng.uniform(0, 1.2, (6, S, S, 3)).astype(np.float32)
    z = rng.uniform(1, 100, (6, S, S)).astype(np.float32)
    rgb, depth = mc.composite_mr(real, real_d, comb, shadow, z)
    np.testing.assert_allclose(rgb, real * shadow * (1 - comb[..., 3:]) + comb[..., :3], rtol=1e-6)
    virt = np.where(comb[..., 3] >= 0.5, z, np.inf)
    np.testing.assert_array_equal(depth, np.minimum(real_d, virt))


def test_virtual_depth_ignores_background_and_uncovered_texels():
    alpha = _cube(value=1.0)
    alpha[0] = 0.2
    z = _cube(value=10.0)
    z[1] = 1e10  # Cycles' background Z
    d = mc.virtual_depth(z, alpha)
    assert np.all(np.isinf(d[0])) and np.all(np.isinf(d[1])) and np.all(d[2:] == 10)


def test_influence_mask_grows_and_leaves_far_texels_exact():
    alpha = _cube()
    noisy = _cube(3, value=1.0)
    noisy[2, 4, 4] = 0.5  # one shadowed texel
    alpha[5, 0, 0] = 0.1  # one virtual texel
    mask = mc.influence_mask(alpha, noisy, margin=1)
    assert mask[2, 3:6, 3:6].all() and mask.sum() == 9 + 4
    denoised = _cube(3, value=1.013)  # what OIDN makes of an exact 1
    real = _cube(3, value=0.5)
    comb = _cube(4)
    comb[..., :3] = 0.002  # denoiser colour smear where alpha = 0
    rgb, depth, a, factor = mc.differential_composite(real, _cube(value=5.0), comb, denoised, noisy, _cube(value=9.0),
                                                      margin=1)
    assert np.array_equal(rgb[~mask], real[~mask]) and np.all(factor[~mask] == 1)
    assert np.allclose(rgb[2, 4, 4], 0.5 * 1.013 + 0.002)
    assert np.array_equal(depth, _cube(value=5.0))


def test_dilate_matches_a_brute_force_reference():
    rng = np.random.default_rng(1)
    m = rng.uniform(size=(6, S, S)) > 0.93
    got = mc.dilate(m, 2)
    ref = np.zeros_like(m)
    for f, r, c in zip(*np.nonzero(m), strict=True):
        ref[f, max(0, r - 2):r + 3, max(0, c - 2):c + 3] = True
    assert np.array_equal(got, ref)


def test_shapes_are_checked():
    with pytest.raises(ValueError, match=r"real_rgb.shape=\(6, 8, 8\)"):
        mc.composite_mr(_cube(), _cube(), _cube(4), _cube(3), _cube())


# ----------------------------------------------------------------- point ranges
def test_parse_points():
    assert parse_points("0-3,7, 5", 10) == [0, 1, 2, 3, 5, 7]
    assert parse_points(None, 3) == [0, 1, 2] == parse_points("all", 3) == parse_points("", 3)
    for bad, msg in (("3-1", "reversed"), ("0-10", "outside"), ("a", "bad point range"), ("-1", "bad")):
        with pytest.raises(ValueError, match=msg):
            parse_points(bad, 10)
    with pytest.raises(ValueError, match="0 points"):
        parse_points(None, 0)



def test_expand_ranges_has_no_grid_to_bound_it():
    assert expand_ranges("1, 4-6,2") == [1, 2, 4, 5, 6] and expand_ranges(" ") == []
    for bad in ("x", "6-4", "1,,2"):
        with pytest.raises(ValueError):
            expand_ranges(bad)

@given(st.sets(st.integers(0, 60), min_size=1))
def test_format_points_round_trips(points):
    assert parse_points(format_points(sorted(points)), 61) == sorted(points)


# ----------------------------------------------------------------- options and registry
def test_every_option_is_documented_and_checked():
    docs = field_docs(BakeOptions)
    assert {f.name for f in dataclasses.fields(BakeOptions)} <= set(docs)
    with pytest.raises(InputError, match="samples"):
        BakeOptions(samples=0).check()


def test_bake_is_registered_between_resample_and_simplify():
    from mrgrid import steps

    names = [s.name for s in steps.STEPS]
    bake = steps.step("bake")
    assert bake.needs == ("bpy",) and bake.load("options") is BakeOptions
    for before, after in (("resample", "bake"), ("bake", "simplify"), ("simplify", "package")):
        if before in names and after in names:
            assert names.index(before) < names.index(after)


def test_cli_has_the_bake_command_with_points(capsys):
    from mrgrid.cli import main

    with pytest.raises(SystemExit):
        main(["bake", "--help"])
    out = capsys.readouterr().out
    assert "--points" in out and "--samples" in out and "--no-denoise" in out and "0-20,25" in out


def test_batch_script_reads_only_after_double_dash():
    from operators.bake.blender import batch

    assert batch._script_argv(["blender", "-b", "x.blend", "--python", "batch.py", "--", "bake", "--points", "0-2"]) \
        == ["bake", "--points", "0-2"]
    assert batch._script_argv(["blender", "-b"]) == []
    args = batch.build_parser().parse_args(["bake", "--points", "0-20", "--samples", "4", "--no-denoise"])
    assert args.opt_points == "0-20" and args.opt_samples == 4 and args.opt_denoise is False


# ----------------------------------------------------------------- planning and resume
@pytest.fixture
def synth(tmp_path):
    from helpers.bake_synth import make_project

    return make_project(tmp_path / "p", size=S)


def _fake_bake(project: Project, n: int) -> None:
    plan = plan_bake(project, BakeOptions(points=str(n), force=True))
    rgb, depth, _ = read_view(plan.real.path(n))
    write_view(plan.mr.path(n), rgb, depth)
    plan.mr.record(n, real_sha256=plan.real.points[n]["sha256"], deps={**plan.deps, "real": plan.real.points[n]["sha256"]})


def test_plan_resumes_and_redoes_invalid_or_stale_points(synth):
    opts = BakeOptions()
    assert plan_bake(synth, opts).todo == [0, 1]
    _fake_bake(synth, 0)
    _fake_bake(synth, 1)
    plan = plan_bake(synth, opts)
    assert plan.todo == [] and plan.done == [0, 1] and bake_status(synth, opts).complete
    mr1 = synth.path("mr_views", "p00001.exr")
    mr1.write_bytes(mr1.read_bytes()[:-10] + b"corrupted!")  # same size, other digest
    assert plan_bake(synth, opts).todo == [1]
    _fake_bake(synth, 1)
    from mrgrid.views import ViewIndex

    real = ViewIndex.open(synth.path("real_views"), "real", plan.grid, S)
    rgb, depth, _ = read_view(real.path(0))
    write_view(real.path(0), rgb * 2, depth)  # resample re-made point 0
    real.record(0)
    stale = plan_bake(synth, opts)
    assert stale.todo == [0] and stale.reasons[0] == ["real"]
    assert plan_bake(synth, dataclasses.replace(opts, force=True)).todo == [0, 1]
    st_ = bake_status(synth, opts)
    assert not st_.complete and "1/2" in st_.detail and "p 0 (real changed)" in st_.detail
    # every dependency named: the samples, a virtual model
    changed = plan_bake(synth, dataclasses.replace(opts, samples=opts.samples + 1))
    assert changed.reasons == {0: ["real", "options"], 1: ["options"]}
    (synth.path("virtual") / "box.obj").write_text((synth.path("virtual") / "box.obj").read_text() + "\n")
    assert plan_bake(synth, opts).reasons[1] == ["virtual"]


def test_bad_input_names_the_file_or_field(synth, tmp_path):
    with pytest.raises(InputError, match="points: point range '5' outside"):
        plan_bake(synth, BakeOptions(points="5"))
    (synth.path("real_views") / "views.json").unlink()
    with pytest.raises(InputError, match=r"real_views/views.json: file not found \(run `mrgrid resample` first\)"):
        plan_bake(synth, BakeOptions())
    assert "views.json" in bake_status(synth, BakeOptions()).detail
    from helpers.bake_synth import make_project

    other = make_project(tmp_path / "q", size=S)
    import shutil

    shutil.rmtree(other.path("mr_views"))
    other.path("mr_views").write_text("a file where the output folder should be")
    with pytest.raises(InputError, match="cannot write the output folder"):
        plan_bake(other, BakeOptions())


def test_a_grid_of_zero_points_is_an_input_error(synth):
    import json

    d = json.loads(synth.settings_file.read_text())
    d["grid"]["counts"] = [0, 1]
    synth.settings_file.write_text(json.dumps(d))
    with pytest.raises(InputError, match="project.json: grid.counts"):
        plan_bake(synth, BakeOptions())


def test_concurrent_workers_keep_each_others_records(synth):
    from operators.bake.plan import record_point

    a = plan_bake(synth, BakeOptions(points="0"))  # two workers open the index before either writes
    b = plan_bake(synth, BakeOptions(points="1"))
    for plan, n in ((a, 0), (b, 1)):
        rgb, depth, _ = read_view(plan.real.path(n))
        write_view(plan.mr.path(n), rgb, depth)
        record_point(plan.mr, n, real_sha256=plan.real.points[n]["sha256"],
                     deps={**plan.deps, "real": plan.real.points[n]["sha256"]})
    assert plan_bake(synth, BakeOptions()).done == [0, 1]


def test_exr_helper_process_round_trips_views_and_errors(synth, tmp_path):
    import sys

    from operators.bake.exr_io import InProcess, Worker

    real = synth.path("real_views", "p00000.exr")
    worker = Worker(sys.executable)
    try:
        rgb, depth, extra = worker.read_view(real)
        ref = InProcess().read_view(real)
        assert np.array_equal(rgb, ref[0]) and np.array_equal(depth, ref[1])
        out = worker.write_view(tmp_path / "copy.exr", rgb, depth, extra={"A": np.zeros_like(depth)})
        assert out.is_file() and np.array_equal(read_view(out)[0], rgb)
        with pytest.raises(InputError, match="EXR file not found"):
            worker.read_view(tmp_path / "missing.exr")
    finally:
        worker.close()


def test_dry_run_says_what_would_be_baked_and_why(synth, capsys):
    from mrgrid.cli import main

    assert main(["bake", str(synth.root), "--dry-run"]) == 0
    assert "bake: would run: 0/2 grid points baked and current; to bake: p 0-1 (never baked)" in capsys.readouterr().out
    _fake_bake(synth, 0)
    _fake_bake(synth, 1)
    assert main(["bake", str(synth.root), "--dry-run"]) == 0
    assert "bake: nothing to do: 2/2 grid points baked and current" in capsys.readouterr().out
    assert main(["bake", str(synth.root), "--dry-run", "--samples", "5"]) == 0
    assert "to bake: p 0-1 (options changed)" in capsys.readouterr().out
