"""Mesh import and validation (frame, units, empty, NaN, degenerate) and the ICP refinement, on synthetic meshes."""

from __future__ import annotations

import numpy as np
import pytest

from mrgrid.errors import InputError
from operators.reconstruct.align import Sim3
from operators.reconstruct.icp import (
    MeshAlign,
    SurfaceSamples,
    gps_heading_and_position,
    icp_sim3,
    refine_vertical,
)
from operators.reconstruct.mesh import MeshFrame, import_mesh

trimesh = pytest.importorskip("trimesh")

CENTRES = np.array([[x, y, 50.0 + 0.5 * i] for i, (x, y) in enumerate(
    [(-40, -40), (0, -45), (40, -40), (45, 0), (40, 40), (0, 45), (-40, 40), (-45, 0)])])


def _terrain(half: float = 150.0, cell: float = 5.0) -> trimesh.Trimesh:
    """Rolling ground with a few box-shaped 'buildings' (walls give ICP a horizontal hold)."""
    xs = np.arange(-half, half + cell, cell)
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    gz = 3 * np.sin(gx / 20) * np.cos(gy / 25)
    n = len(xs)
    v = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    f = np.vstack([np.column_stack([a, a + 1, a + n]), np.column_stack([a + 1, a + n + 1, a + n])])
    parts = [trimesh.Trimesh(v, f, process=False)]
    for cx, cy, h in [(-20, 10, 12), (25, -15, 8), (5, 30, 15), (-30, -25, 10)]:
        parts.append(trimesh.creation.box(extents=(12, 8, h), transform=trimesh.transformations.translation_matrix(
            (cx, cy, h / 2 + 3 * np.sin(cx / 20) * np.cos(cy / 25)))))
    return trimesh.util.concatenate(parts)


def _points_on(mesh, n=1500, seed=0) -> np.ndarray:
    pts, _ = trimesh.sample.sample_surface(mesh, 20 * n, seed=seed)
    near = pts[np.max(np.abs(pts[:, :2]), axis=1) < 80]
    return near[np.random.default_rng(seed).choice(len(near), n, replace=False)]


def _save(mesh, path):
    mesh.export(path)
    return path


@pytest.fixture(scope="module")
def scene():
    mesh = _terrain()
    return mesh, _points_on(mesh)


def _import(path, pts, frame=MeshFrame.AUTO, sim=None):
    return import_mesh(path, frame, sim or Sim3.identity(), CENTRES, pts, max_extent_ratio=50.0, max_fit_share=0.25)


def test_a_site_frame_mesh_is_kept_as_it_is(tmp_path, scene):
    mesh, pts = scene
    sim = Sim3(0.1, np.eye(3), np.array([5.0, 0, 0]))  # SfM frame ≠ ENU
    imp = _import(_save(mesh, tmp_path / "m.ply"), pts, sim=sim)
    assert imp.report["frame_in_file"] == "site"
    assert np.allclose(imp.mesh.bounds, mesh.bounds)
    assert imp.report["sparse_to_mesh_median_m"]["site"] < 0.01
    assert 0.5 < imp.report["extent_ratio"] < 10


def test_a_reconstruction_frame_mesh_is_moved_into_the_site_frame(tmp_path, scene):
    mesh, pts = scene
    rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    enu_from_sfm = Sim3(12.5, rz, np.array([3.0, -2.0, 1.0]))
    in_sfm = trimesh.Trimesh(enu_from_sfm.inverse().apply(mesh.vertices), mesh.faces, process=False)
    imp = _import(_save(in_sfm, tmp_path / "sfm.obj"), pts, sim=enu_from_sfm)
    assert imp.report["frame_in_file"] == "reconstruction"
    assert np.allclose(imp.mesh.vertices, mesh.vertices, atol=1e-6)
    forced = _import(tmp_path / "sfm.obj", pts, frame=MeshFrame.RECONSTRUCTION, sim=enu_from_sfm)
    assert np.allclose(forced.mesh.vertices, mesh.vertices, atol=1e-6)


def test_a_mesh_in_millimetres_is_caught_by_the_extent_check(tmp_path, scene):
    mesh, pts = scene
    mm = trimesh.Trimesh(mesh.vertices * 1000.0, mesh.faces, process=False)
    with pytest.raises(InputError, match=r"mm\.ply: implausible extent: .* is it in millimetres\?"):
        _import(_save(mm, tmp_path / "mm.ply"), pts, frame=MeshFrame.SITE)
    # ground 9 m up (as on the demo site): ×1000 puts the mesh "above" the cameras, which must not pass for scale
    high = trimesh.Trimesh((mesh.vertices + [0, 0, 9.0]) * 1000.0, mesh.faces, process=False)
    with pytest.raises(InputError, match="is it in millimetres"):
        _import(_save(high, tmp_path / "mm9.ply"), pts)


def test_a_mesh_the_points_do_not_lie_on_is_refused(tmp_path, scene):
    mesh, pts = scene
    lifted = trimesh.Trimesh(mesh.vertices + [0, 0, 40.0], mesh.faces, process=False)
    with pytest.raises(InputError, match="sparse points lie .* from the mesh in the site frame"):
        _import(_save(lifted, tmp_path / "up.ply"), pts, frame=MeshFrame.SITE)


