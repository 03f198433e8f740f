"""Equirectangular images: world direction <-> pixel, exactly as Blender/Cycles maps them.

Blender facts (Cycles ``intern/cycles/kernel/camera/projection.h``, the camera's range
in ``intern/cycles/scene/camera.cpp``; proved by the render tests in
``tests/test_conventions_blender.py``)::

    direction_to_equirectangular_range(dir, range):
        u = (atan2(dir.y, dir.x) - range.y) / range.x
        v = (acos(dir.z / |dir|) - range.w) / range.z
    Environment Texture node: range = (-2 pi, pi, -pi, pi); panoramic camera:
    range = (lon_min - lon_max, -lon_min, lat_min - lat_max, -lat_min + pi/2), which for
    the defaults (latitude -90..90 deg, longitude -180..180 deg) is the same, so
        u = (pi - atan2(y, x)) / (2 pi),   v = 1 - theta / pi,   theta = polar angle from +Z.

Blender's image origin is the bottom-left corner (v = 0 is the bottom row in memory)
while files on disk (PNG/EXR) start with the top row, so in our pixel coordinates
(x to the right, y DOWN from the top row of the file; pixel (col c, row r) has its
centre at (c + 0.5, r + 0.5)), for an image of width W and height H::

    x = W * (pi - atan2(d_y, d_x)) / (2 pi)         (wrapped into [0, W))
    y = H * theta / pi,  theta = atan2(hypot(d_x, d_y), d_z)

So the image centre looks along world +X (east), x = W/4 along +Y (north), x = 3W/4
along -Y, the left/right edge (the seam) along -X, row 0 is the zenith (+Z) and the
last row the nadir.  Directions are in the world frame (site ENU, Z up).
``atan2(hypot, z)`` is the same angle as Cycles' ``acos(z/|d|)``, better conditioned
near the poles.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import DTypeLike

from ._arrays import (
    as_dirs,
    as_px,
    check_image,
    check_mode,
    check_size,
    sample_dtype,
)
from .cube import filter_taps


def equirect_px_from_dirs(dirs: np.ndarray, width: int, height: int) -> np.ndarray:
    """Continuous pixel coordinates (..., 2) = (x, y) of ``dirs_in_world`` (..., 3).

    x in [0, W) (wrapped), y in [0, H]; directions need not be unit length.
    """
    dirs = as_dirs(dirs)
    width, height = check_size("width", width), check_size("height", height)
    phi = np.arctan2(dirs[..., 1], dirs[..., 0])
    theta = np.arctan2(np.hypot(dirs[..., 0], dirs[..., 1]), dirs[..., 2])
    x = np.mod(width * (np.pi - phi) / (2 * np.pi), width)
    y = height * theta / np.pi
    return np.stack([x, y], axis=-1)


def dirs_from_equirect_px(px: np.ndarray, width: int, height: int) -> np.ndarray:
    """Unit ``dirs_in_world`` (..., 3) seen at continuous pixel coordinates ``px`` (..., 2)."""
    px = as_px(px)
    width, height = check_size("width", width), check_size("height", height)
    phi = np.pi - 2 * np.pi * px[..., 0] / width
    theta = np.pi * px[..., 1] / height
    sin_theta = np.sin(theta)
    return np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), np.cos(theta)], axis=-1)


def equirect_dirs(width: int, height: int) -> np.ndarray:
    """Unit ``dirs_in_world`` (H, W, 3) at the pixel centres of a W x H equirect image."""
    width, height = check_size("width", width), check_size("height", height)
    cols = np.arange(width) + 0.5
    rows = np.arange(height) + 0.5
    px = np.stack(np.meshgrid(cols, rows, indexing="xy"), axis=-1)
    return dirs_from_equirect_px(px, width, height)


def equirect_pixel_solid_angle(width: int, height: int) -> np.ndarray:
    """(H, W) solid angle of each pixel of a W x H equirect image, steradians:
    (2 pi / W)(pi / H) cos(latitude of the pixel centre); they sum to about 4 pi."""
    dirs = equirect_dirs(width, height)
    return (2 * np.pi / width) * (np.pi / height) * np.cos(np.arcsin(np.clip(dirs[..., 2], -1, 1)))


#: ``sample_equirect``'s modes.
EQUIRECT_SAMPLE_MODES = ("bilinear", "nearest", "catmull-rom")


def sample_equirect(img: np.ndarray, dirs: np.ndarray, mode: str = "bilinear", clamp: bool = False,
                    dtype: DTypeLike | None = None) -> np.ndarray:
    """Sample an equirect image (H, W[, C]) along ``dirs_in_world`` (..., 3) -> (...[, C]).

    Wraps in longitude (x), clamps to the first/last row in latitude.  ``nearest`` keeps
    the image dtype; ``bilinear`` and ``catmull-rom`` (``filter_taps``: the 4 × 4 texels
    around) return float (at least float32; ``dtype`` asks for another, e.g. float64 where
    finite differences of the result matter). ``clamp`` (catmull-rom only) limits each channel to the range of
    the 2 × 2 texels around, so the kernel's negative lobes never ring (next to the sun's
    disc, say): ``vdtm_capture`` in ``operators/resample/shaders/common.glsl`` does the same.
    """
    img = check_image(img)
    mode = check_mode(mode, EQUIRECT_SAMPLE_MODES)
    height, width = img.shape[:2]
    px = equirect_px_from_dirs(dirs, width, height)
    if mode == "nearest":
        cols = np.mod(np.floor(px[..., 0]).astype(np.int64), width)
        rows = np.clip(np.floor(px[..., 1]).astype(np.int64), 0, height - 1)
        return img[rows, cols] if dtype is None else img[rows, cols].astype(dtype)
    x = px[..., 0] - 0.5
    y = px[..., 1] - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    if img.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    dtype = sample_dtype(img, mode) if dtype is None else np.dtype(dtype)
    if mode == "bilinear":
        c0 = np.mod(x0.astype(np.int64), width)
        c1 = np.mod(c0 + 1, width)
        r0 = np.clip(y0.astype(np.int64), 0, height - 1)
        r1 = np.clip(y0.astype(np.int64) + 1, 0, height - 1)
        top = img[r0, c0].astype(dtype) * (1 - fx) + img[r0, c1].astype(dtype) * fx
        bottom = img[r1, c0].astype(dtype) * (1 - fx) + img[r1, c1].astype(dtype) * fx
        return (top * (1 - fy) + bottom * fy).astype(dtype)
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    out, inner = 0, []
    for dy, wy in filter_taps(mode, fy):
        rows = np.clip(y0 + dy, 0, height - 1)
        for dx, wx in filter_taps(mode, fx):
            tap = img[rows, np.mod(x0 + dx, width)].astype(dtype)
            out = out + tap * (wx * wy)
            if dx in (0, 1) and dy in (0, 1):
                inner.append(tap)
    out = np.asarray(out, dtype=dtype)
    if clamp:
        out = np.clip(out, np.minimum.reduce(inner), np.maximum.reduce(inner))
    return out
