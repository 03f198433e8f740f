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
        rel = waves(self.relief, x, y)
        flat = np.zeros_like(rel)
        for zone in self.flat_zones:
            flat = np.maximum(flat, _box_mask(x, y, zone, 25.0))
        r = np.maximum(np.abs(x), np.abs(y))
        r0 = max(self.flight_reach + 60.0, 170.0)
        t = np.clip((r - r0) / max(self.terrain_size / 2 - r0, 1.0), 0.0, 1.0)
        mod = 0.8 + 0.2 * waves(self.hills, x, y) / max(np.abs(self.hills[:, 3]).sum(), 1e-9)
        h = (rel + self.hill_height * smoothstep(t) * mod) * (1.0 - flat)
        cx, cy, rx, ry = self.pond
        e = np.sqrt(((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2)
        return h - 1.6 * smoothstep(1.0 - (e - 0.75) / 0.35)

    def in_pond(self, x, y, grow: float = 0.0) -> np.ndarray:
        cx, cy, rx, ry = self.pond
        return ((x - cx) / (rx + grow)) ** 2 + ((y - cy) / (ry + grow)) ** 2 < 1.0


def smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3 - 2 * t)


def waves(w: np.ndarray, x, y):
    out = np.zeros(np.broadcast(x, y).shape)
    for kx, ky, ph, amp in w:
        out = out + amp * np.sin(kx * x + ky * y + ph)
    return out


def _box_mask(x, y, zone, feather: float):
    x0, y0, x1, y1 = zone
    dx = np.maximum(np.maximum(x0 - x, x - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - y, y - y1), 0.0)
    return smoothstep(1.0 - np.hypot(dx, dy) / feather)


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
