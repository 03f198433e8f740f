"""resample without a GL context: face projections, Eq. 5 penalty, camera choice, caches, inputs, options."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrgrid.conventions import cube_dirs
from mrgrid.errors import InputError
from mrgrid.meshes import gltf_from_enu, real_mesh_path
from mrgrid.project import Project
from operators.resample.captures import CaptureSource, load_capture, load_width, resolve_captures
from operators.resample.geometry import face_clip_from_world, load_mesh, penalty, select_cameras
from operators.resample.options import ResampleOptions
from operators.resample.renderer import SlotCache
from operators.resample.step import load_inputs
from tests.helpers.synth_scene import make_project


@pytest.mark.parametrize("face", range(6))
def test_face_projection_sends_every_texel_direction_to_its_pixel_centre(face):
    size, g = 16, np.array([3.0, -2.0, 40.0])
    m = face_clip_from_world(face, g, 0.5, 1000.0)
    dirs = cube_dirs(size)[face]
    for dist in (1.0, 13.0, 900.0):  # planar depth within [near, far] on the whole face
        p = np.concatenate([g + dist * dirs, np.ones(dirs.shape[:2] + (1,))], axis=-1)
        clip = p @ m.T
        ndc = clip[..., :3] / clip[..., 3:]
        px = (ndc[..., :2] + 1) / 2 * size  # GL window coordinates: x = col, y = row in memory
        rows, cols = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5, indexing="ij")
        np.testing.assert_allclose(px[..., 0], cols, atol=1e-9)
        np.testing.assert_allclose(px[..., 1], rows, atol=1e-9)
        assert np.all(np.abs(ndc[..., 2]) <= 1) and np.all(clip[..., 3] > 0)


def test_face_projection_depth_runs_from_near_to_far():
    m = face_clip_from_world(0, np.zeros(3), 0.5, 100.0)
    z = [(m @ [d, 0, 0, 1]) for d in (0.5, 100.0)]
    assert z[0][2] / z[0][3] == pytest.approx(-1) and z[1][2] / z[1][3] == pytest.approx(1)
    with pytest.raises(ValueError):
        face_clip_from_world(0, np.zeros(3), 0.0, 1.0)


def test_penalty_is_the_distance_to_the_half_line():
    g, r = np.zeros(3), np.array([[1.0, 0.0, 0.0]])
    cams = np.array([[5.0, 0.0, 0.0], [5.0, 3.0, 0.0], [-4.0, 3.0, 0.0], [0.0, 0.0, 2.0]])
    np.testing.assert_allclose(penalty(cams, g, r)[0], [0.0, 3.0, 5.0, 2.0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=9, max_size=9))
def test_penalty_never_exceeds_the_distance_to_the_grid_point(xs):
    c, g, d = np.array(xs[:3]), np.array(xs[3:6]), np.array(xs[6:])
    if np.linalg.norm(d) < 1e-3:
        return
    p = penalty(c[None], g, (d / np.linalg.norm(d))[None])[0, 0]
    assert 0 <= p <= np.linalg.norm(c - g) + 1e-9


def test_select_cameras_nearest_first_deterministic():
    centres = np.array([[10.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 5.0]])
    assert select_cameras(centres, np.zeros(3), 3).tolist() == [1, 2, 3]
    assert select_cameras(centres, np.zeros(3), 9).tolist() == [1, 2, 3, 0]


def test_slot_cache_reuses_slots_and_evicts_least_recently_used():
    cache = SlotCache(3)
    slots, fill = cache.place(["a", "b"])
    assert slots == [0, 1] and fill == [("a", 0), ("b", 1)]
    assert cache.place(["b", "c"]) == ([1, 2], [("c", 2)])
    slots, fill = cache.place(["d", "c", "b"])  # "a" is the least recently used
    assert slots == [0, 2, 1] and fill == [("d", 0)]
    with pytest.raises(ValueError):
        cache.place(["w", "x", "y", "z"])


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return make_project(tmp_path_factory.mktemp("geom") / "p", n_captures=4, width=64)[0]


def test_glb_meshes_are_converted_from_y_up(tmp_path):
    import trimesh

    v = np.array([[0.0, 0, 0], [10, 0, 0], [0, 20, 5]])
    path = tmp_path / "m.glb"
    path.write_bytes(trimesh.Trimesh(gltf_from_enu(v), [[0, 1, 2]], process=False)
                     .export(file_type="glb"))
    verts, faces = load_mesh(path)
    np.testing.assert_allclose(np.sort(verts, axis=0), np.sort(v, axis=0), atol=1e-5)
    assert faces.shape == (1, 3)


def test_bad_meshes_name_the_file(tmp_path, project):
    bad = tmp_path / "real_mesh.obj"
    bad.write_text("garbage\n")
    with pytest.raises(InputError, match="real_mesh.obj"):
        load_mesh(bad)
    with pytest.raises(InputError, match="no dense real mesh"):
        real_mesh_path(Project(tmp_path / "nowhere"))
    (project.path("inputs") / "real_mesh.obj").write_text("v 0 0 0\n")
    try:
        with pytest.raises(InputError, match="more than one real mesh"):
            real_mesh_path(project)
    finally:
        (project.path("inputs") / "real_mesh.obj").unlink()


def test_missing_capture_names_the_file(tmp_path):
    project, _ = make_project(tmp_path / "p", n_captures=3, width=64, completed=False)
    (project.root / "inputs/captures/c001.png").unlink()
    with pytest.raises(InputError, match="c001.png"):
        load_inputs(project, ResampleOptions())


def test_source_auto_falls_back_to_raw_with_a_warning_and_partial_sky_is_an_error(tmp_path):
    project, _ = make_project(tmp_path / "p", n_captures=3, width=64, completed=False)
    caps = resolve_captures(project, CaptureSource.AUTO)
    assert caps.source == CaptureSource.RAW and any("raw 8-bit" in w for w in caps.warnings)
    project.path("sky", "captures").mkdir(parents=True)
    (project.path("sky", "captures") / "c000.exr").write_bytes(b"")
    with pytest.raises(InputError, match="c001.exr"):
        resolve_captures(project, CaptureSource.AUTO)
    with pytest.raises(InputError, match="c001.exr"):
        resolve_captures(project, CaptureSource.COMPLETED)


def test_capture_validity_codes_and_halving(project):
    caps = resolve_captures(project, CaptureSource.COMPLETED)
    img = load_capture(caps.captures[0], caps, 32).astype(np.float32)
    assert img.shape == (16, 32, 4)
    a = load_capture(caps.captures[0], caps, 64)[..., 3].astype(np.float32)
    assert set(np.unique(a)) <= {0.0, 0.5, 1.0} and (a == 0.5).any() and (a == 1.0).any()
    raw = resolve_captures(project, CaptureSource.RAW)
    a_raw = load_capture(raw.captures[0], raw, 64)[..., 3]
    assert set(np.unique(a_raw.astype(np.float32))) == {0.0, 1.0}
    assert load_width(2048, 512) == 512 and load_width(2048, 4096) == 2048 and load_width(1000, 100) == 250


def test_options_are_checked_and_named(project):
    with pytest.raises(InputError, match="k_best"):
        load_inputs(project, ResampleOptions(k_best=0))
    with pytest.raises(InputError, match="points"):
        load_inputs(project, ResampleOptions(points=(99,)))


def test_the_step_is_registered_after_complete_sky_with_its_flags():
    import argparse

    from mrgrid.options import add_options_arguments
    from mrgrid.steps import STEPS, step

    names = [s.name for s in STEPS]
    assert names.index("resample") == names.index("complete-sky") + 1
    parser = argparse.ArgumentParser()
    add_options_arguments(parser, step("resample").load("options"))
    out = parser.format_help()
    for flag in ("--face-size", "--k-best", "--epsilon", "--depth-size", "--source", "--points"):
        assert flag in out
