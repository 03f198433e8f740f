"""The georeferencing's uncertainty (``reports/reconstruct.json`` → ``gcp.uncertainty``).

From the anisotropic GCP fit (``gcp_aniso``): the (7, 7) covariance of the similarity's parameters
(log s, rotation vector, t) is propagated to each panorama's centre and to each check point, whose
predicted residual adds its own triangulation covariance and the survey's σ. It covers the
georeferencing only — SfM's own shape errors and the mesh alignment that follows are not in it —
so check-point residuals against it say whether the GCP fit's frame is as good as it claims.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from operators.reconstruct.gcp_aniso import (
    point_information,
    propagate,
    refine_anisotropic,
    sim3_of,
)


def georeferencing_uncertainty(aligned, surveyed: dict[str, np.ndarray], sigma_gcp_m: float,
                               width_px: int) -> dict[str, Any] | None:
    """The ``uncertainty`` section of ``aligned``'s GCP fit (module docstring); None without an anisotropic fit."""
    fit = aligned.gcp_fit
    if fit is None or fit.covariance is None or fit.params is None:
        return None
    params, cov = fit.params, fit.covariance
    sim = sim3_of(params)
    centres = propagate(params, cov, aligned.src)
    rot_var = np.linalg.eigvalsh(cov[1:4, 1:4])
    out: dict[str, Any] = {
        "covers": "the GCP fit's similarity (before any mesh alignment), not SfM's own shape",
        "scale_sigma_ppm": float(math.sqrt(max(cov[0, 0], 0.0)) * 1e6),
        "rotation_sigma_deg": float(math.degrees(math.sqrt(max(rot_var.max(), 0.0)))),
        "translation_sigma_m": [float(math.sqrt(max(v, 0.0))) for v in np.diag(cov)[4:7]],
        "centre_sigma_m": {img: float(math.sqrt(max(np.trace(c), 0.0))) for img, c in zip(aligned.images, centres,
                                                                                           strict=True)},
        "ray_sigma_px": fit.sigma_ray_px,
    }
    sigma_rad = (fit.sigma_ray_px or 0.0) * 2.0 * math.pi / width_px
    checks = {}
    for t in aligned.gcp_tri:
        if t.point is None or t.name not in fit.check_residuals_m:
            continue
        info = point_information(t.centres, t.dirs, t.point, sigma_rad)
        c = (propagate(params, cov, t.point[None])[0] + sim.scale**2 * sim.rotation @ np.linalg.pinv(info)
             @ sim.rotation.T + sigma_gcp_m**2 * np.eye(3))
        res = sim.apply(t.point) - surveyed[t.name]
        checks[t.name] = {"residual_m": float(np.linalg.norm(res)), "sigma_m": float(math.sqrt(np.trace(c))),
                          "mahalanobis": float(math.sqrt(max(res @ np.linalg.solve(c, res), 0.0)))}
    out["check_points"] = checks
    return out


def gps_uncertainty(aligned, sigma_gps_m: float) -> dict[str, Any] | None:
    """What accuracy to expect of a GPS-only frame: the similarity's covariance from the GPS inliers alone
    (each fix isotropic, ``sigma_gps_m``) propagated to the panorama centres; None with fewer than 3 inliers."""
    inl = np.asarray(aligned.gps.inliers, bool)
    if inl.sum() < 3:
        return None
    empty = np.zeros((0, 3))
    _, params, cov = refine_anisotropic(aligned.gps.sim3, empty, empty, [], 0.0, aligned.src[inl], aligned.dst[inl],
                                        sigma_gps_m, rounds=1)
    centres = propagate(params, cov, aligned.src)
    sig = sorted(float(math.sqrt(max(np.trace(c), 0.0))) for c in centres)
    return {"covers": f"the GPS fit alone, each fix σ {sigma_gps_m:g} m", "centre_sigma_median_m": sig[len(sig) // 2],
            "rotation_sigma_deg": float(math.degrees(math.sqrt(max(np.linalg.eigvalsh(cov[1:4, 1:4]).max(), 0.0)))),
            "scale_sigma_ppm": float(math.sqrt(max(cov[0, 0], 0.0)) * 1e6)}
