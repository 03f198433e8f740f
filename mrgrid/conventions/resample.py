"""Resampling between equirect images and cube maps (both in the world frame)."""

from __future__ import annotations

import numpy as np

from ._arrays import check_cube, check_image, check_size
from .cube import cube_dirs, dirs_from_cube_texel, sample_cube
from .equirect import dirs_from_equirect_px, sample_equirect


def cube_from_equirect(
    img: np.ndarray, size: int, mode: str = "bilinear", supersample: int = 1
) -> np.ndarray:
    """Cube map (6, S, S[, C]) of an equirect image (H, W[, C]), both in world axes.

    Each texel is the mean of ``supersample``**2 samples spread evenly over the texel
    (1 = one sample at the texel centre); use more when the equirect is much finer.
    """
    img = check_image(img)
    size = check_size("size", size)
    n = check_size("supersample", supersample)
    if n == 1:
        return sample_equirect(img, cube_dirs(size), mode)
    offsets = (np.arange(n) + 0.5) / n
    base = np.arange(size, dtype=np.float64)
    face = np.arange(6)[:, None, None]
    total = 0
    for dt in offsets:
        for ds in offsets:
            t_px, s_px = np.meshgrid(base + dt, base + ds, indexing="ij")
            dirs = dirs_from_cube_texel(face, s_px[None], t_px[None], size)
            total = total + sample_equirect(img, dirs, mode).astype(np.float64)
    return (total / (n * n)).astype(np.result_type(img.dtype, np.float32))


def equirect_from_cube(
    cube: np.ndarray, width: int, height: int, mode: str = "bilinear"
) -> np.ndarray:
    """Equirect image (H, W[, C]) of a cube map (6, S, S[, C]), sampled at pixel centres."""
    cube = check_cube(cube)
    width, height = check_size("width", width), check_size("height", height)
    cols = np.arange(width) + 0.5
    rows = np.arange(height) + 0.5
    px = np.stack(np.meshgrid(cols, rows, indexing="xy"), axis=-1)
    return sample_cube(cube, dirs_from_equirect_px(px, width, height), mode)
