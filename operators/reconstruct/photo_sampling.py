"""What the photometric refinement (``photo.py``) samples: the captures' pixels, the mesh points they
see and which captures see each (embree), in the ``mrgrid.conventions`` equirect mapping."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.conventions import dirs_from_equirect_px, equirect_px_from_dirs
from mrgrid.conventions.colour import LUMA

if TYPE_CHECKING:
    from operators.reconstruct.photo_settings import PhotoAlignSettings


def blur(img: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return img
    import cv2

    pad = int(math.ceil(3 * sigma)) + 1
    wrapped = np.pad(img, ((0, 0), (pad, pad)), mode="wrap")  # the seam is not an edge
    return cv2.GaussianBlur(wrapped, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)[:, pad:-pad]


def highpass(img: np.ndarray, sigma: float) -> np.ndarray:
    """``img`` less its Gaussian blur of σ ``sigma`` px (``img`` itself when ``sigma`` ≤ 0): the texture, without
    what varies smoothly between captures (exposure, a glossy ground's sheen towards a low sun)."""
    return img - blur(img, sigma) if sigma > 0 else img


def cast(rays: Any, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(locations, ray indices, triangles) of the first hits, in ray order: embree returns them in the
    order its threads finish, and a different order would pick different points at ties (not reproducible)."""
    loc, ray, tri = rays.intersects_location(origins, dirs, multiple_hits=False)
    order = np.argsort(ray, kind="stable")
    return loc[order], ray[order], tri[order]


def luminance(linear_rgb: np.ndarray) -> np.ndarray:
    """(H, W) float32 Rec.709 luminance of linear RGB (what the refinement compares)."""
    return np.asarray(linear_rgb, np.float32) @ LUMA.astype(np.float32)


def surface_points(images: list[np.ndarray], valid: list[np.ndarray], rotations: list[np.ndarray],
                    centres: list[np.ndarray], mesh: Any, rays: Any, s: PhotoAlignSettings) -> np.ndarray:
    """(N, 3) textured mesh points found from every capture's pixels (module docstring, step 1)."""
    h, w = images[0].shape
    step = s.pixel_stride or max(2, w // 512)
    ys, xs = np.mgrid[h // 2:h:step, 0:w:step]
    px = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], -1).astype(float)
    offsets = np.random.default_rng(0).uniform(-0.5, 0.5, (len(images), *px.shape)) if s.subpixel_jitter else None
    pts, score = [], []
    cos_max = math.cos(math.radians(s.max_incidence_deg))
    for i, (img, ok, r, c) in enumerate(zip(images, valid, rotations, centres, strict=True)):
        d = dirs_from_equirect_px(px if offsets is None else px + offsets[i], w, h) @ r.T
        loc, ray, tri = cast(rays, np.tile(c, (len(d), 1)), d)
        if not len(loc):
            continue
        dist = np.linalg.norm(loc - c, axis=1)
        facing = np.abs(np.einsum("ij,ij->i", mesh.face_normals[tri], d[ray])) >= cos_max
        keep = ok[px[:, 1].astype(int), px[:, 0].astype(int)]
        near = (dist <= s.max_range_m) & facing & keep[ray]
        gy, gx = np.gradient(blur(img, 1.0))
        g = np.hypot(gx, gy)
        sel_px = px[ray[near]]
        pts.append(loc[near])
        score.append(g[sel_px[:, 1].astype(int), sel_px[:, 0].astype(int)])
    if not pts:
        return np.zeros((0, 3))
    pts_a, score_a = np.concatenate(pts), np.concatenate(score)
    n = min(s.max_points, int(len(pts_a) * s.texture_share))
    order = np.argsort(-score_a, kind="stable")[:n]
    return pts_a[order[score_a[order] > s.min_gradient]]


def visibility(points: np.ndarray, valid: list[np.ndarray], rotations: list[np.ndarray], centres: list[np.ndarray],
                mesh: Any, rays: Any, s: PhotoAlignSettings, silhouette_deg: float = 0.0) -> np.ndarray:
    """(cameras, N) bool: capture i sees point k (module docstring, step 2); with ``silhouette_deg``, not where
    k lies at a silhouette in its view (``near_depth_edge``)."""
    h, w = valid[0].shape
    vis = np.zeros((len(centres), len(points)), bool)
    cos_max = math.cos(math.radians(s.max_incidence_deg))
    for i, (ok, r, c) in enumerate(zip(valid, rotations, centres, strict=True)):
        to = points - c
        dist = np.linalg.norm(to, axis=1)
        d = to / dist[:, None]
        loc, ray, tri = cast(rays, np.tile(c, (len(d), 1)), d)
        hit = np.full(len(points), np.inf)
        hit[ray] = np.linalg.norm(loc - c, axis=1)
        facing = np.zeros(len(points), bool)
        facing[ray] = np.abs(np.einsum("ij,ij->i", mesh.face_normals[tri], d[ray])) >= cos_max
        reach = np.abs(hit - dist) <= 0.05 + 0.002 * dist
        px = equirect_px_from_dirs(to @ r, w, h)  # rows · R = Rᵀ · (X − C)
        inside = ok[np.clip(px[:, 1].astype(int), 0, h - 1), np.clip(px[:, 0].astype(int), 0, w - 1)]
        vis[i] = reach & facing & inside & (dist <= s.max_range_m)
        if silhouette_deg > 0 and vis[i].any():
            vis[i, vis[i]] = ~near_depth_edge(rays, c, d[vis[i]], dist[vis[i]], math.radians(silhouette_deg))
    return vis


#: A neighbouring ray's depth differing by more than this share marks a depth edge (``near_depth_edge``).
DEPTH_EDGE_SHARE = 0.03


def near_depth_edge(rays: Any, centre: np.ndarray, dirs: np.ndarray, dist: np.ndarray, angle: float) -> np.ndarray:
    """(n,) bool: a ray ``angle`` radians beside each of ``dirs`` (four ways) meets the mesh more than
    ``DEPTH_EDGE_SHARE`` nearer or farther than ``dist`` (or misses it): the point lies at a silhouette there."""
    side = np.cross(dirs, [0.0, 0.0, 1.0])
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    up = np.cross(dirs, side)
    edge = np.zeros(len(dirs), bool)
    for off in (side, -side, up, -up):
        d = dirs + angle * off
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        loc, ray, _ = cast(rays, np.tile(centre, (len(d), 1)), d)
        hit = np.full(len(d), np.inf)
        hit[ray] = np.linalg.norm(loc - centre, axis=1)
        edge |= np.abs(hit - dist) > DEPTH_EDGE_SHARE * dist
    return edge


def ground_below(centres: list[np.ndarray], rays: Any) -> list[np.ndarray]:
    """The mesh point straight below each camera (the camera itself where the mesh is not below it)."""
    c = np.array(centres)
    loc, ray, _ = cast(rays, c, np.tile([0.0, 0.0, -1.0], (len(c), 1)))
    out = [np.array(x) for x in c]
    for i, p in zip(ray, loc, strict=True):
        out[i] = p
    return out
