"""The influence test's view of a bake scene: virtual objects' boxes, lamps, the world light (no bpy).

``operators.bake.blender.influence_scene`` reads them from Blender; ``operators.bake.influence``
uses them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mrgrid.conventions.equirect import equirect_dirs, equirect_pixel_solid_angle

#: World texels brighter than this times the mean radiance are the world's "sun" (``world_lights``)...
BRIGHT = 16.0
#: ... when they fit in a cone of this half-angle (radians).
BRIGHT_CONE = math.radians(20.0)
#: The near field's direction cells: an equirect of GRID_W × GRID_H (11.25° cells).
GRID_W, GRID_H = 32, 16
@dataclass
class Box:
    """A virtual object's bounds: the unit box [-1, 1]³ mapped by an affine ``world_from_unit``."""

    world_from_unit: np.ndarray
    """(4, 4) affine: unit-box coordinates → world ENU metres."""

    @staticmethod
    def from_corners(lo: np.ndarray, hi: np.ndarray, world_from_local: np.ndarray | None = None) -> Box:
        """The box [lo, hi] in an object's local frame placed by ``world_from_local`` (4 × 4; identity)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        m = np.eye(4)
        m[:3, :3] = np.diag(np.maximum((hi - lo) / 2, 1e-6))
        m[:3, 3] = (hi + lo) / 2
        w = np.eye(4) if world_from_local is None else np.asarray(world_from_local, float)
        return Box(w @ m)

    @property
    def centre(self) -> np.ndarray:
        return self.world_from_unit[:3, 3]

    @property
    def radius(self) -> float:
        """Radius of the bounding sphere (metres)."""
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return float(np.linalg.norm(corners @ self.world_from_unit[:3, :3].T, axis=1).max())

    def unit_per_metre(self) -> float:
        """The most a world metre can be in unit-box coordinates (largest singular value of the inverse)."""
        return float(1.0 / max(np.linalg.svd(self.world_from_unit[:3, :3], compute_uv=False).min(), 1e-12))


def split_boxes(triangles: np.ndarray, max_boxes: int = 64, min_size_m: float = 2.0) -> list[Box]:
    """Axis-aligned boxes that together hold every triangle (T, 3, 3) of a virtual object (world metres).

    A k-d split of the triangles at the median of their centres along the longest axis,
    until ``max_boxes`` leaves or leaves smaller than ``min_size_m``: a ring of buildings round
    a courtyard becomes boxes round the courtyard instead of one box over it.
    """
    tri = np.asarray(triangles, float).reshape(-1, 3, 3)
    if not len(tri):
        return []
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    centre = (lo + hi) / 2
    leaves = [np.arange(len(tri))]
    while len(leaves) < max_boxes:
        sizes = [float((hi[i].max(axis=0) - lo[i].min(axis=0)).max()) if len(i) > 1 else 0.0 for i in leaves]
        k = int(np.argmax(sizes))
        if sizes[k] < min_size_m:
            break
        idx = leaves.pop(k)
        axis = int(np.argmax(hi[idx].max(axis=0) - lo[idx].min(axis=0)))
        order = idx[np.argsort(centre[idx, axis], kind="stable")]
        half = len(order) // 2
        leaves += [order[:half], order[half:]]
    return [Box.from_corners(lo[i].min(axis=0), hi[i].max(axis=0)) for i in leaves]


@dataclass
class Sun:
    """A distant lamp (Blender sun): its direction and angular diameter."""

    direction: np.ndarray
    """(3,) unit ENU vector towards the sun."""
    angle: float = math.radians(0.53)
    """Angular diameter (radians); the penumbra grows with it."""


@dataclass
class LocalLight:
    """A point, spot or area lamp: its position and a radius that contains its emitting surface."""

    position: np.ndarray
    """(3,) ENU metres."""
    radius: float = 0.0
    """Metres (point: its soft radius; area: half its diagonal)."""


@dataclass
class InfluenceScene:
    """What the influence test needs of a bake scene (``operators.bake.blender.influence_scene`` reads it)."""

    boxes: list[Box]
    """One box per virtual object."""
    suns: list[Sun] = field(default_factory=list)
    """Distant lamps."""
    lights: list[LocalLight] = field(default_factory=list)
    """Point, spot and area lamps."""
    cell_density: np.ndarray | None = None
    """(GRID_H × GRID_W,) per direction cell, the most probability per steradian a path puts there
    (``world_lights``); None = 1/π (BSDF sampling only, no world light)."""

    near_boxes: list[Box] | None = None
    """Coarser boxes for the near field (one per object): a sum over the many small ``boxes`` would count
    each solid angle several times; None = ``boxes``."""

    def lit_by(self, env: np.ndarray) -> InfluenceScene:
        """This scene lit by the world light ``env`` (cube or equirect): its bright region a sun, densities of the
        rest (``world_lights``)."""
        if not self.boxes:  # nothing virtual: the world light meets nothing (``influence_mask`` is empty)
            return self
        suns, density = world_lights(env)
        return InfluenceScene(self.boxes, self.suns + suns, self.lights, density, self.near_boxes)

    @property
    def near(self) -> list[Box]:
        """The boxes the near field is bounded with: ``near_boxes``, else ``boxes``."""
        return self.near_boxes if self.near_boxes is not None else self.boxes

    @property
    def density(self) -> np.ndarray:
        return np.full(GRID_H * GRID_W, 1 / math.pi) if self.cell_density is None else self.cell_density


def cell_dirs() -> np.ndarray:
    """Unit directions (GRID_H × GRID_W, 3) of the direction cells' centres (world equirect)."""
    return equirect_dirs(GRID_W, GRID_H).astype(np.float64).reshape(-1, 3)


