"""A 3D (multi-level) grid end to end on the tiny demo site (paper §8), then the viewer on its dataset.

The project is a copy of the session's tiny run with its grid given two levels, 46 and 54 m, round
the altitudes its flight covers (46.8–52.6 m), and 32² faces, 8 bake samples, its views and dataset moved
away (made for the 2D grid): ``mrgrid run`` then runs the grid's steps (resample, bake, simplify, package);
reconstruct (the grid is among its inputs) re-aligns the SfM model it keeps, without the photometric
refinement. (A site made with ``mrgrid demo-site --levels-m`` flies through its levels: ``test_demo_site_levels_*`` checks
its plan; docs/evaluate.md has one run end to end.) On the dataset:

- at every grid point of both levels the output is that point's view (no blending there);
- between the levels the 8 corners of the cell are blended with trilinear weights;
- the lower level is baked by ``mrgrid bake``, the upper one by ``mrgrid farm bake --local 1``;
- a path that climbs through the levels while crossing a cell corner changes smoothly (no frame-to-frame
  change above 1.5× the median plus a code), and renders to an mp4.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import subprocess
import sys

import numpy as np
import pytest

from mrgrid.cli import main
from mrgrid.grid import GridSpec
from online_viewer.camera import Camera, CameraPath, Keyframe
from online_viewer.dataset import ViewerDataset
from online_viewer.decode import decode_view
from online_viewer.options import ViewerOptions
from tests import test_web_viewer as web_viewer_test
from tests.test_viewer_render import (  # noqa: F401 - ctx: the GL fixture
    DEPTH_RANGE,
    VIEWS,
    H,
    W,
    ctx,
    draw,
    near_face_edge,
    path_steps,
    view_lookup,
)
from tests.test_web_viewer import browser  # noqa: F401 - the web viewer's fixture

pytestmark = [pytest.mark.blender, pytest.mark.gl]
LEVELS = (46.0, 54.0)
FACE = 32
LOWER, UPPER = "0-8", "9-17"  # the 3 × 3 grid's points at each level


@pytest.fixture(scope="module")
def project3d(tiny_demo_run, tmp_path_factory):
    import shutil

    root = tmp_path_factory.mktemp("demo3d") / "tiny3d"
    shutil.copytree(tiny_demo_run.project, root, symlinks=True)
    settings = json.loads((root / "project.json").read_text())
    settings["grid"]["levels"] = list(LEVELS)
    settings["steps"]["resample"]["face_size"] = FACE
    settings["steps"]["bake"]["samples"] = 8
    # reconstruct runs again (the grid is among its inputs); its photometric refinement (30 s) is not what
    # this module tests, so it is left out: the GCP fit alone places the captures
    settings["steps"].setdefault("reconstruct", {})["photo_align"] = False
    (root / "project.json").write_text(json.dumps(settings))
    for folder in ("real_views", "mr_views", "online"):  # made for the 2D grid: the steps refuse to mix grids
        shutil.rmtree(root / folder)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["run", str(root), "--only", "reconstruct", "complete-sky", "resample", "--progress", "none"]) == 0
        # the lower level baked on one machine, the upper one on the farm; then run finds the bake complete
        assert main(["bake", str(root), "--points", LOWER, "--progress", "none"]) == 0
    farm = subprocess.run([sys.executable, "-m", "mrgrid.cli", "farm", "bake", str(root), "--local", "1",
                           "--progress", "none"], capture_output=True, text=True, timeout=600)
    assert farm.returncode == 0 and f"baked {UPPER}; already done: {LOWER}" in farm.stdout, farm.stdout + farm.stderr
    with contextlib.redirect_stdout(out):
        assert main(["run", str(root), "--progress", "none"]) == 0
    ran = {line.split()[0] for line in out.getvalue().splitlines() if " ran " in line}
    assert {"resample", "package"} <= ran and "bake" not in ran, out.getvalue()
    assert json.loads((root / "reports" / "reconstruct.json").read_text())["model"]["reused"]  # the SfM kept
    return root


@pytest.fixture
def renderer(ctx, project3d):  # noqa: F811 - ctx is the GL fixture
    from online_viewer.gl import offscreen_target
    from online_viewer.renderer import Renderer

    r = Renderer(ctx, ViewerDataset.open(project3d / "online"), ViewerOptions(width=W, height=H))
    yield r, offscreen_target(ctx, (W, H))
    r.release()


def test_every_step_handles_the_levels(project3d, capsys):
    grid = GridSpec.from_dict(json.loads((project3d / "project.json").read_text())["grid"])
    assert grid.levels == LEVELS and grid.is_3d and grid.n_points == 18
    for folder in ("real_views", "mr_views"):
        assert len(json.loads((project3d / folder / "views.json").read_text())["points"]) == 18, folder
    capsys.readouterr()
    assert main(["validate", str(project3d / "online")]) == 0
    assert main(["info", str(project3d / "online"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert info["points"] == 18 and info["missing_points"] == 0


def test_each_grid_point_of_each_level_shows_its_view_and_between_levels_eight_are_blended(renderer):
    r, target = renderer
    grid = r.dataset.grid
    worst = 0.0
    for index in range(grid.n_points):
        view = decode_view(*r.dataset.point_files(index, "mr"), r.dataset.manifest, DEPTH_RANGE)
        for heading, pitch in VIEWS[:2]:
            cam = Camera.looking(grid.position(index), heading, pitch)
            img = draw(r, target, cam)
            assert r.frame.blend == [(index, 1.0)], (index, r.frame.blend)
            dirs = cam.pixel_dirs(W, H)
            keep = ~near_face_edge(dirs, FACE, 2.5)
            err = np.abs(img - view_lookup(view, dirs, r.options.view_filter)).mean(-1)[keep].mean()
            worst = max(worst, err)
            assert err <= 1.0, (index, heading, pitch, err)
    lo, hi = grid.bounds()
    mid = (lo + hi) / 2 + np.array([7.0, -5.0, 3.0])
    draw(r, target, Camera.looking(mid, 30.0, -30.0))
    weights = dict(r.frame.blend)
    assert len(weights) == 8 and sum(weights.values()) == pytest.approx(1.0)
    assert len({grid.ijk(i)[2] for i in weights}) == 2, "corners from both levels"
    print(f"3D grid points: worst mean |Δ| away from face edges = {worst:.3f} codes")


def test_climbing_through_the_levels_across_a_cell_corner_has_no_pop_and_renders_to_mp4(renderer, project3d, tmp_path):
    from online_viewer.headless import render_path

    r, target = renderer
    grid = r.dataset.grid
    corner = grid.position(grid.index(1, 1, 0))[:2]  # the middle column of the 3 × 3 grid
    cams = [Camera.looking(np.array([*(corner + (t - 0.5) * np.array([12.0, 9.0])), 35.0 + 30.0 * t]), 40.0, -35.0)
            for t in np.linspace(0.0, 1.0, 41)]  # 35 m → 65 m (through both levels) passing diagonally over the corner
    steps, changes = path_steps(r, target, cams)
    assert steps[changes].max() <= 1.5 * np.median(steps) + 1.0
    path = CameraPath((Keyframe(0.0, (*(corner - [6.0, 4.5]), 35.0), 40.0, -35.0),
                       Keyframe(2.0, (*(corner + [6.0, 4.5]), 65.0), 40.0, -35.0)), fps=8.0)
    out = render_path(project3d / "online", path, tmp_path / "climb.mp4", ViewerOptions(width=W, height=H))
    assert (tmp_path / "climb.mp4").stat().st_size > 1000 and out.frames >= 16


def test_demo_site_levels_make_a_3d_grid_and_a_flight_through_them():
    from mrgrid.errors import InputError
    from operators.demo_site import PRESETS, Size
    from operators.demo_site.plan import make_plan

    opts = dataclasses.replace(PRESETS[Size.TINY], levels_m=(40.0, 60.0))
    plan = make_plan(opts)
    assert plan.grid.levels == (40.0, 60.0) and plan.grid.n_points == 18
    z = plan.flight.centres[:, 2]
    assert z.min() < 40.0 < 58.0 < z.max(), z  # the captures reach below and (nearly) above the levels
    for bad in ((40.0,), (60.0, 40.0), (10.0, 20.0)):
        with pytest.raises(InputError, match="levels_m|altitude_variation_m"):
            dataclasses.replace(opts, levels_m=bad).check()


def test_the_web_viewer_agrees_with_the_desktop_viewer_on_the_3d_dataset(browser, project3d):  # noqa: F811
    """The web viewer's 8-view trilinear program on a dataset the pipeline made (tests/test_web_viewer.py's targets)."""
    grid = GridSpec.from_dict(json.loads((project3d / "project.json").read_text())["grid"])
    lo, hi = grid.bounds()
    x, y = grid.position(grid.index(1, 1, 1))[:2]
    cams = [Camera.looking(grid.position(grid.index(1, 1, 1)), 30, -20),            # a grid point of the upper level
            Camera.looking([*((lo[:2] + hi[:2]) / 2 + [7.0, -5.0]), 50.0], 200, -25),  # mid-cell, between the levels
            Camera.looking([x + 3.0, y + 11.0, 47.5], 95, -30)]                       # just above the lower level
    stats = web_viewer_test.agreement(project3d / "online", cams)
    assert [n for *_, n in stats] == [1, 8, 8]  # the 8-view program ran between the levels
    for mean, p99, _ in stats:
        assert mean <= 1.5 and p99 <= 8
