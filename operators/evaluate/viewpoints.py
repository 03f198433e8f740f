"""Evaluation viewpoints: M positions inside the grid, each seen downward and horizontally.

Positions are uniform inside the project grid's extent (its levels' range for a 3D
grid) from a seeded generator. Every view looks towards the virtual model's centre
(so the model is in the picture, as in the paper's Figs. 16–17), turned by a random
heading jitter, at the direction's pitch. The cameras are the viewer's
(``online_viewer.camera.Camera``: columns right, up, backward; vertical field of view)
and the reference renderer's ``look_at`` gives the same rotation, so both images
share every pixel's ray. Pure numpy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mrgrid.grid import GridSpec

from .options import EvaluateOptions


@dataclass(frozen=True)
class View:
    """One compared image: where it is seen from and where it looks."""

    viewpoint: int
    """Index of the viewpoint (0 … M−1)."""
    direction: str
    """``downward`` or ``horizontal``."""
    position: tuple[float, float, float]
    """Camera centre, ENU metres."""
    forward: tuple[float, float, float]
    """Unit viewing direction, ENU."""
    heading_deg: float
    """Heading of ``forward``, degrees clockwise from north."""
    pitch_deg: float
    """Pitch of ``forward``, degrees above the horizon."""
    tag: str = ""
    """Set on derived views (``@40m``: the viewpoint moved onto the nearest point of the 40 m grid)."""

    @property
    def name(self) -> str:
        return f"v{self.viewpoint:02d}{self.tag}-{self.direction}"

    def world_from_cam(self) -> np.ndarray:
        """(3, 3) rotation, columns = right, up, backward (image top towards +Z)."""
        fwd = np.asarray(self.forward, float)
        right = np.cross(fwd, (0.0, 0.0, 1.0))
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        return np.stack([right, up, -fwd], axis=-1)

    def to_dict(self) -> dict:
        d = {"name": self.name, "viewpoint": self.viewpoint, "direction": self.direction,
             "position": list(self.position), "heading_deg": self.heading_deg, "pitch_deg": self.pitch_deg}
        return {**d, "tag": self.tag} if self.tag else d

    def at_grid_point(self, grid: GridSpec) -> View:
        """The same view seen from the grid point of ``grid`` nearest to it (no interpolation there)."""
        p = grid.position(grid.nearest(self.position))
        return dataclasses.replace(self, position=tuple(float(x) for x in p), tag=f"@{grid.spacing[0]:g}m")


def horizontal_fov_deg(fov_y_deg: float, width: int, height: int) -> float:
    """Horizontal field of view of a ``width`` × ``height`` image with vertical field ``fov_y_deg``."""
    return math.degrees(2.0 * math.atan(math.tan(math.radians(fov_y_deg) / 2.0) * width / height))


def make_views(grid: GridSpec, target: np.ndarray, options: EvaluateOptions) -> list[View]:
    """The evaluation views: ``options.viewpoints`` positions × ``options.directions``."""
    rng = np.random.default_rng(options.seed)
    lo, hi = grid.bounds()
    pitch = {"downward": options.downward_pitch_deg, "horizontal": options.horizontal_pitch_deg}
    views = []
    for v in range(options.viewpoints):
        pos = lo + rng.random(3) * (hi - lo)
        to = np.asarray(target, float)[:2] - pos[:2]
        base = math.degrees(math.atan2(to[0], to[1])) if np.linalg.norm(to) > 1e-6 else 0.0
        jitter = rng.uniform(-1.0, 1.0, size=len(options.directions)) * options.heading_jitter_deg
        for d, j in zip(options.directions, jitter, strict=True):
            h, p = (base + j) % 360.0, pitch[d]
            hr, pr = math.radians(h), math.radians(p)
            fwd = (math.sin(hr) * math.cos(pr), math.cos(hr) * math.cos(pr), math.sin(pr))
            views.append(View(v, d, tuple(float(x) for x in pos), fwd, round(h, 6), p))
    return views
