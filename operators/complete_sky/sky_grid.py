"""The sky image grid the completion works on (``SkyGrid``), its colour and fit choices."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy import ndimage

from mrgrid.conventions import skyimg_dirs


class ColourMode(StrEnum):
    """How the model fill gets its colour (the All Sky Model is a luminance model)."""

    LUMINANCE_RING = "luminance-ring"
    """Fit Si and Lz on luminance; colour = the mean chromaticity of the valid ring around the hole."""
    LUMINANCE_GLOBAL = "luminance-global"
    """Fit Si and Lz on luminance; colour = the mean chromaticity of every fitted pixel."""
    PER_CHANNEL = "per-channel"
    """Fit Si and Lz separately for R, G and B."""


class FitObjective(StrEnum):
    """What the brute-force Si search minimises over the valid pixels V."""

    VARIANCE = "variance"
    """Var(Lz_acq), the paper's Eq. 4."""
    RELATIVE_VARIANCE = "relative-variance"
    """Var(Lz_acq) / mean(Lz_acq)²: Eq. 4 made independent of the overall scale of L."""


@dataclass
class SkyGrid:
    """The pixels of a sky image that lie inside its disk."""

    size: int
    """Side of the square sky image, pixels."""
    max_zenith: float
    """Zenith angle on the disk's rim, radians."""
    dirs: np.ndarray
    """(N, 3) ``dirs_in_world`` of the N pixels inside the disk."""
    index: np.ndarray
    """(N,) flat indices of those pixels in the (size, size) image."""

    @classmethod
    def make(cls, size: int, max_zenith: float = math.pi / 2) -> SkyGrid:
        dirs, valid = skyimg_dirs(size, max_zenith)
        index = np.flatnonzero(valid)
        return cls(size, max_zenith, dirs.reshape(-1, 3)[index], index)

    @property
    def n(self) -> int:
        return int(self.index.size)

    @property
    def px_per_rad(self) -> float:
        """Radial scale at the zenith, pixels per radian (f of r = 2 f sin(θ/2))."""
        return self.size / (4 * math.sin(self.max_zenith / 2))

    def to_image(self, values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Scatter flat per-pixel ``values`` (N[, C]) into a (size, size[, C]) image."""
        values = np.asarray(values)
        out = np.full((self.size * self.size, *values.shape[1:]), fill, dtype=values.dtype)
        out[self.index] = values
        return out.reshape(self.size, self.size, *values.shape[1:])

    def from_image(self, img: np.ndarray) -> np.ndarray:
        """The inside pixels of a (size, size[, C]) image, flat."""
        return np.asarray(img).reshape(self.size * self.size, *np.shape(img)[2:])[self.index]


def distance_outside(grid: SkyGrid, region: np.ndarray) -> np.ndarray:
    """(N,) distance in pixels from each inside pixel to the nearest pixel of ``region`` (N,) bool."""
    if not region.any():
        return np.full(grid.n, np.inf)
    img = grid.to_image(~region, fill=True)
    return grid.from_image(ndimage.distance_transform_edt(img))


def ramp(distance: np.ndarray, width_px: float) -> np.ndarray:
    """Alpha-blend weight: 1 at distance 0 (inside the hole), falling linearly to 0 at ``width_px``."""
    if width_px <= 0:
        return (distance <= 0).astype(float)
    return np.clip(1.0 - distance / (width_px + 1.0), 0.0, 1.0)
