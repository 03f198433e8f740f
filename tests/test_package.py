"""Step package, mrgrid info, the package bench and the visibility check, on synthetic views."""

import json
import shutil

import numpy as np
import pytest

from mrgrid.cli import main as cli
from mrgrid.cli.info import info, spacing_table
from mrgrid.dataset import check_dataset, read_manifest
from mrgrid.encodings import DEPTH_CODECS
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.pointfiles import read_colour, read_depth
from mrgrid.progress import Progress
from mrgrid.views import ViewIndex, read_view, write_view
from operators.package import bench as package_bench
from operators.package import visibility
from operators.package.options import PackageOptions
from operators.package.step import package_status, run_package
from operators.simplify.options import SimplifyOptions
from operators.simplify.step import run_simplify
from tests.helpers.synth_views import GRID, make_project, view_arrays

S = 16


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A project with mr and real views, point 3 of mr missing, and a simplified mesh."""
    project = make_project(tmp_path_factory.mktemp("pkg") / "p", face_size=S, skip={"mr": [3]})
    run_simplify(project, SimplifyOptions(target_triangles=400, error_samples=200), Progress.silent())
    return project


@pytest.fixture
def project(base, tmp_path):
    shutil.copytree(base.root, tmp_path / "p")
    return type(base)(tmp_path / "p")


def _run(project, **kw):
    """Package the fixture project, whose point 3 has no MR view (allowed unless the test says not)."""
    return run_package(project, PackageOptions(**{"allow_missing": True, **kw}), Progress.silent())


def test_package_writes_a_valid_dataset_that_decodes_to_the_views(project):
    res = _run(project, lossless=True)
    out = project.path("online")
    check = check_dataset(out)
    assert check.ok, check.issues
    m = check.manifest
    assert m.colour.encoding == "webp-srgb8" and m.depth.encoding == "webp-log16" and m.version == "1.1"
    assert [v.name for v in m.views.variants] == ["mr", "real"] and m.views.default == "mr"
    assert m.mesh is not None and m.mesh.axes == "gltf-y-up" and "quadric" in m.mesh.source
    assert [s.step for s in m.provenance.steps] == ["simplify", "package"]
    assert m.provenance.steps[-1].options["lossless"] is True
    pt = m.point(1)
    rgb, depth, _ = read_view(project.path("mr_views", "p00001.exr"))  # half-float colour
    from mrgrid.conventions import cube_to_strip, encode_srgb8

    got = read_colour(out / pt.variants["mr"].colour.path, "webp-srgb8")
    want = cube_to_strip(rgb)
    assert np.array_equal(encode_srgb8(got), encode_srgb8(want)), "lossless WebP keeps the 8-bit codes"
    d = read_depth(out / pt.depth_for("mr").path, m.depth.encoding, m.depth.params)
    ds = cube_to_strip(depth[..., None])[..., 0]
    fin = np.isfinite(ds)
    assert np.array_equal(np.isfinite(d), fin)
    bound = DEPTH_CODECS["webp-log16"].error_bound(ds[fin], m.depth.params)
    assert np.all(np.abs(d[fin] - ds[fin]) <= bound + ds[fin] * 2.0**-23)
    assert m.depth.params["near_m"] <= ds[fin].min() and m.depth.params["far_m"] >= ds[fin].max(), "from the views"
    assert res.report["bytes"]["per_point"] > 0 and res.report["points"] == 3


def test_real_variant_gets_its_own_depth_only_where_it_differs(project):
    _run(project)
    m = read_manifest(project.path("online"))
    for pt in m.points:
        assert pt.variants["mr"].depth is None
        assert pt.variants["real"].depth is not None, "the real world has no box: other depths"


def test_missing_and_corrupt_points_are_listed_with_reasons(project):
    exr = project.path("real_views", "p00001.exr")
    data = bytearray(exr.read_bytes())
    data[len(data) // 2] ^= 0xFF
    exr.write_bytes(bytes(data))
    res = _run(project, allow_missing=True)
    m = read_manifest(project.path("online"))
    assert m.missing_points == (1, 3) and [p.index for p in m.points] == [0, 2]
    reasons = res.report["missing_points"]
    assert "mr_views/p00003.exr not recorded" in reasons["3"][0]
    assert "real_views/p00001.exr differs from the digest" in reasons["1"][0] and "corrupt" in reasons["1"][0]
    assert not list(project.path("online", "points").glob("p00001.*")), "no files of a missing point"


def test_a_missing_point_stops_the_step_unless_allowed(project):
    with pytest.raises(InputError, match=r"1 grid point.*p00003: mr: mr_views/p00003\.exr not recorded.*--allow-missing"):
        _run(project, allow_missing=False)
    assert not project.path("online", "manifest.json").exists()


def test_unreadable_view_with_a_matching_digest_is_named(project):
    idx = ViewIndex.open(project.path("mr_views"), "mr", GRID, S)
    idx.path(2).write_bytes(b"not an exr at all")
    idx.record(2)
    with pytest.raises(InputError, match=r"mr_views/p00002\.exr.*(OpenEXR|read)"):
        _run(project)


def test_rerun_encodes_nothing_and_status_tracks_views_and_options(project):
    opts = PackageOptions(allow_missing=True)
    assert not package_status(project, opts).complete
    assert run_package(project, opts, Progress.silent()).report["points_encoded_this_run"] == 3
    assert package_status(project, opts).complete
    files = {p.name: p.stat().st_mtime_ns for p in project.path("online", "points").iterdir()}
    assert run_package(project, opts, Progress.silent()).report["points_encoded_this_run"] == 0
    assert files == {p.name: p.stat().st_mtime_ns for p in project.path("online", "points").iterdir()}
    assert not package_status(project, PackageOptions(allow_missing=True, colour_quality=70)).complete
    damaged = project.path("online", "points", "p00000.depth.webp")
    damaged.write_bytes(damaged.read_bytes()[:-1] + b"\x00")
    assert run_package(project, opts, Progress.silent()).report["points_encoded_this_run"] == 1, "re-made"
    assert check_dataset(project.path("online")).ok
    # the missing point arrives: it is packaged and the status follows
    idx = ViewIndex.open(project.path("mr_views"), "mr", GRID, S)
    write_view(idx.path(3), *view_arrays(GRID, 3, S, "mr"))
    idx.record(3)
    assert not package_status(project, opts).complete
    res = run_package(project, opts, Progress.silent())
    assert res.report["points"] == 4 and read_manifest(project.path("online")).missing_points == ()


@pytest.mark.parametrize("depth", ["png16-linear", "png8-linear", "webp-log12", "webp-log16"])
def test_other_depth_encodings_and_png_colour(project, depth):
    _run(project, depth_encoding=depth, colour_encoding="png-srgb8")
    m = read_manifest(project.path("online"))
    assert m.depth.encoding == depth and m.depth.params["far_m"] > m.depth.params["near_m"]
    assert check_dataset(project.path("online")).ok


def test_mesh_is_required_unless_no_mesh(project):
    project.path("online", "mesh.glb").unlink()
    with pytest.raises(InputError, match=r"mesh\.glb.*mrgrid simplify"):
        _run(project)
    _run(project, mesh=False)
    assert read_manifest(project.path("online")).mesh is None


def test_variant_without_views_is_explained(project):
    shutil.rmtree(project.path("real_views"))
    with pytest.raises(InputError, match=r"real_views.*views\.json.*--variants"):
        _run(project)
    _run(project, variants=("mr",))
    assert [v.name for v in read_manifest(project.path("online")).views.variants] == ["mr"]


def test_lossy_colour_is_smaller_and_close(project):
    from mrgrid.conventions import cube_to_strip

    out = project.path("online")
    sizes = {}
    for lossless in (True, False):
        _run(project, colour_quality=90, lossless=lossless)
        m = read_manifest(out)
        sizes[lossless] = m.point(0).variants["mr"].colour.bytes
    got = read_colour(out / m.point(0).variants["mr"].colour.path, "webp-srgb8")
    want = cube_to_strip(view_arrays(GRID, 0, S, "mr")[0])
    assert sizes[False] != sizes[True]  # (at 16² lossy is not smaller: headers; 512²: the bench)
    # 16² faces of hard checker edges are WebP's worst case (4:2:0 chroma); 512² bakes: docs
    assert package_bench.psnr_db(package_bench.display_srgb(want), package_bench.display_srgb(got)) > 25


def test_cli_package_and_info(project, capsys, caplog):
    args = ["package", str(project.root), "--progress", "none", "--colour-quality", "80"]
    assert cli(args) == 1  # point 3 has no MR view: named, nothing written
    err = capsys.readouterr().err
    assert "p00003: mr: mr_views/p00003.exr not recorded" in err and "--allow-missing" in err
    assert not project.path("online", "manifest.json").exists()
    assert cli([*args, "--allow-missing"]) == 0
    assert "1 grid point(s) left out (--allow-missing): p00003" in caplog.text  # the CLI logs to stderr
    assert cli(["info", str(project.path("online")), "--json"]) == 0
    r = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert r["points"] == 3 and r["missing_points"] == 1 and r["bytes"]["mesh"] > 0
    assert [row["spacing_m"] for row in r["table"]] == [10, 20, 40, 80, 100, 200]


# ---------------------------------------------------------------------- info
def test_info_table_reproduces_the_papers_table_iii():
    rows = spacing_table((400, 400), 1, [10, 20, 40, 80, 100, 200], 1.0, 0.0, 0, 6 * 512 * 512 * 4)
    assert [(r["points"], r["table3_bytes"] / 2**20) for r in rows] == [
        (1681, 10086), (441, 2646), (121, 726), (36, 216), (25, 150), (9, 54)]


def test_info_scales_to_other_areas_and_faces(project):
    _run(project)
    m = read_manifest(project.path("online"))
    r = info(m, [20.0], (400, 400), face_size=512)
    row = r["table"][0]
    assert row["points"] == 441
    assert row["bytes"] == pytest.approx(441 * r["bytes_per_point"] * (512 / S) ** 2 + r["bytes"]["mesh"])


@pytest.mark.parametrize("log", ["webp-log12", "webp-log16"])
def test_webp_log_package_and_the_viewer_decode_it_like_png16_inverse(project, log):
    from online_viewer.decode import decode_view

    out, views = project.path("online"), {}
    for depth in ("png16-inverse", log):
        _run(project, depth_encoding=depth)
        check = check_dataset(out)
        assert check.ok, check.issues
        m = check.manifest
        assert m.version == "1.1" and m.depth.encoding == depth
        pt = m.point(1)
        views[depth] = decode_view(out / pt.variants["mr"].colour.path, out / pt.depth_for("mr").path, m,
                                   (1.0, 4096.0))
    m = read_manifest(out)
    p = m.depth.params
    assert p["near_m"] > 0 and p["far_m"] > p["near_m"] and all(f.endswith(".webp") for f in _depth_files(m))
    rgb, depth, _ = read_view(project.path("mr_views", "p00001.exr"))
    from mrgrid.conventions import cube_to_strip

    ds = cube_to_strip(depth[..., None])[..., 0]
    d = read_depth(out / m.point(1).depth_for("mr").path, log, p)
    fin = np.isfinite(ds)
    assert np.array_equal(np.isfinite(d), fin)
    assert np.all(np.abs(d[fin] - ds[fin]) <= DEPTH_CODECS[log].error_bound(ds[fin], p) + ds[fin] * 2.0**-23)
    a, b = views["png16-inverse"], views[log]
    assert np.array_equal(a[..., :3], b[..., :3])
    diff = np.abs(a[..., 3].astype(int) - b[..., 3].astype(int))
    assert diff.max() <= 1 and (diff > 0).mean() < 0.02, "the viewer's 8-bit log codes differ only at ties"


@pytest.mark.parametrize("depth", ["webp-log12", "webp-log16"])
def test_webp_depth_face_size_limit_names_the_option(depth):
    from operators.package.points import check_face_size

    opts = PackageOptions(colour_encoding="png-srgb8", depth_encoding=depth)
    check_face_size(opts, 2730)
    with pytest.raises(InputError, match=f"{depth} stores faces up to 2730.*png16-inverse"):
        check_face_size(opts, 2731)


def _depth_files(m):
    return [ref.path for pt in m.points for ref in [pt.depth, *(v.depth for v in pt.variants.values())] if ref]


# --------------------------------------------------------------------- bench
def test_bench_measures_every_encoding_and_names_the_default():
    pytest.importorskip("flip_evaluator")
    views = package_bench.synthetic_views(1, face=32)
    r = package_bench.bench_encodings(views, flip=True)
    assert r["default"] in r["encodings"] and r["default"] == "webp-lossless+webp-log16"
    row = r["encodings"]["png+png16-inverse"]
    assert row["psnr_db"] > 50 and row["depth_max_rel_error"] < 1e-3 and row["flip"] >= 0
    assert r["encodings"]["png+png8-linear"]["depth_max_rel_error"] > row["depth_max_rel_error"]
    log12 = r["encodings"]["png+webp-log12"]
    p = log12["depth_params"]
    assert log12["depth_max_rel_error"] <= (p["far_m"] / p["near_m"]) ** (1 / 8188) - 1 + 1e-7
    log16 = r["encodings"]["png+webp-log16"]
    p = log16["depth_params"]
    assert log16["depth_max_rel_error"] <= (p["far_m"] / p["near_m"]) ** (1 / 131068) - 1 + 1e-7
    assert log16["depth_max_rel_error"] < log12["depth_max_rel_error"] / 8
    assert all(v["bytes_per_point"] > 0 and v["ratio_vs_raw"] > 1 for v in r["encodings"].values())


def test_bench_cli_prints_json(capsys, monkeypatch):
    monkeypatch.setattr(package_bench, "PAPER_FACE", 32)
    assert cli(["bench", "package", "--points", "1", "--no-flip", "--json", "--colour-quality", "80", "90"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["face_size"] == 32 and "bytes_per_point" in r["encodings"][r["default"]]
    assert r["encodings"]["webp-q80+webp-log12"]["colour_quality"] == 80
    assert sum(k.startswith("webp-q90+") for k in r["encodings"]) == 5, "a listed quality is measured once"


# ---------------------------------------------------------------- visibility
def test_depth_encodings_change_no_visibility_decision_of_the_synthetic_scene(base):
    from mrgrid.meshes import load_mesh

    grid = GridSpec((0.0, 0.0), (20.0, 20.0), (2, 2), (30.0,))
    views = {n: view_arrays(grid, n, 32, "mr") for n in range(4)}
    mesh = load_mesh(base.path("online", "mesh.glb"))
    params = {"png16-inverse": {"near_m": 20.0}, "webp-log16": {"near_m": 20.0, "far_m": 5000.0},
              "png8-linear": {"near_m": 20.0, "far_m": 5000.0}}
    r = visibility.compare_depths(mesh, grid, views, np.array([[10.0, 10.0, 30.0]]), params, size=24,
                                  rel_tol=0.004)
    assert r["png16-inverse"]["decisions_changed"] == 0 and r["png16-inverse"]["pixels"] > 100
    assert r["webp-log16"]["decisions_changed"] == 0
    assert r["png8-linear"]["decisions_changed"] > 0, "8 bits over 5 km: 10 m steps flip decisions"


def test_colour_psnr_db_picks_the_lowest_webp_quality_reaching_it(project, tmp_path):
    import io

    from PIL import Image

    from mrgrid.encodings import COLOUR_CODECS
    from mrgrid.metrics import psnr_db
    from mrgrid.pointfiles import _webp_bytes, write_colour_for_psnr

    report = _run(project, lossless=False, colour_psnr_db=24.0).report["colour"]
    assert check_dataset(project.path("online")).ok
    assert report["psnr_db_target"] == 24.0 and report["psnr_db"]["min"] >= 24.0, report
    assert report["chosen_quality"]["lossless"] == 0 and report["chosen_quality"]["max"] < 100
    # 16² faces of hard checker edges: no lossy quality reaches 60 dB, so the files stay lossless
    report = _run(project, lossless=False, colour_psnr_db=60.0).report["colour"]
    assert report["chosen_quality"]["lossless"] > 0 and report["chosen_quality"]["min"] is None
    rng = np.random.default_rng(1)
    strip = np.clip(rng.normal(0.3, 0.02, (6 * 32, 32, 3)) + np.linspace(0, 0.4, 32)[None, :, None], 0, 1)
    q, db = write_colour_for_psnr(tmp_path / "c.webp", strip, 35.0)
    assert q is not None and db >= 35.0
    codec = COLOUR_CODECS["webp-srgb8"]
    codes = codec.encode(strip)
    assert abs(psnr_db(codes, codec.encode(read_colour(tmp_path / "c.webp", "webp-srgb8"))) - db) < 0.05
    assert q > 0
    with Image.open(io.BytesIO(_webp_bytes(codes, q - 1))) as im:  # one step lower misses: q is the lowest
        assert psnr_db(codes, np.asarray(im.convert("RGB"))) < 35.0
    with pytest.raises(InputError, match="colour_psnr_db"):
        PackageOptions(colour_psnr_db=5.0).validate()
