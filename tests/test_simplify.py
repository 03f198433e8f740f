"""Step simplify and mrgrid.meshes: loading, glTF axes, merge + quadric decimation, error, bad input."""

import numpy as np
import pytest
import trimesh

from mrgrid import meshes
from mrgrid.errors import InputError
from mrgrid.progress import Progress
from mrgrid.project import Project, ProjectSettings, Site
from mrgrid.steps import step
from operators.simplify.decimate import simplify_meshes, target_count
from operators.simplify.options import BorderMode, SimplifyOptions
from operators.simplify.step import find_inputs, run_simplify, simplify_status
from tests.helpers.synth_views import GRID, terrain_mesh, write_meshes

FAST = {"error_samples": 300, "min_triangles": 0}


def _terrain():
    return terrain_mesh()


def _building():
    m = trimesh.creation.icosphere(subdivisions=3, radius=8.0)
    m.apply_translation([10.0, -5.0, 12.0])
    return m


@pytest.fixture
def project(tmp_path):
    p = Project(tmp_path / "p").create(ProjectSettings("t", Site(35.0, 135.0), GRID))
    write_meshes(p)
    return p


# ------------------------------------------------------------------ glTF axes
def test_gltf_axes_are_east_up_minus_north_and_round_trip(tmp_path):
    enu = np.array([[1.0, 2.0, 3.0], [-4.0, 5.0, -6.0]])
    assert np.allclose(meshes.gltf_from_enu(enu), [[1, 3, -2], [-4, -6, -5]])
    assert np.allclose(meshes.enu_from_gltf(meshes.gltf_from_enu(enu)), enu)
    m = _building()
    path = meshes.write_glb(tmp_path / "b.glb", m)
    raw = trimesh.load(path, force="mesh", process=False)  # what any glTF viewer sees: Y up
    assert np.allclose(raw.vertices, meshes.gltf_from_enu(m.vertices), atol=1e-4)
    assert raw.bounds[1][1] == pytest.approx(m.bounds[1][2], abs=1e-4), "ENU up is glTF +Y"
    back = meshes.load_mesh(path)
    assert np.allclose(back.vertices, m.vertices, atol=1e-4) and np.array_equal(back.faces, m.faces)
    # PLY/OBJ are read as ENU as stored
    m.export(tmp_path / "b.ply")
    assert np.allclose(meshes.load_mesh(tmp_path / "b.ply").vertices, m.vertices)


# ----------------------------------------------------------------- the algorithm
def test_decimation_reaches_the_ratio_with_small_error_and_stays_sane():
    parts = {"real": [_terrain()], "virtual": [_building()]}
    n = sum(len(m.faces) for v in parts.values() for m in v)
    out, rep = simplify_meshes(parts, SimplifyOptions(target_ratio=0.1, border=BorderMode.REAL, **FAST))
    t = rep["triangles"]
    assert t["merged"] == n and t["target"] == round(0.1 * n)
    assert abs(t["simplified"] - t["target"]) <= 0.1 * t["target"] + 4
    e = rep["geometric_error"]
    assert 0 < e["mean_m"] < 0.5 and e["mean_m"] <= e["p99_m"] <= e["hausdorff_m"] < 3.0
    assert e["flipped_share"] < 0.01 and rep["sane"]["ok"], rep["sane"]
    assert set(e["by_part"]) == {"real", "virtual"}
    assert rep["after"]["boundary_edges"] <= rep["before"]["boundary_edges"]


def test_the_ratio_keeps_at_least_min_triangles_and_target_triangles_overrides_both():
    assert target_count(100_000, SimplifyOptions(target_ratio=0.014, min_triangles=50_000)) == 50_000
    assert target_count(10_000_000, SimplifyOptions(target_ratio=0.014, min_triangles=50_000)) == 140_000
    assert target_count(30_000, SimplifyOptions(target_ratio=0.014, min_triangles=50_000)) == 30_000  # keeps all
    assert target_count(100_000, SimplifyOptions(target_ratio=0.014, min_triangles=0)) == 1400
    assert target_count(100_000, SimplifyOptions(target_triangles=300, min_triangles=50_000)) == 300
    with pytest.raises(InputError, match="min_triangles"):
        SimplifyOptions(min_triangles=-1).validate()


