"""The similarity ENU ← SfM fitted to the triangulated GCPs and the GPS fixes, weighted by their σ (``fit_with_gcps``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from operators.reconstruct.align import Sim3, collinearity
from operators.reconstruct.gcp import Triangulated


def weighted_umeyama(src: np.ndarray, dst: np.ndarray, weights: np.ndarray) -> Sim3:
    """Weighted least-squares similarity: min Σ wᵢ |dstᵢ − (s R srcᵢ + t)|² (Umeyama with weights)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    w = np.asarray(weights, float).reshape(-1)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3 or len(w) != len(src):
        raise ValueError(f"{src.shape=} {dst.shape=} {w.shape=} but expected (N≥3, 3), (N≥3, 3), (N,).")
    if np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights must be ≥ 0 and not all 0")
    w = w / w.sum()
    mu_s, mu_d = w @ src, w @ dst
    xs, xd = src - mu_s, dst - mu_d
    var_s = float(w @ (xs**2).sum(1))
    if var_s <= 0:
        raise ValueError("all source points coincide.")
    u, sig, vt = np.linalg.svd((xd * w[:, None]).T @ xs)
    d = np.ones(3)
    d[2] = np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0
    rot = u @ np.diag(d) @ vt
    scale = float((sig * d).sum() / var_s)
    return Sim3(scale, rot, mu_d - scale * rot @ mu_s)


@dataclass
class GcpFit:
    """The weighted fit over GCPs and GPS inliers, and how every GCP fared."""

    sim3: Sim3 | None
    """ENU from SfM; None when no GCP survived (the GPS fit stays)."""
    used: list[str]
    """GCPs in the fit."""
    residuals_m: dict[str, float]
    """Used GCP → |fit(triangulated) − surveyed|, metres."""
    check_residuals_m: dict[str, float]
    """Check point (held out) → residual, metres."""
    rejected: dict[str, str]
    """GCP → why it left the fit (residual beyond max_gcp_error_m)."""
    sigmas_m: dict[str, float]
    """GCP → the σ it was weighted with."""
    src: np.ndarray
    """(k, 3) the used GCPs in the SfM frame."""
    dst: np.ndarray
    """(k, 3) their surveyed ENU positions."""
    params: np.ndarray | None = None
    """The anisotropic fit's parameters (log s, rotation vector, t), or None (isotropic fit)."""
    covariance: np.ndarray | None = None
    """Their (7, 7) covariance (``gcp_aniso.refine_anisotropic``), or None."""
    sigma_ray_px: float | None = None
    """The rays' angular σ the anisotropic fit assumed, capture pixels."""


