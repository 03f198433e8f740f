"""The view blend on the GPU (EGL): grid points reproduce their views, paths change continuously,
visibility renormalises over the neighbours that see a point, bad files degrade gracefully,
headless rendering and the CLI."""

from __future__ import annotations

import json
import logging
import shutil

import numpy as np
import pytest

from mrgrid.conventions import cube_texel_from_dirs, sample_cube
from mrgrid.grid import GridSpec
from online_viewer.camera import Camera, CameraPath, Keyframe
from online_viewer.dataset import ViewerDataset
from online_viewer.decode import decode_log_depth, decode_view
from online_viewer.options import ViewerOptions
from tests.helpers.synth_dataset import SynthScene, make_dataset

pytestmark = pytest.mark.gl

GRID = GridSpec((0.0, 0.0), (20.0, 20.0), (3, 3), (50.0,))
GRID3 = GridSpec((0.0, 0.0), (20.0, 20.0), (2, 2), (30.0, 50.0))
FACE = 64
W, H = 192, 108
DEPTH_RANGE = (1.0, 4096.0)


@pytest.fixture(scope="module")
def ctx(egl_ctx):
    return egl_ctx


@pytest.fixture(scope="module")
def ds2(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("v2") / "ds", GRID, face_size=FACE)


@pytest.fixture(scope="module")
def ds3(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("v3") / "ds", GRID3, face_size=32, variants=("mr",))


def make_renderer(ctx, path, **opts):
    from online_viewer.gl import offscreen_target
    from online_viewer.renderer import Renderer

    renderer = Renderer(ctx, ViewerDataset.open(path), ViewerOptions(width=W, height=H, **opts))
    return renderer, offscreen_target(ctx, (W, H))


def draw(renderer, target, cam, mode="ibr") -> np.ndarray:
    from online_viewer.gl import read_rgb

    renderer.render(cam, target, mode=mode)
    return read_rgb(target).astype(float)


def near_face_edge(dirs: np.ndarray, size: int, texels: float = 1.5) -> np.ndarray:
    _, s, t = cube_texel_from_dirs(dirs, size)
    return np.minimum(np.minimum(s, size - s), np.minimum(t, size - t)) < texels


VIEWS = [(30.0, -30.0), (200.0, 0.0), (95.0, 20.0), (0.0, -89.0), (300.0, -55.0)]


@pytest.mark.parametrize(("change", "field"), [({"view_filter": "bicubic"}, "view_filter"), ({"gpu_slots": 1}, "gpu_slots")])
def test_bad_viewer_options_are_named(change, field):
    with pytest.raises(ValueError, match=f"^{field}: "):
        ViewerOptions(**change).checked()


def view_lookup(view: np.ndarray, dirs: np.ndarray, view_filter: str) -> np.ndarray:
    """What the viewer reads from a decoded view's colour (codes): its filter, clamped to [0, 255]."""
    return np.clip(sample_cube(view[..., :3], dirs, view_filter), 0.0, 255.0)


