"""The influence region's three geometric tests, per block of texels then per texel (no bpy).

Own pixels (camera rays against the boxes), shadows (rays from the surface towards each sun
or lamp against the boxes grown by the penumbra) and the near field (bound on a path's
probability to meet a box); ``operators.bake.influence`` puts them together. Blocks of
b × b texels are culled first with their bounding cone (own pixels) or sphere (the rest).
"""

from __future__ import annotations

import math

import numpy as np

from operators.bake.influence_types import Box, InfluenceScene

#: Slack beyond the real surface for "own pixels" (the real depth's error): relative and in metres.
DEPTH_SLACK_REL, DEPTH_SLACK_M = 0.02, 0.5


def _slab(o: np.ndarray, d: np.ndarray, t0: np.ndarray, t1: np.ndarray, grow: np.ndarray | float) -> np.ndarray:
    """Rays o + t d, t ∈ [t0, t1], that meet the box [-1-grow, 1+grow]³ (unit-box coordinates)."""
    lim = 1.0 + np.asarray(grow, float)
    lim = lim[..., None] if np.ndim(lim) else lim
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        ta, tb = (-lim - o) * inv, (lim - o) * inv
    lo = np.where(np.isnan(ta), -np.inf, np.minimum(ta, tb))
    hi = np.where(np.isnan(tb), np.inf, np.maximum(ta, tb))
    parallel = d == 0  # a ray parallel to a slab meets it only from inside
    inside = np.abs(o) <= lim
    lo = np.where(parallel, np.where(inside, -np.inf, np.inf), lo)
    hi = np.where(parallel, np.where(inside, np.inf, -np.inf), hi)
    enter = np.maximum(lo.max(axis=-1), t0)
    leave = np.minimum(hi.min(axis=-1), t1)
    return enter <= leave


def _to_unit(box: Box, points: np.ndarray, vectors: np.ndarray | None = None):
    inv = np.linalg.inv(box.world_from_unit)
    p = points @ inv[:3, :3].T + inv[:3, 3]
    return p if vectors is None else (p, vectors @ inv[:3, :3].T)


def block_size(size: int) -> int:
    """Texels per block side for the culling: about 1/32 of a face, dividing it."""
    for b in (16, 8, 4, 2):
        if size % b == 0 and size // b >= 8:
            return b
    return 1


