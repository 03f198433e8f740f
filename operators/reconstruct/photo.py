"""Photometric pose refinement on the site-frame mesh (``--photo-align``).

The later steps texture the mesh from the captures, so what matters is that every capture,
projected onto the mesh, shows the same colour at the same surface point. Sparse SIFT points
(a few hundred on the tiny sites) and five targets leave each panorama a few tenths of a degree
off; the mesh's own relief and the 360° captures' oblique rays pin every pose far better when
*every* textured pixel votes (direct alignment, as in Zhou & Koltun's colour-map optimisation,
here with the geometry held fixed and the poses free).

Method:

1. **Surface points**: from each capture, rays through a regular subset of its pixels below the
   horizon (outside the vehicle mask) meet the mesh; the hits are kept where the capture shows
   texture (the gradient of its blurred, perceptually encoded luminance in the top share
   ``texture_share`` and above ``min_gradient``), nearer than ``max_range_m`` and not grazing
   (< ``max_incidence_deg`` from the surface normal).
2. **Visibility**: each point is seen by every capture whose sight line to it reaches it first
   (embree), outside that capture's mask and not grazing; points seen by fewer than 2 are dropped.
3. **Colour**: captures over their exposure (``exposure.csv``) are linear radiance; each is
   compared as ``linear_to_srgb(k · luminance)`` (``k`` maps the median below the horizon to
   0.18), so 8-bit noise weighs about evenly from shadow to sunlit ground.
4. **Alternation** (coarse to fine, Gaussian blur σ = ``blur_px``): each point's colour is the
   median of what its captures show; each panorama's rotation (a rotation vector in the site
   frame) is then fitted to those colours by robust least squares (soft-L1 at ``loss_scale``),
   with a weak prior of ``prior_rotation_deg`` around the rotation it started from. Points at
   silhouettes (a crown against the ground) stay in: they carry the relief's parallax, and
   leaving them out made the rotations worse (docs/reconstruct.md).
5. **The centres**: fitted photometrically too, the centres drift (from the true poses, by
   0.3 m on the tiny site) while the rotations improve: with the ground 50–100 m away a shift
   and a turn look alike. So each centre keeps its place in the SfM shape, but the rotation all
   captures share moves it: a common turn δ of cameras whose points already lie on the mesh is
   the bundle adjustment's tilt-shift valley, where each camera sits h·δ off sideways (h: its
   height above the ground). Each centre is turned with δ about the mesh point straight below
   it, which shifts it sideways by h·δ and keeps its height.
6. **Accepted only when it helps**: the robust photometric cost over all points at full
   resolution must fall, and no capture may turn by more than ``max_turn_deg`` (one that does
   matched something else than the mesh: it is named); otherwise the poses stay as they were
   and the report says why.

Nothing here reads ``truth/``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mrgrid.conventions import dirs_from_equirect_px, equirect_px_from_dirs, linear_to_srgb


@dataclass(frozen=True)
class PhotoAlignSettings:
    """How the photometric refinement samples and solves (``ReconstructOptions.photo_*`` map onto it)."""

    pixel_stride: int | None = None
    """Every how many capture pixels (both axes) a ray is cast to find surface points; None = width / 512,
    at least 2."""
    max_points: int = 40000
    """At most this many surface points (the most textured are kept)."""
    texture_share: float = 0.4
    """The share of the hits with the strongest image gradient kept as points."""
    min_gradient: float = 1 / 255
    """A hit is textured only where the encoded luminance changes by more than this a pixel (one 8-bit step)."""
    max_range_m: float = 400.0
    """Points farther than this from the capture that found them are not used (grazing, coarse)."""
    max_incidence_deg: float = 80.0
    """A capture sees a point only where its ray is within this of the surface normal."""
    blur_px: tuple[float, ...] = (1.5, 0.75, 0.0)
    """The coarse-to-fine levels: Gaussian blur σ of the captures in pixels."""
    rounds: int = 3
    """Alternations of (point colours, rotation fits) per level."""
    cycles: int = 2
    """Times the rotations are fitted and the centres turned with their shared part (later ones at full resolution)."""
    loss_scale: float = 0.02
    """Soft-L1 scale of a colour residual (encoded luminance, 0–1)."""
    prior_rotation_deg: float = 0.5
    """σ of the prior that holds each rotation near its start."""
    max_turn_deg: float = 1.0
    """A capture turned further than this means the refinement matched something wrongly (the GCP and mesh fits
    leave tenths of a degree): nothing is kept, and the report names the capture."""
    min_points: int = 200
    """Fewer surface points seen by 2 captures than this: nothing is refined (a capture needs a tenth of it)."""


@dataclass
class PhotoAlignResult:
    """What ``refine_photometric`` did."""

    rotations: dict[str, np.ndarray]
    """world_from_pano after the refinement (the input's where not accepted)."""
    centres: dict[str, np.ndarray]
    accepted: bool
    why: str
    points: int
    observations: int
    cost_before: float
    """Mean robust cost per observation at full resolution, before."""
    cost_after: float
    corrections: dict[str, dict[str, float]] = field(default_factory=dict)
    """Per panorama: ``rotation_deg`` and ``shift_m`` applied."""
    common_rotation_deg: float = 0.0
    """The rotation all captures shared (δ, the tilt-shift valley's), which also moved the centres."""

    def report(self) -> dict[str, Any]:
        rot = [c["rotation_deg"] for c in self.corrections.values()]
        return {"accepted": self.accepted, "why": self.why, "points": self.points,
                "observations": self.observations, "cost_before": self.cost_before,
                "cost_after": self.cost_after, "common_rotation_deg": self.common_rotation_deg,
                "rotation_deg_median": float(np.median(rot)) if rot else 0.0,
                "rotation_deg_max": float(np.max(rot)) if rot else 0.0, "corrections": self.corrections}


# ------------------------------------------------------------------ helpers
def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(w).as_matrix()


def _rotvec(m: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(m).as_rotvec()


def _blur(img: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return img
    import cv2

    pad = int(math.ceil(3 * sigma)) + 1
    wrapped = np.pad(img, ((0, 0), (pad, pad)), mode="wrap")  # the seam is not an edge
    return cv2.GaussianBlur(wrapped, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)[:, pad:-pad]


def _sample(img: np.ndarray, px: np.ndarray) -> np.ndarray:
    """Bilinear lookup of (H, W) ``img`` at continuous pixel coordinates (N, 2), wrapping in x."""
    h, w = img.shape
    x = px[:, 0] - 0.5
    y = np.clip(px[:, 1] - 0.5, 0.0, h - 1.0)
    x0 = np.floor(x).astype(np.int64)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
    fx, fy = x - x0, y - y0
    x0 %= w
    x1 = (x0 + 1) % w
    top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    bot = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x1] * fx
    return top * (1 - fy) + bot * fy


def _project(points: np.ndarray, rotation: np.ndarray, centre: np.ndarray, w: int, h: int) -> np.ndarray:
    return equirect_px_from_dirs((points - centre) @ rotation, w, h)  # rows · R = Rᵀ · (X − C)


def luminance(linear_rgb: np.ndarray) -> np.ndarray:
    """(H, W) float32 Rec.709 luminance of linear RGB (what the refinement compares)."""
    return np.asarray(linear_rgb, np.float32) @ np.array([0.2126, 0.7152, 0.0722], np.float32)


# ------------------------------------------------------------------ points
def _surface_points(images: list[np.ndarray], valid: list[np.ndarray], rotations: list[np.ndarray],
                    centres: list[np.ndarray], mesh: Any, rays: Any, s: PhotoAlignSettings) -> np.ndarray:
    """(N, 3) textured mesh points found from every capture's pixels (module docstring, step 1)."""
    h, w = images[0].shape
    step = s.pixel_stride or max(2, w // 512)
    ys, xs = np.mgrid[h // 2:h:step, 0:w:step]
    px = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], -1).astype(float)
    cam_dirs = dirs_from_equirect_px(px, w, h)
    pts, score = [], []
    cos_max = math.cos(math.radians(s.max_incidence_deg))
    for img, ok, r, c in zip(images, valid, rotations, centres, strict=True):
        d = cam_dirs @ r.T
        loc, ray, tri = rays.intersects_location(np.tile(c, (len(d), 1)), d, multiple_hits=False)
        if not len(loc):
            continue
        dist = np.linalg.norm(loc - c, axis=1)
        facing = np.abs(np.einsum("ij,ij->i", mesh.face_normals[tri], d[ray])) >= cos_max
        keep = ok[px[:, 1].astype(int), px[:, 0].astype(int)]
        near = (dist <= s.max_range_m) & facing & keep[ray]
        gy, gx = np.gradient(_blur(img, 1.0))
        g = np.hypot(gx, gy)
        sel_px = px[ray[near]]
        pts.append(loc[near])
        score.append(g[sel_px[:, 1].astype(int), sel_px[:, 0].astype(int)])
    if not pts:
        return np.zeros((0, 3))
    pts_a, score_a = np.concatenate(pts), np.concatenate(score)
    n = min(s.max_points, int(len(pts_a) * s.texture_share))
    order = np.argsort(-score_a)[:n]
    return pts_a[order[score_a[order] > s.min_gradient]]


def _visibility(points: np.ndarray, valid: list[np.ndarray], rotations: list[np.ndarray], centres: list[np.ndarray],
                mesh: Any, rays: Any, s: PhotoAlignSettings) -> np.ndarray:
    """(cameras, N) bool: capture i sees point k (module docstring, step 2)."""
    h, w = valid[0].shape
    vis = np.zeros((len(centres), len(points)), bool)
    cos_max = math.cos(math.radians(s.max_incidence_deg))
    for i, (ok, r, c) in enumerate(zip(valid, rotations, centres, strict=True)):
        to = points - c
        dist = np.linalg.norm(to, axis=1)
        d = to / dist[:, None]
        loc, ray, tri = rays.intersects_location(np.tile(c, (len(d), 1)), d, multiple_hits=False)
        hit = np.full(len(points), np.inf)
        hit[ray] = np.linalg.norm(loc - c, axis=1)
        facing = np.zeros(len(points), bool)
        facing[ray] = np.abs(np.einsum("ij,ij->i", mesh.face_normals[tri], d[ray])) >= cos_max
        reach = np.abs(hit - dist) <= 0.05 + 0.002 * dist
        px = _project(points, r, c, w, h)
        inside = ok[np.clip(px[:, 1].astype(int), 0, h - 1), np.clip(px[:, 0].astype(int), 0, w - 1)]
        vis[i] = reach & facing & inside & (dist <= s.max_range_m)
    return vis


# ------------------------------------------------------------------ solve
def _robust(r: np.ndarray, scale: float) -> np.ndarray:
    z = (r / scale) ** 2
    return 2 * scale**2 * (np.sqrt(1 + z) - 1)  # scipy's soft_l1 ρ, in residual units²


def _colours(levels: list[np.ndarray], points: np.ndarray, vis: np.ndarray, rotations: list[np.ndarray],
             centres: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(cameras, N) sampled values (NaN where not seen) and (N,) their median per point."""
    h, w = levels[0].shape
    vals = np.full(vis.shape, np.nan)
    for i, (img, r, c) in enumerate(zip(levels, rotations, centres, strict=True)):
        k = vis[i]
        vals[i, k] = _sample(img, _project(points[k], r, c, w, h))
    return vals, np.nanmedian(vals, axis=0)


def _cost(levels: list[np.ndarray], points: np.ndarray, vis: np.ndarray, rotations: list[np.ndarray],
          centres: list[np.ndarray], scale: float) -> float:
    vals, med = _colours(levels, points, vis, rotations, centres)
    r = (vals - med[None])[vis]
    return float(_robust(r, scale).mean()) if len(r) else 0.0


def _fit_one(img: np.ndarray, points: np.ndarray, target: np.ndarray, r0: np.ndarray, c0: np.ndarray,
             x0: np.ndarray, s: PhotoAlignSettings) -> np.ndarray:
    """The rotation vector (site frame) that best brings one capture's view of ``points`` to ``target``."""
    from scipy.optimize import least_squares

    h, w = img.shape
    sr = math.radians(s.prior_rotation_deg)

    def fun(x: np.ndarray) -> np.ndarray:
        val = _sample(img, _project(points, _rotvec_matrix(x) @ r0, c0, w, h))
        return np.concatenate([val - target, x / sr * s.loss_scale])

    return least_squares(fun, x0, loss="soft_l1", f_scale=s.loss_scale, x_scale=np.full(3, sr),
                         diff_step=1e-4, max_nfev=30).x


def _common_rotation(corrections: list[np.ndarray]) -> np.ndarray:
    return Rotation.from_matrix(np.array(corrections)).mean().as_matrix()


def refine_photometric(names: list[str], rotations: list[np.ndarray], centres: list[np.ndarray],
                       lum: list[np.ndarray], valid: list[np.ndarray], mesh: Any,
                       settings: PhotoAlignSettings | None = None,
                       check: Callable[[], None] | None = None) -> PhotoAlignResult:
    """Refine every panorama's rotation so the captures agree on the mesh (module docstring).

    ``lum``: (H, W) linear luminance of each capture over its exposure (``luminance``); ``valid``: (H, W) bool,
    False under the vehicle mask; ``rotations`` world_from_pano, ``centres`` in the mesh's frame.
    ``check`` is called between fits (cancellation).
    """
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    s = settings or PhotoAlignSettings()
    rays = RayMeshIntersector(mesh)
    ground = np.concatenate([x[x.shape[0] // 2:][ok[x.shape[0] // 2:]] for x, ok in zip(lum, valid, strict=True)])
    k = 0.18 / max(float(np.median(ground)) if len(ground) else 0.0, 1e-6)
    enc = [linear_to_srgb(np.clip(x * k, 0.0, 1.0)).astype(np.float32) for x in lum]
    r0 = [np.asarray(r, float) for r in rotations]
    c0 = [np.asarray(c, float) for c in centres]
    points = _surface_points(enc, valid, r0, c0, mesh, rays, s)
    vis = _visibility(points, valid, r0, c0, mesh, rays, s) if len(points) else np.zeros((len(r0), 0), bool)
    seen = vis.sum(0) >= 2
    points, vis = points[seen], vis[:, seen]
    before = _cost(enc, points, vis, r0, c0, s.loss_scale)

    def kept(why: str, after: float) -> PhotoAlignResult:
        return PhotoAlignResult(dict(zip(names, r0, strict=True)), dict(zip(names, c0, strict=True)), False, why,
                                len(points), int(vis.sum()), before, after,
                                {n: {"rotation_deg": 0.0, "shift_m": 0.0} for n in names})

    if len(points) < s.min_points:
        return kept(f"only {len(points)} textured surface points are seen by 2 captures (< {s.min_points})", before)
    pivot = _ground_below(c0, rays)
    rs, cs, turned = r0, c0, np.eye(3)
    for cycle in range(s.cycles):
        x = [np.zeros(3) for _ in names]
        for sigma in s.blur_px if cycle == 0 else s.blur_px[-1:]:
            levels = [_blur(e, sigma) for e in enc]
            for _ in range(s.rounds):
                now = [_rotvec_matrix(xi) @ r for xi, r in zip(x, rs, strict=True)]
                _, target = _colours(levels, points, vis, now, cs)
                for i in range(len(names)):
                    if check is not None:
                        check()
                    if vis[i].sum() >= s.min_points // 10:
                        x[i] = _fit_one(levels[i], points[vis[i]], target[vis[i]], rs[i], cs[i], x[i], s)
        new = [_rotvec_matrix(xi) @ r for xi, r in zip(x, rs, strict=True)]
        # the rotation every capture shares: turn each centre with it about the ground below it (docstring, 5)
        common = _common_rotation([a @ b.T for a, b in zip(new, rs, strict=True)])
        rs, cs, turned = new, [g + common @ (c - g) for c, g in zip(cs, pivot, strict=True)], common @ turned
    after = _cost(enc, points, vis, rs, cs, s.loss_scale)
    if not after < before:
        return kept(f"the captures agreed no better ({after:.3g} against {before:.3g})", after)
    corr = {n: {"rotation_deg": float(np.degrees(np.linalg.norm(_rotvec(a @ b.T)))), "shift_m": float(np.linalg.norm(c - q))}
            for n, a, b, c, q in zip(names, rs, r0, cs, c0, strict=True)}
    far = [n for n, c in corr.items() if c["rotation_deg"] > s.max_turn_deg]
    if far:
        return kept(f"{', '.join(far)} would turn by more than {s.max_turn_deg:g}° "
                    f"({max(corr[n]['rotation_deg'] for n in far):.2f}°): the captures do not match the mesh", after)
    return PhotoAlignResult(dict(zip(names, rs, strict=True)), dict(zip(names, cs, strict=True)), True,
                            "the captures agree better on the mesh", len(points), int(vis.sum()), before, after, corr,
                            float(np.degrees(np.linalg.norm(_rotvec(turned)))))


def _ground_below(centres: list[np.ndarray], rays: Any) -> list[np.ndarray]:
    """The mesh point straight below each camera (the camera itself where the mesh is not below it)."""
    c = np.array(centres)
    loc, ray, _ = rays.intersects_location(c, np.tile([0.0, 0.0, -1.0], (len(c), 1)), multiple_hits=False)
    out = [np.array(x) for x in c]
    for i, p in zip(ray, loc, strict=True):
        out[i] = p
    return out


__all__ = ["PhotoAlignResult", "PhotoAlignSettings", "luminance", "refine_photometric"]
