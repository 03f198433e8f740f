"""The sun's shadow geometry of the live objects (pure numpy): the orthographic light frustum and the
screen rectangles that hold each object's shadow (docs/live-objects.md)."""

from __future__ import annotations

import numpy as np


def light_from_world(sun_dir: np.ndarray, lo: np.ndarray, hi: np.ndarray, z_lo: float, z_hi: float,
                     basis: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Orthographic NDC-from-world for the sun: light-space x, y in [lo, hi] → [−1, 1], depth z
    (distance along −sun) in [z_lo, z_hi] → [−1, 1]."""
    s = np.asarray(sun_dir, float) / np.linalg.norm(sun_dir)
    u, v = basis if basis is not None else light_basis(s)
    rot = np.eye(4)
    rot[0, :3], rot[1, :3], rot[2, :3] = u, v, -s
    scale = np.diag([2.0 / (hi[0] - lo[0]), 2.0 / (hi[1] - lo[1]), 2.0 / (z_hi - z_lo), 1.0])
    scale[:3, 3] = [-(hi[0] + lo[0]) / (hi[0] - lo[0]), -(hi[1] + lo[1]) / (hi[1] - lo[1]),
                    -(z_hi + z_lo) / (z_hi - z_lo)]
    return scale @ rot


def light_basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the sun direction ``s`` to a right-handed frame (u, v, −s)."""
    up = np.array([0.0, 0.0, 1.0]) if abs(s[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    u = np.cross(up, -s)
    u /= np.linalg.norm(u)
    return u, np.cross(-s, u)


def screen_rects(boxes: list[np.ndarray], sun: np.ndarray, clip_from_world: np.ndarray,
             size: tuple[int, int]) -> list[tuple[int, int, int, int]]:
    """Scissor rectangles (x, y, w, h) holding every object's shadow on screen: its box (world corners
    (8, 4)) and the box swept along −``sun`` to 3 m below it, projected; overlapping ones merged (a
    pixel is darkened once); the whole screen when any corner lies behind the camera (no clipping)."""
    s = np.asarray(sun, float)
    w, h = size
    rects = []
    for corners in boxes:
        drop = (corners[:, 2] - corners[:, 2].min() + 3.0) / max(s[2], 0.05)
        swept = corners[:, :3] - np.minimum(drop, 500.0)[:, None] * s
        pts = np.hstack([np.vstack([corners[:, :3], swept]), np.ones((16, 1))]) @ clip_from_world.T
        if np.any(pts[:, 3] <= 1e-6):
            return [(0, 0, w, h)]  # behind the camera: no bound
        ndc = pts[:, :2] / pts[:, 3:4]
        lo = np.floor((ndc.min(0) * 0.5 + 0.5) * [w, h]) - 2
        hi = np.ceil((ndc.max(0) * 0.5 + 0.5) * [w, h]) + 2
        lo, hi = np.clip(lo, 0, [w, h]), np.clip(hi, 0, [w, h])
        if np.all(hi > lo):
            rects.append([*lo, *hi])
    return [(int(a), int(b), int(c - a), int(d - b)) for a, b, c, d in _merged(rects)]


def _merged(rects: list[list[float]]) -> list[list[float]]:
    """Rectangles [x0, y0, x1, y1] with overlapping ones replaced by their bounding box until none overlap."""
    out = [list(r) for r in rects]
    merged = True
    while merged:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    out[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out