def test_target_triangles_overrides_the_ratio_and_a_bigger_target_keeps_all():
    parts = {"real": [_terrain()]}
    out, rep = simplify_meshes(parts, SimplifyOptions(target_triangles=200, **FAST))
    assert rep["triangles"]["target"] == 200 and len(out.faces) <= 210
    out, rep = simplify_meshes(parts, SimplifyOptions(target_triangles=10**6, **FAST))
    assert len(out.faces) == rep["triangles"]["merged"] and rep["geometric_error"]["hausdorff_m"] < 1e-6


# ---------------------------------------------------------------------- the step
def test_pinning_the_real_border_keeps_the_terrain_outline():
    parts = {"real": [_terrain()], "virtual": [_building()]}
    free = simplify_meshes(parts, SimplifyOptions(target_ratio=0.1, **FAST))[1]
    pinned = simplify_meshes(parts, SimplifyOptions(target_ratio=0.1, border=BorderMode.REAL, **FAST))[1]
    assert free["geometric_error"]["by_part"]["real"]["max_m"] > 5.0, "free collapses erode the outline"
    assert pinned["geometric_error"]["by_part"]["real"]["max_m"] < 3.0
    assert np.allclose(pinned["after"]["bounds_enu"][0][:2], pinned["before"]["bounds_enu"][0][:2])


def test_step_writes_glb_reports_and_resumes(project):
    opts = SimplifyOptions(target_triangles=300, border=BorderMode.REAL, **FAST)
    assert not simplify_status(project, opts).complete
    res = run_simplify(project, opts, Progress.silent())
    glb = project.path("online", "mesh.glb")
    assert glb in res.outputs and res.report["triangles"]["simplified"] <= 360  # the pinned terrain outline
    assert res.report["geometric_error"]["hausdorff_m"] < 3.0
    assert res.report["inputs"] == {"real": ["inputs/real_mesh.ply"], "virtual": ["inputs/virtual/box.glb"]}
    assert "quadric decimation" in res.report["source"]
    assert "near_grid" in res.report["geometric_error"]
    mesh = meshes.load_mesh(glb)
    lo, hi = project.load().grid.bounds()
    assert mesh.bounds[0][0] < lo[0] and mesh.bounds[1][2] > 5.0, "ENU frame kept"
    st = simplify_status(project, opts)
    assert st.complete and "triangles" in st.detail
    mtime = glb.stat().st_mtime_ns
    run_simplify(project, opts, Progress.silent())
    assert glb.stat().st_mtime_ns == mtime, "a re-run with the same inputs does nothing"
    assert not simplify_status(project, SimplifyOptions(target_triangles=200, border=BorderMode.REAL, **FAST)).complete


def test_step_is_registered_after_the_earlier_steps():
    info = step("simplify")
    assert info.options_for.__self__ is info and info.load("options") is SimplifyOptions
    from mrgrid.steps import STEPS

    names = [s.name for s in STEPS]
    assert names.index("simplify") < names.index("package") == len(names) - 1


# --------------------------------------------------------------------- bad input
def test_empty_mesh_is_refused_naming_the_file(project):
    path = project.path("inputs", "real_mesh.ply")
    path.write_text("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                    "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")
    with pytest.raises(InputError, match=r"real_mesh\.ply.*(no triangles|not a readable)"):
        run_simplify(project, SimplifyOptions(**FAST), Progress.silent())
    path.write_bytes(b"\x00garbage")
    with pytest.raises(InputError, match=r"real_mesh\.ply"):
        meshes.load_mesh(path)


def test_missing_parts_and_blend_files_are_explained(project):
    (project.path("virtual", "box.glb")).unlink()
    (project.path("virtual", "palace.blend")).write_bytes(b"BLENDER")
    with pytest.raises(InputError, match=r"palace\.blend.*export the model as glTF"):
        find_inputs(project, SimplifyOptions())
    (project.path("virtual", "palace.blend")).unlink()
    with pytest.raises(InputError, match="no virtual model"):
        find_inputs(project, SimplifyOptions())
    assert find_inputs(project, SimplifyOptions(include_virtual=False))["virtual"] == []
    project.path("inputs", "real_mesh.ply").unlink()
    with pytest.raises(InputError, match="no dense real mesh"):
        find_inputs(project, SimplifyOptions(include_virtual=False))
    with pytest.raises(InputError, match="include_real or include_virtual"):
        SimplifyOptions(include_real=False, include_virtual=False).validate()


def test_blend_beside_its_glb_export_is_fine(project):
    (project.path("virtual", "box.blend")).write_bytes(b"BLENDER")
    assert [p.name for p in find_inputs(project, SimplifyOptions())["virtual"]] == ["box.glb"]
