"""Refine the GPS similarity on a georeferenced mesh: robust point-to-plane ICP.

Later steps texture the real mesh from the captures (VDTM), so the cameras must agree with
*that* mesh; when the mesh is already in the site frame (a survey, or MVS georeferenced
elsewhere) the SfM's sparse points are registered to it, by Gauss–Newton on

    Σ_points (nᵀ(T p − q))² / σ_mesh²   [ + Σ_fixes |T c − g|² / σ_gps²  in ``full`` mode ]

with q, n the nearest dense surface sample and its face normal, over the points within a
trimmed band (it starts GPS-wide, 6 m — 2 m with GCPs in the fit — and narrows to 0.5 m). Each source gives what it
determines (``MeshAlign``):

* ``vertical`` (default): the mesh gives tilt and height (3 parameters); heading and
  horizontal position are then refitted to the GPS fixes (2-D rigid fit), and the scale
  stays the GPS similarity's. Measured on the demo sites, sparse points on gently sloping
  ground with few walls say little about the other four: the fit cost changes by < 2 %
  over ±3 m of horizontal shift or ±2° of yaw, and the scale it gave was 0.9 % off on the
  small site (1.3 m at its edge) where the GPS similarity's was 0.1 %; a 7-parameter fit
  there follows noise (it made the centres worse than GPS alone);
* ``full``: all 7 parameters from the mesh with the GPS as a prior (sites with walls and roofs).

With ground control points in the fit (``operators/reconstruct/gcp.py``), ``vertical`` refits heading
and horizontal position to the GCPs *and* the GPS inliers, weighted by their σ (so the GCPs
decide), instead of the GPS alone: the mesh gives tilt and height, the GCPs the rest.

The result is kept only if every GPS inlier stays within ``max_gps_error_m`` of its camera,
every GCP in the fit within ``max_gcp_error_m`` of its survey, and the points sit closer to
the mesh than before; otherwise the previous similarity stays and the report says why.
Pure numpy/scipy/trimesh.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from operators.reconstruct.align import Sim3

if TYPE_CHECKING:
    from operators.reconstruct.model import Aligned

class MeshAlign(StrEnum):
    """What a site-frame mesh may change in the GPS alignment."""

    OFF = "off"
    """Nothing: GPS alone (the paper's method)."""
    VERTICAL = "vertical"
    """Tilt and height from the mesh; scale, heading and horizontal position from the GPS."""
    FULL = "full"
    """All 7 parameters from the mesh, the GPS as a prior (sites whose sparse points cover walls and roofs)."""


#: Surface samples per square metre of the cropped mesh (capped by MAX_SAMPLES).
SAMPLES_PER_M2 = 20.0
MAX_SAMPLES = 400_000
CROP_MARGIN_M = 20.0
SIGMA_MESH_M = 0.2
SIGMA_GPS_M = 2.5
MIN_TRIM_M = 0.5
#: The inlier band starts this wide (GPS-level misalignment) and narrows by TRIM_DECAY per iteration to
#: MIN_TRIM_M. A fixed schedule, not one from the residuals' MAD: measured on the demo site with one
#: capture missing, a MAD band stayed 3 m wide around a poor fit and left a 2° tilt; the schedule 0.3°.
START_TRIM_M = 6.0
TRIM_DECAY = 0.7
#: With GCPs in the fit the frame is good to decimetres, and a GPS-wide first band only lets points on
#: trees and walls pull the early iterations into a tilt that the narrow band then keeps. Measured over
#: the 10 tiny seeds of ``mrgrid bench reconstruct`` (docs/reconstruct.md): a first band of 6 / 2 / 1 /
#: 0.5 m gave a median centre RMSE of 0.249 / 0.216 / 0.220 / 0.220 m and rotation 0.204 / 0.171 /
#: 0.188 / 0.187°.
START_TRIM_GCP_M = 2.0


def refine_on_mesh(mesh: Any, points_sfm: np.ndarray, aligned: Aligned, mode: MeshAlign,
                   max_gps_error_m: float, iterations: int = 40, max_gcp_error_m: float = np.inf) -> dict[str, Any]:
    """Refine ``aligned.sim3`` in place when the refinement is kept; return what happened."""
    sel = aligned.gps.inliers
    cams_sfm, fixes = aligned.src[sel], aligned.dst[sel]
    ctrl_sfm, ctrl_enu, weights = cams_sfm, fixes, None
    fit = aligned.gcp_fit if aligned.gcp_used else None
    if fit is not None:  # the control points of the horizontal fit: GCPs + GPS inliers, weighted by 1/σ²
        ctrl_sfm, ctrl_enu = np.concatenate([fit.src, cams_sfm]), np.concatenate([fit.dst, fixes])
        weights = np.concatenate([[fit.sigmas_m[n] ** -2 for n in fit.used],
                                  np.full(len(cams_sfm), aligned.gps_sigma_m ** -2)])
    pts0 = aligned.sim3.apply(points_sfm)
    samples = SurfaceSamples.of(mesh, pts0)
    if samples is None:
        return {"kept": False, "why": "no mesh surface near the sparse points"}
    before = samples.median_distance(pts0)
    start = START_TRIM_GCP_M if fit is not None else START_TRIM_M
    if mode == MeshAlign.VERTICAL:
        refined, info = refine_vertical(samples, points_sfm, aligned.sim3, ctrl_sfm, ctrl_enu, iterations,
                                        weights=weights, start_trim_m=start)
    else:
        delta, info = icp_sim3(samples, pts0, aligned.sim3.apply(cams_sfm), fixes, mode, iterations, start)
        refined = delta.compose(aligned.sim3)
    after = samples.median_distance(refined.apply(points_sfm))
    gps_rms = float(np.sqrt(np.mean(((refined.apply(cams_sfm) - fixes) ** 2).sum(1))))
    gps_max = float(np.max(np.linalg.norm(refined.apply(cams_sfm) - fixes, axis=1)))
    out = {"median_distance_before_m": before, "median_distance_after_m": after,
           "gps_rmse_after_m": gps_rms, "gps_max_after_m": gps_max, "sigma_mesh_m": SIGMA_MESH_M,
           "sigma_gps_m": SIGMA_GPS_M, **info}
    why = _reject_reason(info, before, after, gps_max, max_gps_error_m)
    if fit is not None:
        gcp_res = np.linalg.norm(refined.apply(fit.src) - fit.dst, axis=1)
        out["gcp_rmse_after_m"] = float(np.sqrt(np.mean(gcp_res**2)))
        out["gcp_rmse_before_m"] = aligned.gcp_rmse_m()
        if not why and gcp_res.max() > max_gcp_error_m:
            why = (f"moves GCP {fit.used[int(np.argmax(gcp_res))]} {gcp_res.max():.2f} m from its survey "
                   f"(> max_gcp_error_m {max_gcp_error_m:g} m)")
    if why:
        return {"kept": False, "why": why, **out}
    aligned.sim3 = refined
    return {"kept": True, **out}


def refine_vertical(samples: SurfaceSamples, points_sfm: np.ndarray, sim3: Sim3, cams_sfm: np.ndarray,
                    fixes: np.ndarray, iterations: int = 40, rounds: int = 3,
                    weights: np.ndarray | None = None, start_trim_m: float = START_TRIM_M) -> tuple[Sim3, dict[str, Any]]:
    """Alternate tilt/height on the mesh with heading/position on the control points (GPS fixes, or
    GCPs + fixes with ``weights``), ``rounds`` times (a horizontal offset biases the tilt through
    points on walls until the control points have removed it)."""
    info: dict[str, Any] = {}
    for _ in range(rounds):
        delta, info = icp_sim3(samples, sim3.apply(points_sfm), sim3.apply(cams_sfm), fixes, MeshAlign.VERTICAL,
                               iterations, start_trim_m)
        sim3 = gps_heading_and_position(delta.compose(sim3), cams_sfm, fixes, weights)
    return sim3, {**info, "rounds": rounds}


def gps_heading_and_position(sim3: Sim3, cams_sfm: np.ndarray, fixes: np.ndarray,
                             weights: np.ndarray | None = None) -> Sim3:
    """``sim3`` followed by the rotation about the vertical and the horizontal shift that best fit
    the points' east/north to the fixes' (2-D rigid least squares, optionally weighted): tilt, height
    and scale stay."""
    c = sim3.apply(cams_sfm)[:, :2]
    g = np.asarray(fixes, float)[:, :2]
    w = np.ones(len(c)) if weights is None else np.asarray(weights, float).reshape(-1)
    w = w / w.sum()
    mc, mg = w @ c, w @ g
    m = ((g - mg) * w[:, None]).T @ (c - mc)
    yaw = np.arctan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1])
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    t = np.zeros(3)
    t[:2] = mg - rz[:2, :2] @ mc
    return Sim3(1.0, rz, t).compose(sim3)


