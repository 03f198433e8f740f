"""Differential rendering at a grid point (paper §4.4, Debevec 1998): the pure maths, no bpy.

Cycles renders the virtual objects lit by the real view at the grid point, with the real
mesh as shadow catcher and a transparent film. Per texel it gives

* ``combined``: the virtual objects, premultiplied RGB and alpha α (the shadow catcher
  and the background are transparent, so a virtual part behind real geometry has α = 0);
* ``shadow``: the shadow-catcher factor, light on the real mesh *with* the virtual
  objects divided by light *without* them (< 1 in their shadows, > 1 where they add
  light, exactly 1 where they change nothing);
* ``z``: the distance to the first surface hit, real (catcher) or virtual.

The MR view is then::

    MR    = real × shadow × (1 − α) + combined_rgb
    depth = min(real depth, virtual depth)   (virtual depth = z where α ≥ ½, else +inf)

Denoising smears the factor: OpenImageDenoise turns the exact 1 of untouched texels into
values spread by about ±1.5 % (measured on the demo site, 16 spp), enough to change an
8-bit sRGB code. So the factor is trusted only near the virtual objects' influence: the
texels where the *noisy* factor differs from 1 or α > 0, grown by a margin; elsewhere it is
exactly 1, the render's colour is dropped and the real view passes through unchanged
(``influence_mask``, ``differential_composite``).
"""

from __future__ import annotations

import numpy as np

from mrgrid.conventions import SKY_DEPTH

#: A texel belongs to the virtual objects for depth when at least this much of it is covered.
VIRTUAL_DEPTH_MIN_ALPHA = 0.5
#: A noisy factor within this of 1 counts as "no influence" (float noise of the ratio).
NO_INFLUENCE_TOLERANCE = 1e-6
#: Cycles writes this (or more) as the Z of background texels; anything beyond is sky.
BACKGROUND_Z = 1.0e8


def _check_cube(name: str, a: np.ndarray, channels: int | None) -> np.ndarray:
    """``a`` as float32, checked to be (6, S, S) or, with ``channels``, (6, S, S, channels)."""
    a = np.asarray(a, dtype=np.float32)
    ok = a.ndim == (4 if channels else 3) and a.shape[0] == 6 and a.shape[1] == a.shape[2]
    if not ok or (channels and a.shape[3] != channels):
        raise ValueError(f"{name}.shape={a.shape} but expected (6, S, S{', ' + str(channels) if channels else ''})")
    return a


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` (6, S, S) grown by ``radius`` texels (square neighbourhood) within each face."""
    mask = np.asarray(mask, dtype=bool)
    if radius <= 0:
        return mask.copy()
    out = mask.copy()
    s = mask.shape[-1]
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            if dx == 0 and dy == 0:
                continue
            src_r = slice(max(0, -dy), s - max(0, dy))
            dst_r = slice(max(0, dy), s - max(0, -dy))
            src_c = slice(max(0, -dx), s - max(0, dx))
            dst_c = slice(max(0, dx), s - max(0, -dx))
            out[:, dst_r, dst_c] |= mask[:, src_r, src_c]
    return out


def influence_margin(face_size: int) -> int:
    """Texels by which the influence mask grows: the denoiser's reach, about 1/32 of a face, ≥ 2."""
    return max(2, int(round(face_size / 32)))


def influence_mask(alpha: np.ndarray, noisy_shadow: np.ndarray, margin: int | None = None) -> np.ndarray:
    """Texels (6, S, S) the virtual objects may change: α > 0 or noisy factor ≠ 1, grown by ``margin``."""
    alpha = _check_cube("alpha", alpha, None)
    noisy = np.asarray(noisy_shadow, dtype=np.float32)
    if noisy.ndim == 4:
        touched = np.any(np.abs(noisy - 1) > NO_INFLUENCE_TOLERANCE, axis=-1)
    else:
        touched = np.abs(noisy - 1) > NO_INFLUENCE_TOLERANCE
    seed = touched | (alpha > 0)
    return dilate(seed, influence_margin(alpha.shape[1]) if margin is None else margin)


def clean_shadow(shadow: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The factor (6, S, S, 3): ``shadow`` inside ``mask``, exactly 1 outside; negatives clipped to 0."""
    shadow = _check_cube("shadow", shadow, 3)
    out = np.where(np.asarray(mask, bool)[..., None], np.maximum(shadow, 0), 1).astype(np.float32)
    return out


def virtual_depth(z_radial: np.ndarray, alpha: np.ndarray,
                  min_alpha: float = VIRTUAL_DEPTH_MIN_ALPHA) -> np.ndarray:
    """Radial distance (6, S, S) to the virtual objects: ``z_radial`` where α ≥ ``min_alpha``, else +inf."""
    z = _check_cube("z_radial", z_radial, None)
    alpha = _check_cube("alpha", alpha, None)
    ok = (alpha >= min_alpha) & np.isfinite(z) & (z < BACKGROUND_Z)
    return np.where(ok, z, SKY_DEPTH).astype(np.float32)


def composite_mr(real_rgb: np.ndarray, real_depth: np.ndarray, combined: np.ndarray,
                 shadow: np.ndarray, z_radial: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(MR rgb (6, S, S, 3), MR depth (6, S, S)) from the real view and the render's passes.

    ``combined`` (6, S, S, 4) premultiplied RGBA, ``shadow`` (6, S, S, 3) the factor to
    apply (after ``clean_shadow``), ``z_radial`` (6, S, S) radial depth of the render.
    """
    real_rgb = _check_cube("real_rgb", real_rgb, 3)
    real_depth = _check_cube("real_depth", real_depth, None)
    combined = _check_cube("combined", combined, 4)
    shadow = _check_cube("shadow", shadow, 3)
    if not (real_rgb.shape[:3] == real_depth.shape == combined.shape[:3] == shadow.shape[:3]):
        raise ValueError(f"{real_rgb.shape=}, {real_depth.shape=}, {combined.shape=}, {shadow.shape=} "
                         "but expected one cube size")
    alpha = combined[..., 3:4]
    rgb = real_rgb * shadow * (1 - alpha) + combined[..., :3]
    depth = np.minimum(real_depth, virtual_depth(z_radial, combined[..., 3]))
    return rgb.astype(np.float32), depth.astype(np.float32)


def differential_composite(real_rgb: np.ndarray, real_depth: np.ndarray, combined: np.ndarray,
                           shadow: np.ndarray, noisy_shadow: np.ndarray, z_radial: np.ndarray,
                           margin: int | None = None):
    """(MR rgb, MR depth, α, factor (6, S, S, 3)) from the real view and a point's raw passes.

    Outside ``influence_mask`` the factor is exactly 1 and the render contributes nothing
    (the denoiser's smear is dropped), so the real view passes through bit for bit.
    """
    mask = influence_mask(np.asarray(combined)[..., 3], noisy_shadow, margin)
    factor = clean_shadow(shadow, mask)
    combined = np.where(mask[..., None], np.asarray(combined, np.float32), 0).astype(np.float32)
    rgb, depth = composite_mr(real_rgb, real_depth, combined, factor, z_radial)
    return rgb, depth, combined[..., 3], factor
