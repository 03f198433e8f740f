"""Structured viewpoints: the grid of points at which MR views are pre-rendered.

A grid is ``nx × ny`` points on a horizontal plane at one altitude (2D grid, the
paper's §5) or the same plane repeated at several altitudes (3D grid, §8). Positions
are in the site ENU frame (metres, +Z up; see ``mrgrid.conventions``).

Point numbering (used by every file name and the dataset manifest):
``index = i + nx * (j + ny * k)`` with ``i`` along +X (east), ``j`` along +Y (north),
``k`` along the altitude levels (ascending).

Blending weights (paper Eq. 6): the 4 corners of the cell holding the viewpoint with
bilinear weights, or the 8 corners with trilinear weights for a 3D grid. A viewpoint
outside the grid is **clamped** onto the grid's box first (each coordinate limited to
the extent of the grid), so the viewer shows the nearest boundary blend instead of
extrapolating; ``GridSpec.contains`` tells whether clamping happened.
Along an axis with a single point, the cell is that point and its weight along that
axis is 1. Weights are ≥ 0, sum to 1, reproduce the (clamped) position exactly as
``Σ w_k c_k``, and equal 1 at a grid point.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class Cell:
    """The grid cell holding a viewpoint, with the blend of its corners."""

    base: tuple[int, int, int]
    """(i, j, k) of the cell's lowest corner."""
    frac: tuple[float, float, float]
    """Fractional position inside the cell along x, y, z, each in [0, 1]."""
    indices: tuple[int, ...]
    """Point indices of the 4 (2D) or 8 (3D) corners, x fastest, then y, then z."""
    weights: tuple[float, ...]
    """Bilinear or trilinear weight of each corner (same order), ≥ 0, summing to 1."""


