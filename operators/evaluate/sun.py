"""The sun complete-sky estimated from the captures (``sky/sun.json``) against the demo site's true sun.

The true sun is the disc of ``truth/sky.exr`` (``operators.demo_site.sun.sun_irradiance_rgb``);
the true sky irradiance is that sky's upper hemisphere without the disc, and the captured
one the completed sky image's (``sky/completed.exr``). The estimate is made against the
captured sky (8-bit captures clip the circumsolar sky), so its ratio to the true sun is
expected near the captured / true sky-irradiance ratio: what matters to the bake is that
the lit / shadow contrast of the real ground is reproduced (``docs/complete-sky.md``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrgrid.jsonio import read_json
from mrgrid.project import Project


def _horizontal(sky: np.ndarray, dirs: np.ndarray, d_omega: np.ndarray, keep: np.ndarray) -> list[float]:
    w = np.clip(dirs[..., 2], 0.0, None) * d_omega * keep
    return [float((sky[..., c] * w).sum()) for c in range(3)]


def sun_check(project: Project) -> dict[str, Any] | None:
    """Estimate vs truth per channel (None when the project has no estimate or no truth)."""
    from mrgrid.conventions import (
        equirect_dirs,
        equirect_pixel_solid_angle,
        skyimg_dirs,
        skyimg_pixel_solid_angle,
    )
    from mrgrid.exr import read_exr_rgb
    from operators.demo_site.sun import sun_irradiance_rgb

    est_path, truth_path = project.path("sky", "sun.json"), project.path("truth", "sky.exr")
    if not est_path.is_file() or not truth_path.is_file():
        return None
    est = read_json(est_path)
    sky = read_exr_rgb(truth_path).astype(np.float64)
    true_rgb = sun_irradiance_rgb(sky)
    h, w = sky.shape[:2]
    dirs, d_omega = equirect_dirs(w, h), equirect_pixel_solid_angle(w, h)
    lum = sky.mean(-1)
    true_sky = _horizontal(sky, dirs, d_omega, lum < 0.25 * lum.max())
    out: dict[str, Any] = {"estimate_rgb": est.get("irradiance_rgb"), "truth_rgb": [float(v) for v in true_rgb],
                           "pairs": est.get("pairs"), "spread": est.get("spread"),
                           "sky_irradiance_truth_rgb": true_sky}
    done = project.path("sky", "completed.exr")
    if done.is_file():
        cap = read_exr_rgb(done).astype(np.float64)
        sdirs, valid = skyimg_dirs(cap.shape[0], math.pi / 2)
        omega = np.full(cap.shape[:2], skyimg_pixel_solid_angle(cap.shape[0], math.pi / 2))
        out["sky_irradiance_captured_rgb"] = _horizontal(cap, sdirs, omega, valid)
        out["sky_ratio_rgb"] = [c / t if t > 0 else None for c, t in zip(out["sky_irradiance_captured_rgb"],
                                                                         true_sky, strict=True)]
    if est.get("irradiance_rgb"):
        e = np.asarray(est["irradiance_rgb"], float)
        out["ratio_rgb"] = [float(v) for v in e / true_rgb]
        out["colour_estimate"] = [float(v) for v in e / e.max()]
        out["colour_truth"] = [float(v) for v in true_rgb / true_rgb.max()]
    return out
