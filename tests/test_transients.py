"""Transient vehicles of the demo site (``operators.demo_site.transients``) and the ghost study (#22).

The plan's vehicles stand on free ground, elsewhere in every capture, the same for the same seed; the
ghost region covers where they stood. The slow test makes a tiny site with vehicles and runs
``mrgrid evaluate --ghosts`` (docs/evaluate.md has its numbers)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mrgrid.conventions import cube_dirs
from operators.demo_site import PRESETS, Size
from operators.demo_site.plan import make_plan
from operators.demo_site.transients import (
    VEHICLE_SIZE_M,
    free_for_vehicle,
    ghost_texels,
    vehicle_box,
)


def test_vehicles_stand_on_free_ground_elsewhere_in_every_capture_and_are_seeded():
    opts = dataclasses.replace(PRESETS[Size.TINY], transient_vehicles=6)
    plan = make_plan(opts)
    t = plan.transients
    assert t.shape == (opts.n_captures, 6, 4)
    assert np.array_equal(t, make_plan(opts).transients)
    assert not np.array_equal(t, make_plan(dataclasses.replace(opts, seed=opts.seed + 1)).transients)
    half = opts.area_m / 2 + opts.flight_margin_m
    assert np.all(np.abs(t[..., :2]) <= half)
    for x, y, z, _ in t.reshape(-1, 4):
        assert free_for_vehicle(plan.layout, plan.gcps.true_enu, x, y)
        assert z == pytest.approx(float(plan.layout.height(x, y)))
    assert np.min(np.linalg.norm(t[1:, :, :2] - t[:-1, :, :2], axis=-1)) > 0.5  # they move between captures
    assert make_plan(PRESETS[Size.TINY]).transients.shape == (opts.n_captures, 0, 4)


def test_vehicle_box_and_ghost_region():
    verts, faces = vehicle_box(np.array([10.0, -4.0, 2.0, 90.0]))
    assert verts.shape == (8, 3) and faces.shape == (12, 3) and faces.max() == 7
    lo, hi = verts.min(0), verts.max(0)
    assert hi[0] - lo[0] == pytest.approx(VEHICLE_SIZE_M[1]) and hi[1] - lo[1] == pytest.approx(VEHICLE_SIZE_M[0])
    assert lo[2] == pytest.approx(2.0) and hi[2] == pytest.approx(2.0 + VEHICLE_SIZE_M[2])
    s = 32
    point = np.array([10.0, -4.0, 40.0])
    dirs = cube_dirs(s)
    depth = np.where(dirs[..., 2] < 0, 40.0 / np.maximum(-dirs[..., 2], 1e-9), np.inf)  # flat ground z = 0
    near = ghost_texels(point, dirs, depth, np.array([[10.0, -4.0, 0.0, 0.0]]))
    hit = point + dirs * np.where(np.isfinite(depth), depth, 0)[..., None]
    dist = np.hypot(hit[..., 0] - 10.0, hit[..., 1] + 4.0)
    assert near.any() and np.all(dist[near] < VEHICLE_SIZE_M[0] / 2 + 3.0) and not near[~np.isfinite(depth)].any()
    assert not ghost_texels(point, dirs, depth, np.zeros((0, 4))).any()


@pytest.mark.slow
@pytest.mark.blender
@pytest.mark.gl
def test_robust_blending_removes_the_vehicles_ghosts_on_a_tiny_site(tmp_path):
    from mrgrid.cli import main

    root = tmp_path / "tiny"
    assert main(["demo-site", "--size", "tiny", "--transient-vehicles", "10", "--out", str(root)]) == 0
    assert main(["evaluate", str(root), "--viewpoints", "1", "--spacings-m", "40", "--no-viewer-fps",
                 "--baselines", "nearest", "--ghosts", "--width", "96", "--height", "64",
                 "--reference-samples", "16", "--progress", "none"]) == 0
    g = json.loads((root / "evaluation" / "report.json").read_text())["ghosts"]
    off, on = g["rows"]
    print("ghost study:", json.dumps(g))
    assert on["ghost_flip"] < off["ghost_flip"] and off["rejected_fraction"] == 0 < on["rejected_fraction"]
    assert on["static_flip"] <= off["static_flip"] + 0.002  # the rest of the surface is no worse
