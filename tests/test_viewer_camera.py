"""Camera model and camera paths: orientation conventions, JSON, Catmull-Rom + slerp sampling."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrgrid.errors import InputError
from online_viewer.camera import (
    Camera,
    CameraPath,
    Keyframe,
    hpr_from_world_from_cam,
    matrix_from_quat,
    orbit_path,
    quat_from_matrix,
    slerp,
    world_from_cam_hpr,
)

angles = st.floats(-3.1, 3.1)


def test_heading_zero_looks_north_and_ninety_east():
    assert np.allclose(Camera.looking((0, 0, 0), 0.0).forward, [0, 1, 0])
    assert np.allclose(Camera.looking((0, 0, 0), 90.0).forward, [1, 0, 0])
    assert np.allclose(Camera.looking((0, 0, 0), 0.0, 90.0).forward, [0, 0, 1], atol=1e-12)


@given(angles, st.floats(-1.5, 1.5), st.floats(-1.0, 1.0))
def test_rotation_round_trips_through_hpr_and_quaternion(h, p, r):
    m = world_from_cam_hpr(h, p, r)
    assert np.allclose(m.T @ m, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(m), 1.0)
    assert np.allclose(world_from_cam_hpr(*hpr_from_world_from_cam(m)), m, atol=1e-9)
    assert np.allclose(matrix_from_quat(quat_from_matrix(m)), m, atol=1e-9)


def test_view_matrix_maps_the_centre_to_the_origin_and_forward_to_minus_z():
    cam = Camera.looking((10, 20, 30), 45.0, -20.0)
    v = cam.view_matrix()
    assert np.allclose(v @ [10, 20, 30, 1], [0, 0, 0, 1])
    ahead = np.append(cam.position + cam.forward, 1)
    assert np.allclose(v @ ahead, [0, 0, -1, 1])


def test_pixel_dirs_top_row_looks_up():
    cam = Camera.looking((0, 0, 0), 0.0, 0.0, fov_y_deg=90.0)
    d = cam.pixel_dirs(4, 2)
    assert d[0, :, 2].min() > 0 and d[1, :, 2].max() < 0  # row 0 = top of the image


def _path() -> CameraPath:
    return CameraPath((Keyframe(0.0, (0, 0, 50), 0, -10), Keyframe(1.0, (10, 0, 50), 90, -10),
                       Keyframe(3.0, (10, 20, 55), 180, 0), Keyframe(4.0, (0, 20, 50), 270, -30)), fps=10)


def test_path_passes_through_its_keyframes_and_round_trips_json(tmp_path):
    path = _path()
    for k in path.keyframes:
        cam = path.sample(k.t)
        assert np.allclose(cam.position, k.position)
        assert np.allclose(cam.world_from_cam, Camera.looking(k.position, k.heading_deg, k.pitch_deg).world_from_cam,
                           atol=1e-9)
    path.write(tmp_path / "p.json")
    again = CameraPath.read(tmp_path / "p.json")
    assert again == path
    assert len(path.frame_times()) == 41 and path.frame_times()[-1] == pytest.approx(4.0)


def test_path_position_is_c1_and_orientation_continuous():
    path = _path()
    ts = np.linspace(0, 4, 4001)
    pos = np.array([path.sample(t).position for t in ts])
    vel = np.diff(pos, axis=0) / np.diff(ts)[:, None]
    assert np.abs(np.diff(vel, axis=0)).max() < 0.5  # no velocity jumps, also at the keyframes
    rots = [path.sample(t).world_from_cam for t in ts[::10]]
    steps = [math.degrees(math.acos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1))) for a, b in zip(rots, rots[1:], strict=False)]
    assert max(steps) < 2.5


def test_slerp_takes_the_shortest_arc_across_north():
    q0 = Keyframe(0, (0, 0, 0), 350.0).quat()
    q1 = Keyframe(1, (0, 0, 0), 10.0).quat()
    mid = Camera(np.zeros(3), matrix_from_quat(slerp(q0, q1, 0.5)))
    assert mid.hpr_deg()[0] == pytest.approx(0.0, abs=1e-6)


def test_bad_path_files_are_input_errors(tmp_path):
    (tmp_path / "a.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(InputError, match="not a camera path"):
        CameraPath.read(tmp_path / "a.json")
    bad = _path().to_dict()
    bad["keyframes"][1]["t"] = 0.0
    (tmp_path / "b.json").write_text(json.dumps(bad))
    with pytest.raises(InputError, match="increase"):
        CameraPath.read(tmp_path / "b.json")


def test_orbit_path_is_closed():
    path = orbit_path((0, 0), 50.0, 40.0, seconds=6.0)
    assert np.allclose(path.sample(0).position, path.sample(6.0).position)
    assert path.duration == pytest.approx(6.0)
