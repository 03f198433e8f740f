"""Where the virtual objects can change a grid point's cube faces: the bake renders only there (no bpy).

A texel of the real view changes in the MR view only through a light path that meets a
virtual object. Per texel this module decides, conservatively and without rendering,
whether such a path is likely enough to matter. With the texel's real surface point
``P = grid point + depth × direction`` (from the real view's radial depth), a texel is in
the *influence region* when

1. **own pixels**: its camera ray meets a virtual object's box before the real surface
   (a little beyond it, for the depth's error);
2. **sun shadows**: a ray from ``P`` towards a sun lamp meets a box grown by the sun's
   penumbra (``angle``) — the whole shadow volume, so a long low-sun shadow is never clipped;
3. **local lights**: the segment from ``P`` to a point, spot or area lamp meets a box grown
   by the lamp's radius;
4. **near field** (sky occlusion, bounce light, reflections, a bright sky region): the
   probability that one path from ``P`` meets a virtual object is at least ``tolerance``.
   A box seen from ``P`` fills at most the solid angle Ω of its bounding sphere; a path's
   direction is sampled either from the BSDF (density ≤ 1/π per steradian, cosine-weighted)
   or from the world light (density ≤ L_max / ∫L dω), so ``p ≤ Σ_boxes Ω · κ`` with
   ``κ = max(1/π, L_max / ∫L dω)`` (``world_lights``); a compact bright region of the
   world (an HDR sun) is taken out of κ and tested as a sun (2.).

The tolerance's meaning: where ``p`` is below 1/N, an N-sample render sees the virtual
objects on fewer than one path per texel, so the change it would make is below its own
noise (mean change p·c, noise ≥ √(p/N)·c for a contribution c per path). The default
1/1024 keeps everything a 1024-spp reference could tell apart from noise.

Finally the region grows by ``margin`` texels (the denoiser's reach and the texel's
footprint) and each face is reduced to the rectangle that bounds it (``face_rects``), the
part Cycles renders (render border); a face without influence is not rendered at all.
"""

from __future__ import annotations

import numpy as np

from mrgrid.conventions import cube_dirs
from operators.bake.influence_geometry import (
    block_size,
    blocks,
    near_field,
    near_field_sum,
    own_pixels,
    shadowed,
    unblocks,
)
from operators.bake.influence_types import Box, InfluenceScene, LocalLight, Sun, world_lights

#: Default tolerance: below one path in 1024 meets the virtual objects (a 1024-spp reference's noise).
DEFAULT_TOLERANCE = 1.0 / 1024
#: A face's rectangle to render: (row0, row1, col0, col1) of the GL-layout face, end-exclusive.
Rect = tuple[int, int, int, int]
#: Depth ratio of the near field's slices of a block (``clusters``).
DEPTH_BIN = 1.1


def influence_mask(scene: InfluenceScene, origin: np.ndarray, real_depth: np.ndarray,
                   tolerance: float = DEFAULT_TOLERANCE, margin: int = 2) -> np.ndarray:
    """Texels (6, S, S) of the grid point at ``origin`` that the virtual objects may change.

    ``real_depth`` (6, S, S) is the real view's radial depth (inf = sky), GL cube layout.
    Own pixels and shadows are culled per block of texels (``block_size``) and then tested
    per texel; the near field is bounded per slice of a block (``clusters``).
    """
    from operators.bake.composite import dilate

    depth = np.asarray(real_depth, np.float64)
    size = depth.shape[1]
    if not scene.boxes:  # nothing virtual: nothing to hide, shade or light
        return np.zeros(depth.shape, bool)
    b = block_size(size)
    origin = np.asarray(origin, float)
    dirs = blocks(cube_dirs(size).astype(np.float64), b)
    depth_b = blocks(depth, b)
    pts = origin + dirs * np.where(np.isfinite(depth_b), depth_b, np.nan)[..., None]
    blk, tex = np.nonzero(np.isfinite(depth_b))
    centre, rho = bounding_spheres(pts[blk, tex], blk, len(depth_b))
    mask = own_pixels(scene, origin, dirs, depth_b)
    solid = np.unique(blk)  # blocks with a real surface (not only sky)
    with np.errstate(invalid="ignore"):
        mask[solid] |= shadowed(scene, pts[solid], centre[solid], rho[solid])
    mask |= near_field_texels(scene, pts, depth_b, tolerance)
    return dilate(unblocks(mask, size, b), margin)