@pytest.mark.parametrize(("which", "view_filter"), [("2d", "catmull-rom"), ("3d", "catmull-rom"), ("2d", "bilinear")])
def test_at_a_grid_point_the_output_is_that_points_view(ctx, ds2, ds3, which, view_filter):
    path, grid, face = (ds2, GRID, FACE) if which == "2d" else (ds3, GRID3, 32)
    renderer, target = make_renderer(ctx, path, view_filter=view_filter)
    try:
        worst = 0.0
        for index in (0, grid.n_points - 1, grid.n_points // 2):
            view = decode_view(*renderer.dataset.point_files(index, "mr"), renderer.dataset.manifest, DEPTH_RANGE)
            for heading, pitch in VIEWS:
                cam = Camera.looking(grid.position(index), heading, pitch)
                img = draw(renderer, target, cam)
                assert renderer.frame.blend == [(index, 1.0)]
                dirs = cam.pixel_dirs(W, H)
                ref = view_lookup(view, dirs, view_filter)
                keep = ~near_face_edge(dirs, face, 2.5)
                err = np.abs(img - ref).mean(-1)[keep].mean()
                worst = max(worst, err)
                assert err <= 1.0, (index, heading, pitch, err)
        print(f"{which}, {view_filter}: worst mean |Δ| away from face edges = {worst:.3f} codes (≤ 1 = 1/255)")
    finally:
        renderer.release()


def path_steps(renderer, target, cams) -> tuple[np.ndarray, list[int]]:
    """Frame-to-frame mean |Δ| (codes) along ``cams``, and the indices of the steps that change cells."""
    frames, cells = [], []
    for cam in cams:
        frames.append(draw(renderer, target, cam))
        cells.append(renderer.frame.cell)
    steps = np.array([np.abs(b - a).mean() for a, b in zip(frames, frames[1:], strict=False)])
    crossing = [n for n in range(len(cells) - 1) if cells[n] != cells[n + 1]]
    assert crossing, "the path must change cells"
    print(f"frame-to-frame mean |Δ|: median {np.median(steps):.2f}, max {steps.max():.2f}, "
          f"at cell changes {steps[crossing].round(2).tolist()}")
    return steps, crossing


def test_along_a_path_the_output_changes_continuously_without_pops_at_cell_changes(ctx, ds2):
    renderer, target = make_renderer(ctx, ds2)
    try:
        xs = np.arange(4.0, 36.01, 1.0)  # crosses the cell boundary x = 20 in 1 m steps
        steps, crossing = path_steps(renderer, target, [Camera.looking((x, 13.0, 50.0), 70.0, -35.0) for x in xs])
        assert steps.max() <= 12.0
        assert steps[crossing].max() <= 2.0 * np.median(steps) + 1.0
        # Tiny steps across the boundary: the image hardly changes (weights are continuous).
        a = draw(renderer, target, Camera.looking((19.95, 13.0, 50.0), 70.0, -35.0))
        cell_a = renderer.frame.cell
        b = draw(renderer, target, Camera.looking((20.05, 13.0, 50.0), 70.0, -35.0))
        assert renderer.frame.cell != cell_a
        assert np.abs(a - b).mean() < 1.0
    finally:
        renderer.release()


def cpu_reference(renderer, cam, rel_tol, abs_tol):
    """Eq. 6 with per-pixel visibility on the CPU, from the decoded views; plus a mask of reliable pixels."""
    grid, ds = renderer.dataset.grid, renderer.dataset
    scene = SynthScene.for_grid(grid)
    dirs = cam.pixel_dirs(W, H)
    t, _ = scene.trace(cam.position, dirs)
    p = cam.position + dirs * np.where(np.isfinite(t), t, 1e4)[..., None]
    blend = ds.blend(cam.position)
    all_c, seen_c, seen_w = 0.0, 0.0, 0.0
    reliable = np.isfinite(t) & (t < 1500)
    vis_count = 0
    for index, w in blend:
        view = decode_view(*ds.point_files(index, "mr"), ds.manifest, DEPTH_RANGE)
        d = p - grid.position(index)
        dist = np.linalg.norm(d, axis=-1)
        c = w * (view_lookup(view, d, renderer.options.view_filter) / 255.0) ** 2
        code = sample_cube(view[..., 3], d, "bilinear")  # the GPU filters the log depth too
        depth = decode_log_depth(code, *DEPTH_RANGE)
        limit = depth * (1 + rel_tol) + abs_tol
        vis = dist <= limit
        # Unreliable: near the threshold, near a depth edge of view k, near a cube face edge.
        reliable &= np.abs(dist / np.where(np.isfinite(limit), limit, 1e30) - 1) > 0.01
        reliable &= np.abs(sample_cube(view[..., 3], d, "nearest") - code) < 1.5
        reliable &= ~near_face_edge(d, FACE, 2.5)
        all_c, seen_c = all_c + c, seen_c + np.where(vis[..., None], c, 0.0)
        seen_w = seen_w + np.where(vis, w, 0.0)
        vis_count = vis_count + vis
    out = np.where((seen_w > 0)[..., None], seen_c / np.maximum(seen_w, 1e-12)[..., None], all_c)
    # Depth edges of the true image (the mesh silhouette) are not comparable pixel for pixel.
    edge = np.zeros_like(reliable)
    dz = np.abs(np.diff(np.where(np.isfinite(t), t, 1e4), axis=0)) > 1.0
    edge[:-1] |= dz
    edge[1:] |= dz
    dx = np.abs(np.diff(np.where(np.isfinite(t), t, 1e4), axis=1)) > 1.0
    edge[:, :-1] |= dx
    edge[:, 1:] |= dx
    return 255.0 * np.sqrt(out), reliable & ~edge, vis_count, len(blend)


def test_visibility_renormalises_over_the_neighbours_that_see_the_point(ctx, ds2):
    rel_tol, abs_tol = 0.04, 0.25
    renderer, target = make_renderer(ctx, ds2, rel_tol=rel_tol, abs_tol=abs_tol)
    try:
        cam = Camera.looking((23.0, 4.0, 50.0), 10.0, -40.0)  # looks at the box from inside a cell
        img = draw(renderer, target, cam)
        assert len(renderer.frame.blend) == 4
        ref, ok, vis_count, n = cpu_reference(renderer, cam, rel_tol, abs_tol)
        partial = ok & (vis_count > 0) & (vis_count < n)
        assert partial.sum() > 200, "the view must show points that some neighbours cannot see"
        err_partial = np.abs(img - ref).mean(-1)[partial].mean()
        err_all = np.abs(img - ref).mean(-1)[ok].mean()
        renderer.visibility = False
        no_vis = draw(renderer, target, cam)
        err_off = np.abs(no_vis - ref).mean(-1)[partial].mean()
        print(f"GPU vs CPU Eq. 6 with visibility: {err_all:.2f} codes overall, {err_partial:.2f} where 1–3 of 4 "
              f"neighbours see the point ({partial.sum()} px); without the test there: {err_off:.1f}")
        assert err_all <= 1.5 and err_partial <= 2.0
        assert err_off > 4 * err_partial
    finally:
        renderer.release()


def test_visibility_brings_the_blend_closer_to_the_truth(ctx, ds2):
    from mrgrid.conventions import encode_srgb8

    renderer, target = make_renderer(ctx, ds2)
    try:
        cam = Camera.looking((27.0, 2.0, 50.0), 20.0, -45.0)
        dirs = cam.pixel_dirs(W, H)
        truth = encode_srgb8(SynthScene.for_grid(GRID).trace(cam.position, dirs)[1]).astype(float)
        on = np.abs(draw(renderer, target, cam) - truth).mean()
        renderer.visibility = False
        off = np.abs(draw(renderer, target, cam) - truth).mean()
        print(f"mean |Δ| to the true image: visibility on {on:.2f}, off {off:.2f} codes")
        assert on < off
    finally:
        renderer.release()


def test_missing_and_corrupt_point_files_degrade_gracefully(ctx, ds2, tmp_path, caplog):
    root = tmp_path / "ds"
    shutil.copytree(ds2.parent, root)
    (root / "points/p0004.mr.colour.png").write_bytes(b"\x89PNG broken")
    (root / "points/p0001.depth.png").unlink()
    renderer, target = make_renderer(ctx, root)
    good, good_target = make_renderer(ctx, ds2)
    try:
        cam = Camera.looking((8.0, 8.0, 50.0), 45.0, -30.0)  # cell (0, 0): corners 0, 1, 3, 4
        with caplog.at_level(logging.WARNING, logger="mrgrid.viewer"):
            for x in (8.0, 9.0, 10.0):
                img = draw(renderer, target, Camera.looking((x, 8.0, 50.0), 45.0, -30.0))
        warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
        assert len(warnings) == 2 and any("p0004" in w for w in warnings) and any("p0001" in w for w in warnings)
        assert sorted(i for i, _ in renderer.frame.blend) == [0, 3]
        assert sum(w for _, w in renderer.frame.blend) == pytest.approx(1.0)
        img = draw(renderer, target, cam)
        ref = draw(good, good_target, cam)
        assert img.std() > 10 and np.abs(img - ref).mean() < 6.0
    finally:
        renderer.release()
        good.release()


def test_sky_and_missing_mesh_use_the_view_direction(ctx, tmp_path):
    path = make_dataset(tmp_path / "nomesh", GRID, face_size=32, mesh=False, variants=("mr",))
    renderer, target = make_renderer(ctx, path)
    try:
        cam = Camera.looking(GRID.position(4), 0.0, 10.0)
        img = draw(renderer, target, cam)
        view = decode_view(*renderer.dataset.point_files(4, "mr"), renderer.dataset.manifest, DEPTH_RANGE)
        dirs = cam.pixel_dirs(W, H)
        keep = ~near_face_edge(dirs, 32, 2.5)
        assert np.abs(img - view_lookup(view, dirs, renderer.options.view_filter)).mean(-1)[keep].mean() <= 1.0
        assert img[0].mean() > img[-1].mean() - 80  # sky at the top: the PNG row 0 is the top
    finally:
        renderer.release()


def test_mr_and_real_variants_differ_where_the_virtual_box_stands(ctx, ds2):
    renderer, target = make_renderer(ctx, ds2)
    try:
        cam = Camera.looking((10.0, 10.0, 50.0), 45.0, -50.0)
        mr = draw(renderer, target, cam)
        renderer.next_variant()
        assert renderer.variant == "real"
        real = draw(renderer, target, cam)
        assert np.abs(mr - real).mean() > 5
        simple = draw(renderer, target, cam, mode="simple")
        assert simple.std() > 1 and np.abs(simple - mr).mean() > 5
    finally:
        renderer.release()


def test_headless_render_writes_png_frames_and_an_mp4(ctx, ds2, tmp_path):
    from online_viewer.headless import render_path

    path = CameraPath((Keyframe(0.0, (5.0, 5.0, 50.0), 0.0, 0.0), Keyframe(0.2, (15.0, 5.0, 50.0), 20.0, -5.0)),
                      fps=10.0)
    opts = ViewerOptions(width=96, height=54)
    res = render_path(ds2, path, tmp_path / "frames", opts)
    assert res.frames == 3 and sorted(p.name for p in (tmp_path / "frames").iterdir()) == [
        "frame_00000.png", "frame_00001.png", "frame_00002.png"]
    from PIL import Image

    first = np.asarray(Image.open(tmp_path / "frames/frame_00000.png")).astype(float)
    assert first.shape == (54, 96, 3) and first[:10, :, 2].mean() > first[-10:, :, 2].mean()  # blue sky on top
    pytest.importorskip("imageio_ffmpeg")
    video = render_path(ds2, path, tmp_path / "out.mp4", opts)
    assert video.out.stat().st_size > 500 and not list(tmp_path.glob("*mrgrid-tmp*"))


def test_render_and_bench_commands(ctx, ds2, tmp_path, capsys):
    from mrgrid.cli import main

    path = CameraPath((Keyframe(0.0, (5.0, 5.0, 50.0), 0.0, -10.0), Keyframe(0.1, (8.0, 5.0, 50.0), 5.0, -10.0)),
                      fps=20.0)
    path.write(tmp_path / "path.json")
    assert main(["render", str(ds2.parent), "--path", str(tmp_path / "path.json"), "--out", str(tmp_path / "f"),
                 "--width", "64", "--height", "36", "--progress", "none"]) == 0
    assert len(list((tmp_path / "f").glob("frame_*.png"))) == 3
    capsys.readouterr()
    assert main(["bench", "viewer", str(ds2.parent), "--json", "--frames", "4", "--full-frames", "2", "--rounds", "1",
                 "--full-mesh", str(ds2.parent / "mesh.glb"), "--width", "64", "--height", "36"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("ibr_simplified_fps", "ibr_full_fps", "simple_simplified_fps", "simple_full_fps"):
        assert result[key] > 0
    assert result["triangles"] == {"simplified": 14, "full": 14} and result["open_s"] > 0
    assert result["ibr_to_simple_simplified"] == pytest.approx(
        result["ibr_simplified_fps"] / result["simple_simplified_fps"], rel=0.01)
    assert result["ibr_to_simple_full"] == pytest.approx(
        result["ibr_simplified_fps"] / result["simple_full_fps"], rel=0.01)
    assert result["gpu_slots"] == 16 and result["gpu_uploads_timed"] >= 0  # 9 points: one slot each


def test_streaming_never_waits_and_fades_late_views_in(ctx, tmp_path):
    """wait_for_views off: after the first frame, a frame uses only resident views (renormalised),
    counts the ones it lacks, and a late view enters with a weight that grows over fade_s."""
    import time

    ds = make_dataset(tmp_path / "ds", GridSpec((0.0, 0.0), (20.0, 20.0), (4, 1), (50.0,)), face_size=32,
                      variants=("mr",))
    renderer, target = make_renderer(ctx, ds, wait_for_views=False, fade_s=0.5, cache_mb=64)
    try:
        info = renderer.render(Camera.looking([0.0, 0.0, 50.0], 90, -30), target)  # opening: waits for point 0
        assert [i for i, _ in info.blend] == [0] and info.waiting == 0
        t0 = time.perf_counter()
        info = renderer.render(Camera.looking([50.0, 0.0, 50.0], 90, -30), target)  # points 2 and 3, not decoded
        assert time.perf_counter() - t0 < 0.5  # no decode on the render thread
        assert info.waiting == 2 and [i for i, _ in info.blend] == [0]  # the nearest resident view stands in
        weights = []
        deadline = time.perf_counter() + 20
        while time.perf_counter() < deadline:
            info = renderer.render(Camera.looking([50.0, 0.0, 50.0], 90, -30), target)
            weights.append(dict(info.blend))
            if info.waiting == 0 and abs(dict(info.blend).get(3, 0) - 0.5) < 1e-6:
                break
            time.sleep(0.02)
        assert info.waiting == 0 and dict(info.blend) == pytest.approx({2: 0.5, 3: 0.5})  # point 0 faded out
        late = min((2, 3), key=lambda i: sum(i in w for w in weights))  # the view that arrived last
        ramp = [w[late] for w in weights if late in w]
        assert len(ramp) >= 2 and ramp[0] < 0.5 * ramp[-1]  # it faded in, it did not pop in
    finally:
        renderer.release()
        target.release()
