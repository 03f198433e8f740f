"""The Blender extension in background mode (bpy module): registration, operators, bad input,
the manifest (built with Blender's own extension tool) and the template .blend."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[1]
S = 16


@pytest.fixture(scope="module")
def bpy():
    bpy = pytest.importorskip("bpy")
    import blender_addon

    blender_addon.register()
    yield bpy
    blender_addon.unregister()


@pytest.fixture
def project(tmp_path):
    from helpers.bake_synth import GRID, make_project

    from mrgrid.poses import PanoPose, PoseSet

    p = make_project(tmp_path / "proj", size=S)
    poses = [PanoPose(f"inputs/captures/c{i:03d}.png", np.eye(3), GRID.position(i) + [0, 0, 2]) for i in range(2)]
    PoseSet(poses, source="test").write(p.path("reconstruction", "poses.json"))
    return p


def _fresh(bpy, project):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.mrgrid.project_dir = str(project.root)
    return bpy.context.scene


def test_register_and_unregister_twice_in_one_process():
    bpy = pytest.importorskip("bpy")
    import blender_addon

    for _ in range(2):
        blender_addon.register()
        assert hasattr(bpy.types.Scene, "mrgrid") and "MRGRID_OT_bake" in dir(bpy.types)
        blender_addon.unregister()
        assert not hasattr(bpy.types.Scene, "mrgrid") and "MRGRID_OT_bake" not in dir(bpy.types)


def test_every_step_option_is_settable_from_the_panel(bpy, project):
    """Each step's group has one property per options field; panel → options round-trips;
    a step runs from the panel with the panel's options; Save writes them to project.json."""
    import json

    from blender_addon.props import STEP_GROUPS, step_group
    from mrgrid import steps
    from operators.resample.options import ResampleOptions

    assert set(STEP_GROUPS) == {s.name for s in steps.STEPS} - {"bake"}
    scene = _fresh(bpy, project)
    for info in steps.STEPS:
        cls = info.load("options")
        group = step_group(scene.mrgrid, info.name)
        assert set(group.field_names) == {f.name for f in dataclasses.fields(cls)}, info.name
        assert group.to_options() == cls(), info.name
    rs = step_group(scene.mrgrid, "resample")
    rs.points, rs.face_size, rs.smooth_blend = "0, 2-3", 32, False
    assert rs.to_options() == ResampleOptions(points=(0, 2, 3), face_size=32, smooth_blend=False)
    rs.from_options(ResampleOptions(points=(1, 4)))
    assert rs.points == "1, 4" and rs.to_options().points == (1, 4)
    simplify = step_group(scene.mrgrid, "simplify")
    simplify.target_triangles = "200"
    assert bpy.ops.mrgrid.run_step(step="simplify") == {"FINISHED"}
    state = json.loads(project.path("online", "simplify.json").read_text())
    assert state["options"]["target_triangles"] == 200
    assert bpy.ops.mrgrid.save_step_options(step="simplify") == {"FINISHED"}
    saved = json.loads(project.settings_file.read_text())
    assert saved["steps"]["simplify"]["target_triangles"] == 200 and saved["name"] == "synthetic bake"
    simplify.target_triangles = ""
    assert bpy.ops.mrgrid.setup_project() == {"FINISHED"}  # loads project.json's step options into the panel
    assert step_group(bpy.context.scene.mrgrid, "simplify").target_triangles == "200"


def test_panel_properties_adapt_the_bake_options(bpy):
    from blender_addon.props import MRGRID_PG_bake as pg
    from mrgrid.options import field_docs
    from operators.bake.options import BakeOptions

    docs = field_docs(BakeOptions)
    props = pg.bl_rna.properties
    for f in dataclasses.fields(BakeOptions):
        assert props[f.name].description == docs[f.name]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    b = bpy.context.scene.mrgrid.bake
    assert b.to_options() == BakeOptions()
    b.points, b.samples, b.denoise, b.adaptive_threshold = "0-1", 7, False, 0.03
    opts = b.to_options()
    assert (opts.points, opts.samples, opts.denoise) == ("0-1", 7, False) and abs(opts.adaptive_threshold - 0.03) < 1e-6
    b.from_options(BakeOptions(points="1"))
    assert b.to_options() == BakeOptions(points="1")