def clusters(pts: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cluster of each finite texel (n,), centres (k, 3), radii (k,)): each block's texels grouped by
    depth in steps of ``DEPTH_BIN`` (a grazing block spans hundreds of metres; its depth slices do not)."""
    finite = np.isfinite(depth)
    blk, tex = np.nonzero(finite)
    level = np.floor(np.log(np.maximum(depth[blk, tex], 1e-3)) / np.log(DEPTH_BIN)).astype(np.int64)
    level -= level.min(initial=0)
    _, cid = np.unique(blk.astype(np.int64) * (int(level.max(initial=0)) + 1) + level, return_inverse=True)
    cid = cid.ravel()
    centre, rho = bounding_spheres(pts[blk, tex], cid, int(cid.max()) + 1 if cid.size else 0)
    return cid, centre, rho


def bounding_spheres(p: np.ndarray, group: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(centres (k, 3), radii (k,)) of the points ``p`` (n, 3) of each of ``k`` groups (``group`` (n,)):
    the centre of their bounding box and the farthest point from it (a group without points: NaN, 0)."""
    lo = np.full((k, 3), np.inf)
    hi = np.full((k, 3), -np.inf)
    np.minimum.at(lo, group, p)
    np.maximum.at(hi, group, p)
    with np.errstate(invalid="ignore"):
        centre = (lo + hi) / 2
    rho = np.zeros(k)
    np.maximum.at(rho, group, np.linalg.norm(p - centre[group], axis=1))
    return centre, rho


def near_field_texels(scene: InfluenceScene, pts: np.ndarray, depth: np.ndarray, tolerance: float) -> np.ndarray:
    """Blocked texels (nb, b²) in the near field: their cluster's bound (``near_field`` per cluster of
    ``clusters``) and their own sum bound (``near_field_sum``, the cluster's radius left out) both
    reach ``tolerance`` (each bounds the texel's probability, so the smaller decides)."""
    out = np.zeros(depth.shape, bool)
    cid, centre, rho = clusters(pts, depth)
    if cid.size:
        blk, tex = np.nonzero(np.isfinite(depth))
        keep = np.flatnonzero(near_field(scene, centre, rho, tolerance)[cid])
        own = near_field_sum(scene, pts[blk[keep], tex[keep]]) >= tolerance
        out[blk[keep[own]], tex[keep[own]]] = True
    return out


def face_rects(mask: np.ndarray) -> list[Rect | None]:
    """Per face, the rectangle (row0, row1, col0, col1) (end-exclusive, GL layout) bounding its mask; None = empty."""
    out: list[Rect | None] = []
    for m in np.asarray(mask, bool):
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        out.append(None if rows.size == 0 else (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1))
    return out


def rect_fraction(rects: list[Rect | None], size: int) -> float:
    """Fraction of the six faces' texels the rectangles cover (what the bake renders)."""
    area = sum((r1 - r0) * (c1 - c0) for r0, r1, c0, c1 in (r for r in rects if r is not None))
    return area / (6 * size * size)


def rect_mask(rects: list[Rect | None], size: int) -> np.ndarray:
    """(6, S, S) True inside each face's rectangle."""
    out = np.zeros((6, size, size), bool)
    for f, r in enumerate(rects):
        if r is not None:
            out[f, r[0]:r[1], r[2]:r[3]] = True
    return out


__all__ = ["DEFAULT_TOLERANCE", "Box", "InfluenceScene", "LocalLight", "Rect", "Sun", "face_rects", "influence_mask",
           "rect_fraction", "rect_mask", "world_lights"]
