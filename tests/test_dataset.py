"""Dataset format: manifest write/read/validate, file verification and ``mrgrid validate``."""

import argparse
import copy
import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrgrid import __version__
from mrgrid.commands import validate as validate_command
from mrgrid.dataset import (
    FORMAT_VERSION,
    FileRef,
    Manifest,
    ManifestError,
    check_dataset,
    read_manifest,
    validate_manifest,
    verify_files,
    write_manifest,
)
from mrgrid.dataset_schema import load_schema, path_problem
from mrgrid.encodings import COLOUR_CODECS, DEPTH_CODECS
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.pointfiles import read_colour, read_depth
from tests.helpers.synth_dataset import expected_strips, make_dataset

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


def _snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(root.rglob("*"))}


def main(argv: list[str]) -> int:
    """``mrgrid validate`` in-process, with only this command registered (no step registry)."""
    parser = argparse.ArgumentParser(prog="mrgrid")
    validate_command.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def _validate_cli(capsys, *args) -> tuple[int, list[str], str]:
    rc = main(["validate", *map(str, args)])
    out = capsys.readouterr()
    return rc, [line for line in out.err.splitlines() if line], out.out


def _validate_subprocess(*args) -> subprocess.CompletedProcess:
    """The real command line, end to end: ``python -m mrgrid.cli validate ...``."""
    return subprocess.run([sys.executable, "-m", "mrgrid.cli", "validate", *map(str, args)],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})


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
    assert Manifest.from_dict(m.to_dict()) == m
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
    broken = copy.deepcopy(m.to_dict())
    broken["mesh"]["file"]["path"] = "../mesh.glb"
    with pytest.raises(ManifestError, match=r"mesh\.file\.path: '\.\.'"):
        Manifest.from_dict(broken)
    with pytest.raises(ManifestError, match="neither in points nor in missing_points"):
        write_manifest(dataclasses.replace(m, missing_points=()), copy_ds)
    (copy_ds / "mesh.glb").unlink()
    before = _snapshot(copy_ds)
    with pytest.raises(ManifestError, match="mesh.glb: file missing"):
        write_manifest(m, copy_ds)
    assert _snapshot(copy_ds) == before


def test_file_ref_of(tmp_path):
    (tmp_path / "a.bin").write_bytes(b"abc")
    ref = FileRef.of(tmp_path, "a.bin")
    assert ref.bytes == 3 and ref.sha256 == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"


# ------------------------------------------------------------ the must-show cases
def _nan_spacing(text: str) -> str:
    return re.sub(r'"spacing": \[\s*20\.0', '"spacing": [NaN', text, count=1)


MUST_SHOW = {
    "missing field": (lambda d: d["site"]["origin_wgs84"].pop("lat_deg"), None,
                      "site.origin_wgs84.lat_deg: missing field"),
    "dotdot path": (lambda d: d["points"][1]["variants"]["mr"]["colour"].update(path="points/../../x.png"), None,
                    "points[1].variants.mr.colour.path: '..' in 'points/../../x.png' not allowed"),
    "absolute path": (lambda d: d["mesh"]["file"].update(path="/tmp/mesh.glb"), None,
                      "mesh.file.path: absolute path '/tmp/mesh.glb' not allowed"),
    "unknown version": (lambda d: d.update(version="2.0"), None,
                        "version: unsupported format version '2.0'"),
    "nan spacing": (None, _nan_spacing, "grid.spacing: expected finite numbers, got [NaN, 20.0]"),
    "zero counts": (lambda d: d["grid"].update(counts=[0, 0]), None, "grid.counts: each must be ≥ 1, got [0, 0]"),
}


@pytest.mark.parametrize("case", list(MUST_SHOW))
def test_must_show_bad_manifest_one_clear_line_nothing_written(copy_ds, case):
    mutate, raw, expected = MUST_SHOW[case]
    obj = _manifest(copy_ds)
    if mutate:
        mutate(obj)
    text = json.dumps(obj, indent=2)
    (copy_ds / "manifest.json").write_text(raw(text) if raw else text)
    before = _snapshot(copy_ds)
    r = _validate_subprocess(copy_ds)
    lines = r.stderr.splitlines()
    assert r.returncode == 1 and r.stdout == ""
    assert len(lines) == 1 and lines[0].startswith(f"{copy_ds / 'manifest.json'}: {expected}"), lines
    assert _snapshot(copy_ds) == before, "validate must not write anything"
    with pytest.raises(InputError) as exc:
        read_manifest(copy_ds)
    assert str(copy_ds / "manifest.json") in str(exc.value) and expected in str(exc.value)


def test_valid_dataset_through_the_real_command_line(dataset):
    r = _validate_subprocess(dataset)
    assert r.returncode == 0 and r.stderr == "" and r.stdout.startswith("OK ")


# ----------------------------------------------------------- more validation
def test_valid_dataset_ok_line_and_json(dataset, capsys):
    rc, lines, out = _validate_cli(capsys, dataset)
    assert rc == 0 and lines == []
    assert out.startswith(f"OK {dataset / 'manifest.json'}: mrgrid-dataset 1.0: grid 2×2×1 (4 points, 1 missing)")
    assert "files checked (sizes and SHA-256)" in out
    rc, _, out = _validate_cli(capsys, dataset / "manifest.json", "--json", "--no-checksums")
    result = json.loads(out)
    assert rc == 0 and result["ok"] and result["issues"] == [] and result["files_checked"] == 13


def test_bad_command_line_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["validate", str(tmp_path / "nowhere")])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["validate"])
    assert exc.value.code == 2
    assert "no such file or folder" in capsys.readouterr().err
    rc, lines, _ = _validate_cli(capsys, tmp_path)  # a folder without a manifest: invalid dataset
    assert rc == 1 and lines == [f"{tmp_path / 'manifest.json'}: no such file"]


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


def test_strict_json_reading(copy_ds, capsys):
    mp = copy_ds / "manifest.json"
    for text, expected in [
        (mp.read_text().replace('"face_size": 8', '"face_size": 8, "face_size": 8'), "key 'face_size' appears twice"),
        (mp.read_text()[:-10], "not valid JSON"),
        ("[1, 2]", "expected a JSON object at the top level"),
        (mp.read_text().replace('"height_m": 50.0', '"height_m": -Infinity'),
         "site.origin_wgs84.height_m: expected a finite number, got -Infinity"),
    ]:
        mp.write_text(text)
        rc, lines, _ = _validate_cli(capsys, mp)
        assert rc == 1 and len(lines) == 1 and expected in lines[0], (expected, lines)


def test_verify_reports_every_missing_and_corrupt_file(copy_ds, capsys):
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
    rc, lines, _ = _validate_cli(capsys, copy_ds)
    assert rc == 1 and len(lines) == 3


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