def blocks(a: np.ndarray, b: int) -> np.ndarray:
    """(6, S, S, ...) → (blocks, b², ...): each b × b block of a face on one row."""
    s = a.shape[1]
    rest = a.shape[3:]
    a = a.reshape((6, s // b, b, s // b, b) + rest).swapaxes(2, 3)
    return a.reshape((6 * (s // b) ** 2, b * b) + rest)


def unblocks(a: np.ndarray, size: int, b: int) -> np.ndarray:
    """The inverse of ``blocks`` for a (blocks, b²) array."""
    n = size // b
    return a.reshape(6, n, n, b, b).swapaxes(2, 3).reshape(6, size, size)


def _sphere_omega(r: float, d: np.ndarray) -> np.ndarray:
    """Solid angle of a sphere of radius ``r`` seen from distance ``d`` (2π inside it: a hemisphere or more)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        om = 2 * math.pi * (1 - np.sqrt(np.clip(1 - (r / np.maximum(d, 1e-9)) ** 2, 0, 1)))
    return np.where(d > r, om, 2 * math.pi)


def _cone_candidates(origin: np.ndarray, dirs: np.ndarray, box: Box) -> np.ndarray:
    """Blocks (nb,) whose rays from ``origin`` may meet ``box``: their cone overlaps its bounding sphere's."""
    v = box.centre - origin
    dist = float(np.linalg.norm(v))
    if dist <= box.radius:
        return np.ones(len(dirs), bool)
    mean = dirs.mean(axis=1)
    mean /= np.linalg.norm(mean, axis=1, keepdims=True)
    spread = np.arccos(np.clip(np.einsum("bkc,bc->bk", dirs, mean), -1, 1)).max(axis=1)
    to_box = np.arccos(np.clip(mean @ (v / dist), -1, 1))
    return to_box <= spread + math.asin(box.radius / dist) + 1e-6


def own_pixels(scene: InfluenceScene, origin: np.ndarray, dirs: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Blocked texels (nb, b²) whose camera ray meets a box before the real surface (plus the depth slack)."""
    far = np.where(np.isfinite(depth), depth * (1 + DEPTH_SLACK_REL) + DEPTH_SLACK_M, np.inf)
    hit = np.zeros(depth.shape, bool)
    for box in scene.boxes:
        cand = np.flatnonzero(_cone_candidates(origin, dirs, box))
        if cand.size:
            o, d = _to_unit(box, np.asarray(origin, float)[None], dirs[cand])
            hit[cand] |= _slab(np.broadcast_to(o, d.shape), d, np.zeros(far[cand].shape), far[cand], 0.0)
    return hit


def _shadow_candidates(centre: np.ndarray, rho: np.ndarray, box: Box, direction: np.ndarray,
                       grow: np.ndarray) -> np.ndarray:
    """Blocks (centre, radius ρ) that may lie in the shadow cylinder of ``box`` along ``direction``."""
    q = centre - box.centre
    along = q @ direction
    perp = np.sqrt(np.maximum((q * q).sum(axis=1) - along ** 2, 0))
    return (along <= box.radius + rho) & (perp <= box.radius + grow + rho)


def shadowed(scene: InfluenceScene, pts: np.ndarray, centre: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Blocked surface points (nb, b², 3) that a virtual box may shade from a sun or a local lamp."""
    hit = np.zeros(pts.shape[:2], bool)
    finite = np.isfinite(pts[..., 0])
    for box in scene.boxes:
        k = box.unit_per_metre()
        reach = np.linalg.norm(centre - box.centre, axis=1) + rho + box.radius
        for sun in scene.suns:
            s = np.asarray(sun.direction, float)
            grow = reach * math.tan(sun.angle / 2) + DEPTH_SLACK_M
            cand = np.flatnonzero(_shadow_candidates(centre, rho, box, s, grow))
            if cand.size:
                p = np.where(finite[cand, :, None], pts[cand], 0.0)
                o, d = _to_unit(box, p, np.broadcast_to(s, p.shape))
                n = o.shape[:2]
                grow_p = (np.linalg.norm(p - box.centre, axis=-1) + box.radius) * math.tan(sun.angle / 2) \
                    + DEPTH_SLACK_M
                hit[cand] |= finite[cand] & _slab(o, d, np.zeros(n), np.full(n, np.inf), grow_p * k)
        for light in scene.lights:
            pos = np.asarray(light.position, float)
            p = np.where(finite[..., None], pts, pos)
            o, d = _to_unit(box, p, pos - p)
            n = o.shape[:2]
            hit |= finite & _slab(o, d, np.zeros(n), np.ones(n), (light.radius + DEPTH_SLACK_M) * k)
    return hit


def near_field(scene: InfluenceScene, pts: np.ndarray, centre: np.ndarray, rho: np.ndarray,
               tolerance: float) -> np.ndarray:
    """Blocked surface points (nb, b², 3) where one path meets a virtual box with probability ≥ ``tolerance``.

    Per block a lower and an upper bound (the block's points within ``rho`` of ``centre``)
    settle most blocks; the others are summed per point.
    """
    lo = np.zeros(len(centre))
    hi = np.zeros(len(centre))
    for box in scene.boxes:
        d = np.linalg.norm(centre - box.centre, axis=1)
        lo += _sphere_omega(box.radius, d + rho) * scene.kappa
        hi += _sphere_omega(box.radius, d - rho) * scene.kappa
    finite = np.isfinite(pts[..., 0])
    out = np.repeat((lo >= tolerance)[:, None], pts.shape[1], axis=1) & finite
    refine = np.flatnonzero((hi >= tolerance) & (lo < tolerance))
    if refine.size:
        p = np.zeros((refine.size, pts.shape[1]))
        for box in scene.boxes:
            p += _sphere_omega(box.radius, np.linalg.norm(pts[refine] - box.centre, axis=-1)) * scene.kappa
        out[refine] = finite[refine] & (p >= tolerance)
    return out


__all__ = ["DEPTH_SLACK_M", "DEPTH_SLACK_REL", "near_field", "own_pixels", "shadowed"]
