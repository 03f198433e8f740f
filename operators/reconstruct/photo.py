"""Photometric pose refinement on the site-frame mesh (``--photo-align``).

The later steps texture the mesh from the captures, so what matters is that every capture,
projected onto the mesh, shows the same colour at the same surface point. Sparse SIFT points
(a few hundred on the tiny sites) and five targets leave each panorama a few tenths of a degree
off; the mesh's own relief and the 360° captures' oblique rays pin every pose far better when
*every* textured pixel votes (direct alignment, as in Zhou & Koltun's colour-map optimisation,
here with the geometry held fixed and the poses free).

Method:

1. **Surface points**: from each capture, rays through a regular subset of its pixels below the
   horizon (outside the vehicle mask), each through a random point of its pixel (a fixed seed: a point
   at a pixel centre reads that pixel exactly in its own capture, and any correction that moves it off
   averages neighbours, so the start would be a cusp of the cost), meet the mesh; the hits are kept where the capture shows
   texture (the gradient of its blurred, perceptually encoded luminance in the top share
   ``texture_share`` and above ``min_gradient``), nearer than ``max_range_m`` and not grazing
   (< ``max_incidence_deg`` from the surface normal).
2. **Visibility**: each point is seen by every capture whose sight line to it reaches it first
   (embree), outside that capture's mask and not grazing; points seen by fewer than 2 are dropped. (The
   second pass of step 5 also leaves out, for each capture, the points at a silhouette in its view.)
3. **Texture**: captures over their exposure (``exposure.csv``) are linear radiance; each is
   encoded as ``linear_to_srgb(k · luminance)`` (``k`` maps the median below the horizon to
   0.18), so 8-bit noise weighs about evenly from shadow to sunlit ground, and compared less its
   Gaussian blur of ``highpass_px`` (1 px). What differs smoothly from capture to capture (a glossy
   ground's sheen towards a low sun, 25–40 % brighter seen from one place than from another 40 m
   away on the `small` demo site; exposure) then does not pull the poses, and the centres can be fitted.
4. **Alternation** (coarse to fine, Gaussian blur σ = ``blur_px``): each point's value is the
   median of what its captures show; each panorama's rotation (a rotation vector in the site
   frame) and centre are then fitted to those values by robust least squares (soft-L1 at
   ``loss_scale``), with weak priors of ``prior_rotation_deg`` and ``prior_height_m`` around the pose it
   started from. Points at
   silhouettes (a crown against the ground) stay in: they carry the relief's parallax, and
   leaving them out made the rotations worse (docs/reconstruct.md).
5. **The centres**: each capture's whole centre is fitted with its rotation (``fit_position``; with
   ``fit_height`` alone only its height), relative to the others: their mean move is taken out after
   every round, so the common position stays the GCP fit's and the common height the mesh alignment's
   (fitted too, the common height and position made the centres worse: docs/reconstruct.md). Started from
   the true poses of tiny demo sites the centres drift by 0.08–0.09 m compared as texture, 0.10–0.12 m as
   colours, 0.2–0.3 m with the common position fitted too; over ten tiny seeds they end 27 % closer to
   the truth (median) than with the heights alone. Most of that drift is a common scale (the layout
   shrinks by 0.1 %, from the true poses of `small` as of tiny seed 0), and nearly all of the shrinking
   comes from points at silhouettes (a crown's edge: docs/reconstruct.md). So each capture's rays to the
   GCPs of the GCP fit weigh in its fit (``Anchor``, ``gcp_weight``), and after the fit a second pass
   fits the centres again, the rotations held, without the points at silhouettes (``silhouette_deg``):
   silhouettes carry the rotations, and `small`'s centres come out 0.164 → 0.098 m. The rotation all
   captures share still moves them: a common turn δ of
   cameras whose points already lie on the mesh is the bundle adjustment's tilt-shift valley, where each
   camera sits h·δ off sideways (h: its height above the ground). Each centre is turned with δ about the
   mesh point straight below it, which shifts it sideways by h·δ and keeps its height.
6. **Accepted only when it helps**: the robust photometric cost over all points at full
   resolution must fall, and no capture may turn by more than ``max_turn_deg`` (one that does
   matched something else than the mesh: it is named); otherwise the poses stay as they were
   and the report says why.

Nothing here reads ``truth/``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mrgrid.conventions import linear_to_srgb
from operators.reconstruct.photo_fit import (
    colours,
    common_rotation,
    cost,
    fit_one,
    moved,
    relative_moves,
    rotvec,
    rotvec_matrix,
)
from operators.reconstruct.photo_sampling import (
    blur,
    ground_below,
    highpass,
    luminance,
    surface_points,
    visibility,
)
from operators.reconstruct.photo_settings import Anchor, PhotoAlignSettings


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
    """Per panorama: ``rotation_deg``, ``shift_m`` (the centre's whole move) and ``height_m`` (signed) applied."""
    common_rotation_deg: float = 0.0
    """The rotation all captures shared (δ, the tilt-shift valley's), which also moved the centres."""
    centre_pass_observations: int = 0
    """The views of points away from silhouettes the centres were fitted again on (0: no second pass)."""

    def report(self) -> dict[str, Any]:
        rot = [c["rotation_deg"] for c in self.corrections.values()]
        return {"accepted": self.accepted, "why": self.why, "points": self.points,
                "observations": self.observations, "centre_pass_observations": self.centre_pass_observations,
                "cost_before": self.cost_before,
                "cost_after": self.cost_after, "common_rotation_deg": self.common_rotation_deg,
                "rotation_deg_median": float(np.median(rot)) if rot else 0.0,
                "rotation_deg_max": float(np.max(rot)) if rot else 0.0,
                "height_m_median_abs": float(np.median([abs(c["height_m"]) for c in self.corrections.values()]))
                if self.corrections else 0.0,
                "shift_m_median": float(np.median([c["shift_m"] for c in self.corrections.values()]))
                if self.corrections else 0.0, "corrections": self.corrections}


def _cycles(texture: list[np.ndarray], points: np.ndarray, vis: np.ndarray, r0: list[np.ndarray], c0: list[np.ndarray],
            pivot: list[np.ndarray], s: PhotoAlignSettings, anchors: list[Anchor | None],
            check: Callable[[], None] | None) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """(rotations, centres, the shared turn) after ``s.cycles`` of the alternation (module docstring, 4–5)."""
    rs, cs, turned = r0, c0, np.eye(3)
    for cycle in range(s.cycles):
        x = [np.zeros(s.parameters()) for _ in rs]
        for sigma in s.blur_px if cycle == 0 else s.blur_px[-1:]:
            levels = [blur(e, sigma) for e in texture]
            for _ in range(s.rounds):
                now = [rotvec_matrix(xi[:3]) @ r for xi, r in zip(x, rs, strict=True)]
                _, target = colours(levels, points, vis, now, [moved(c, xi) for xi, c in zip(x, cs, strict=True)])
                for i in range(len(rs)):
                    if check is not None:
                        check()
                    if vis[i].sum() >= s.min_points // 10:
                        x[i] = fit_one(levels[i], points[vis[i]], target[vis[i]], rs[i], cs[i], x[i], s, anchors[i])
                if s.parameters() > 3:
                    x = relative_moves(x)
        new = [rotvec_matrix(xi[:3]) @ r for xi, r in zip(x, rs, strict=True)]
        # the rotation every capture shares: turn each centre with it about the ground below it (docstring, 5)
        common = common_rotation([a @ b.T for a, b in zip(new, rs, strict=True)])
        cs = [moved(c, xi) for xi, c in zip(x, cs, strict=True)]
        rs, cs, turned = new, [g + common @ (c - g) for c, g in zip(cs, pivot, strict=True)], common @ turned
    return rs, cs, turned


def refine_photometric(names: list[str], rotations: list[np.ndarray], centres: list[np.ndarray],
                       lum: list[np.ndarray], valid: list[np.ndarray], mesh: Any,
                       settings: PhotoAlignSettings | None = None,
                       check: Callable[[], None] | None = None,
                       anchors: list[Anchor | None] | None = None) -> PhotoAlignResult:
    """Refine every panorama's rotation and height so the captures agree on the mesh (module docstring).

    ``lum``: (H, W) linear luminance of each capture over its exposure (``luminance``); ``valid``: (H, W) bool,
    False under the vehicle mask; ``rotations`` world_from_pano, ``centres`` in the mesh's frame.
    ``check`` is called between fits (cancellation); ``anchors``: each capture's GCP rays, or None.
    """
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    s = settings or PhotoAlignSettings()
    rays = RayMeshIntersector(mesh)
    ground = np.concatenate([x[x.shape[0] // 2:][ok[x.shape[0] // 2:]] for x, ok in zip(lum, valid, strict=True)])
    k = 0.18 / max(float(np.median(ground)) if len(ground) else 0.0, 1e-6)
    enc = [linear_to_srgb(np.clip(x * k, 0.0, 1.0)).astype(np.float32) for x in lum]
    r0 = [np.asarray(r, float) for r in rotations]
    c0 = [np.asarray(c, float) for c in centres]
    points = surface_points(enc, valid, r0, c0, mesh, rays, s)
    vis = visibility(points, valid, r0, c0, mesh, rays, s) if len(points) else np.zeros((len(r0), 0), bool)
    seen = vis.sum(0) >= 2
    points, vis = points[seen], vis[:, seen]
    texture = [highpass(e, s.highpass_px) for e in enc]
    before = cost(texture, points, vis, r0, c0, s.loss_scale)

    def kept(why: str, after: float) -> PhotoAlignResult:
        return PhotoAlignResult(dict(zip(names, r0, strict=True)), dict(zip(names, c0, strict=True)), False, why,
                                len(points), int(vis.sum()), before, after,
                                {n: {"rotation_deg": 0.0, "shift_m": 0.0, "height_m": 0.0} for n in names})

    if len(points) < s.min_points:
        return kept(f"only {len(points)} textured surface points are seen by 2 captures (< {s.min_points})", before)
    anchors = anchors or [None] * len(r0)
    rs, cs, turned = _cycles(texture, points, vis, r0, c0, ground_below(c0, rays), s, anchors, check)
    clear = 0
    if s.silhouette_deg > 0 and s.parameters() > 3:
        rs, cs, clear = _centres_again(texture, points, vis, valid, rs, cs, mesh, rays, s, anchors, check)
    rs, cs = _quantised(rs, cs, r0, c0)
    after = cost(texture, points, vis, rs, cs, s.loss_scale)
    if not after < before:
        return kept(f"the captures agreed no better ({after:.3g} against {before:.3g})", after)
    corr = {n: {"rotation_deg": float(np.degrees(np.linalg.norm(rotvec(a @ b.T)))), "shift_m": float(np.linalg.norm(c - q)),
                "height_m": float(c[2] - q[2])}
            for n, a, b, c, q in zip(names, rs, r0, cs, c0, strict=True)}
    far = [n for n, c in corr.items() if c["rotation_deg"] > s.max_turn_deg]
    if far:
        return kept(f"{', '.join(far)} would turn by more than {s.max_turn_deg:g}° "
                    f"({max(corr[n]['rotation_deg'] for n in far):.2f}°): the captures do not match the mesh", after)
    return PhotoAlignResult(dict(zip(names, rs, strict=True)), dict(zip(names, cs, strict=True)), True,
                            "the captures agree better on the mesh", len(points), int(vis.sum()), before, after, corr,
                            float(np.degrees(np.linalg.norm(rotvec(turned)))), clear)


def _centres_again(texture: list[np.ndarray], points: np.ndarray, vis: np.ndarray, valid: list[np.ndarray],
                   rs: list[np.ndarray], cs: list[np.ndarray], mesh: Any, rays: Any, s: PhotoAlignSettings,
                   anchors: list[Anchor | None],
                   check: Callable[[], None] | None) -> tuple[list[np.ndarray], list[np.ndarray], int]:
    """The centres fitted again, the rotations held, without the points at silhouettes (``silhouette_deg``),
    and the observations that took part (0: too few points away from silhouettes, nothing done)."""
    second = replace(s, fit_rotation=False, blur_px=(0.0,), cycles=1, rounds=s.centre_rounds)
    clear = visibility(points, valid, rs, cs, mesh, rays, second, s.silhouette_deg) & vis
    keep = clear.sum(0) >= 2
    if keep.sum() < s.min_points:
        return rs, cs, 0
    out_r, out_c, _ = _cycles(texture, points[keep], clear[:, keep], rs, cs, [np.asarray(c) for c in cs], second,
                              anchors, check)
    return out_r, out_c, int(clear[:, keep].sum())


def _quantised(rs: list[np.ndarray], cs: list[np.ndarray], r0: list[np.ndarray],
               c0: list[np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each correction rounded (1e-10 rad, 1e-8 m): runs in two processes differ by about 1e-15 in the last
    digits (library code whose sums follow memory alignment), and poses.json must come out byte-identical."""
    turns = [np.round(rotvec(a @ b.T), 10) for a, b in zip(rs, r0, strict=True)]
    return ([rotvec_matrix(t) @ b for t, b in zip(turns, r0, strict=True)],
            [b + np.round(a - b, 8) for a, b in zip(cs, c0, strict=True)])


__all__ = ["Anchor", "PhotoAlignResult", "PhotoAlignSettings", "luminance", "refine_photometric"]
