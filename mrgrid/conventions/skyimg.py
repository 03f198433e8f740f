"""Sky images (paper Sec. 4.2, DESIGN 3.1): equisolid-angle view of the upper hemisphere.

A sky image is square, N x N pixels, zenith (+Z) at the image centre (N/2, N/2), world
+X (east) to the RIGHT of the image and world +Y (north) toward the TOP (row 0) — a map
seen from above, i.e. the sky seen from below mirrored.  Pixel coordinates: x to the
right, y down from row 0, pixel (col c, row r) centred at (c + 0.5, r + 0.5).

Projection: r = 2 f sin(theta / 2) with theta the zenith angle and
f = N / (4 sin(max_zenith / 2)), so theta = max_zenith lands on the radius N/2 (the
inscribed circle).  Pixels whose centre lies outside that circle are invalid.  The
projection is equal-area: every pixel covers the same solid angle 1 / f**2 steradian,
and the valid pixels together cover 2 pi (1 - cos(max_zenith)) (2 pi for the hemisphere).
For a unit direction d: x = N/2 + f d_x / cos(theta/2), y = N/2 - f d_y / cos(theta/2),
with cos(theta/2) = sqrt((1 + d_z) / 2).
"""

from __future__ import annotations

import math

import numpy as np

from ._arrays import as_dirs, as_px, check_size, normalized


def _focal(size: int, max_zenith: float) -> float:
    size = check_size("size", size)
    if not 0 < max_zenith <= math.pi:
        raise ValueError(f"{max_zenith=} but expected 0 < max_zenith <= pi (radians)")
    return size / (4 * math.sin(max_zenith / 2))


def skyimg_px_from_dirs(dirs: np.ndarray, size: int, max_zenith: float = math.pi / 2) -> np.ndarray:
    """Continuous sky-image pixel coordinates (..., 2) = (x, y) of ``dirs_in_world``.

    Directions beyond ``max_zenith`` land outside the radius N/2; the nadir is undefined
    (its coordinates are not finite).
    """
    dirs = normalized(as_dirs(dirs))
    f = _focal(size, max_zenith)
    half_cos = np.sqrt(np.maximum(1 + dirs[..., 2], 0) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = f / half_cos
        x = size / 2 + scale * dirs[..., 0]
        y = size / 2 - scale * dirs[..., 1]
    return np.stack([x, y], axis=-1)


def dirs_from_skyimg_px(
    px: np.ndarray, size: int, max_zenith: float = math.pi / 2
) -> tuple[np.ndarray, np.ndarray]:
    """Unit ``dirs_in_world`` (..., 3) at sky-image pixel coordinates, and ``valid`` (...).

    ``valid`` is True where the point lies within the radius N/2 (zenith angle at most
    ``max_zenith``); elsewhere the direction is still returned (clamped to the nadir).
    """
    px = as_px(px)
    f = _focal(size, max_zenith)
    u = (px[..., 0] - size / 2) / f
    v = (size / 2 - px[..., 1]) / f
    q2 = u * u + v * v
    valid = q2 * f * f <= (size / 2) ** 2
    q2 = np.minimum(q2, 4)
    half_cos = np.sqrt(1 - q2 / 4)
    with np.errstate(invalid="ignore"):  # non-finite px (the nadir) stay non-finite
        dirs = np.stack([u * half_cos, v * half_cos, 1 - q2 / 2], axis=-1)
    return dirs, valid


def skyimg_dirs(size: int, max_zenith: float = math.pi / 2) -> tuple[np.ndarray, np.ndarray]:
    """``dirs_in_world`` (N, N, 3) and ``valid`` (N, N) at the pixel centres of a sky image."""
    size = check_size("size", size)
    centres = np.arange(size) + 0.5
    px = np.stack(np.meshgrid(centres, centres, indexing="xy"), axis=-1)
    return dirs_from_skyimg_px(px, size, max_zenith)


def skyimg_pixel_solid_angle(size: int, max_zenith: float = math.pi / 2) -> float:
    """Solid angle (steradian) of every sky-image pixel: 1 / f**2."""
    return 1.0 / _focal(size, max_zenith) ** 2
