"""Ground control points of the demo site: survey targets on the ground, their survey and clicks (no bpy).

A surveyor lays ``n_gcps`` flat square targets (``gcp_marker_m`` wide, a 2 × 2
black-and-white checker whose centre is the control point) on the ground before the
flight, measures them with RTK GNSS (``gcp_sigma_m``, 2 cm), and after the flight an
operator clicks each target's centre in every capture where it can be seen (as in
Metashape). Here:

* **placement** (``plan_gcps``): the corners of the flight footprint pulled in to 70 %
  and its centre (then more points on a ring), each jittered by N(0, 3 m) and moved to
  the nearest spot free of trees, buildings, the pond and the gate; the target lies on
  the terrain surface (``TARGET_LIFT_M`` above it, following the slope);
* **survey** (``gcp.csv``): true centre + N(0, ``gcp_sigma_m``) per axis, ENU → WGS84
  by the same PROJ pipeline as the GPS;
* **clicks** (``gcp_observations.csv``, ``observations``): the true projection of the
  centre through the truth pose with ``mrgrid.conventions``' equirect mapping, plus
  N(0, ``gcp_click_sigma_px``) per axis, kept only where the target is not hidden by
  the vehicle (mask) and the line of sight to it crosses no triangle of the truth mesh.

Pixel coordinates: x right from the image's left edge, y down from its top edge, pixel
(col c, row r) covering [c, c + 1) × [r, r + 1) (``mrgrid.conventions.equirect``).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from mrgrid.conventions import equirect_px_from_dirs

from .options import DemoSiteOptions
from .terrain import GATE_XY, SiteLayout

#: The target lies this far above the terrain function (the terrain mesh is within ~1 mm of it there).
TARGET_LIFT_M = 0.04
#: Lines of sight start this far above the target's centre (so the target itself is never "in the way").
SIGHT_START_M = 0.3
#: Clearance of a target from tree crowns, buildings, the pond and the gate, metres.
CLEARANCE_M = 3.0
#: How the placement searches for a free spot: rings of these radii (m) around the nominal point.
_SEARCH_RADII = np.arange(0.0, 30.1, 2.0)


@dataclass(frozen=True)
class Gcps:
    """The targets: true and surveyed positions."""

    names: tuple[str, ...]
    """GCP1, GCP2, …"""
    true_enu: np.ndarray
    """(n, 3) true target centres, site ENU metres."""
    survey_enu: np.ndarray
    """(n, 3) surveyed positions (true + noise), site ENU."""
    survey_wgs84: np.ndarray
    """(n, 3) the survey as latitude°, longitude°, ellipsoidal height m."""


def nominal_xy(centres_xy: np.ndarray, n: int) -> np.ndarray:
    """(n, 2) nominal positions: centre and the 4 corners of the flight footprint at 70 %, then a ring."""
    lo, hi = centres_xy.min(0), centres_xy.max(0)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    pts = [mid] + [mid + 0.7 * half * np.array(s) for s in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    k = max(n - 5, 0)
    for i in range(k):  # more targets: a ring at 45 % between the others
        a = 2 * np.pi * (i + 0.5) / k
        pts.append(mid + 0.45 * half * np.array([np.cos(a), np.sin(a)]))
    return np.array(pts[:n], float).reshape(-1, 2)


def _free(layout: SiteLayout, x: float, y: float, half: float) -> bool:
    r = half * np.sqrt(2) + CLEARANCE_M
    if layout.in_pond(np.array([x]), np.array([y]), grow=r)[0]:
        return False
    for b in layout.buildings:
        if abs(x - b.x) < b.w / 2 + r and abs(y - b.y) < b.d / 2 + r:
            return False
    gx, gy = GATE_XY
    if abs(x - gx) < 18 + r and abs(y - gy) < 10 + r:
        return False
    t = layout.trees
    return not (len(t) and np.any(np.hypot(t[:, 0] - x, t[:, 1] - y) < t[:, 3] * 1.2 + r))


def place_xy(layout: SiteLayout, xy: np.ndarray, half: float) -> np.ndarray:
    """The nearest free spot to each nominal point (rings of growing radius, 12 directions)."""
    out = []
    for x0, y0 in xy:
        spot = (x0, y0)
        for rad in _SEARCH_RADII:
            cands = [(x0, y0)] if rad == 0 else [(x0 + rad * np.cos(a), y0 + rad * np.sin(a))
                                                 for a in np.arange(12) * np.pi / 6]
            hit = [c for c in cands if _free(layout, *c, half)]
            if hit:
                spot = hit[0]
                break
        out.append(spot)
    return np.array(out, float).reshape(-1, 2)


def plan_gcps(options: DemoSiteOptions, layout: SiteLayout, centres: np.ndarray) -> Gcps:
    """Targets for the flight whose camera centres are ``centres`` (seeded by ``options.seed``)."""
    from .flight import wgs84_from_enu

    o = options
    rng = np.random.default_rng([o.seed, 53])
    n = o.n_gcps
    xy = nominal_xy(np.asarray(centres, float)[:, :2], n) + rng.normal(0, 3.0, (n, 2))
    xy = place_xy(layout, xy, o.gcp_marker_m / 2)
    z = layout.height(xy[:, 0], xy[:, 1]) + TARGET_LIFT_M
    true = np.concatenate([xy, np.asarray(z, float).reshape(-1, 1)], 1)
    survey = true + rng.normal(0, o.gcp_sigma_m, (n, 3))
    return Gcps(tuple(f"GCP{i + 1}" for i in range(n)), true, survey,
                wgs84_from_enu(survey, o.lat_deg, o.lon_deg, o.height_m).reshape(-1, 3))


def marker_mesh(layout: SiteLayout, gcps: Gcps, size_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, white) of the targets: 3 × 3 vertices each on the terrain (+ lift), 8 triangles,
    a 2 × 2 checker (``white`` per face: True for the north-east and south-west quarters)."""
    g = np.array([-0.5, 0.0, 0.5]) * size_m
    gx, gy = np.meshgrid(g, g, indexing="xy")  # row = y index, col = x index
    verts, faces, white = [], [], []
    for k, (cx, cy, _) in enumerate(gcps.true_enu):
        x, y = (cx + gx).ravel(), (cy + gy).ravel()
        z = layout.height(x, y) + TARGET_LIFT_M
        verts.append(np.stack([x, y, z], -1))
        base = 9 * k
        for r in range(2):
            for c in range(2):
                a, b, d, e = base + 3 * r + c, base + 3 * r + c + 1, base + 3 * (r + 1) + c + 1, base + 3 * (r + 1) + c
                faces += [[a, b, d], [a, d, e]]
                w = (r == c)  # (0,0) south-west, (1,1) north-east
                white += [w, w]
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, bool)
    return np.concatenate(verts), np.array(faces, np.int64), np.array(white, bool)


