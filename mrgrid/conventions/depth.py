"""Depth convention: radial distance in metres from the view centre along the texel's ray.

Offline (float EXR) the sky/background is ``SKY_DEPTH`` = +inf.  The online dataset
stores depth with an 8-bit/16-bit code with a reserved sky code (0 for png16-inverse,
the maximum for the linear codes; see ``mrgrid.encodings``).

Blender fact (Cycles ``camera_z_depth`` in ``intern/cycles/kernel/camera/camera.h``,
proved by ``tests/test_conventions_blender.py``): the Z ("Depth") pass is PLANAR for a
perspective (and orthographic) camera — the distance along the camera's viewing axis —
and RADIAL (Euclidean distance to the camera centre) for a panoramic camera.  So the
equirect Z pass is already our depth, and perspective cube-face Z passes go through
``radial_from_planar``.  The background's Z pass is 1e10 (finite, measured in 5.0.1):
map it to ``SKY_DEPTH`` with the render's alpha or a threshold.
"""

from __future__ import annotations

import math

import numpy as np

from ._arrays import as_dirs, as_float

SKY_DEPTH: float = math.inf
"""Depth of sky/background texels offline (radial metres)."""


def _forward_cosine(dirs_in_cam: np.ndarray) -> np.ndarray:
    """cos of the angle between each ray and the camera axis (-Z); NaN where <= 0."""
    dirs_in_cam = as_dirs(dirs_in_cam)
    norm = np.linalg.norm(dirs_in_cam, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos = -dirs_in_cam[..., 2] / norm
    return np.where(cos > 0, cos, np.nan)


def radial_from_planar(z_depth: np.ndarray, dirs_in_cam: np.ndarray) -> np.ndarray:
    """Radial depth (...) from planar depth ``z_depth`` (...) along ``dirs_in_cam`` (..., 3).

    ``dirs_in_cam``: ray directions in the Blender camera frame (looks along -Z, +Y up;
    any length).  radial = planar / cos(angle to -Z).  +inf stays +inf; rays not in front
    of the camera give NaN.
    """
    return as_float(z_depth) / _forward_cosine(dirs_in_cam)


def planar_from_radial(radial: np.ndarray, dirs_in_cam: np.ndarray) -> np.ndarray:
    """Planar depth (...) from ``radial`` depth (...) along ``dirs_in_cam`` (..., 3).

    The inverse of ``radial_from_planar``: planar = radial * cos(angle to -Z).
    """
    return as_float(radial) * _forward_cosine(dirs_in_cam)
