"""pycolmap's panorama frame vs ours: the fixed rotation, proved pixel by pixel.

The pure tests pin the facts the derivation rests on; the pycolmap tests compare our
equirect convention (``mrgrid.conventions.equirect``) with pycolmap's own
``spherical_img_from_cam`` and with its C++ EQUIRECTANGULAR camera model.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrgrid.conventions import equirect_px_from_dirs
from operators.reconstruct.frames import (
    COLMAP_PANO_FROM_PANO,
    cam_from_pano,
    centre_from_pose,
    colmap_pano_from_world,
    look_direction_label,
    rotation_angle_deg,
    world_from_pano,
)

W, H = 512, 256


def _rotation(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _colmap_px(rays: np.ndarray) -> np.ndarray:
    """pycolmap.panorama.spherical_img_from_cam, restated (its source, 4.2.1) for the pure tests."""
    yaw = np.arctan2(rays[:, 0], rays[:, 2])
    pitch = -np.arctan2(rays[:, 1], np.linalg.norm(rays[:, [0, 2]], axis=1))
    return np.stack([(1 + yaw / np.pi) / 2 * W, (1 - pitch * 2 / np.pi) / 2 * H], -1)


def test_the_fixed_rotation_is_a_rotation():
    assert np.allclose(COLMAP_PANO_FROM_PANO @ COLMAP_PANO_FROM_PANO.T, np.eye(3))
    assert np.linalg.det(COLMAP_PANO_FROM_PANO) == pytest.approx(1.0)


@pytest.mark.parametrize(("ours", "px"), [
    ([1, 0, 0], (W / 2, H / 2)),      # image centre
    ([0, 1, 0], (W / 4, H / 2)),      # +Y a quarter in
    ([0, -1, 0], (3 * W / 4, H / 2)),
    ([0, 0, 1], (None, 0.0)),         # top row
    ([0, 0, -1], (None, H)),          # bottom row
])
def test_axes_land_on_the_same_pixels(ours, px):
    d = np.array([ours], float)
    a = equirect_px_from_dirs(d, W, H)[0]
    b = _colmap_px(d @ COLMAP_PANO_FROM_PANO.T)[0]
    for got in (a, b):
        if px[0] is not None:
            assert got[0] == pytest.approx(px[0], abs=1e-9)
        assert got[1] == pytest.approx(px[1], abs=1e-9)


@given(st.integers(0, 10_000))
def test_world_points_project_to_the_same_pixel(seed):
    r = _rotation(seed)  # our world_from_pano
    dirs_world = np.random.default_rng(seed).normal(size=(50, 3))
    ours = equirect_px_from_dirs(dirs_world @ r, W, H)  # dirs_in_pano = Rᵀ d
    theirs = _colmap_px(dirs_world @ colmap_pano_from_world(r).T)
    dx = np.mod(ours[:, 0] - theirs[:, 0] + W / 2, W) - W / 2  # the seam wraps
    assert np.abs(dx).max() < 1e-7 and np.abs(ours[:, 1] - theirs[:, 1]).max() < 1e-7
    assert np.allclose(world_from_pano(colmap_pano_from_world(r)), r)


def test_helpers():
    r = _rotation(4)
    t = np.array([1.0, 2.0, 3.0])
    assert np.allclose(r @ centre_from_pose(r, t) + t, 0)
    assert rotation_angle_deg(r, r) == pytest.approx(0, abs=1e-6)
    rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    assert rotation_angle_deg(np.eye(3), rz) == pytest.approx(90)
    assert look_direction_label([0.1, -0.9, 0.2]) == "-Y"
    assert np.allclose(cam_from_pano(np.eye(3)), COLMAP_PANO_FROM_PANO)  # the view that IS the colmap pano frame


def test_against_pycolmaps_own_spherical_mapping():
    pp = pytest.importorskip("pycolmap.panorama")
    for seed in range(20):
        r = _rotation(seed)
        d = np.random.default_rng(seed).normal(size=(200, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        ours = equirect_px_from_dirs(d @ r, W, H)
        theirs = pp.spherical_img_from_cam((W, H), d @ colmap_pano_from_world(r).T)
        dx = np.mod(ours[:, 0] - theirs[:, 0] + W / 2, W) - W / 2
        assert np.abs(dx).max() < 1e-6 and np.abs(ours[:, 1] - theirs[:, 1]).max() < 1e-6


def test_against_pycolmaps_equirectangular_camera_model():
    pycolmap = pytest.importorskip("pycolmap")
    cam = pycolmap.Camera.create_from_model_id(camera_id=1, model=pycolmap.CameraModelId.EQUIRECTANGULAR,
                                               focal_length=0.0, width=W, height=H)
    d = np.random.default_rng(1).normal(size=(200, 3))
    d = d[np.abs(d[:, 2]) < 0.9 * np.linalg.norm(d, axis=1)]  # keep away from the poles
    ours = equirect_px_from_dirs(d, W, H)
    theirs = np.asarray(cam.img_from_cam(d @ COLMAP_PANO_FROM_PANO.T))
    dx = np.mod(ours[:, 0] - theirs[:, 0] + W / 2, W) - W / 2
    assert np.abs(dx).max() < 1e-6 and np.abs(ours[:, 1] - theirs[:, 1]).max() < 1e-6


def test_cube_rig_has_a_nadir_and_a_zenith():
    pytest.importorskip("pycolmap")
    from operators.reconstruct.rig import cube_rig

    rig = cube_rig(256)
    assert sorted(rig.labels()) == sorted(["+X", "-Y", "-X", "+Y", "+Z", "-Z"])
    for r in rig.cams_from_pano:
        assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1)