def _occluded(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, target: np.ndarray) -> bool:
    """Whether the segment origin → target crosses a triangle (trimesh's ray test on the candidates)."""
    from trimesh.ray.ray_triangle import ray_triangle_id

    slo, shi = np.minimum(origin, target) - 0.05, np.maximum(origin, target) + 0.05
    cand = np.all((hi >= slo) & (lo <= shi), axis=1)
    if not cand.any():
        return False
    seg = target - origin
    length = float(np.linalg.norm(seg))
    _, _, loc = ray_triangle_id(tri[cand], origin[None], (seg / length)[None], multiple_hits=True)
    return bool(len(loc) and np.any(np.linalg.norm(loc - origin, axis=1) < length - 0.05))


def observations(gcps: Gcps, world_from_pano: np.ndarray, centres: np.ndarray, images: list[str],
                 mesh: tuple[np.ndarray, np.ndarray], mask: np.ndarray, click_sigma_px: float,
                 seed: int) -> tuple[list[tuple[str, str, float, float]], dict]:
    """The clicks: (image, gcp, x_px, y_px) where the target is visible, and counts of what was dropped.

    The click noise is drawn for every (capture, target) pair in a fixed order, so visibility
    never shifts the random stream."""
    h, w = mask.shape
    v, f = np.asarray(mesh[0], float), np.asarray(mesh[1], np.int64)
    tri = v[f]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    tri = tri[area > 1e-10]
    lo, hi = tri.min(1), tri.max(1)
    rng = np.random.default_rng([seed, 59])
    noise = rng.normal(0, click_sigma_px, (len(images), len(gcps.names), 2))
    rows, dropped = [], {"vehicle_mask": 0, "occluded": 0}
    for i, image in enumerate(images):
        r, c = np.asarray(world_from_pano[i], float), np.asarray(centres[i], float)
        for j, name in enumerate(gcps.names):
            p = gcps.true_enu[j]
            px = equirect_px_from_dirs(r.T @ (p - c), w, h) + noise[i, j]
            x, y = float(np.mod(px[0], w)), float(np.clip(px[1], 0.0, np.nextafter(h, 0)))
            if mask[int(y), int(x) % w]:
                dropped["vehicle_mask"] += 1
                continue
            if _occluded(tri, lo, hi, p + [0, 0, SIGHT_START_M], c):
                dropped["occluded"] += 1
                continue
            rows.append((image, name, x, y))
    return rows, dropped


def gcp_csv(gcps: Gcps) -> str:
    """``inputs/gcp.csv``: name,lat_deg,lon_deg,height_m (WGS84, ellipsoidal height)."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["name", "lat_deg", "lon_deg", "height_m"])
    for name, (lat, lon, hgt) in zip(gcps.names, gcps.survey_wgs84, strict=True):
        wr.writerow([name, f"{lat:.10f}", f"{lon:.10f}", f"{hgt:.4f}"])
    return buf.getvalue()


def observations_csv(rows: list[tuple[str, str, float, float]]) -> str:
    """``inputs/gcp_observations.csv``: image,gcp,x_px,y_px."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["image", "gcp", "x_px", "y_px"])
    for image, name, x, y in rows:
        wr.writerow([image, name, f"{x:.3f}", f"{y:.3f}"])
    return buf.getvalue()
