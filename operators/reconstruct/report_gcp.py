"""The GCP part of ``mrgrid reconstruct``'s report (``report.py``): the ``gcp`` section and its text lines."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from operators.reconstruct.uncertainty import georeferencing_uncertainty

if TYPE_CHECKING:
    from operators.reconstruct.inputs import Inputs
    from operators.reconstruct.model import Aligned, Model
    from operators.reconstruct.options import ReconstructOptions


def gcp_section(inputs: Inputs, aligned: Aligned, options: ReconstructOptions,
                model: Model | None = None) -> dict[str, Any] | None:
    """Ground control points: which took part, their residuals after the final fit, check points, skips, and
    (with ``model``) every GCP re-triangulated from the delivered poses."""
    g = inputs.gcps
    if g is None:
        return None
    fit = aligned.gcp_fit
    final = {}
    for t in aligned.gcp_tri:
        if t.point is not None:
            final[t.name] = float(np.linalg.norm(aligned.sim3.apply(t.point) - g.enu[t.name]))
    used = fit.used if aligned.gcp_used else []
    checks = [t.name for t in aligned.gcp_tri if t.point is not None and fit is not None and t.name in fit.check_residuals_m]
    scale = aligned.sim3.scale
    tri = {t.name: {"observations": len([o for o in g.observations if o.gcp == t.name]),
                    "used": len(t.images), "unregistered": t.unregistered, "dropped": t.dropped,
                    "ray_rmse_m": float(np.sqrt(np.mean((t.ray_residuals * scale) ** 2))) if t.point is not None else None,
                    "ray_rmse_px": float(np.sqrt(np.mean(t.ray_angles_px ** 2))) if t.point is not None else None,
                    "sigma_m": (fit.sigmas_m.get(t.name) if fit is not None else None),
                    "skipped": t.why or None}
           for t in aligned.gcp_tri}

    def rms(names: list[str], res: dict[str, float] | None = None) -> float | None:
        res = final if res is None else res
        names = [n for n in names if n in res]
        return float(np.sqrt(np.mean([res[n] ** 2 for n in names]))) if names else None

    points = delivered_points(aligned, model, g, options.gcp_sigma_m) if model is not None and fit is not None else {}
    delivered = {n: v["residual_m"] for n, v in points.items()}

    return {
        "file": str(g.path), "observations_file": str(g.obs_path),
        "gcps": len(g.names), "observations": len(g.observations),
        "used": len(used), "used_names": used,
        "residuals_m": {n: final[n] for n in used},
        "rmse_m": rms(used),
        "check_points": checks,
        "check_residuals_m": {n: final[n] for n in checks},
        "check_rmse_m": rms(checks),
        "delivered": {"residuals_m": delivered, "rmse_m": rms(used, delivered),
                      "check_rmse_m": rms(checks, delivered), "points": points,
                      "what": "each GCP triangulated from its rays at the delivered poses (after the mesh and "
                              "photometric refinements), against its survey"} if delivered else None,
        "rejected": fit.rejected if fit is not None else {},
        "skipped": {t.name: t.why for t in aligned.gcp_tri if t.why},
        "residuals_all_m": final,
        "triangulation": tri,
        "refinement": aligned.gcp_refine.to_dict() if aligned.gcp_refine is not None else None,
        "uncertainty": georeferencing_uncertainty(aligned, g.enu, options.gcp_sigma_m, g.size[0])
        if aligned.gcp_used else None,
        "sigma_gcp_m": options.gcp_sigma_m, "sigma_gps_m": options.gps_sigma_m,
        "max_gcp_error_m": options.max_gcp_error_m,
        "gps_inliers_in_fit": int(aligned.gps.inliers.sum()) if aligned.gcp_used else 0,
        "method": "GCPs triangulated in the SfM frame (least-squares point nearest the rays through the clicked "
                  "pixels); ENU ← SfM = weighted Umeyama over GCPs (σ² = σ_gcp² + triangulation variance) and "
                  "GPS inliers (σ_gps); GCP residuals are after the final similarity",
    }


def delivered_points(aligned: Aligned, model: Model, g: Any, sigma_gcp_m: float) -> dict[str, dict[str, float]]:
    """Each GCP triangulated from the delivered poses (``Aligned.delivered_gcps``): its residual against the
    survey, the σ to expect of it and the residual in those σ (Mahalanobis, three dimensions). The σ adds the
    survey's, its rays' triangulation with the clicks' σ and the GCP fit's georeferencing σ at the point (the
    refinements keep the GCP fit's common position); the refinements' own σ is not in it."""
    from operators.reconstruct.gcp_aniso import point_information, propagate
    from operators.reconstruct.gcp_fit import click_sigma_rad

    fit = aligned.gcp_fit
    sigma_rad = click_sigma_rad(fit, aligned.gcp_tri, g.size[0])
    sfm = {t.name: t.point for t in aligned.gcp_tri if t.point is not None}
    out = {}
    for name, (x, centres, dirs) in aligned.delivered_gcps(model.poses).items():
        res = x - g.enu[name]
        cov = sigma_gcp_m**2 * np.eye(3)
        if sigma_rad > 0:
            cov = cov + np.linalg.pinv(point_information(centres, dirs, x, sigma_rad))
        if fit.covariance is not None and fit.params is not None:
            cov = cov + propagate(fit.params, fit.covariance, sfm[name][None])[0]
        out[name] = {"residual_m": float(np.linalg.norm(res)), "sigma_m": float(np.sqrt(np.trace(cov))),
                     "mahalanobis": float(np.sqrt(max(res @ np.linalg.solve(cov, res), 0.0)))}
    return out


def gcp_lines(g: dict[str, Any] | None, f) -> list[str]:
    """The text report's GCP lines (none without GCPs)."""
    lines: list[str] = []
    if not g:
        return lines
    res = ", ".join(f"{k} {v:.2f}" for k, v in g["residuals_m"].items())
    lines.append(f"  GCP: {g['used']} of {g['gcps']} used ({g['observations']} observations), residual RMS "
                 f"{f(g['rmse_m'], '.3f')} m" + (f" ({res} m)" if res else ""))
    if g["check_points"]:
        lines.append(f"  GCP check points: RMS {f(g['check_rmse_m'], '.3f')} m (" + ", ".join(
            f"{k} {v:.2f}" for k, v in g["check_residuals_m"].items()) + " m)")
    if d := g.get("delivered"):
        lines.append(f"  GCPs from the delivered poses: RMS {f(d['rmse_m'], '.3f')} m"
                     + (f", check points {f(d['check_rmse_m'], '.3f')} m" if d["check_rmse_m"] is not None else "")
                     + " (" + ", ".join(f"{k} {v['residual_m']:.2f} m = {v['mahalanobis']:.1f} σ"
                                        for k, v in d["points"].items()) + ")")
    if r := g.get("refinement"):
        lines.append(f"  GCP clicks refined to the targets' centres ({r['target_m']:g} m targets): {r['refined']} of "
                     f"{r['refined'] + len(r['kept'])}, moved {f(r['shift_px_median'], '.2f')} px median, "
                     f"{f(r['shift_px_max'], '.2f')} px at most")
        for k in r["kept"]:
            lines.append(f"  GCP {k['gcp']} in {k['image']}: click kept ({k['why']})")
    for name, why in {**g["skipped"], **g["rejected"]}.items():
        lines.append(f"  GCP {name} not used: {why}")
    if u := g.get("uncertainty"):
        cs = sorted(u["centre_sigma_m"].values())
        lines.append(f"  georeferencing σ (GCP fit): scale {u['scale_sigma_ppm']:.0f} ppm, rotation "
                     f"{u['rotation_sigma_deg']:.3f}°, panorama centres {cs[len(cs) // 2]:.3f} m median")
        for name, c in u["check_points"].items():
            lines.append(f"  check point {name}: residual {c['residual_m']:.3f} m, σ {c['sigma_m']:.3f} m "
                         f"({c['mahalanobis']:.2f} σ)")
    return lines