@dataclass(frozen=True)
class GridSpec:
    """A regular grid of viewpoints in the site ENU frame."""

    origin: tuple[float, float]
    """ENU (x, y) in metres of point (i=0, j=0)."""
    spacing: tuple[float, float]
    """Distance in metres between neighbouring points along x and y (> 0)."""
    counts: tuple[int, int]
    """Number of points along x and y (≥ 1 each)."""
    levels: tuple[float, ...] = (50.0,)
    """Altitude(s) z in metres of the grid plane(s), strictly increasing; one level = 2D grid."""

    def __post_init__(self) -> None:
        _check_grid(self.origin, self.spacing, self.counts, self.levels, source=None)

    # ----------------------------------------------------------------- sizes
    @property
    def is_3d(self) -> bool:
        """True when the grid has more than one altitude level (8-neighbour blending)."""
        return len(self.levels) > 1

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nx, ny, nz)."""
        return (self.counts[0], self.counts[1], len(self.levels))

    @property
    def n_points(self) -> int:
        """Total number of viewpoints."""
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def n_neighbours(self) -> int:
        """4 for a 2D grid, 8 for a 3D grid."""
        return 8 if self.is_3d else 4

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest corner of the grid's box, each (3,)."""
        nx, ny, _ = self.shape
        lo = np.array([self.origin[0], self.origin[1], self.levels[0]], dtype=float)
        hi = np.array(
            [
                self.origin[0] + (nx - 1) * self.spacing[0],
                self.origin[1] + (ny - 1) * self.spacing[1],
                self.levels[-1],
            ],
            dtype=float,
        )
        return lo, hi

    # ------------------------------------------------------- index/position
    def index(self, i: int, j: int, k: int = 0) -> int:
        """Flat point index of (i, j, k); raises IndexError outside the grid."""
        nx, ny, nz = self.shape
        if not (0 <= i < nx and 0 <= j < ny and 0 <= k < nz):
            raise IndexError(f"grid point {(i, j, k)} outside grid of shape {self.shape}")
        return i + nx * (j + ny * k)

    def ijk(self, index: int) -> tuple[int, int, int]:
        """(i, j, k) of a flat point index; raises IndexError outside the grid."""
        nx, ny, _ = self.shape
        if not 0 <= index < self.n_points:
            raise IndexError(f"grid point index {index} outside 0..{self.n_points - 1}")
        return index % nx, (index // nx) % ny, index // (nx * ny)

    def position(self, index: int) -> np.ndarray:
        """ENU position (3,) in metres of a point."""
        i, j, k = self.ijk(index)
        return np.array(
            [
                self.origin[0] + i * self.spacing[0],
                self.origin[1] + j * self.spacing[1],
                self.levels[k],
            ],
            dtype=float,
        )

    def positions(self) -> np.ndarray:
        """ENU positions (n_points, 3) in index order."""
        return np.stack([self.position(n) for n in range(self.n_points)])

    # ----------------------------------------------------------- blending
    def contains(self, p: np.ndarray | tuple[float, ...], tol: float = 1e-9) -> bool:
        """True when ``p`` (x, y[, z]) lies inside the grid's box (so no clamping)."""
        q = self._as_point(p)
        lo, hi = self.bounds()
        return bool(np.all(q >= lo - tol) and np.all(q <= hi + tol))

    def clamp(self, p: np.ndarray | tuple[float, ...]) -> np.ndarray:
        """``p`` limited to the grid's box; a 2D grid's z is set to its altitude."""
        lo, hi = self.bounds()
        return np.clip(self._as_point(p), lo, hi)

    def cell(self, p: np.ndarray | tuple[float, ...]) -> Cell:
        """The cell holding viewpoint ``p`` (clamped) and its corners' blending weights."""
        q = self.clamp(p)
        nx, ny, nz = self.shape
        i0, fx = _axis_cell(q[0], self.origin[0], self.spacing[0], nx)
        j0, fy = _axis_cell(q[1], self.origin[1], self.spacing[1], ny)
        k0, fz = _level_cell(q[2], self.levels)
        corners_z = (0, 1) if self.is_3d else (0,)
        indices, weights = [], []
        for dz in corners_z:
            for dy in (0, 1):
                for dx in (0, 1):
                    i = min(i0 + dx, nx - 1)
                    j = min(j0 + dy, ny - 1)
                    k = min(k0 + dz, nz - 1)
                    w = (fx if dx else 1 - fx) * (fy if dy else 1 - fy)
                    if self.is_3d:
                        w *= fz if dz else 1 - fz
                    indices.append(self.index(i, j, k))
                    weights.append(float(w))
        return Cell((i0, j0, k0), (fx, fy, fz), tuple(indices), tuple(weights))

    def nearest(self, p: np.ndarray | tuple[float, ...]) -> int:
        """Index of the grid point nearest to ``p`` (clamped)."""
        c = self.cell(p)
        return c.indices[int(np.argmax(c.weights))]

    def _as_point(self, p: np.ndarray | tuple[float, ...]) -> np.ndarray:
        q = np.asarray(p, dtype=float).reshape(-1)
        if q.shape[0] == 2:
            q = np.array([q[0], q[1], self.levels[0]])
        if q.shape[0] != 3 or not np.all(np.isfinite(q)):
            raise ValueError(f"{q=} but expected a finite (x, y) or (x, y, z) viewpoint")
        if not self.is_3d:
            q = np.array([q[0], q[1], self.levels[0]])
        return q

    # ------------------------------------------------------------ (de)serialise
    def to_dict(self) -> dict[str, Any]:
        """The JSON form used in project.json and the dataset manifest."""
        return {
            "origin": [float(v) for v in self.origin],
            "spacing": [float(v) for v in self.spacing],
            "counts": [int(v) for v in self.counts],
            "levels": [float(v) for v in self.levels],
        }

    @classmethod
    def from_dict(cls, d: Any, source: str | None = None, field: str = "grid") -> GridSpec:
        """Parse the JSON form; errors name ``source`` (a file) and the offending field."""
        if not isinstance(d, dict):
            raise InputError(source, "expected an object", field)
        for key in ("origin", "spacing", "counts"):
            if key not in d:
                raise InputError(source, "missing field", f"{field}.{key}")
        levels = d.get("levels", [50.0])
        _check_grid(d["origin"], d["spacing"], d["counts"], levels, source=source, field=field)
        return cls(
            origin=(float(d["origin"][0]), float(d["origin"][1])),
            spacing=(float(d["spacing"][0]), float(d["spacing"][1])),
            counts=(int(d["counts"][0]), int(d["counts"][1])),
            levels=tuple(float(v) for v in levels),
        )

    @classmethod
    def centred(
        cls, size: tuple[float, float], spacing: float, altitude: float | tuple[float, ...] = 50.0,
        centre: tuple[float, float] = (0.0, 0.0),
    ) -> GridSpec:
        """A grid covering ``size`` (metres along x, y) centred on ``centre`` at ``spacing``.

        ``GridSpec.centred((400, 400), 20)`` is the paper's 21 × 21 grid.
        """
        counts = tuple(int(math.floor(s / spacing + 1e-9)) + 1 for s in size)
        origin = tuple(c - (n - 1) * spacing / 2 for c, n in zip(centre, counts, strict=True))
        levels = (altitude,) if isinstance(altitude, (int, float)) else tuple(altitude)
        return cls(origin=origin, spacing=(spacing, spacing), counts=counts, levels=levels)  # type: ignore[arg-type]


def _axis_cell(x: float, x0: float, dx: float, n: int) -> tuple[int, float]:
    if n == 1:
        return 0, 0.0
    u = (x - x0) / dx
    if abs(u - round(u)) < 1e-9:  # a grid point (up to rounding of x0 + i·dx) blends itself alone
        u = float(round(u))
    i0 = int(min(max(math.floor(u), 0), n - 2))
    return i0, float(min(max(u - i0, 0.0), 1.0))


def _level_cell(z: float, levels: tuple[float, ...]) -> tuple[int, float]:
    if len(levels) == 1:
        return 0, 0.0
    k0 = int(np.clip(np.searchsorted(levels, z, side="right") - 1, 0, len(levels) - 2))
    f = (z - levels[k0]) / (levels[k0 + 1] - levels[k0])
    return k0, float(min(max(f, 0.0), 1.0))


def _check_grid(origin, spacing, counts, levels, source, field: str = "grid") -> None:
    def vec(name, v, n, kind):
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise InputError(source, f"expected {n} numbers, got {v!r}", f"{field}.{name}")
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise InputError(source, f"expected finite numbers, got {v!r}", f"{field}.{name}")
            if kind is int and (float(x) != int(x)):
                raise InputError(source, f"expected whole numbers, got {v!r}", f"{field}.{name}")

    vec("origin", origin, 2, float)
    vec("spacing", spacing, 2, float)
    vec("counts", counts, 2, int)
    if any(s <= 0 for s in spacing):
        raise InputError(source, f"spacing must be > 0, got {list(spacing)!r}", f"{field}.spacing")
    if any(c < 1 for c in counts):
        raise InputError(source, f"counts must be ≥ 1, got {list(counts)!r}", f"{field}.counts")
    if not isinstance(levels, (list, tuple)) or len(levels) < 1:
        raise InputError(source, "expected at least one altitude level", f"{field}.levels")
    vec("levels", levels, len(levels), float)
    if any(b <= a for a, b in itertools.pairwise(levels)):
        raise InputError(source, f"levels must increase strictly, got {list(levels)!r}", f"{field}.levels")
