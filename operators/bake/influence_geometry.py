"""The influence region's three geometric tests, per block of texels then per texel (no bpy).

Own pixels (camera rays against the boxes), shadows (rays from the surface towards each sun
or lamp against the boxes grown by the penumbra) and the near field (bound on a path's
probability to meet a box); ``operators.bake.influence`` puts them together. Blocks of
b × b texels are culled first with their bounding cone (own pixels) or sphere (the rest).
"""

from __future__ import annotations

import math

import numpy as np

from operators.bake.influence_types import (
    Box,
    InfluenceScene,
    cell_dirs,
    cell_half_diagonal,
    cell_omega,
)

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
    """Texels per block side for the culling: 16 or fewer, at most 1/8 of a face, dividing it."""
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


def block_cones(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit mean direction (nb, 3), half-angle (nb,)) of each block's texel directions (nb, b², 3)."""
    mean = dirs.mean(axis=1)
    mean /= np.linalg.norm(mean, axis=1, keepdims=True)
    spread = np.arccos(np.clip(np.einsum("bkc,bc->bk", dirs, mean), -1, 1)).max(axis=1)
    return mean, spread


def _cone_candidates(origin: np.ndarray, cones: tuple[np.ndarray, np.ndarray], box: Box) -> np.ndarray:
    """Blocks (nb,) whose rays from ``origin`` may meet ``box``: their cone overlaps its bounding sphere's."""
    mean, spread = cones
    v = box.centre - origin
    dist = float(np.linalg.norm(v))
    if dist <= box.radius:
        return np.ones(len(mean), bool)
    to_box = np.arccos(np.clip(mean @ (v / dist), -1, 1))
    return to_box <= spread + math.asin(box.radius / dist) + 1e-6


def own_pixels(scene: InfluenceScene, origin: np.ndarray, dirs: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Blocked texels (nb, b²) whose camera ray meets a box before the real surface (plus the depth slack)."""
    far = np.where(np.isfinite(depth), depth * (1 + DEPTH_SLACK_REL) + DEPTH_SLACK_M, np.inf)
    hit = np.zeros(depth.shape, bool)
    cones = block_cones(dirs)
    for box in scene.boxes:
        cand = np.flatnonzero(_cone_candidates(origin, cones, box))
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


def near_field_sum(scene: InfluenceScene, pts: np.ndarray) -> np.ndarray:
    """Per point (n, 3): ΣΩ of the boxes' bounding spheres times the largest path density (4π inside one)."""
    total = np.zeros(len(pts))
    for box in scene.near:
        d = np.linalg.norm(pts - box.centre, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            om = 2 * np.pi * (1 - np.sqrt(np.clip(1 - (box.radius / d) ** 2, 0, 1)))
        total += np.where(d > box.radius, om, 4 * np.pi)
    return np.minimum(total, 4 * np.pi) * scene.density.max()


def near_field(scene: InfluenceScene, centre: np.ndarray, rho: np.ndarray, tolerance: float) -> np.ndarray:
    """Blocks (centre, radius ρ) where one path from a point of the block may meet a virtual box with
    probability ≥ ``tolerance``.

    From anywhere within ρ of the centre a box's bounding sphere lies in a cone of half-angle
    β = asin(r / (d − ρ)) + asin(ρ / d) round its direction, solid angle Ω = 2π(1 − cos β).
    Two bounds, the smaller holds: ΣΩ times the largest path density, and a union over the
    world's direction cells: each cell the cone reaches gets Ω (every cell, inside the sphere),
    a cell's covered solid angle is at most its own (``cell_omega``) however many boxes reach
    it, and the bound sums covered solid angle times the cell's path density
    (``InfluenceScene.density``). Clusters the sum settles skip the cells.
    """
    if not scene.near:
        return np.zeros(len(centre), bool)
    dirs, cells, reach = cell_dirs(), cell_omega(), cell_half_diagonal()
    density = scene.density
    d = np.stack([np.linalg.norm(box.centre - centre, axis=1) for box in scene.near], axis=1)
    r = np.array([box.radius for box in scene.near])
    near = d - rho[:, None] <= r
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.arcsin(np.minimum(1, r / (d - rho[:, None]))) + np.arcsin(np.minimum(1, rho[:, None] / d))
    omega = np.where(near, 4 * math.pi, 2 * math.pi * (1 - np.cos(np.minimum(np.nan_to_num(beta), math.pi))))
    upper = np.minimum(omega.sum(axis=1), 4 * math.pi) * density.max()  # no union, the brightest cell
    lower = np.where(near, 2 * math.pi, omega).max(axis=1) * density.min()  # the largest box alone
    out = lower >= tolerance
    todo = np.flatnonzero((upper >= tolerance) & ~out)
    if todo.size:
        acc = np.zeros((todo.size, len(dirs)))
        for k, box in enumerate(scene.near):
            v = box.centre - centre[todo]
            nk = near[todo, k]
            acc[nk] = np.inf  # within its bounding sphere: the box may fill every direction
            touch = (v / d[todo, k, None]) @ dirs.T >= np.cos(np.minimum(beta[todo, k, None] + reach, math.pi))
            acc[~nk] += (touch * omega[todo, k, None])[~nk]
        out[todo] = (np.minimum(acc, cells) * density).sum(axis=1) >= tolerance
    return out


__all__ = ["DEPTH_SLACK_M", "DEPTH_SLACK_REL", "block_cones", "near_field", "near_field_sum", "own_pixels", "shadowed"]