def fit_with_gcps(tri: list[Triangulated], surveyed: dict[str, np.ndarray], gps_src: np.ndarray,
                  gps_dst: np.ndarray, initial: Sim3, sigma_gcp_m: float, sigma_gps_m: float,
                  max_gcp_error_m: float, check: set[str] | None = None, anisotropic: bool = False,
                  width_px: int | None = None) -> GcpFit:
    """The similarity ENU ← SfM fitted to GCPs and GPS inliers (module docstring); ``sim3`` None when no
    GCP survives.

    ``initial`` (the GPS fit) converts the triangulation residuals to metres for the GCPs' σ;
    ``anisotropic``: the final fit is refined with each GCP's triangulation covariance
    (``gcp_aniso``; ``width_px``, the captures' width, turns the rays' misses into angles)."""
    check = check or set()
    ok = [t for t in tri if t.point is not None]
    cand = [t for t in ok if t.name not in check]
    sig = {}
    for t in ok:
        r = t.ray_residuals * initial.scale
        var_tri = float(np.mean(r**2)) / max(len(r), 1)
        sig[t.name] = float(math.sqrt(sigma_gcp_m**2 + var_tri))
    rejected: dict[str, str] = {}
    while cand:
        src = np.concatenate([np.array([t.point for t in cand]), gps_src]).reshape(-1, 3)
        dst = np.concatenate([np.array([surveyed[t.name] for t in cand]), gps_dst]).reshape(-1, 3)
        w = np.concatenate([[sig[t.name] ** -2 for t in cand], np.full(len(gps_src), sigma_gps_m ** -2)])
        if len(src) < 3 or collinearity(dst) < 1e-6:
            break
        sim3 = weighted_umeyama(src, dst, w)
        res = {t.name: float(np.linalg.norm(sim3.apply(t.point) - surveyed[t.name])) for t in cand}
        worst = max(res, key=res.get)
        if res[worst] > max_gcp_error_m:
            rejected[worst] = f"residual {res[worst]:.2f} m > max_gcp_error_m {max_gcp_error_m:g} m"
            cand = [t for t in cand if t.name != worst]
            continue
        params = cov = sigma_px = None
        if anisotropic and width_px:
            sim3, params, cov, sigma_px = _refined(sim3, cand, surveyed, gps_src, gps_dst, sigma_gcp_m, sigma_gps_m,
                                                   width_px)
            res = {t.name: float(np.linalg.norm(sim3.apply(t.point) - surveyed[t.name])) for t in cand}
        checks = {t.name: float(np.linalg.norm(sim3.apply(t.point) - surveyed[t.name])) for t in ok
                  if t.name in check}
        return GcpFit(sim3, [t.name for t in cand], res, checks, rejected, sig,
                      np.array([t.point for t in cand]), np.array([surveyed[t.name] for t in cand]), params, cov,
                      sigma_px)
    return GcpFit(None, [], {}, {}, rejected, sig, np.zeros((0, 3)), np.zeros((0, 3)))


#: The least angular noise assumed of a clicked GCP ray, capture pixels (exact synthetic clicks).
MIN_CLICK_SIGMA_PX = 0.02


def click_sigma_px(tri: list[Triangulated]) -> float:
    """The clicked rays' angular σ in capture pixels: Σ |miss|² over Σ (2 n − 3) degrees of freedom (n rays fix a
    point's 3 coordinates), at least ``MIN_CLICK_SIGMA_PX``."""
    sq = float(sum(np.sum(t.ray_angles_px**2) for t in tri))
    dof = sum(max(2 * len(t.ray_angles_px) - 3, 0) for t in tri)
    return max(math.sqrt(sq / dof) if dof else 0.0, MIN_CLICK_SIGMA_PX)


def click_sigma_rad(fit: GcpFit, tri: list[Triangulated], width_px: int) -> float:
    """The clicked rays' angular σ in radians: the anisotropic fit's, else ``click_sigma_px`` over the GCPs of the
    fit (0 without any)."""
    used = [t for t in tri if t.point is not None and t.name in fit.used]
    sigma_px = fit.sigma_ray_px or (click_sigma_px(used) if used else 0.0)
    return sigma_px * 2.0 * math.pi / width_px


def _refined(sim3: Sim3, cand: list[Triangulated], surveyed: dict[str, np.ndarray], gps_src: np.ndarray,
             gps_dst: np.ndarray, sigma_gcp_m: float, sigma_gps_m: float,
             width_px: int) -> tuple[Sim3, np.ndarray, np.ndarray, float]:
    """``sim3`` refined with the GCPs' triangulation covariances; the rays' angular σ is estimated from
    their misses (``click_sigma_px``)."""
    from operators.reconstruct.gcp_aniso import point_information, refine_anisotropic

    sigma_px = click_sigma_px(cand)
    sigma_rad = sigma_px * 2.0 * math.pi / width_px
    infos = [point_information(t.centres, t.dirs, t.point, sigma_rad) for t in cand]
    sim, params, cov = refine_anisotropic(sim3, np.array([t.point for t in cand]),
                                          np.array([surveyed[t.name] for t in cand]), infos, sigma_gcp_m, gps_src,
                                          gps_dst, sigma_gps_m)
    return sim, params, cov, sigma_px