def cell_omega() -> np.ndarray:
    """Solid angle (GRID_H × GRID_W,) of each direction cell."""
    return np.broadcast_to(equirect_pixel_solid_angle(GRID_W, GRID_H), (GRID_H, GRID_W)).astype(np.float64).ravel()


def cell_half_diagonal() -> np.ndarray:
    """(GRID_H × GRID_W,) the largest angle from a cell's centre to a point of the cell (its corners)."""
    from mrgrid.conventions.equirect import dirs_from_equirect_px

    y, x = np.meshgrid(np.arange(GRID_H) + 0.5, np.arange(GRID_W) + 0.5, indexing="ij")
    c = dirs_from_equirect_px(np.stack([x, y], -1).reshape(-1, 2), GRID_W, GRID_H).astype(np.float64)
    worst = np.zeros(len(c))
    for dx in (-0.5, 0.5):
        for dy in (-0.5, 0.0, 0.5):  # the widest point of a polar cell may be on its edge
            px = np.stack([x + dx, np.clip(y + dy, 0, GRID_H)], -1).reshape(-1, 2)
            corner = dirs_from_equirect_px(px, GRID_W, GRID_H).astype(np.float64)
            worst = np.maximum(worst, np.arccos(np.clip((corner * c).sum(-1), -1, 1)))
    return worst


def _texels(env: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(unit directions (n, 3), solid angles (n,), radiance (n,), a texel's angular half-diagonal) of a
    world light given as a cube (6, S, S, 3) in the GL layout or as an equirect (H, W, 3)."""
    from mrgrid.conventions import cube_dirs

    rgb = np.asarray(env, np.float64)[..., :3]
    lum = rgb.mean(axis=-1)
    if lum.ndim == 3 and lum.shape[0] == 6:
        size = lum.shape[1]
        c = (np.arange(size) + 0.5) * (2 / size) - 1
        u, v = np.meshgrid(c, c, indexing="ij")
        omega = np.broadcast_to((2 / size) ** 2 / (1 + u * u + v * v) ** 1.5, lum.shape)
        return cube_dirs(size).astype(np.float64).reshape(-1, 3), omega.ravel(), lum.ravel(), math.sqrt(2) / size
    h, w = lum.shape
    omega = np.broadcast_to(equirect_pixel_solid_angle(w, h), lum.shape)
    return equirect_dirs(w, h).astype(np.float64).reshape(-1, 3), omega.ravel(), lum.ravel(), math.pi / h


def world_lights(env: np.ndarray) -> tuple[list[Sun], np.ndarray]:
    """(bright region as a sun, per-cell path densities of the rest) of a world light: a cube (6, S, S, 3)
    or an equirect (H, W, 3), linear.

    A path from a surface leaves towards direction ω with density at most
    max(1/π, L(ω) / ∫L dω) (BSDF sampling, cosine-weighted, or world-light sampling by
    radiance); per direction cell the density bound uses the cell's brightest texel. Texels
    brighter than ``BRIGHT`` times the mean radiance (an HDR sun, a bright aureole) within one
    cone of at most ``BRIGHT_CONE`` become a ``Sun`` whose shadow volume is tested exactly
    and leave the densities; a bright part that is not one compact cone stays in them.
    """
    from mrgrid.conventions.equirect import equirect_px_from_dirs

    dirs, omega, lum, half_texel = _texels(env)
    total = float((lum * omega).sum())
    floor = np.full(GRID_H * GRID_W, 1.0 / math.pi)
    if total <= 0:
        return [], floor
    bright = lum > BRIGHT * total / (4 * math.pi)
    suns: list[Sun] = []
    if bright.any():
        weight = (lum * omega)[bright]
        axis = (dirs[bright] * weight[:, None]).sum(axis=0)
        axis /= np.linalg.norm(axis)
        spread = float(np.arccos(np.clip(dirs[bright] @ axis, -1, 1)).max()) + half_texel
        if spread <= BRIGHT_CONE:
            suns.append(Sun(axis, 2 * spread))
            lum = np.where(bright, 0.0, lum)
    px = np.floor(equirect_px_from_dirs(dirs, GRID_W, GRID_H)).astype(np.int64)
    cell = np.clip(px[:, 1], 0, GRID_H - 1) * GRID_W + np.clip(px[:, 0], 0, GRID_W - 1)
    cell_max = np.zeros(GRID_H * GRID_W)
    np.maximum.at(cell_max, cell, lum)
    return suns, np.maximum(floor, cell_max / total)


__all__ = ["BRIGHT", "BRIGHT_CONE", "GRID_H", "GRID_W", "cell_dirs", "cell_half_diagonal", "cell_omega", "Box", "InfluenceScene", "LocalLight", "Sun", "split_boxes", "world_lights"]