def _reject_reason(info: dict[str, Any], before: float, after: float, gps_max: float, max_gps: float) -> str:
    if info["inliers"] < 30:
        return f"only {info['inliers']} sparse points lie on the mesh"
    if after >= before:
        return f"no closer to the mesh ({after:.2f} m vs {before:.2f} m median)"
    if gps_max > max_gps:
        return f"moves a camera {gps_max:.1f} m from its GPS fix (> max_gps_error_m {max_gps:g} m)"
    return ""


class SurfaceSamples:
    """Dense samples of the mesh near the sparse points, with their face normals, in a KD-tree."""

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        from scipy.spatial import cKDTree

        self.points, self.normals = points, normals
        self.tree = cKDTree(points)

    @classmethod
    def of(cls, mesh: Any, near: np.ndarray) -> SurfaceSamples | None:
        import trimesh

        lo, hi = near.min(0) - CROP_MARGIN_M, near.max(0) + CROP_MARGIN_M
        tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
        keep = np.all((tri.max(1) >= lo) & (tri.min(1) <= hi), axis=1)
        if not keep.any():
            return None
        crop = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)[keep], process=False)
        n = int(np.clip(crop.area * SAMPLES_PER_M2, 1000, MAX_SAMPLES))
        pts, face = trimesh.sample.sample_surface(crop, n, seed=0)
        return cls(np.asarray(pts), np.asarray(crop.face_normals)[face])

    def nearest(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sample points, normals, point-to-plane distances) nearest to ``pts``."""
        _, idx = self.tree.query(pts)
        q, n = self.points[idx], self.normals[idx]
        return q, n, np.einsum("ij,ij->i", pts - q, n)

    def median_distance(self, pts: np.ndarray) -> float:
        return float(np.median(np.abs(self.nearest(pts)[2])))


def icp_sim3(samples: SurfaceSamples, pts: np.ndarray, cams: np.ndarray, fixes: np.ndarray,
             mode: MeshAlign = MeshAlign.FULL, iterations: int = 40,
             start_trim_m: float = START_TRIM_M) -> tuple[Sim3, dict[str, Any]]:
    """The similarity ``delta`` (in ENU) that registers ``pts`` to the surface; in ``full`` mode with the
    GPS prior pulling ``cams`` towards ``fixes``, in ``vertical`` mode changing tilt and height only; the
    inlier band starts ``start_trim_m`` wide."""
    delta = Sim3.identity()
    trim, n_in, it = np.inf, 0, 0
    for it in range(1, iterations + 1):
        p = delta.apply(pts)
        q, n, d = samples.nearest(p)
        trim = max(MIN_TRIM_M, start_trim_m * TRIM_DECAY ** (it - 1))
        inl = np.abs(d) <= trim
        n_in = int(inl.sum())
        if n_in < 10:
            break
        step = _gauss_newton_step(p[inl], q[inl], n[inl], delta.apply(cams), fixes, mode)
        delta = step.compose(delta)
        if abs(step.scale - 1) < 1e-6 and np.linalg.norm(step.translation) < 1e-4 and \
                np.arccos(np.clip((np.trace(step.rotation) - 1) / 2, -1, 1)) < 1e-6:
            break
    return delta, {"iterations": it, "inliers": n_in, "points": len(pts), "trim_m": float(trim),
                   "delta": delta.to_dict()}


#: Parameters of a step, x = (ω_x, ω_y, ω_z, t_x, t_y, t_z, σ), that each mode estimates.
FREE = {MeshAlign.FULL: [0, 1, 2, 3, 4, 5, 6], MeshAlign.VERTICAL: [0, 1, 5]}  # vertical: ω_x, ω_y, t_z


def _gauss_newton_step(p: np.ndarray, q: np.ndarray, n: np.ndarray, cams: np.ndarray, fixes: np.ndarray,
                       mode: MeshAlign) -> Sim3:
    """One linearised step about the centroid c: T x = (1+σ)(I+[ω]×)(x − c) + c + t."""
    c = p.mean(0)
    a = p - c
    rows = [np.hstack([np.cross(a, n), n, np.einsum("ij,ij->i", n, a)[:, None]]) / SIGMA_MESH_M]
    rhs = [-np.einsum("ij,ij->i", n, p - q) / SIGMA_MESH_M]
    if mode == MeshAlign.FULL:
        for cam, fix in zip(cams, fixes, strict=True):
            b = cam - c
            rows.append(np.hstack([-_skew(b), np.eye(3), b[:, None]]) / SIGMA_GPS_M)
            rhs.append((fix - cam) / SIGMA_GPS_M)
    free = FREE[mode]
    a_mat, b_vec = np.vstack(rows)[:, free], np.concatenate(rhs)
    x = np.zeros(7)
    x[free] = np.linalg.solve(a_mat.T @ a_mat + 1e-9 * np.eye(len(free)), a_mat.T @ b_vec)
    rot = _rodrigues(x[:3])
    s = 1.0 + x[6]
    return Sim3(s, rot, c + x[3:6] - s * rot @ c)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _rodrigues(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = _skew(w / th)
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k
