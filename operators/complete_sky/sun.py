"""The sun's irradiance and colour, estimated from the captures' shadows (no truth, no artist).

8-bit captures clip the sun, so its strength cannot be read off the sky; the shadows it
casts carry it (Sato, Sato & Ikeuchi 2003; Lalonde, Efros & Narasimhan 2012). For a
Lambertian surface point X with normal n, albedo ρ, sun direction s and sky radiance L:

    I(X) = ρ/π (E_sun max(0, n·s) V_sun(X) + E_sky(X)),   E_sky(X) = ∫ L(ω) V(X, ω) max(0, n·ω) dω

Two points of the same material just outside (lit, V_sun = 1) and inside (umbra,
V_sun = 0) a shadow the real mesh predicts give r = I_lit / I_sh, and ρ cancels:

    E_sun = (r E_sky,sh − E_sky,lit) / (n_lit · s)

per colour channel. Here: pixels of every capture below the horizon are cast onto the real
mesh (Embree through trimesh); a point is lit when none of 5 rays towards the sun disc
(±``jitter_deg``) hits the mesh, nor the sun rays of the surface ``margin_px`` capture pixels round
it, in umbra when all do (penumbrae and pixels that mix both dropped); E_sky comes from
the completed sky image with visibility from ``sun_light.SKY_RAYS`` rays per point, each carrying the mean
radiance and solid angle of its cell of the sky; pairs are an
umbra point and its lit neighbours within ``pair_radius_m`` with nearly the same normal,
in the same capture (same exposure); clipped pixels, the vehicle mask and grazing surfaces
are left out. A sky direction the mesh blocks is not dark: it adds the radiance of the
surface that blocks it, read from the same capture where it sees that surface (one
interreflection; without it, light bounced into the shadows reads as a weaker sun). The
estimate is the per-channel median over the pairs, ``spread`` its interquartile range over
the median. Units: those of the captures' linear values times
steradians, which is what a Blender sun lamp's strength means next to a world lit by the
real view at strength 1 (``operators.bake``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mrgrid.conventions import equirect_dirs
from mrgrid.errors import InputError
from operators.complete_sky.sun_light import EPS_M, Bounce, SkyLight

#: Bumped whenever the estimator changes what it computes: an estimate of another version is stale.
METHOD_VERSION = 6
#: Rays towards the sun per point: its centre and four around it.
SUN_RAYS = 5


@dataclass
class SunEstimate:
    """The sun a bake should add, as estimated from the captures."""

    direction: list[float]
    """Unit ENU vector towards the sun (the solar position at the capture time)."""
    elevation_deg: float
    """Its apparent elevation."""
    irradiance_rgb: list[float] | None
    """E_sun per channel (linear RGB, the captures' units × sr; a sun lamp's strength × colour);
    None when too few shadow pairs were found."""
    spread: list[float | None] | None
    """Per channel, the interquartile range of the pairs' estimates over their median (None where it is 0)."""
    pairs: int
    """Lit/umbra pairs used."""
    points: dict[str, int]
    """Surface points cast, lit and in umbra."""
    note: str = ""
    """Why there is no estimate, when there is none."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def strength(self) -> float:
        """A Blender sun lamp's strength: the largest channel (0 without an estimate)."""
        return float(max(self.irradiance_rgb)) if self.irradiance_rgb else 0.0

    @property
    def colour(self) -> list[float]:
        """A Blender sun lamp's colour: the irradiance over its largest channel (white without one)."""
        s = self.strength
        return [float(c) / s for c in self.irradiance_rgb] if s > 0 else [1.0, 1.0, 1.0]


