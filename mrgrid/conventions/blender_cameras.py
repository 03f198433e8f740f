"""Blender camera orientations that capture images in our conventions (no bpy here).

A Blender camera looks along its local -Z with +Y up and +X to the right; a rotation
``world_from_cam`` (3 x 3, columns = camera axes in world coordinates) goes into
``camera.matrix_world`` (e.g. ``mathutils.Matrix(R).to_4x4()`` plus the translation).

Cube faces: a square render (resolution S x S, ``camera.data.angle = pi/2``, sensor fit
AUTO, no shift) with ``world_from_cam = cube_face_world_from_cam()[f]`` written to disk
(row 0 = top) becomes the GL-layout face f by ``cube_face_from_blender_render`` = a
vertical flip.  Put differently: the GL face is Blender's in-memory image (bottom row
first, as ``Image.pixels`` holds it).  The camera axes are X = sc, Y = tc, Z = -ma of
the GL table (``mrgrid.conventions.cube``).

Equirect: Cycles' panoramic camera maps its image centre to the camera's forward (-Z),
the top row to its +Y and the left of the centre to its -X (``blender_camera_matrix``
in ``intern/cycles/blender/camera.cpp``); ``equirect_world_from_cam`` points it so that
the image follows the world equirect convention (centre = +X, top = +Z, x = W/4 = +Y).
It equals Euler XYZ (pi/2, 0, -pi/2), i.e. ``rotation_euler = (radians(90), 0, radians(-90))``.
"""

from __future__ import annotations

import numpy as np

from ._arrays import check_size, normalized
from .cube import cube_face_axes


def cube_face_world_from_cam() -> np.ndarray:
    """The six ``world_from_cam`` rotations (6, 3, 3) of the cube-face cameras, face order."""
    sc, tc, ma = cube_face_axes()
    return np.stack([sc, tc, -ma], axis=-1)


def cube_face_from_blender_render(img: np.ndarray) -> np.ndarray:
    """The GL-layout face (S, S[, C]) from a face render as written to disk (row 0 = top).

    A vertical flip (rows reversed); it is its own inverse.  Works for colour and depth.
    """
    img = np.asarray(img)
    if img.ndim not in (2, 3) or img.shape[0] != img.shape[1]:
        raise ValueError(f"{img.shape=} but expected (S,S) or (S,S,C)")
    return img[::-1]


def cube_face_render_dirs_in_cam(size: int) -> np.ndarray:
    """Unit ``dirs_in_cam`` (S, S, 3) of a 90-degree face render's pixel centres, disk layout.

    Row 0 = top of the file; Blender camera frame (-Z forward, +Y up).  Feed these to
    ``radial_from_planar`` with the render's Z pass.
    """
    size = check_size("size", size)
    centres = (np.arange(size) + 0.5) * (2 / size) - 1
    y, x = np.meshgrid(-centres, centres, indexing="ij")
    return normalized(np.stack([x, y, -np.ones_like(x)], axis=-1))


def equirect_world_from_cam() -> np.ndarray:
    """``world_from_cam`` (3, 3) of Blender's equirect panoramic camera for world equirects.

    Camera -Z (image centre) -> world +X, camera +Y (top) -> world +Z, camera +X -> world -Y.
    """
    return np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
