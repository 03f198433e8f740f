"""The GPU check (``scripts/gpu_check.py``) on this CPU machine at its tiny size, and the bake's
Cycles device option (``BakeOptions.device``): auto falls back to the CPU, a named backend
without a device is an error naming what Blender sees, never a silent CPU bake."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mrgrid.errors import InputError
from operators.bake.options import BakeOptions, Device

ROOT = Path(__file__).resolve().parents[1]


def test_device_option_is_a_cli_flag_of_bake_and_farm_and_reaches_the_workers():
    from mrgrid.cli.main import build_parser
    from mrgrid.options import options_from_args
    from operators.bake.farm import bake_args

    for cmd in (["bake", "P"], ["farm", "bake", "P"]):
        args = build_parser().parse_args([*cmd, "--device", "optix"])
        assert options_from_args(BakeOptions, args).device is Device.OPTIX
    assert BakeOptions().device is Device.CPU
    assert "--device=auto" in bake_args(BakeOptions(device=Device.AUTO))  # every farm worker bakes on the same device
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bake", "P", "--device", "tpu"])


@pytest.mark.blender
def test_auto_is_the_cpu_without_a_gpu_and_a_missing_backend_is_an_error():
    bpy = pytest.importorskip("bpy")
    from operators.bake.blender import device

    scene = bpy.context.scene
    assert device.configure_device(scene, Device.CPU) == "CPU" == device.describe(scene)
    found = device.available()
    if found:
        pytest.skip(f"this machine has a GPU backend: {found}")
    assert device.configure_device(scene, Device.AUTO) == "CPU" and scene.cycles.device == "CPU"
    with pytest.raises(InputError, match="no OPTIX device in this Blender .*no GPU at all.*--device auto or cpu"):
        device.configure_device(scene, "optix")


@pytest.mark.blender
@pytest.mark.gl
@pytest.mark.slow  # 47 s of the default suite; run it (pytest -m slow) before a session with a GPU machine
def test_gpu_check_runs_every_part_and_prints_one_json_object(tiny_run_project, tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "gpu_check.py"), "--size", "tiny", "--project",
                        str(tiny_run_project), "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout)
    assert out == json.loads((tmp_path / "gpu_check.json").read_text())
    viewer = out["viewer"]
    for grid, points in (("5x5", 25), ("41x41", 1681)):
        for res in ("320x180", "640x360"):
            row = viewer[f"{grid}_{res}"]
            assert "error" not in row, row
            assert row["points"] == points and row["renderer"]
            for key in ("ibr_simplified_fps", "ibr_full_fps", "simple_simplified_fps", "simple_full_fps"):
                assert row[key] > 0, (grid, res, key)
    assert out["resample"]["seconds_per_point"] > 0
    bake = out["bake"]
    assert "error" not in bake, bake
    assert bake["cpu"]["cycles_device"] == "CPU" and bake["cpu"]["seconds_per_point"] > 0
    if bake["auto"]["cycles_device"] == "CPU":  # no GPU here: the same device, seed and scene
        assert bake["flip_auto_vs_cpu"] == 0.0
    assert out["web_viewer"].get("skipped")