def sun_ring(s: np.ndarray, jitter_deg: float) -> np.ndarray:
    """(SUN_RAYS, 3): ``s`` and four directions ``jitter_deg`` around it."""
    a = np.cross(s, [0.0, 0.0, 1.0] if abs(s[2]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(s, a)
    t = np.tan(np.radians(jitter_deg))
    out = [s] + [s + t * v for v in (a, -a, b, -b)]
    return np.array([v / np.linalg.norm(v) for v in out])


def cast_capture(intersector: Any, faces_normal: np.ndarray, centre: np.ndarray, world_from_pano: np.ndarray,
                 image: np.ndarray, keep: np.ndarray, step: int) -> dict[str, np.ndarray]:
    """Surface points of every ``step``-th pixel below the horizon: position, normal, colour, distance and
    ``footprint``, the width of one capture pixel on the surface (metres; its long axis where the view is oblique)."""
    h, w = image.shape[:2]
    ys, xs = np.mgrid[step // 2:h:step, step // 2:w:step]
    d = equirect_dirs(w, h)[ys, xs] @ world_from_pano.T
    sel = (d[..., 2] < -0.02) & keep[ys, xs]
    d, colour = d[sel], image[ys[sel], xs[sel]].astype(np.float64)
    loc, ray, tri = intersector.intersects_location(np.tile(centre, (len(d), 1)), d, multiple_hits=False)
    n = faces_normal[tri]
    cos_view = (n * d[ray]).sum(-1)
    n = np.where((cos_view > 0)[:, None], -n, n)  # face the camera
    dist = np.linalg.norm(loc - centre, axis=1)
    footprint = dist * (2 * np.pi / w) / np.maximum(np.abs(cos_view), 0.3)
    return {"x": loc, "n": n, "rgb": colour[ray], "dist": dist, "footprint": footprint}


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (P, 3) perpendicular to each normal and to each other."""
    a = np.cross(n, [0.0, 0.0, 1.0])
    flat = np.linalg.norm(a, axis=1) < 1e-3
    a[flat] = np.cross(n[flat], [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a, axis=1)[:, None]
    return a, np.cross(n, a)


def classify(intersector: Any, pts: dict[str, np.ndarray], ring: np.ndarray, min_cos: float,
             margin_px: float = 0.0) -> np.ndarray:
    """+1 lit, 0 umbra, −1 neither (penumbra, facing away, grazing) for each point.

    Lit: no ray towards the ``ring`` is blocked; umbra: all are. With ``margin_px`` > 0, the sun ray
    from 8 points ``margin_px`` footprints round the point on its tangent plane must agree too: a
    pixel's colour mixes its neighbours' (its footprint, the pixel filter, the denoiser), so a pixel
    next to a shadow edge is neither lit nor in umbra (left in, it reads as a weaker sun)."""
    s = ring[0]
    cos = pts["n"] @ s
    p = len(cos)
    origins = np.repeat(pts["x"] + EPS_M * pts["n"], len(ring), axis=0)
    blocked = intersector.intersects_any(origins, np.tile(ring, (p, 1))).reshape(p, len(ring)).sum(1)
    out = np.full(p, -1)
    ok = cos > min_cos
    out[ok & (blocked == 0)] = 1
    out[ok & (blocked == len(ring))] = 0
    cand = np.flatnonzero(out >= 0)
    if margin_px > 0 and len(cand):  # only points still lit or in umbra need the 8 surface rays
        x, n = pts["x"][cand], pts["n"][cand]
        a, b = _tangents(n)
        rho = (margin_px * pts["footprint"][cand])[:, None]
        ang = np.arange(8) * (np.pi / 4)
        off = x + rho * (np.cos(ang)[:, None, None] * a + np.sin(ang)[:, None, None] * b) + EPS_M * n  # (8, C, 3)
        hits = intersector.intersects_any(off.reshape(-1, 3), np.tile(s, (off.shape[0] * len(cand), 1)))
        hits = hits.reshape(8, len(cand)).sum(0)
        out[cand[hits != np.where(out[cand] == 1, 0, 8)]] = -1
    return out


def find_pairs(pts: dict[str, np.ndarray], label: np.ndarray, radius_m: float, min_normal_dot: float = 0.97,
               neighbours: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(umbra, lit) point indices of one capture: each umbra point with its lit neighbours within
    ``radius_m`` whose normal nearly agrees, the umbra pixel not black."""
    from scipy.spatial import cKDTree

    lit, sh = np.flatnonzero(label == 1), np.flatnonzero(label == 0)
    if not len(lit) or not len(sh):
        return np.zeros(0, int), np.zeros(0, int)
    k = min(neighbours, len(lit))
    dist, j = cKDTree(pts["x"][lit]).query(pts["x"][sh], k=k, distance_upper_bound=radius_m)
    dist, j = dist.reshape(len(sh), k), j.reshape(len(sh), k)
    ok = np.isfinite(dist)
    u, v = np.repeat(sh, k).reshape(len(sh), k)[ok], lit[j[ok]]
    keep = ((pts["n"][u] * pts["n"][v]).sum(-1) > min_normal_dot) & (pts["rgb"][u].min(-1) > 1e-3)
    return u[keep], v[keep]


def pair_estimates(pts: dict[str, np.ndarray], u: np.ndarray, v: np.ndarray, e_sky: np.ndarray,
                   s: np.ndarray) -> np.ndarray:
    """(K, 3) E_sun of each (umbra ``u``, lit ``v``) pair (the module docstring's formula); ``e_sky``
    is E_sky at every point (rows not in a pair are not read)."""
    r = pts["rgb"][v] / pts["rgb"][u]
    return (r * e_sky[u] - e_sky[v]) / (pts["n"][v] @ s)[:, None]


def summarise(estimates: np.ndarray, min_pairs: int) -> tuple[list[float] | None, list[float | None] | None]:
    """Per-channel median and IQR / median of the pair estimates (None when fewer than ``min_pairs``; a
    channel's spread None when its median is 0: undefined, and JSON has no infinity)."""
    finite = estimates[np.isfinite(estimates).all(1)]
    if len(finite) < min_pairs:
        return None, None
    q1, med, q3 = np.percentile(finite, [25, 50, 75], axis=0)
    med = np.maximum(med, 0.0)
    spread = [float((b - a) / m) if m > 0 else None for a, b, m in zip(q1, q3, med, strict=True)]
    return [float(m) for m in med], spread


def estimate_sun(project: Any, inputs: Any, grid: Any, sky_rgb: np.ndarray, *, samples_per_capture: int = 20000,
                 pair_radius_m: float = 3.0, jitter_deg: float = 1.0, margin_px: float = 1.0,
                 min_cos: float = 0.05, min_pairs: int = 30, saturation_code: int = 250) -> SunEstimate:
    """The sun of ``project`` from its captures (``inputs``: the step's ``SkyInputs``), its real mesh
    and poses, and the completed sky (``sky_rgb`` on ``grid``)."""
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    from mrgrid.meshes import load_mesh, real_mesh_path
    from mrgrid.poses import PoseSet
    from operators.complete_sky.inputs import read_capture

    s = np.asarray(inputs.sun.direction, float)
    result = SunEstimate([float(v) for v in s], float(np.degrees(inputs.sun.elevation)), None, None, 0,
                         {"cast": 0, "lit": 0, "umbra": 0})
    if inputs.sun.elevation <= 0:
        result.note = "the sun is below the horizon at the capture time"
        return result
    try:
        mesh_path = real_mesh_path(project)
    except InputError as exc:
        result.note = f"no real mesh to cast shadows on ({exc})"
        return result
    mesh = load_mesh(mesh_path)
    rays = RayMeshIntersector(mesh)
    sky = SkyLight(sky_rgb if sky_rgb.ndim == 3 else grid.to_image(sky_rgb), grid.max_zenith, rays)
    ring = sun_ring(s, jitter_deg)
    poses = PoseSet.read(project.path("reconstruction", "poses.json")).registered()
    centres = {p.image: np.asarray(p.centre, float) for p in poses}
    found = []
    for cap in inputs.captures:
        rgb, saturated = read_capture(cap.path, saturation_code, cap.stops)
        h, w = rgb.shape[:2]
        step = max(1, int(np.sqrt(h * w / 2 / samples_per_capture)))
        pts = cast_capture(rays, mesh.face_normals, centres[cap.image], cap.world_from_pano, rgb,
                           ~inputs.missing & ~saturated, step)
        label = classify(rays, pts, ring, min_cos, margin_px)
        result.points["cast"] += int(label.size)
        used = label >= 0
        pts = {k: v[used] for k, v in pts.items()}
        label = label[used]
        result.points["lit"] += int((label == 1).sum())
        result.points["umbra"] += int((label == 0).sum())
        u, v = find_pairs(pts, label, pair_radius_m)
        if not len(u):
            continue
        need = np.unique(np.concatenate([u, v]))
        e_sky = np.zeros((len(label), 3))
        bounce = Bounce(rays, rgb, ~inputs.missing & ~saturated, centres[cap.image], cap.world_from_pano)
        e_sky[need] = sky.irradiance(pts["x"][need], pts["n"][need], bounce)
        found.append(pair_estimates(pts, u, v, e_sky, s))
    est = np.concatenate(found) if found else np.zeros((0, 3))
    result.pairs = int(len(est))
    result.irradiance_rgb, result.spread = summarise(est, min_pairs)
    if result.irradiance_rgb is None:
        result.note = f"too few lit/umbra pairs ({result.pairs} < {min_pairs}): no shadow the mesh predicts was seen"
    return result
