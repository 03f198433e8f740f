"""The bake with Cycles on a synthetic site whose truth is analytic (``helpers/bake_synth.py``).

A ground plane and a real wall (the shadow catcher), one virtual box, a sky with a
bright sun disc; 24² faces, 8 spp. Checks the differential rendering texel by texel,
resumability, persistent data (a point baked after another equals the point baked
alone), that the artist's lighting edits survive set-up and bake, and the headless
entries (``mrgrid bake`` in a subprocess, ``operators/bake/blender/batch.py`` in a Blender binary).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mrgrid.conventions import encode_srgb8
from mrgrid.progress import Progress, parse_progress_line
from mrgrid.views import read_view

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[1]
S = 24
OPTS = dict(samples=8)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    pytest.importorskip("bpy")
    from helpers.bake_synth import make_project

    from operators.bake.blender.render import run_bake_headless
    from operators.bake.options import BakeOptions

    project = make_project(tmp_path_factory.mktemp("bake") / "synth", size=S)
    result = run_bake_headless(project, BakeOptions(**OPTS), Progress.silent("bake"))
    print(f"synthetic bake: {result.report['seconds_per_point']:.2f} s per point (24² faces, 8 spp)")
    return project, result


def _views(project, n):
    mr_rgb, mr_d, ex = read_view(project.path("mr_views", f"p{n:05d}.exr"))
    real_rgb, real_d, _ = read_view(project.path("real_views", f"p{n:05d}.exr"))
    return mr_rgb, mr_d, ex, real_rgb, real_d


def _interior(mask):
    """Texels whose 4-neighbours (within the face) are in ``mask`` too."""
    m = mask.copy()
    m[:, 1:, :] &= mask[:, :-1, :]
    m[:, :-1, :] &= mask[:, 1:, :]
    m[:, :, 1:] &= mask[:, :, :-1]
    m[:, :, :-1] &= mask[:, :, 1:]
    return m


def test_differential_rendering_texel_by_texel(baked, record_property):
    from helpers.bake_synth import GRID, point_truth

    from operators.bake.composite import dilate

    project, _ = baked
    lines = []
    for n in range(GRID.n_points):
        mr, mr_d, ex, real, real_d = _views(project, n)
        tr = point_truth(GRID.position(n), S)
        alpha = ex["A"]
        factor = np.stack([ex[f"shadow.{c}"] for c in "RGB"], axis=-1)
        # 1. where the box shadows real ground: darker than the real view by the factor
        shadowed = _interior(tr.in_box_shadow) & (alpha == 0)
        assert shadowed.sum() >= 5
        assert np.median(factor[shadowed].mean(-1)) < 0.7
        # MR = real × factor + the light the box adds (Cycles' combined pass, α = 0): small and ≥ 0
        added = mr[shadowed] - real[shadowed] * factor[shadowed]
        assert added.min() > -2e-3 * real[shadowed].max() and np.median(added / real[shadowed]) < 0.02
        assert np.all(mr[shadowed].sum(-1) < real[shadowed].sum(-1))
        # 2. far from any virtual influence: unchanged after 8-bit encoding
        influence = np.isfinite(tr.t_box) | tr.in_box_shadow | (alpha > 0) | np.any(factor != 1, axis=-1)
        far = ~dilate(influence, S // 8)
        e8 = lambda x: encode_srgb8(np.clip(x, 0, 1)).astype(int)  # noqa: E731
        diff = np.abs(e8(mr) - e8(real)).max(-1)
        assert far.mean() > 0.3 and diff[far].max() <= 1
        # 3. the virtual box: visible where it is nearer than the real world, hidden behind the wall
        visible = _interior(np.isfinite(tr.t_box) & (tr.t_box < tr.t_real))
        hidden = _interior(np.isfinite(tr.t_box) & (tr.t_wall < tr.t_box))
        assert visible.sum() >= 3 and np.median(alpha[visible]) > 0.95 and np.all(alpha[visible] > 0.8)
        if n == 0:
            assert hidden.sum() >= 10
        assert np.all(alpha[hidden] < 0.02) and np.abs(e8(mr[hidden]) - e8(real[hidden])).max(initial=0) <= 2
        # 4. depth = min(real, virtual)
        solid = visible & (alpha > 0.95)
        np.testing.assert_allclose(mr_d[solid], tr.t_box[solid], rtol=1e-3)
        assert np.all(mr_d <= real_d) and np.array_equal(mr_d[alpha < 0.5], real_d[alpha < 0.5])
        lines.append(f"p{n}: {shadowed.sum()} shadowed texels (median factor {np.median(factor[shadowed]):.2f}), "
                     f"{far.sum()} far texels (max |Δ8| {diff[far].max()}), {visible.sum()} box texels, "
                     f"{hidden.sum()} hidden behind the wall (max α {alpha[hidden].max() if hidden.any() else 0:.3f})")
    print("\n".join(lines))
    record_property("differential_rendering", "; ".join(lines))


def test_resume_and_persistent_data(baked):
    from operators.bake.blender.render import run_bake_headless
    from operators.bake.options import BakeOptions
    from operators.bake.plan import plan_bake

    project, first = baked
    assert first.report["points_baked"] == "0-1"
    assert plan_bake(project, BakeOptions(**OPTS)).todo == []
    again = run_bake_headless(project, BakeOptions(**OPTS), Progress.silent())
    assert again.report["points_baked"] == "" and again.report["points_already_done"] == "0-1"
    before = _views(project, 1)[0]
    alone = run_bake_headless(project, BakeOptions(points="1", force=True, **OPTS), Progress.silent())
    assert alone.report["points_baked"] == "1"
    after = _views(project, 1)[0]  # baked first in a fresh session, not after point 0
    assert np.abs(after - before).max() < 1e-3 * max(1.0, float(before.max()))


def _virtual_brightness(project, n):
    _, _, ex, _, _ = _views(project, n)
    mr, _, _, real, _ = _views(project, n)
    a = ex["A"]
    sel = a > 0.95
    return float(mr[sel].mean())


def test_lighting_edits_survive_setup_and_bake(tmp_path):
    import bpy
    from helpers.bake_synth import make_project

    from operators.bake.blender import markers
    from operators.bake.blender import scene as bake_scene
    from operators.bake.blender.render import run_bake_headless
    from operators.bake.options import BakeOptions

    project = make_project(tmp_path / "artist", size=16)
    blend = project.root / "project.blend"
    bake_scene.open_template()
    markers.setup_project(bpy.context.scene, project)
    bake_scene.save_blend(blend)
    opts = BakeOptions(points="1", samples=8, force=True)
    run_bake_headless(project, opts, Progress.silent())
    dark = _virtual_brightness(project, 1)
    # the artist: a point light near the box and a stronger world, saved
    bake_scene.open_blend(blend)
    light = bpy.data.objects.new("artist_lamp", bpy.data.lights.new("artist_lamp", "POINT"))
    light.data.energy = 3000.0
    light.location = (0.0, 4.0, 8.0)
    bpy.data.collections["Lighting"].objects.link(light)
    bg = bpy.context.scene.world.node_tree.nodes["mrgrid_background"]
    bg.inputs["Strength"].default_value = 2.0
    mapping = bpy.context.scene.world.node_tree.nodes["mrgrid_mapping"]
    mapping.inputs["Rotation"].default_value[2] = 0.25
    bpy.ops.wm.save_mainfile()
    n_objects = len(bpy.data.objects)
    # set-up again (with re-import) and bake again
    report = markers.setup_project(bpy.context.scene, project, reimport=True, sun_strength=5.0)
    assert report["imported_real"] and report["imported_virtual"] and not report["lighting"]["lights_added"]
    bake_scene.save_blend(blend)
    run_bake_headless(project, opts, Progress.silent())
    bright = _virtual_brightness(project, 1)
    bake_scene.open_blend(blend)
    nodes = bpy.context.scene.world.node_tree.nodes
    assert "artist_lamp" in bpy.data.collections["Lighting"].objects
    assert bpy.data.objects["artist_lamp"].data.energy == 3000.0
    assert nodes["mrgrid_background"].inputs["Strength"].default_value == 2.0
    assert abs(nodes["mrgrid_mapping"].inputs["Rotation"].default_value[2] - 0.25) < 1e-6
    assert len(bpy.data.objects) == n_objects  # re-import replaced, did not duplicate
    print(f"virtual box mean MR colour: {dark:.4f} before the edits, {bright:.4f} after")
    assert bright > 1.3 * dark


def test_mrgrid_bake_in_a_subprocess(baked, tmp_path):
    project, _ = baked
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "mrgrid.cli", "bake", str(project.root), "--points", "0", "--force",
           "--samples", "4", "--progress", "lines"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = [parse_progress_line(x) for x in r.stderr.splitlines() if x.startswith("MRGRID-PROGRESS")]
    assert lines and lines[-1]["step"] == "bake" and lines[-1]["done"] == lines[-1]["total"] == "1"
    bad = subprocess.run(cmd[:5] + ["--points", "7"], capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode == 1 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().splitlines()[-1].startswith("mrgrid: error: points: point range '7' outside")


def _blender_binary() -> str | None:
    return os.environ.get("MRGRID_BLENDER") or shutil.which("blender")


@pytest.mark.skipif(_blender_binary() is None, reason="no Blender binary (set MRGRID_BLENDER or put blender on PATH)")
def test_batch_script_in_a_blender_binary(baked, tmp_path):
    project, _ = baked
    work = tmp_path / "farm"
    shutil.copytree(project.root, work, ignore=shutil.ignore_patterns("mr_views", "*.blend"))
    blender = _blender_binary()
    version = subprocess.run([blender, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    denoise = [] if " 3." not in version else ["--no-denoise"]  # Debian's 3.4 has no OpenImageDenoise
    base = [blender, "-b", "--factory-startup", "--python-exit-code", "2", "--python", str(ROOT / "operators/bake/blender/batch.py"),
            "--"]
    r = subprocess.run(base + ["bake", "--project", str(work), "--points", "0-1", "--samples", "4", *denoise],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    done = [parse_progress_line(x) for x in r.stderr.splitlines() if x.startswith("MRGRID-PROGRESS")]
    assert [d["done"] for d in done] == ["1", "2"]
    for n in (0, 1):
        rgb, depth, ex = read_view(work / "mr_views" / f"p{n:05d}.exr")
        assert rgb.shape == (6, S, S, 3) and ex["A"].max() > 0.9
    resumed = subprocess.run(base + ["bake", "--project", str(work), *denoise], capture_output=True, text=True,
                             timeout=600)
    assert resumed.returncode == 0 and "already done: 0-1" in resumed.stdout
    bad = subprocess.run(base + ["bake", "--project", str(work), "--points", "9"], capture_output=True, text=True,
                         timeout=600)
    assert bad.returncode == 1 and "Traceback" not in bad.stderr and "point range '9' outside" in bad.stderr
    print(f"{version}: batch bake, resume and bad input OK")


def test_options_reach_cycles(baked):
    import bpy

    from operators.bake.blender.render_settings import configure_render
    from operators.bake.options import BakeOptions

    opts = dataclasses.replace(BakeOptions(), samples=5, adaptive=True, adaptive_threshold=0.05, denoise=False,
                               threads=1)
    sc = bpy.context.scene
    configure_render(sc, opts, 16)
    c = sc.cycles
    assert (c.samples, c.use_adaptive_sampling, c.use_denoising, sc.render.threads) == (5, True, False, 1)
    assert abs(c.adaptive_threshold - 0.05) < 1e-6 and sc.render.film_transparent and sc.render.use_persistent_data
    assert all(vl.cycles.use_pass_shadow_catcher and vl.use_pass_z for vl in sc.view_layers)


def test_an_edit_makes_exactly_the_points_it_affects_stale(tmp_path):
    """A light edit, a world-strength edit, a moved virtual object and a changed sample count each
    make the points stale, naming what changed; nothing changed → nothing baked (inside Blender,
    the live scene; outside, the .blend file and the inputs)."""
    import bpy
    from helpers.bake_synth import make_project

    from operators.bake.blender import markers
    from operators.bake.blender import scene as bake_scene
    from operators.bake.blender.render import run_bake_in_scene
    from operators.bake.blender.signature import scene_signature
    from operators.bake.options import BakeOptions
    from operators.bake.plan import plan_bake
    from operators.bake.step import bake_status

    project = make_project(tmp_path / "stale", size=16)
    bake_scene.open_template()
    markers.setup_project(bpy.context.scene, project)
    bake_scene.save_blend(project.root / "project.blend")
    opts = BakeOptions(points="0-1", samples=2)
    scene = bpy.context.scene
    assert run_bake_in_scene(scene, project, opts, Progress.silent()).report["points_baked"] == "0-1"

    def why(o=opts):
        plan = plan_bake(project, o, scene_key=scene_signature(bpy.context.scene))
        return plan.todo, {plan.reasons[n][0] for n in plan.todo}

    assert why() == ([], set())
    again = run_bake_in_scene(scene, project, opts, Progress.silent())
    assert again.report["points_baked"] == "" and again.report["points_already_done"] == "0-1"
    assert bake_status(project, opts).complete  # outside Blender: the .blend and inputs unchanged
    assert why(BakeOptions(points="0-1", samples=3)) == ([0, 1], {"options"})
    assert why(BakeOptions(points="0-1", samples=2, threads=1)) == ([], set())  # no pixel changes

    lamp = bpy.data.objects.new("artist_lamp", bpy.data.lights.new("artist_lamp", "POINT"))
    bpy.data.collections["Lighting"].objects.link(lamp)
    assert why() == ([0, 1], {"scene"})
    lamp.data.energy = 10.0 if lamp.data.energy != 10.0 else 20.0
    sig_energy = scene_signature(scene)
    bpy.data.objects.remove(lamp)
    assert why() == ([], set()) and sig_energy != scene_signature(scene)

    bg = scene.world.node_tree.nodes["mrgrid_background"]
    bg.inputs["Strength"].default_value = 1.7
    assert why() == ([0, 1], {"scene"})
    bg.inputs["Strength"].default_value = 1.0

    box = next(ob for ob in bpy.data.collections["Virtual"].all_objects if ob.type == "MESH")
    box.location.x += 0.5
    bpy.context.view_layer.update()
    assert why() == ([0, 1], {"scene"})
    box.location.x -= 0.5
    bpy.context.view_layer.update()
    assert why() == ([], set())

    # outside Blender: a saved edit of the .blend makes every point stale, named
    bg.inputs["Strength"].default_value = 1.3
    bake_scene.save_blend(project.root / "project.blend")
    st = bake_status(project, opts)
    assert not st.complete and "scene_file changed" in st.detail, st.detail
    # and a new real mesh too
    mesh = project.path("inputs", "real_mesh.ply")
    mesh.write_bytes(mesh.read_bytes() + b"\n")
    assert plan_bake(project, opts).reasons[0] == ["mesh", "scene_file"]
