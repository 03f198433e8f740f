"""The real world of the demo site: relief, ground texture and present-day structures (no bpy).

The site is a flat basin (like the Heijō palace site in Nara): gentle relief at the
centre, flattened where the lost palace and the reconstructed gate stand, a pond, and
forested hills rising towards the terrain's edge so that the horizon seen from the
flight altitude is land, not the HDRI's own ground. The ground texture is a jōri-style
field pattern (rectangular blocks of strip fields: paddies, soil, grass, stubble),
levees, roads, a railway, gravel around the monuments and a multi-scale noise, so that
SfM finds features at every scale from the flight altitude.

Everything is a pure function of ``(options, seed)`` through ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import palace
from .geometry import MeshBuilder, PartMesh, box, cylinders, gable_prism, grid_faces

#: Level of the pond's water surface (metres, site ENU).
WATER_LEVEL = -0.6
#: Position of the reconstructed gate (x, y) in site ENU metres.
GATE_XY = (0.0, -110.0)
#: y of the railway crossing the site from west to east.
RAILWAY_Y = -78.0

#: Linear albedo of the ground classes.
GROUND = {
    "paddy": (0.085, 0.14, 0.045),
    "flooded": (0.09, 0.11, 0.13),
    "soil": (0.20, 0.135, 0.08),
    "grass": (0.11, 0.19, 0.055),
    "stubble": (0.30, 0.24, 0.12),
    "levee": (0.22, 0.22, 0.13),
    "gravel": (0.36, 0.34, 0.30),
    "asphalt": (0.055, 0.055, 0.06),
    "marking": (0.60, 0.60, 0.58),
    "ballast": (0.19, 0.18, 0.16),
    "rail": (0.04, 0.035, 0.03),
    "pond": (0.05, 0.06, 0.04),
    "hedge": (0.035, 0.08, 0.025),
    "forest": (0.045, 0.075, 0.03),
}
FIELD_CLASSES = ("paddy", "flooded", "soil", "grass", "stubble", "paddy")

#: Part (material) names of the present-day structures.
STRUCTURE_PARTS = ["wall", "roof", "trunk", "crown", *palace.PARTS]


@dataclass(frozen=True)
class Building:
    """A present-day low building."""

    x: float
    y: float
    w: float
    """Extent along x (before rotation), metres."""
    d: float
    """Extent along y, metres."""
    h: float
    """Eave height, metres."""
    gable: bool
    """Gable roof (else flat)."""
    wall: tuple[float, float, float]
    roof: tuple[float, float, float]


@dataclass(frozen=True)
class SiteLayout:
    """Every random choice of the real world, drawn once from the seed."""

    terrain_size: float
    texture_size: float
    flight_reach: float
    """Half-side of the square the flight stays inside, metres."""
    relief: np.ndarray
    """(k, 4) sinusoids of the central relief: kx, ky, phase, amplitude."""
    hills: np.ndarray
    """(k, 4) sinusoids modulating the hills."""
    hill_height: float
    pond: tuple[float, float, float, float]
    """(cx, cy, rx, ry) of the pond ellipse."""
    roads_x: tuple[float, ...]
    """x of the north–south roads."""
    roads_y: tuple[float, ...]
    """y of the east–west roads."""
    block_origin: tuple[float, float]
    field_hash: int
    buildings: tuple[Building, ...]
    trees: np.ndarray
    """(n, 7): x, y, height, crown radius, r, g, b (crown colour)."""
    flat_zones: tuple[tuple[float, float, float, float], ...]

    # --------------------------------------------------------------- relief
    def height(self, x, y) -> np.ndarray:
        """Ground height (metres) at ENU (x, y); vectorised."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        rel = _waves(self.relief, x, y)
        flat = np.zeros_like(rel)
        for zone in self.flat_zones:
            flat = np.maximum(flat, _box_mask(x, y, zone, 25.0))
        r = np.maximum(np.abs(x), np.abs(y))
        r0 = max(self.flight_reach + 60.0, 170.0)
        t = np.clip((r - r0) / max(self.terrain_size / 2 - r0, 1.0), 0.0, 1.0)
        mod = 0.8 + 0.2 * _waves(self.hills, x, y) / max(np.abs(self.hills[:, 3]).sum(), 1e-9)
        h = (rel + self.hill_height * _smooth(t) * mod) * (1.0 - flat)
        cx, cy, rx, ry = self.pond
        e = np.sqrt(((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2)
        return h - 1.6 * _smooth(1.0 - (e - 0.75) / 0.35)

    def in_pond(self, x, y, grow: float = 0.0) -> np.ndarray:
        cx, cy, rx, ry = self.pond
        return ((x - cx) / (rx + grow)) ** 2 + ((y - cy) / (ry + grow)) ** 2 < 1.0


def _smooth(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _waves(w: np.ndarray, x, y):
    out = np.zeros(np.broadcast(x, y).shape)
    for kx, ky, ph, amp in w:
        out = out + amp * np.sin(kx * x + ky * y + ph)
    return out


def _box_mask(x, y, zone, feather: float):
    x0, y0, x1, y1 = zone
    dx = np.maximum(np.maximum(x0 - x, x - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - y, y - y1), 0.0)
    return _smooth(1.0 - np.hypot(dx, dy) / feather)


def _random_waves(rng: np.random.Generator, n: int, lam_lo: float, lam_hi: float, amp: float) -> np.ndarray:
    lam = np.exp(rng.uniform(np.log(lam_lo), np.log(lam_hi), n))
    ang = rng.uniform(0, 2 * np.pi, n)
    k = 2 * np.pi / lam
    a = amp * (lam / lam_hi) / np.sqrt(n)
    return np.stack([k * np.cos(ang), k * np.sin(ang), rng.uniform(0, 2 * np.pi, n), a], -1)


def make_layout(seed: int, terrain_size: float, texture_size: float, flight_reach: float,
                altitude: float, n_trees: int) -> SiteLayout:
    """Draw the real world's layout from ``seed``."""
    rng = np.random.default_rng([seed, 11])
    half_tex = texture_size / 2
    gx, gy = GATE_XY
    flat = (*palace.palace_footprints(), (gx - 30, gy - 45, gx + 30, gy + 25))
    pond = (float(rng.uniform(128, 138)), float(rng.uniform(10, 60)), float(rng.uniform(18, 24)),
            float(rng.uniform(11, 15)))
    pond = (min(pond[0], half_tex - 1.2 * pond[2] - 5), *pond[1:])
    roads_x = (float(-95 - rng.uniform(0, 12)), float(95 + rng.uniform(0, 10)))
    roads_y = (float(-160 - rng.uniform(0, 15)), float(165 + rng.uniform(0, 20)))
    layout = SiteLayout(
        terrain_size=terrain_size, texture_size=texture_size, flight_reach=flight_reach,
        relief=_random_waves(rng, 24, 30.0, 400.0, 2.2), hills=_random_waves(rng, 12, 80.0, 600.0, 1.0),
        hill_height=0.5 * altitude, pond=pond, roads_x=roads_x, roads_y=roads_y,
        block_origin=(float(rng.uniform(0, 109)), float(rng.uniform(0, 109))),
        field_hash=int(rng.integers(1, 2**31 - 1)), buildings=(), trees=np.zeros((0, 7)), flat_zones=flat,
    )
    buildings = _place_buildings(rng, layout)
    layout = _replace(layout, buildings=tuple(buildings))
    return _replace(layout, trees=_place_trees(rng, layout, n_trees))


def _replace(layout: SiteLayout, **kw) -> SiteLayout:
    from dataclasses import replace

    return replace(layout, **kw)


def _blocked(layout: SiteLayout, x: np.ndarray, y: np.ndarray, pad: float) -> np.ndarray:
    """True where nothing may be built: monuments, pond, roads, railway, buildings."""
    bad = layout.in_pond(x, y, grow=pad + 3)
    for x0, y0, x1, y1 in layout.flat_zones:
        bad |= (x > x0 - pad) & (x < x1 + pad) & (y > y0 - pad) & (y < y1 + pad)
    for rx in layout.roads_x:
        bad |= np.abs(x - rx) < 5 + pad
    for ry in layout.roads_y:
        bad |= np.abs(y - ry) < 5 + pad
    bad |= np.abs(y - RAILWAY_Y) < 4 + pad
    bad |= (np.abs(x - GATE_XY[0]) < 12 + pad) & (y < GATE_XY[1])  # the avenue south of the gate
    for b in layout.buildings:
        bad |= (np.abs(x - b.x) < b.w / 2 + pad) & (np.abs(y - b.y) < b.d / 2 + pad)
    return bad


def _place_buildings(rng: np.random.Generator, layout: SiteLayout) -> list[Building]:
    kinds = [  # (w, d, h, gable, wall, roof): museum, visitor centre, sheds, houses
        (42, 22, 7.0, False, (0.55, 0.53, 0.50), (0.25, 0.25, 0.27)),
        (28, 16, 6.0, True, (0.60, 0.57, 0.50), (0.10, 0.12, 0.16)),
        (16, 9, 4.5, True, (0.45, 0.42, 0.38), (0.28, 0.09, 0.06)),
        (12, 9, 5.5, True, (0.62, 0.60, 0.55), (0.08, 0.08, 0.09)),
        (10, 8, 5.0, True, (0.50, 0.45, 0.36), (0.18, 0.20, 0.24)),
        (14, 10, 4.0, False, (0.40, 0.40, 0.42), (0.30, 0.30, 0.30)),
        (11, 8, 5.5, True, (0.58, 0.52, 0.44), (0.10, 0.10, 0.12)),
        (18, 12, 5.0, True, (0.52, 0.50, 0.47), (0.22, 0.07, 0.05)),
    ]
    lim = layout.texture_size / 2 - 25
    out: list[Building] = []
    for w, d, h, gable, wall, roof in kinds:
        for _ in range(200):
            x, y = rng.uniform(-lim, lim, 2)
            rot = rng.random() < 0.5
            bw, bd = (d, w) if rot else (w, d)
            probe = _replace(layout, buildings=tuple(out))
            xs = x + np.array([-1, 1, 1, -1, 0]) * bw / 2
            ys = y + np.array([-1, -1, 1, 1, 0]) * bd / 2
            if not _blocked(probe, xs, ys, pad=6.0).any():
                jitter = rng.uniform(0.9, 1.1, 3)
                col = tuple(float(c) for c in np.clip(np.asarray(wall) * jitter, 0, 1))
                out.append(Building(float(x), float(y), float(bw), float(bd), h, gable, col, roof))
                break
    return out


def _place_trees(rng: np.random.Generator, layout: SiteLayout, n: int) -> np.ndarray:
    lim = layout.texture_size / 2 - 8
    centres = rng.uniform(-lim, lim, (max(3, n // 25), 2))
    trees = []
    greens = np.array([(0.04, 0.09, 0.025), (0.06, 0.12, 0.03), (0.08, 0.13, 0.04), (0.05, 0.07, 0.03),
                       (0.10, 0.12, 0.04)])
    tries = 0
    while len(trees) < n and tries < 50 * n + 100:
        tries += 1
        if rng.random() < 0.65:  # clumps
            c = centres[rng.integers(len(centres))]
            x, y = c + rng.normal(0, 14, 2)
        elif rng.random() < 0.6:  # rows along the roads
            if rng.random() < 0.5:
                x = rng.choice(layout.roads_x) + rng.choice([-1, 1]) * 9.0
                y = rng.uniform(-lim, lim)
            else:
                x = rng.uniform(-lim, lim)
                y = rng.choice(layout.roads_y) + rng.choice([-1, 1]) * 9.0
        else:
            x, y = rng.uniform(-lim, lim, 2)
        if abs(x) > lim or abs(y) > lim or _blocked(layout, np.array([x]), np.array([y]), pad=3.0)[0]:
            continue
        hgt = rng.uniform(6, 14)
        rad = hgt * rng.uniform(0.25, 0.4)
        col = greens[rng.integers(len(greens))] * rng.uniform(0.85, 1.15)
        trees.append([x, y, hgt, rad, *col])
    return np.array(trees, float).reshape(-1, 7)


# ------------------------------------------------------------------- meshes
def terrain_mesh(layout: SiteLayout, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, uv) of the heightfield; uv maps the texture square to [0, 1]²."""
    half = layout.terrain_size / 2
    n = int(round(layout.terrain_size / cell)) + 1
    xs = np.linspace(-half, half, n)
    gx, gy = np.meshgrid(xs, xs)
    gz = layout.height(gx, gy)
    v = np.stack([gx, gy, gz], -1).reshape(-1, 3)
    uv = (v[:, :2] + layout.texture_size / 2) / layout.texture_size
    return v, grid_faces(n, n), uv


def mountain_mesh(layout: SiteLayout, eye_z: float, outer: float = 4000.0, n_angles: int = 256,
                  n_rings: int = 14) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, uv) of a coarse ring of distant hills around the terrain square.

    Its inner edge runs 12 m inside the square, 0.5 m under the terrain (hidden by it);
    seen from the site centre at ``eye_z`` the crest stands 2.5–4.5° above the horizon,
    the basin's surrounding mountains, so the HDRI's own distant ground never shows.
    """
    half = layout.terrain_size / 2 - 12.0
    a = 2 * np.pi * np.arange(n_angles) / n_angles
    dirs = np.stack([np.cos(a), np.sin(a)], -1)
    inner = dirs * (half / np.abs(dirs).max(axis=1))[:, None]
    r_in = np.linalg.norm(inner, axis=1)
    crest_r = 0.6 * outer
    mod = _waves(layout.hills, 1000 * np.cos(a), 1000 * np.sin(a)) / max(np.abs(layout.hills[:, 3]).sum(), 1e-9)
    crest_el = np.radians(3.5 + 1.0 * mod)
    crest_z = eye_z + crest_r * np.tan(crest_el)
    t = np.linspace(0, 1, n_rings)[:, None]
    r = r_in[None] + (outer - r_in[None]) * t
    xy = dirs[None] * r[..., None]
    h_in = layout.height(inner[:, 0], inner[:, 1]) - 0.5
    ramp = _smooth(np.clip((r - r_in[None]) / (crest_r - r_in[None]), 0, 1))
    z = h_in[None] + (crest_z[None] - h_in[None]) * ramp
    v = np.concatenate([xy.reshape(-1, 2), z.reshape(-1, 1)], 1)
    i, j = np.meshgrid(np.arange(n_angles), np.arange(n_rings - 1))
    i2 = (i + 1) % n_angles
    a0, b0 = j * n_angles + i, j * n_angles + i2
    a1, b1 = a0 + n_angles, b0 + n_angles
    f = np.concatenate([np.stack([a0, b0, b1], -1).reshape(-1, 3), np.stack([a0, b1, a1], -1).reshape(-1, 3)])
    uv = (v[:, :2] + layout.texture_size / 2) / layout.texture_size
    return v, f.astype(np.int64), uv


def water_mesh(layout: SiteLayout, sides: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A flat polygon over the pond at ``WATER_LEVEL`` (the terrain hides it outside the basin)."""
    cx, cy, rx, ry = layout.pond
    a = 2 * np.pi * np.arange(sides) / sides
    ring = np.stack([cx + 1.15 * rx * np.cos(a), cy + 1.15 * ry * np.sin(a), np.full(sides, WATER_LEVEL)], -1)
    v = np.concatenate([[[cx, cy, WATER_LEVEL]], ring])
    i = np.arange(sides)
    f = np.stack([np.zeros(sides, int), 1 + i, 1 + (i + 1) % sides], -1)
    return v, f


def structures_mesh(layout: SiteLayout, gate_detail: float = 0.5) -> PartMesh:
    """Present-day buildings, trees and the reconstructed gate as one part-indexed mesh."""
    mb = MeshBuilder(STRUCTURE_PARTS)
    for b in layout.buildings:
        z = float(np.min(layout.height(b.x + np.array([-1, 1, 1, -1]) * b.w / 2,
                                       b.y + np.array([-1, -1, 1, 1]) * b.d / 2)))
        lo = (b.x - b.w / 2, b.y - b.d / 2, z - 1.0)
        hi = (b.x + b.w / 2, b.y + b.d / 2, z + b.h)
        mb.add("wall", box(lo, hi, bottom=False), b.wall)
        if b.gable:
            along_x = b.w >= b.d
            ov = 0.6
            rlo = (lo[0] - ov, lo[1] - ov, hi[2])
            rhi = (hi[0] + ov, hi[1] + ov)
            mb.add("roof", gable_prism(rlo, rhi, 0.3 * min(b.w, b.d), along_x), b.roof)
        else:
            mb.add("roof", box((lo[0], lo[1], hi[2]), (hi[0], hi[1], hi[2] + 0.6), bottom=False), b.roof)
    t = layout.trees
    if len(t):
        ground = layout.height(t[:, 0], t[:, 1])
        trunk_h = t[:, 2] * 0.45
        bases = np.stack([t[:, 0], t[:, 1], ground - 0.5], -1)
        mb.add("trunk", cylinders(bases, 0.12 + 0.02 * t[:, 2], trunk_h + 0.5, sides=6, top=False),
               (0.09, 0.06, 0.04))
        crown_v, crown_f, crown_c = _crowns(t, ground + trunk_h)
        mb.add("crown", (crown_v, crown_f), crown_c)
    gate = palace.hall(palace.HallSpec(5, 2, bay_m=5.0, podium_m=1.6, column_m=7.5, column_d_m=0.8,
                                       overhang_m=4.0, walls="centre"), gate_detail)
    gz = float(layout.height(*GATE_XY))
    mb.extend(gate, 0.0, (GATE_XY[0], GATE_XY[1], gz))
    return mb.build()


def _crowns(t: np.ndarray, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lumpy ellipsoid crowns (one low-poly UV sphere per tree), colours per vertex."""
    nu, nv = 9, 6
    u = 2 * np.pi * np.arange(nu) / nu
    v = np.pi * (np.arange(1, nv) / nv)
    ring = np.stack([np.outer(np.sin(v), np.cos(u)), np.outer(np.sin(v), np.sin(u)),
                     np.repeat(np.cos(v)[:, None], nu, 1)], -1).reshape(-1, 3)
    unit = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]])
    nr = nv - 1
    faces = []
    for i in range(nu):
        j = (i + 1) % nu
        faces.append([0, 1 + i, 1 + j])
        for r in range(nr - 1):
            a, b = 1 + r * nu + i, 1 + r * nu + j
            c, d = a + nu, b + nu
            faces += [[a, c, d], [a, d, b]]
        last = 1 + (nr - 1) * nu
        faces.append([last + i, len(unit) - 1, last + j])
    f0 = np.array(faces, np.int64)
    k = len(t)
    # deterministic lumps from the tree's own numbers (no extra random draws)
    phase = (t[:, 0] * 12.9898 + t[:, 1] * 78.233) % (2 * np.pi)
    lump = 1 + 0.18 * np.sin(3 * np.arctan2(unit[None, :, 1], unit[None, :, 0]) + phase[:, None]) * \
        np.cos(2 * unit[None, :, 2] + phase[:, None])
    rad = t[:, 3][:, None, None]
    centre = np.stack([t[:, 0], t[:, 1], z0 + t[:, 3] * 0.9], -1)[:, None, :]
    verts = centre + unit[None] * lump[..., None] * rad * np.array([1, 1, 1.2])
    faces_all = f0[None] + len(unit) * np.arange(k)[:, None, None]
    shade = 0.75 + 0.25 * (unit[None, :, 2] + 1) / 2
    colors = t[:, None, 4:7] * shade[..., None]
    return verts.reshape(-1, 3), faces_all.reshape(-1, 3), colors.reshape(-1, 3)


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
    f = _smooth(edge / (0.06 * t))[..., None]
    forest = np.asarray(GROUND["forest"]) * (1 + 0.3 * value_noise(px, max(2, int(t / 6)), rng))[..., None]
    col = f * col + (1 - f) * forest
    return np.clip(col, 0.0, 1.0).astype(np.float32)


def value_noise(px: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Smooth noise in [-1, 1] on a (px, px) image from a (cells+1)² random lattice."""
    lattice = rng.uniform(-1, 1, (cells + 1, cells + 1))
    u = (np.arange(px) + 0.5) / px * cells
    i = np.minimum(u.astype(int), cells - 1)
    f = _smooth(u - i)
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
