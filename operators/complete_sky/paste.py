"""Paste the completed sky image back into each equirect capture, with a blended boundary (paper §4.2.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mrgrid.conventions import dirs_from_equirect_px, skyimg_px_from_dirs
from operators.complete_sky.sky_grid import SkyGrid, ramp


def sample_skyimg(img: np.ndarray, dirs: np.ndarray, max_zenith: float = math.pi / 2) -> np.ndarray:
    """Bilinear sample of a sky image (S, S[, C]) along ``dirs_in_world`` (..., 3); edges clamp."""
    size = img.shape[0]
    px = skyimg_px_from_dirs(dirs, size, max_zenith)
    x = np.nan_to_num(px[..., 0] - 0.5)
    y = np.nan_to_num(px[..., 1] - 0.5)
    x0 = np.clip(np.floor(x), 0, size - 2)
    y0 = np.clip(np.floor(y), 0, size - 2)
    fx, fy = np.clip(x - x0, 0, 1), np.clip(y - y0, 0, 1)
    c0, r0 = x0.astype(np.int64), y0.astype(np.int64)
    if img.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    top = img[r0, c0] * (1 - fx) + img[r0, c0 + 1] * fx
    bottom = img[r0 + 1, c0] * (1 - fx) + img[r0 + 1, c0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def extend_beyond_rim(grid: SkyGrid, values: np.ndarray) -> np.ndarray:
    """A (S, S[, C]) image of ``values`` whose pixels outside the disk copy the nearest inside pixel.

    So that bilinear samples on the rim (the horizon) never mix in the empty corners.
    """
    inside = grid.to_image(np.ones(grid.n, bool), fill=False)
    _, (rows, cols) = ndimage.distance_transform_edt(~inside, return_indices=True)
    return grid.to_image(values)[rows, cols]


def paste_weight(missing: np.ndarray, width_px: float) -> np.ndarray:
    """(H, W) blend weight of the completed sky in an equirect capture: 1 in the missing area,
    a linear ramp to 0 over ``width_px`` pixels outside it (distances wrap in longitude)."""
    if not missing.any():
        return np.zeros(missing.shape)
    pad = int(math.ceil(width_px)) + 1
    padded = np.pad(~missing, ((0, 0), (pad, pad)), mode="wrap")
    dist = ndimage.distance_transform_edt(padded)[:, pad:-pad]
    return np.where(missing, 1.0, ramp(dist, width_px))


@dataclass
class PasteResult:
    """A capture with the completed sky pasted in."""

    rgb: np.ndarray
    """(H, W, 3) linear float32."""
    stats: dict[str, float]
    """Counts: masked pixels, how many were filled and from which source."""


def paste_sky(
    rgb: np.ndarray,
    missing: np.ndarray,
    weight: np.ndarray,
    world_from_pano: np.ndarray,
    sky_rgb_img: np.ndarray,
    sky_model_img: np.ndarray,
    max_zenith: float = math.pi / 2,
) -> PasteResult:
    """Blend the completed sky (S, S, 3) into a linear capture (H, W, 3) where ``weight`` (H, W) > 0.

    Only directions within ``max_zenith`` of the world zenith get sky; masked pixels below
    it keep the capture (the vehicle) and are counted as unfilled.
    """
    h, w = missing.shape
    out = np.array(rgb, dtype=np.float32, copy=True)
    rows, cols = np.nonzero(weight > 0)
    dirs_in_pano = dirs_from_equirect_px(np.stack([cols + 0.5, rows + 0.5], axis=-1), w, h)
    dirs_in_world = dirs_in_pano @ np.asarray(world_from_pano, float).T
    sky = dirs_in_world[:, 2] >= math.cos(max_zenith) - 1e-12
    rows, cols, dirs_in_world = rows[sky], cols[sky], dirs_in_world[sky]
    a = weight[rows, cols][:, None]
    out[rows, cols] = (1 - a) * out[rows, cols] + a * sample_skyimg(sky_rgb_img, dirs_in_world, max_zenith)
    filled = missing[rows, cols]
    from_model = sample_skyimg(sky_model_img, dirs_in_world[filled], max_zenith)
    n_missing = int(missing.sum())
    stats = {
        "missing_pixels": n_missing,
        "filled_pixels": int(filled.sum()),
        "unfilled_pixels": n_missing - int(filled.sum()),
        "filled_by_model_share": float(from_model.mean()) if from_model.size else 0.0,
    }
    return PasteResult(out, stats)
