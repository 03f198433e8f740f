"""pycolmap's panorama frame versus ours, and pose conversions (pure numpy).

pycolmap's ``panorama.spherical_img_from_cam`` maps a ray (x, y, z) in *its* panorama
frame (a camera frame: x right, y down, z forward) to
``u = W (1 + atan2(x, z)/π) / 2``, ``v = H (1 + 2 atan2(y, hypot(x, z))/π) / 2``: the
image centre looks along +z, the top row along −y, columns grow towards +x.

Ours (``mrgrid.conventions.equirect``, Blender's mapping): the centre looks along +X,
the top row along +Z, x = W/4 along +Y, so columns grow towards −Y. Hence

    z_colmap = X,   x_colmap = −Y,   y_colmap = −Z,
    dirs_in_colmap_pano = COLMAP_PANO_FROM_PANO @ dirs_in_pano

and a panorama's pose in our convention is
``world_from_pano = (colmap pano_from_world rotation)ᵀ @ COLMAP_PANO_FROM_PANO``.
``tests/test_reconstruct_frames.py`` proves it pixel by pixel against pycolmap's own
function and against truth poses; the end-to-end test against the demo site's truth.
"""

from __future__ import annotations

import numpy as np

#: dirs_in_colmap_pano = COLMAP_PANO_FROM_PANO @ dirs_in_pano (module docstring).
COLMAP_PANO_FROM_PANO = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def world_from_pano(colmap_pano_from_world_rotation: np.ndarray) -> np.ndarray:
    """Our world_from_pano rotation (3, 3) of a panorama whose pycolmap pose has this
    pano_from_world rotation (in the same world frame)."""
    r = np.asarray(colmap_pano_from_world_rotation, float)
    if r.shape != (3, 3):
        raise ValueError(f"{r.shape=} but expected (3, 3).")
    return r.T @ COLMAP_PANO_FROM_PANO


def colmap_pano_from_world(world_from_pano_rotation: np.ndarray) -> np.ndarray:
    """The inverse of ``world_from_pano``: pycolmap's pano_from_world rotation of our pose."""
    return COLMAP_PANO_FROM_PANO @ np.asarray(world_from_pano_rotation, float).T


def centre_from_pose(pano_from_world_rotation: np.ndarray, pano_from_world_translation: np.ndarray) -> np.ndarray:
    """Camera centre in world coordinates of a world→camera rigid pose: −Rᵀ t."""
    r = np.asarray(pano_from_world_rotation, float)
    return -r.T @ np.asarray(pano_from_world_translation, float).reshape(3)


def cam_from_pano(cam_from_colmap_pano: np.ndarray) -> np.ndarray:
    """A virtual view's rotation relative to OUR pano frame (for cameras.json)."""
    return np.asarray(cam_from_colmap_pano, float) @ COLMAP_PANO_FROM_PANO


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle of the rotation aᵀ b, degrees (0 when equal)."""
    c = (np.trace(np.asarray(a, float).T @ np.asarray(b, float)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def orthonormalize(r: np.ndarray) -> np.ndarray:
    """The nearest rotation (SVD), to clean accumulated round-off."""
    u, _, vt = np.linalg.svd(np.asarray(r, float))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    return u @ d @ vt


def look_direction_label(dir_in_pano: np.ndarray) -> str:
    """'+X', '−Z', … for the axis nearest a direction in our pano frame."""
    d = np.asarray(dir_in_pano, float)
    i = int(np.argmax(np.abs(d)))
    return ("+" if d[i] >= 0 else "-") + "XYZ"[i]