def test_empty_nan_and_degenerate_meshes(tmp_path, scene):
    _, pts = scene
    (tmp_path / "empty.ply").write_text("ply\nformat ascii 1.0\nelement vertex 0\nelement face 0\n"
                                        "property list uchar int vertex_indices\nend_header\n")
    with pytest.raises(InputError, match="empty.ply: holds no triangles"):
        _import(tmp_path / "empty.ply", pts)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, np.nan]], float)
    (tmp_path / "nan.obj").write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "f 1 2 3\n")
    with pytest.raises(InputError, match="nan.obj: has NaN or infinite vertex coordinates"):
        _import(tmp_path / "nan.obj", pts)
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 2], [0, 1, 3]],
                           process=False)
    with pytest.raises(InputError, match="2 of 3 faces are degenerate"):
        _import(_save(flat, tmp_path / "flat.ply"), pts)
    with pytest.raises(InputError, match="mesh file not found"):
        _import(tmp_path / "missing.ply", pts)


def test_gltf_is_read_as_y_up(tmp_path, scene):
    from mrgrid.meshes import write_glb

    mesh, pts = scene
    imp = _import(write_glb(tmp_path / "m.glb", mesh), pts)
    assert imp.report["frame_in_file"] == "site"
    assert np.allclose(imp.mesh.bounds, mesh.bounds, atol=1e-3)


def _yaw(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _tilted(deg_yaw: float, tilt_rad: float, scale: float, shift) -> Sim3:
    rx = np.array([[1, 0, 0], [0, np.cos(tilt_rad), -np.sin(tilt_rad)], [0, np.sin(tilt_rad), np.cos(tilt_rad)]])
    return Sim3(scale, _yaw(deg_yaw) @ rx, np.asarray(shift, float))


def test_full_icp_recovers_all_seven_parameters_on_walls(scene):
    mesh, pts = scene
    off = _tilted(0.5, 0.02, 1.01, [0.8, -0.6, 1.5])  # 1 % scale, 0.5° yaw, 1.1° tilt, 1.5 m up
    rng = np.random.default_rng(1)
    fixes = CENTRES + rng.normal(scale=[2, 2, 3], size=CENTRES.shape)
    noisy = pts + rng.normal(scale=0.05, size=pts.shape)
    delta, info = icp_sim3(SurfaceSamples.of(mesh, pts), off.apply(noisy), off.apply(CENTRES), fixes, MeshAlign.FULL)
    est = delta.compose(off)
    assert info["inliers"] > 0.8 * len(pts)
    assert np.abs(est.apply(noisy) - noisy).max() < 0.3  # the buildings' walls pin it down
    angle = np.degrees(np.arccos(np.clip((np.trace(est.rotation) - 1) / 2, -1, 1)))
    assert angle < 0.1 and est.scale == pytest.approx(1.0, abs=0.002)


def test_vertical_icp_takes_tilt_and_height_from_the_mesh_and_the_rest_from_gps(scene):
    from operators.reconstruct.align import umeyama

    mesh, pts = scene
    off = _tilted(1.5, 0.02, 1.01, [3.0, -2.0, 1.5])  # ENU from "SfM" (here: the true points)
    rng = np.random.default_rng(2)
    fixes = CENTRES + rng.normal(scale=[0.3, 0.3, 3], size=CENTRES.shape)  # good horizontal GPS, poor height
    noisy = pts + rng.normal(scale=0.05, size=pts.shape)
    sfm_pts, sfm_cams = off.inverse().apply(noisy), off.inverse().apply(CENTRES)
    start = umeyama(sfm_cams, fixes)  # the GPS similarity: tilted and off in height by the 3 m noise
    est, info = refine_vertical(SurfaceSamples.of(mesh, pts), sfm_pts, start, sfm_cams, fixes)
    residual = est.rotation @ off.rotation.T  # est should be `off`
    assert np.abs(residual[2] - [0, 0, 1]).max() < 3e-4  # up is up: the GPS start's tilt is gone
    assert est.scale == start.scale and info["rounds"] == 3  # the scale stays the GPS one
    err = est.apply(sfm_cams) - CENTRES
    assert np.abs(err[:, 2]).max() < 0.3  # height from the mesh, not from the 3 m GPS noise
    assert np.sqrt((err[:, :2] ** 2).sum(1).mean()) < 0.5  # east/north as good as the GPS
    gps_err = start.apply(sfm_cams) - CENTRES
    assert np.abs(err[:, 2]).max() < np.abs(gps_err[:, 2]).max()


def test_gps_heading_and_position_is_a_2d_rigid_fit():
    sim = Sim3(2.0, _tilted(0.0, 0.03, 1.0, [0, 0, 0]).rotation, np.array([1.0, 2.0, 3.0]))
    wrong = Sim3(1.0, _yaw(5.0), np.array([4.0, -3.0, 0.0])).compose(sim)  # 5° and 5 m off in the plane
    fixed = gps_heading_and_position(wrong, CENTRES / 2, sim.apply(CENTRES / 2))
    assert np.allclose(fixed.apply(CENTRES / 2), sim.apply(CENTRES / 2), atol=1e-9)
    assert fixed.scale == 2.0
