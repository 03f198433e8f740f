"""Image metrics, in one place: FLIP (NVIDIA ``flip-evaluator``), PSNR and SSIM (scikit-image).

Every function takes display-referred images: float sRGB-encoded values in [0, 1],
(H, W, 3), or 8-bit sRGB codes (uint8, divided by 255 here). ``display_srgb`` turns
linear scene-referred colour into that (clip to [0, 1], exact sRGB curve: what an 8-bit
capture or the viewer's output records). Masks are boolean (H, W); a masked metric is
computed over the pixels where the mask is true (FLIP and SSIM from their per-pixel
maps, PSNR from the masked squared error) and is ``None`` where the mask is empty.

PSNR is ``None`` rather than +inf for identical images so that reports stay strict JSON.
"""

from __future__ import annotations

import numpy as np

from .conventions import linear_to_srgb


def display_srgb(linear: np.ndarray) -> np.ndarray:
    """float32 sRGB in [0, 1] of linear colour (NaN → 0, +inf → 1, then clipped)."""
    x = np.nan_to_num(np.asarray(linear, np.float32), nan=0.0, posinf=1.0, neginf=0.0)
    return np.clip(linear_to_srgb(np.clip(x, 0.0, 1.0)), 0.0, 1.0).astype(np.float32)


def as_display(img: np.ndarray) -> np.ndarray:
    """float32 (H, W, 3) in [0, 1] of an 8-bit or float display-referred image."""
    a = np.asarray(img)
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    return np.clip(a.astype(np.float32), 0.0, 1.0)


def _pair(ref: np.ndarray, test: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r, t = as_display(ref), as_display(test)
    if r.shape != t.shape or r.ndim != 3 or r.shape[2] != 3:
        raise ValueError(f"images must both be (H, W, 3), got {r.shape} and {t.shape}")
    return np.ascontiguousarray(r), np.ascontiguousarray(t)


def flip_map(ref: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Per-pixel LDR FLIP error (H, W) in [0, 1]; 0 = identical."""
    import flip_evaluator

    r, t = _pair(ref, test)
    err, _, _ = flip_evaluator.evaluate(r, t, "LDR", inputsRGB=True, applyMagma=False, computeMeanError=False)
    return np.asarray(err, np.float32).reshape(r.shape[:2])


def flip_mean(ref: np.ndarray, test: np.ndarray, mask: np.ndarray | None = None) -> float | None:
    """Mean LDR FLIP over the image (or the mask)."""
    return masked_mean(flip_map(ref, test), mask)


def psnr_db(ref: np.ndarray, test: np.ndarray, mask: np.ndarray | None = None) -> float | None:
    """PSNR in dB (peak 1) over the image (or the mask); None when identical or the mask is empty."""
    r, t = _pair(ref, test)
    se = ((r.astype(np.float64) - t) ** 2).mean(axis=2)
    mse = masked_mean(se, mask)
    if mse is None or mse == 0.0:
        return None
    return float(10.0 * np.log10(1.0 / mse))


def ssim_map(ref: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM (H, W) of the colour images (scikit-image, 7 × 7 window, channels averaged)."""
    from skimage.metrics import structural_similarity

    r, t = _pair(ref, test)
    win = min(7, *[s if s % 2 else s - 1 for s in r.shape[:2]])
    _, smap = structural_similarity(r, t, data_range=1.0, channel_axis=2, full=True, win_size=max(win, 3))
    return np.asarray(smap, np.float32).mean(axis=2)


def ssim(ref: np.ndarray, test: np.ndarray, mask: np.ndarray | None = None) -> float | None:
    """Mean SSIM over the image (or the mask); 1 = identical."""
    return masked_mean(ssim_map(ref, test), mask)


def masked_mean(values: np.ndarray, mask: np.ndarray | None) -> float | None:
    """Mean of ``values`` where ``mask`` is true (everywhere when None); None for an empty mask."""
    v = np.asarray(values, np.float64)
    if mask is None:
        return float(v.mean()) if v.size else None
    m = np.asarray(mask, bool)
    if m.shape != v.shape:
        raise ValueError(f"mask shape {m.shape} does not match the image's {v.shape}")
    return float(v[m].mean()) if m.any() else None


def region_metrics(ref: np.ndarray, test: np.ndarray, regions: dict[str, np.ndarray | None]) -> dict[str, dict]:
    """``{region: {"flip", "psnr_db", "ssim", "pixels"}}`` for each named mask (None = the whole image).

    The FLIP and SSIM maps are computed once over the whole image and averaged per region,
    so a region's value sees its surroundings (as a viewer would) rather than a cut-out.
    """
    fmap, smap = flip_map(ref, test), ssim_map(ref, test)
    out = {}
    for name, mask in regions.items():
        n = int(fmap.size if mask is None else np.count_nonzero(mask))
        out[name] = {"flip": masked_mean(fmap, mask), "psnr_db": psnr_db(ref, test, mask),
                     "ssim": masked_mean(smap, mask), "pixels": n}
    return out
