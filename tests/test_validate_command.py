"""``mrgrid validate``: the must-show bad manifests, OK output, exit codes; never writes."""

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mrgrid.cli import validate as validate_command
from mrgrid.dataset import FORMAT_VERSION, read_manifest
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from tests.helpers.synth_dataset import make_dataset, tree_snapshot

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
    before = tree_snapshot(copy_ds)
    r = _validate_subprocess(copy_ds)
    lines = r.stderr.splitlines()
    assert r.returncode == 1 and r.stdout == ""
    assert len(lines) == 1 and lines[0].startswith(f"{copy_ds / 'manifest.json'}: {expected}"), lines
    assert tree_snapshot(copy_ds) == before, "validate must not write anything"
    with pytest.raises(InputError) as exc:
        read_manifest(copy_ds)
    assert str(copy_ds / "manifest.json") in str(exc.value) and expected in str(exc.value)


def test_valid_dataset_through_the_real_command_line(dataset):
    r = _validate_subprocess(dataset)
    assert r.returncode == 0 and r.stderr == "" and r.stdout.startswith("OK ")


def test_valid_dataset_ok_line_and_json(dataset, capsys):
    rc, lines, out = _validate_cli(capsys, dataset)
    assert rc == 0 and lines == []
    assert out.startswith(f"OK {dataset / 'manifest.json'}: mrgrid-dataset {FORMAT_VERSION}: grid 2×2×1 (4 points, 1 missing)")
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
    assert rc == 1 and lines == [f"{tmp_path / 'manifest.json'}: file not found"]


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


