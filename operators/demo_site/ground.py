"""The ground texture from the site layout: fields, paths, the road and railway, value noise."""

from __future__ import annotations

import numpy as np

from operators.demo_site.terrain import (
    FIELD_CLASSES,
    GATE_XY,
    GROUND,
    RAILWAY_Y,
    SiteLayout,
    smoothstep,
)

from . import palace


# ------------------------------------------------------------------ texture
def ground_albedo(layout: SiteLayout, px: int, seed: int) -> np.ndarray:
    """Linear albedo (px, px, 3) float32 of the texture square; row 0 is the north edge."""
    t = layout.texture_size
    c = (np.arange(px) + 0.5) / px * t - t / 2
    x = c[None, :].repeat(px, 0)
    y = -c[:, None].repeat(px, 1)
    col = _fields(layout, x, y)
    _paint_lines(layout, x, y, col)
    rng = np.random.default_rng([seed, 23])
    texel = t / px
    noise = np.zeros((px, px))
    for metres, weight in ((60.0, 0.22), (15.0, 0.16), (4.0, 0.12), (1.2, 0.10)):
        cells = max(2, int(round(t / metres)))
        if t / cells < 2 * texel:
            continue
        noise += weight * value_noise(px, cells, rng)
    noise += 0.10 * rng.uniform(-1, 1, (px, px))
    col = col * (1.0 + noise)[..., None]
    # fade into forest towards the texture's edge, matching the terrain's outer material
    edge = np.minimum(t / 2 - np.abs(x), t / 2 - np.abs(y))
    f = smoothstep(edge / (0.06 * t))[..., None]
    forest = np.asarray(GROUND["forest"]) * (1 + 0.3 * value_noise(px, max(2, int(t / 6)), rng))[..., None]
    col = f * col + (1 - f) * forest
    return np.clip(col, 0.0, 1.0).astype(np.float32)


def value_noise(px: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Smooth noise in [-1, 1] on a (px, px) image from a (cells+1)² random lattice."""
    lattice = rng.uniform(-1, 1, (cells + 1, cells + 1))
    u = (np.arange(px) + 0.5) / px * cells
    i = np.minimum(u.astype(int), cells - 1)
    f = smoothstep(u - i)
    rows = lattice[i] * (1 - f)[:, None] + lattice[i + 1] * f[:, None]
    return rows[:, i] * (1 - f)[None, :] + rows[:, i + 1] * f[None, :]


def _hash(*ints: np.ndarray) -> np.ndarray:
    h = np.uint64(1469598103934665603)
    out = np.full(np.broadcast(*ints).shape, h, np.uint64)
    for a in ints:
        out = (out ^ np.asarray(a).astype(np.int64).astype(np.uint64)) * np.uint64(1099511628211)
        out ^= out >> np.uint64(29)
    return out


def _fields(layout: SiteLayout, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    block = 109.0  # one chō, the jōri land-division unit
    ox, oy = layout.block_origin
    bx, by = np.floor((x - ox) / block), np.floor((y - oy) / block)
    lx, ly = (x - ox) - bx * block, (y - oy) - by * block
    hb = _hash(bx, by, layout.field_hash)
    along_x = (hb % np.uint64(2)) == 0
    width = 8.0 + (hb >> np.uint64(3)) % np.uint64(14)
    coord = np.where(along_x, ly, lx)
    strip = np.floor(coord / width)
    kind = (_hash(bx, by, strip, layout.field_hash + 1) % np.uint64(len(FIELD_CLASSES))).astype(int)
    palette = np.array([GROUND[k] for k in FIELD_CLASSES])
    col = palette[kind]
    across = np.where(along_x, lx, ly)
    rows = 0.5 + 0.5 * np.cos(2 * np.pi * across / 1.5)
    is_row = np.isin(kind, (0, 2, 5))[..., None]
    col = np.where(is_row, col * (0.8 + 0.35 * rows[..., None]), col)
    levee = (coord - strip * width < 1.0) | (np.minimum(lx, block - lx) < 1.5) | (np.minimum(ly, block - ly) < 1.5)
    col[levee] = GROUND["levee"]
    return col


def _paint_lines(layout: SiteLayout, x: np.ndarray, y: np.ndarray, col: np.ndarray) -> None:
    """Monuments' gravel, the palace's marked footprint, pond, roads, railway (in place)."""
    for zone in layout.flat_zones:
        x0, y0, x1, y1 = zone
        inside = (x > x0) & (x < x1) & (y > y0) & (y < y1)
        col[inside] = GROUND["grass"]
    cx0, cy0, cx1, cy1 = palace.COMPOUND
    band = ((np.abs(x - cx0) < 5) | (np.abs(x - cx1) < 5)) & (y > cy0 - 5) & (y < cy1 + 5)
    band |= ((np.abs(y - cy0) < 5) | (np.abs(y - cy1) < 5)) & (x > cx0 - 5) & (x < cx1 + 5)
    col[band] = GROUND["hedge"]  # hedges mark the lost corridor, as on the real site
    col[(np.abs(x) < 8) & (y > cy0 - 5) & (y < cy1)] = GROUND["gravel"]
    col[(np.abs(x) < 26) & (np.abs(y - 75) < 13)] = GROUND["gravel"]
    gx, gy = GATE_XY
    col[(np.abs(x - gx) < 12) & (y < gy + 20)] = GROUND["gravel"]  # the avenue south of the gate
    col[(np.abs(x - gx) < 22) & (np.abs(y - gy) < 12)] = GROUND["gravel"]
    col[layout.in_pond(x, y, grow=2.0)] = GROUND["pond"]
    for rx in layout.roads_x:
        _road(col, np.abs(x - rx), y)
    for ry in layout.roads_y:
        _road(col, np.abs(y - ry), x)
    d = np.abs(y - RAILWAY_Y)
    col[d < 3.0] = GROUND["ballast"]
    sleeper = (d < 1.3) & (np.mod(x, 0.65) < 0.25)
    col[sleeper] = (0.12, 0.10, 0.08)
    col[np.abs(d - 0.72) < 0.08] = GROUND["rail"]


def _road(col: np.ndarray, dist: np.ndarray, along: np.ndarray) -> None:
    col[dist < 4.0] = GROUND["asphalt"]
    dash = (dist < 0.12) & (np.mod(along, 9.0) < 5.0)
    col[dash] = GROUND["marking"]
    col[(np.abs(dist - 3.6) < 0.1)] = GROUND["marking"]
