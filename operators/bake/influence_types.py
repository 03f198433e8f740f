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
    kappa: float = 1.0 / math.pi
    """Path density per steradian bound of the near field (``world_lights``)."""

    def lit_by(self, env: np.ndarray) -> InfluenceScene:
        """This scene lit by the world light ``env`` (equirect): its bright region a sun, κ of the rest."""
        suns, kappa = world_lights(env)
        return InfluenceScene(self.boxes, self.suns + suns, self.lights, kappa)


def world_lights(env: np.ndarray) -> tuple[list[Sun], float]:
    """(bright region as a sun, κ of the rest) of an equirect world light (H, W, 3) linear.

    A world light is sampled by its radiance: a path from a surface leaves towards direction
    ω with density ≤ max(1/π, L(ω) / ∫L dω). Texels brighter than ``BRIGHT`` times the mean
    radiance (an HDR sun, a bright aureole) within one cone of at most ``BRIGHT_CONE``
    become a ``Sun`` whose shadow volume is tested exactly; κ bounds the rest (see the module
    docstring). A brighter part that is not one compact cone stays in κ.
    """
    rgb = np.asarray(env, np.float64)[..., :3]
    lum = rgb.mean(axis=-1)
    h, w = lum.shape
    omega = equirect_pixel_solid_angle(w, h)
    total = float((lum * omega).sum())
    if total <= 0:
        return [], 1.0 / math.pi
    bright = lum > BRIGHT * total / (4 * math.pi)
    suns: list[Sun] = []
    if bright.any():
        dirs = equirect_dirs(w, h).astype(np.float64)[bright]
        weight = (lum * omega)[bright]
        axis = (dirs * weight[:, None]).sum(axis=0)
        axis /= np.linalg.norm(axis)
        spread = float(np.arccos(np.clip(dirs @ axis, -1, 1)).max()) + math.pi / h  # + a texel's half-diagonal
        if spread <= BRIGHT_CONE:
            suns.append(Sun(axis, 2 * spread))
            lum = np.where(bright, 0.0, lum)
    return suns, max(1.0 / math.pi, float(lum.max()) / total)


__all__ = ["BRIGHT", "BRIGHT_CONE", "Box", "InfluenceScene", "LocalLight", "Sun", "world_lights"]