def test_every_operator_runs_in_background_mode(bpy, project):
    from operators.bake.blender import importer

    scene = _fresh(bpy, project)
    assert bpy.ops.mrgrid.setup_project() == {"FINISHED"}
    scene = bpy.context.scene
    assert {c.name for c in scene.collection.children} >= {"Real", "Virtual", "Lighting", "Grid", "Captures"}
    assert importer.real_meshes(bpy.data.collections["Real"])
    for op in ("import_real", "import_virtual", "import_poses", "setup_lighting", "show_grid"):
        assert getattr(bpy.ops.mrgrid, op)() == {"FINISHED"}, op
    assert len(bpy.data.collections["Captures"].objects) == 2 and len(bpy.data.collections["Grid"].objects) >= 2
    assert len(bpy.data.collections["Virtual"].children) == 1  # re-import replaced, not duplicated
    scene.mrgrid.bake.samples = 4
    scene.mrgrid.preview_samples = 2
    assert bpy.ops.mrgrid.preview_point() == {"FINISHED"}
    assert tuple(bpy.data.images["mrgrid_preview"].size) == (4 * S, 2 * S)
    assert not project.path("mr_views", "p00000.exr").exists()  # a preview writes nothing
    assert bpy.ops.mrgrid.check_bake() == {"FINISHED"} and "0/2 current; stale: p 0-1 (never baked)" in \
        scene.mrgrid.bake_check, scene.mrgrid.bake_check
    assert bpy.ops.mrgrid.bake() == {"FINISHED"}
    assert project.path("mr_views", "p00001.exr").is_file()
    assert bpy.ops.mrgrid.check_bake() == {"FINISHED"} and scene.mrgrid.bake_check == "2/2 current"
    scene.world.node_tree.nodes["mrgrid_background"].inputs["Strength"].default_value = 1.5  # an unsaved edit
    assert bpy.ops.mrgrid.check_bake() == {"FINISHED"} and "p 0-1 (scene changed)" in scene.mrgrid.bake_check
    try:
        assert bpy.ops.mrgrid.export() == {"FINISHED"}
    except RuntimeError as exc:  # a later step may refuse this tiny project: a report, not a crash
        assert "internal error" not in str(exc) and "Traceback" not in str(exc)


def test_bad_input_is_reported_not_raised(bpy, project, tmp_path):
    from helpers.bake_synth import write_vertices_only_obj

    def report(op, **kw):
        with pytest.raises(RuntimeError) as info:
            op(**kw)
        msg = str(info.value)
        assert msg.startswith("Error: ") and "Traceback" not in msg and "internal error" not in msg
        return msg

    _fresh(bpy, project)
    assert "no 'Real' collection" in report(bpy.ops.mrgrid.bake)
    empty = write_vertices_only_obj(tmp_path / "points_only.obj")
    bpy.ops.mrgrid.setup_project()
    n_before = len(bpy.data.objects)
    assert "no geometry" in report(bpy.ops.mrgrid.import_virtual, filepath=str(empty))
    assert len(bpy.data.objects) == n_before and "points_only" not in bpy.data.collections
    bpy.context.scene.mrgrid.project_dir = str(tmp_path / "nowhere")
    assert "project.json" in report(bpy.ops.mrgrid.show_grid)
    bpy.context.scene.mrgrid.project_dir = str(project.root)
    bpy.context.scene.mrgrid.bake.points = "0-9"
    assert "outside the grid's points 0-1" in report(bpy.ops.mrgrid.bake)
    bpy.context.scene.mrgrid.bake.points = ""
    mr = project.path("mr_views")
    mr.rmdir() if mr.is_dir() and not any(mr.iterdir()) else None
    if not mr.exists():
        mr.write_text("not a folder")
        assert "cannot write the output folder" in report(bpy.ops.mrgrid.bake)
        mr.unlink()
    d = json.loads(project.settings_file.read_text())
    d["grid"]["counts"] = [0, 1]
    project.settings_file.write_text(json.dumps(d))
    assert "grid.counts" in report(bpy.ops.mrgrid.show_grid)
    assert "grid.counts" in report(bpy.ops.mrgrid.bake)


