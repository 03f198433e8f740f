"""The light that reaches a surface point for the sun estimate (``operators.complete_sky.sun``): the
completed sky with the real mesh's visibility, and one interreflection read from a capture."""

from __future__ import annotations

from typing import Any

import numpy as np

from mrgrid.conventions import skyimg_dirs

#: Sky directions sampled per point for E_sky (Fibonacci upper hemisphere).
SKY_RAYS = 256
#: Offset of secondary rays off the surface, metres.
EPS_M = 0.05


def hemisphere(n: int) -> np.ndarray:
    """(n, 3) unit directions spread evenly over the upper hemisphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - k / n
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


class SkyLight:
    """E_sky(X, n) with visibility, from the completed sky image (``mrgrid.conventions.skyimg``)."""

    def __init__(self, sky_image: np.ndarray, max_zenith: float, intersector: Any):
        """Each of the ``SKY_RAYS`` directions carries the mean radiance of its cell (the sky pixels
        nearer to it than to any other direction) and the cell's solid angle: the unoccluded
        E_sky is the image's own integral, whatever the number of rays (point samples were not: a
        bright aureole counted or missed by the nearest ray moved the estimate by several per cent)."""
        from scipy.spatial import cKDTree

        self.dirs = hemisphere(SKY_RAYS)
        size = sky_image.shape[0]
        pix, valid = skyimg_dirs(size, max_zenith)
        up = valid & (pix[..., 2] >= 0)
        cell = cKDTree(self.dirs).query(pix[up])[1]
        count = np.bincount(cell, minlength=SKY_RAYS).astype(np.float64)
        total = np.stack([np.bincount(cell, sky_image[..., c][up].astype(np.float64), SKY_RAYS) for c in range(3)], -1)
        self.radiance = total / np.maximum(count, 1.0)[:, None]  # (M, 3); a cell without pixels weighs 0
        self.d_omega = count * (2.0 * np.pi / count.sum())  # (M,) sr: the pixels share the hemisphere
        self.rays = intersector

    def irradiance(self, x: np.ndarray, n: np.ndarray, bounce: Bounce | None = None) -> np.ndarray:
        """(P, 3) E_sky at points ``x`` (P, 3) with normals ``n``; with ``bounce``, a blocked
        direction adds the radiance of the surface that blocks it (one interreflection)."""
        p, m = len(x), len(self.dirs)
        origins = np.repeat(x + EPS_M * n, m, axis=0)
        dirs = np.tile(self.dirs, (p, 1))
        cos = np.clip(n @ self.dirs.T, 0.0, None)
        if bounce is None:
            blocked = self.rays.intersects_any(origins, dirs).reshape(p, m)
            return (cos * self.d_omega * ~blocked) @ self.radiance
        loc, ray, _ = self.rays.intersects_location(origins, dirs, multiple_hits=False)
        radiance = np.repeat(self.radiance[None], p, axis=0).reshape(p * m, 3)
        radiance[ray] = bounce.radiance(loc)
        return np.einsum("pm,pmc->pc", cos * self.d_omega, radiance.reshape(p, m, 3))


class Bounce:
    """The radiance that surface points send back, read from one capture (Lambertian: the same
    towards every direction); a point the capture does not see, or sees masked or clipped, takes
    the median of those it does."""

    def __init__(self, intersector: Any, image: np.ndarray, keep: np.ndarray, centre: np.ndarray,
                 world_from_pano: np.ndarray):
        self.rays, self.image, self.keep = intersector, image, keep
        self.centre, self.world_from_pano = np.asarray(centre, float), np.asarray(world_from_pano, float)

    def radiance(self, points: np.ndarray) -> np.ndarray:
        from mrgrid.conventions import equirect_px_from_dirs

        out = np.zeros((len(points), 3))
        if not len(points):
            return out
        d = points - self.centre
        dist = np.linalg.norm(d, axis=1)
        d /= dist[:, None]
        h, w = self.image.shape[:2]
        px = equirect_px_from_dirs(d @ self.world_from_pano, w, h)
        c = np.clip(px[:, 0].astype(int), 0, w - 1)
        r = np.clip(px[:, 1].astype(int), 0, h - 1)
        first, ray, _ = self.rays.intersects_location(np.tile(self.centre, (len(d), 1)), d, multiple_hits=False)
        seen = np.zeros(len(d), bool)
        seen[ray] = np.linalg.norm(first - self.centre, axis=1) >= dist[ray] * 0.98 - 0.2
        seen &= self.keep[r, c]
        out[seen] = self.image[r[seen], c[seen]]
        if seen.any():
            out[~seen] = np.median(out[seen], axis=0)
        return out
