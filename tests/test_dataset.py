"""Dataset format: manifest write/read/validate and file verification (the CLI: test_validate_command)."""

import copy
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrgrid import __version__
from mrgrid.dataset import (
    FORMAT_VERSION,
    FileRef,
    ManifestError,
    check_dataset,
    manifest_to_dict,
    parse_manifest,
    read_manifest,
    validate_manifest,
    verify_files,
    write_manifest,
)
from mrgrid.dataset.schema import load_schema, path_problem
from mrgrid.encodings import COLOUR_CODECS, DEPTH_CODECS
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.pointfiles import read_colour, read_depth
from tests.helpers.synth_dataset import expected_strips, make_dataset, tree_snapshot

ROOT = Path(__file__).resolve().parents[1]
GRID = GridSpec(origin=(-10.0, -10.0), spacing=(20.0, 20.0), counts=(2, 2), levels=(50.0,))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A valid dataset (2×2 grid, point 3 missing); tests copy it before changing anything."""
    return make_dataset(tmp_path_factory.mktemp("ds") / "ds", GRID, face_size=8, missing=(3,)).parent


@pytest.fixture
def copy_ds(dataset, tmp_path) -> Path:
    import shutil

    return Path(shutil.copytree(dataset, tmp_path / "ds"))


def _manifest(ds: Path) -> dict:
    return json.loads((ds / "manifest.json").read_text())




# ------------------------------------------------------------------- writing
@pytest.mark.parametrize("colour", list(COLOUR_CODECS))
@pytest.mark.parametrize("depth", list(DEPTH_CODECS))
def test_make_dataset_every_encoding_is_valid_and_content_decodes(tmp_path, colour, depth):
    mp = make_dataset(tmp_path / "ds", GRID, face_size=4, colour_encoding=colour, depth_encoding=depth)
    m = read_manifest(mp)
    assert verify_files(m, mp.parent) == []
    pt = m.point(1)
    want_rgb, want_d = expected_strips(GRID, 1, 4, "mr")
    rgb = read_colour(mp.parent / pt.variants["mr"].colour.path, colour)
    assert np.allclose(rgb, COLOUR_CODECS[colour].decode(COLOUR_CODECS[colour].encode(want_rgb)))
    codec = DEPTH_CODECS[depth]
    d = read_depth(mp.parent / pt.depth_for("mr").path, depth, m.depth.params)
    assert np.array_equal(np.isinf(d), np.isinf(want_d))
    lo, hi = codec.valid_range(m.depth.params)
    ok = np.isfinite(want_d) & (want_d >= lo) & (want_d <= hi)
    assert np.all(np.abs(d[ok] - want_d[ok]) <= codec.error_bound(want_d[ok], m.depth.params) + want_d[ok] * 2.0**-23)


def test_real_variant_has_own_depth_without_the_box(dataset):
    m = read_manifest(dataset)
    centre = min(m.points, key=lambda p: abs(np.array(p.position[:2])).sum())
    assert centre.variants["mr"].depth is None and centre.variants["real"].depth is not None
    d_mr = read_depth(dataset / centre.depth_for("mr").path, m.depth.encoding, m.depth.params)
    d_real = read_depth(dataset / centre.depth_for("real").path, m.depth.encoding, m.depth.params)
    assert (d_mr < d_real - 1).any(), "the box is nearer than the ground somewhere"
    assert m.mesh is not None and m.mesh.triangles == 14


def test_round_trip_and_deterministic(dataset, tmp_path):
    m = read_manifest(dataset / "manifest.json")
    assert m.version == FORMAT_VERSION and m.provenance.tool_version == __version__
    assert parse_manifest(manifest_to_dict(m)) == m
    assert m.missing_points == (3,) and m.point(3) is None and [p.index for p in m.points] == [0, 1, 2]
    again = make_dataset(tmp_path / "again", GRID, face_size=8, missing=(3,))
    assert again.read_bytes() == (dataset / "manifest.json").read_bytes()


def test_3d_grid_dataset(tmp_path):
    grid = GridSpec((0.0, 0.0), (40.0, 40.0), (2, 1), (10.0, 30.0, 50.0))
    mp = make_dataset(tmp_path / "ds", grid, face_size=4, variants=("mr",), mesh=False)
    m = read_manifest(mp)
    assert len(m.points) == 6 and m.mesh is None and m.points[5].ijk == (1, 0, 2)
    assert check_dataset(mp).ok


def test_write_manifest_refuses_invalid_and_writes_nothing(copy_ds):
    m = read_manifest(copy_ds)
    (copy_ds / "manifest.json").unlink()
    broken = copy.deepcopy(manifest_to_dict(m))
    broken["mesh"]["file"]["path"] = "../mesh.glb"
    with pytest.raises(ManifestError, match=r"mesh\.file\.path: '\.\.'"):
        parse_manifest(broken)
    with pytest.raises(ManifestError, match="neither in points nor in missing_points"):
        write_manifest(dataclasses.replace(m, missing_points=()), copy_ds)
    (copy_ds / "mesh.glb").unlink()
    before = tree_snapshot(copy_ds)
    with pytest.raises(ManifestError, match="mesh.glb: file missing"):
        write_manifest(m, copy_ds)
    assert tree_snapshot(copy_ds) == before


def test_file_ref_of(tmp_path):
    (tmp_path / "a.bin").write_bytes(b"abc")
    ref = FileRef.of(tmp_path, "a.bin")
    assert ref.bytes == 3 and ref.sha256 == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"


# ----------------------------------------------------------- more validation
@pytest.mark.parametrize("path, problem", [
    ("a\\b.png", "backslash"), ("C:/x.png", "drive letter"), ("c:x.png", "drive letter"), ("..", "'..'"),
    ("./a.png", "'.' or empty"), ("a//b.png", "'.' or empty"), ("", "empty"), ("a/b\x01.png", "control"),
])
def test_path_problems(path, problem):
    assert problem in path_problem(path)


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="ab./\\:C\x00", max_size=12))
def test_schema_pattern_agrees_with_path_problem(p):
    pattern = load_schema()["$defs"]["relpath"]["pattern"]
    assert (re.search(pattern, p) is not None) == (path_problem(p) is None)


def _issues(obj, **kw):
    return [str(i).split(": ", 1)[1] for i in validate_manifest(obj, "m.json", **kw)]


def test_semantic_checks(dataset):
    good = _manifest(dataset)
    cases = {
        "points: index 0 listed more than once": lambda d: d["points"][1].update(index=0),
        "missing_points: index 0 also in points": lambda d: d["missing_points"].append(0),
        "missing_points: index 9 outside the grid's 0..3": lambda d: d["missing_points"].append(9),
        "points[0].ijk: expected [0, 0, 0] for index 0, got [1, 0, 0]": lambda d: d["points"][0].update(ijk=[1, 0, 0]),
        "points[0].position: expected [-10.0, -10.0, 50.0]": lambda d: d["points"][0].update(position=[0, 0, 50]),
        "views.default: \"vr\" is not a declared variant": lambda d: d["views"].update(default="vr"),
        "points[2].variants.real: missing variant": lambda d: d["points"][2]["variants"].pop("real"),
        "points[2].variants.xr: variant not declared": lambda d: d["points"][2]["variants"].update(
            xr=d["points"][2]["variants"]["mr"]),
        "points[0].variants.mr.depth: missing (and no shared points[0].depth)": lambda d: d["points"][0].pop("depth"),
        "depth.params.far_m: must be > near_m": lambda d: d["depth"].update(encoding="png8-linear",
                                                                           params={"near_m": 9, "far_m": 2}),
        "points[0].depth.path: expected a .exr file for depth": lambda d: d["depth"].update(encoding="exr-float32",
                                                                                           params={}),
        "colour.colour_space: expected \"srgb\"": lambda d: d["colour"].update(colour_space="linear-rec709"),
        "grid.levels: levels must increase strictly": lambda d: d["grid"].update(levels=[50.0, 50.0]),
        "created_utc: not a valid date/time": lambda d: d.update(created_utc="2026-13-01T00:00:00Z"),
        "mehs: unknown field": lambda d: d.update(mehs=1),
        "points[0].depth.sha256: expected 64 lowercase hexadecimal digits": lambda d: d["points"][0]["depth"].update(
            sha256="ABC"),
        "format: got \"x\"; expected 'mrgrid-dataset'": lambda d: d.update(format="x"),
        "version: expected 'MAJOR.MINOR'": lambda d: d.update(version=1),
        "face_size: expected an integer, got 8.5": lambda d: d.update(face_size=8.5),
        "points[1].depth.path: 'points/p0000.depth.png' also listed": lambda d: d["points"][1]["depth"].update(
            path="points/p0000.depth.png"),
    }
    for expected, mutate in cases.items():
        d = copy.deepcopy(good)
        mutate(d)
        got = _issues(d)
        assert any(g.startswith(expected) for g in got), (expected, got)


def test_python_nan_and_strict_mode(dataset):
    d = _manifest(dataset)
    d["site"]["origin_wgs84"]["height_m"] = float("inf")
    assert _issues(d) == ["site.origin_wgs84.height_m: expected a finite number, got Infinity (JSON has no NaN/Infinity)"]
    with pytest.raises(InputError) as exc:
        validate_manifest(d, "m.json", strict=True)
    assert exc.value.field == "site.origin_wgs84.height_m" and str(exc.value.path) == "m.json"


def test_newer_minor_version_accepted_other_major_refused(dataset):
    d = _manifest(dataset)
    d.update(version="1.7", future_field={"x": 1})
    d["points"][0]["future"] = True
    assert _issues(d) == []
    d["version"] = "0.9"
    assert _issues(d) == [f"version: unsupported format version '0.9': mrgrid {__version__} reads 1.x"]


@pytest.mark.parametrize("log", ["webp-log12", "webp-log16"])
def test_versions_1_0_and_1_1_strict_and_webp_logs_need_1_1(tmp_path, log):
    d = json.loads(make_dataset(tmp_path / "ds", GRID, face_size=4, depth_encoding=log).read_text())
    assert FORMAT_VERSION == "1.1" and d["version"] == "1.1" and _issues(d) == []
    assert d["depth"]["params"].keys() == {"near_m", "far_m"}
    old = copy.deepcopy(d)
    old["version"] = "1.0"
    assert _issues(old) == [f"depth.encoding: {log} is a format 1.1 encoding; a version 1.0 manifest "
                            "may not use it (write '1.1')"]
    old["depth"] = {"encoding": "png16-inverse", "kind": "radial", "units": "m", "params": {"near_m": 1.0}}
    for p in old["points"]:  # a 1.0 reader's manifest: the same points with .png depth
        for ref in [p["depth"]] + [v["depth"] for v in p["variants"].values() if "depth" in v]:
            ref["path"] = ref["path"].replace(".webp", ".png")
    assert _issues(old) == []
    for version in ("1.0", "1.1"):  # both checked strictly; only a newer minor may carry unknown fields
        assert _issues({**old, "version": version, "future": 1}) == ["future: unknown field"]
    del d["depth"]["params"]["far_m"]
    assert _issues(d) == ["depth.params.far_m: missing field"]


def test_verify_reports_every_missing_and_corrupt_file(copy_ds):
    m = read_manifest(copy_ds)
    (copy_ds / "points/p0000.mr.colour.png").unlink()
    (copy_ds / "mesh.glb").unlink()
    depth = copy_ds / "points/p0001.depth.png"
    data = bytearray(depth.read_bytes())
    data[-20] ^= 0xFF
    depth.write_bytes(bytes(data))
    issues = [str(i) for i in verify_files(m, copy_ds)]
    assert len(issues) == 3
    assert any("points[0].variants.mr.colour: points/p0000.mr.colour.png: file missing" in i for i in issues)
    assert any("mesh.file: mesh.glb: file missing" in i for i in issues)
    assert any("points[1].depth: points/p0001.depth.png: SHA-256 differs" in i for i in issues)
    assert len(verify_files(m, copy_ds, checksums=False)) == 2
    assert len(check_dataset(copy_ds).issues) == 3


def test_verify_size_image_size_and_symlink(copy_ds, tmp_path):
    d = _manifest(copy_ds)
    d["points"][0]["depth"]["bytes"] += 1
    (copy_ds / "manifest.json").write_text(json.dumps(d))
    assert "size" in str(check_dataset(copy_ds).issues[0])
    d = _manifest(copy_ds)
    d["points"][0]["depth"]["bytes"] -= 1
    d["face_size"] = 4
    (copy_ds / "manifest.json").write_text(json.dumps(d))
    issues = check_dataset(copy_ds, checksums=False).issues
    assert issues and all("expected 4×24 (face_size 4)" in str(i) for i in issues)
    outside = tmp_path / "outside.glb"
    outside.write_bytes((copy_ds / "mesh.glb").read_bytes())
    (copy_ds / "mesh.glb").unlink()
    (copy_ds / "mesh.glb").symlink_to(outside)
    d["face_size"] = 8
    (copy_ds / "manifest.json").write_text(json.dumps(d))
    assert [str(i).split(": ", 2)[2] for i in check_dataset(copy_ds).issues] == [
        "mesh.glb: resolves outside the dataset folder (symbolic link)"]


def test_schema_is_valid_and_matches_registries():
    from jsonschema import Draft202012Validator

    schema = load_schema()
    Draft202012Validator.check_schema(schema)
    props = schema["properties"]
    assert props["colour"]["properties"]["encoding"]["enum"] == list(COLOUR_CODECS)
    assert props["depth"]["properties"]["encoding"]["enum"] == list(DEPTH_CODECS)
    assert props["version"]["pattern"] == r"^1\.[0-9]+$" and FORMAT_VERSION.startswith("1.")