def test_manifest_builds_with_blenders_extension_tool(tmp_path):
    bpy = pytest.importorskip("bpy")
    manifest = tomllib.loads((ROOT / "blender_addon" / "blender_manifest.toml").read_text())
    assert manifest["type"] == "add-on" and manifest["blender_version_min"] >= "4.2.0"
    tool = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    out = tmp_path / "mrgrid.zip"
    r = subprocess.run([sys.executable, str(tool), "build", "--source-dir", str(ROOT / "blender_addon"),
                        "--output-filepath", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    names = zipfile.ZipFile(out).namelist()
    assert {"__init__.py", "blender_manifest.toml", "operators.py", "props.py", "ui.py"} <= set(names)
    v = subprocess.run([sys.executable, str(tool), "validate", str(out)], capture_output=True, text=True, timeout=120)
    assert v.returncode == 0, v.stdout + v.stderr


def test_template_is_reproducible(bpy, tmp_path):
    sys.path.insert(0, str(ROOT / "blend_templates"))
    import make_template

    from operators.bake.blender import scene as bake_scene

    made = make_template.main(tmp_path / "t.blend")
    committed = ROOT / "blend_templates" / "mrgrid_template.blend"
    assert committed.stat().st_size < 300_000

    def structure(path):
        bake_scene.open_blend(path)
        sc = bpy.context.scene
        nodes = sorted(n.name for n in sc.world.node_tree.nodes)
        return ({c.name for c in sc.collection.children}, sc.world.name, nodes, sc.render.engine,
                sc.render.film_transparent, sc.camera.name)

    assert structure(made) == structure(committed)
    cols, world, nodes, engine, transparent, cam = structure(committed)
    assert cols == {"Real", "Virtual", "Lighting", "Grid", "Captures"} and "mrgrid_env" in nodes
    assert engine == "CYCLES" and transparent and cam == "mrgrid_camera"


@pytest.mark.slow
def test_packaged_extension_installs_and_registers(tmp_path):
    """``python -m blender_addon.build`` (pip downloads the wheels), then Blender's own installer."""
    pytest.importorskip("bpy")
    r = subprocess.run([sys.executable, "-m", "blender_addon.build", "--out", str(tmp_path / "dist")], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    zip_path = next((tmp_path / "dist").glob("mrgrid-*.zip"))
    wheels = [n for n in zipfile.ZipFile(zip_path).namelist() if n.endswith(".whl")]
    assert {w.split("/")[1].split("-")[0].lower() for w in wheels} == {"openexr", "tqdm"}
    script = (
        "import sys, bpy\n"
        "bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo='user_default', enable_on_install=True)\n"
        "import importlib; paths = importlib.import_module('bl_ext.user_default.mrgrid._vendor.mrgrid.paths')\n"
        "print('ENABLED', [m for m in bpy.context.preferences.addons.keys() if 'mrgrid' in m], "
        "'MRGRID_OT_bake' in dir(bpy.types), paths.__file__)\n")
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "user")
    out = subprocess.run([sys.executable, "-c", script, str(zip_path)], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    line = next(x for x in out.stdout.splitlines() if x.startswith("ENABLED"))
    assert "bl_ext.user_default.mrgrid" in line and " True " in line and str(tmp_path / "user") in line


VENDOR_PROBE = r"""
import json, sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]       # a foreign add-on's `operators`, then the staged extension
import operators                                  # another add-on's top-level package, loaded first
import bpy
import fake_ext.mrgrid as addon
addon.register()
from fake_ext.mrgrid._vendor.mrgrid import steps, paths
opts = steps.step("bake").load("options")
status = steps.step("simplify").load("status")
loaded = {n: getattr(m, "__file__", None) for n, m in list(sys.modules.items())
          if n.split(".")[0] in ("mrgrid", "operators") or ".mrgrid._vendor." in n}
print(json.dumps({"foreign": getattr(operators, "FOREIGN", False), "options": opts.__module__,
                  "status": status.__module__, "prefix": paths.PREFIX, "template": paths.BLEND_TEMPLATE.is_file(),
                  "operator": "MRGRID_OT_bake" in dir(bpy.types), "loaded": loaded}))
addon.unregister()
"""


def test_packaged_addon_vendors_its_packages_under_its_own_namespace(tmp_path):
    """The extension's code cannot clash with another add-on's ``operators``: built, then imported
    with a foreign ``operators`` package first on ``sys.path`` (no wheels, no zip: the staging step)."""
    pytest.importorskip("bpy")
    from blender_addon.build import stage_addon

    (tmp_path / "ext" / "fake_ext").mkdir(parents=True)
    (tmp_path / "ext" / "fake_ext" / "__init__.py").write_text("")
    stage = stage_addon(tmp_path / "ext" / "fake_ext" / "mrgrid")
    assert (stage / "_vendor" / "operators" / "resample" / "shaders" / "common.glsl").is_file()
    assert (stage / "_vendor" / "mrgrid" / "schema").is_dir()
    (tmp_path / "foreign" / "operators").mkdir(parents=True)
    (tmp_path / "foreign" / "operators" / "__init__.py").write_text("FOREIGN = True\n")
    r = subprocess.run([sys.executable, "-c", VENDOR_PROBE, str(tmp_path / "foreign"), str(tmp_path / "ext")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["foreign"] is True and out["operator"] and out["template"]
    assert out["prefix"] == "fake_ext.mrgrid._vendor."
    assert out["options"] == "fake_ext.mrgrid._vendor.operators.bake.options"
    assert out["status"] == "fake_ext.mrgrid._vendor.operators.simplify.step"
    ours = {n: f for n, f in out["loaded"].items() if n.split(".")[0] in ("mrgrid", "operators")}
    assert ours == {"operators": str(tmp_path / "foreign" / "operators" / "__init__.py")}, ours
    vendored = [f for n, f in out["loaded"].items() if ".mrgrid._vendor." in n and f]
    assert len(vendored) > 10 and all(f.startswith(str(stage)) for f in vendored)
