"""The report of ``mrgrid reconstruct``: JSON (``reports/reconstruct.json``) and text.

Keys (at least): ``registered``, ``total``, ``reprojection_error_px``, ``centre_rmse_m``,
``rotation_err_deg``, ``seconds``; the last three truth keys are null without the demo
site's ``truth/poses.json`` (which the pipeline never reads for anything else). ``gcp``
(null without GCP files): ``used``, ``residuals_m``, ``rmse_m``, check points, skipped
GCPs and the triangulation of each.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.errors import InputError
from mrgrid.options import options_to_dict
from mrgrid.poses import PoseSet
from mrgrid.project import Project
from operators.reconstruct.align import umeyama
from operators.reconstruct.frames import rotation_angle_deg
from operators.reconstruct.uncertainty import georeferencing_uncertainty, gps_uncertainty

if TYPE_CHECKING:
    from operators.reconstruct.inputs import Inputs
    from operators.reconstruct.model import Aligned, Model
    from operators.reconstruct.options import ReconstructOptions


def build_report(project: Project, inputs: Inputs, options: ReconstructOptions, model: Model,
                 aligned: Aligned, mesh: Any | None, timings: dict[str, float]) -> dict[str, Any]:
    registered = [c for c in inputs.captures if c in model.poses]
    total_s = timings.get("total_s", 0.0)
    truth = compare_with_truth(project, inputs, model, aligned)
    return {
        "registered": len(registered),
        "total": len(inputs.captures),
        "unregistered": [c for c in inputs.captures if c not in model.poses],
        "reprojection_error_px": _num(model.stats.get("reprojection_error_px")),
        "centre_rmse_m": truth.get("centre_rmse_m") if truth else None,
        "rotation_err_deg": truth.get("rotation_err_deg") if truth else None,
        "seconds": total_s,
        "timings_s": timings,
        "table_i": {"process": "3D reconstruction (SfM; dense mesh imported)", "minutes": total_s / 60.0,
                    "paper_minutes": 118, "panoramas": len(inputs.captures), "paper_panoramas": 174},
        "model": {"source": model.source, "points3D": int(model.equirect.num_points3D()), **model.stats},
        "gps": gps_section(inputs, aligned, options),
        "gcp": gcp_section(inputs, aligned, options, model),
        "mesh": mesh.report if mesh is not None else None,
        "photo_align": aligned.photo.report() if aligned.photo is not None else None,
        "truth": truth,
        "options": options_to_dict(options),
        "machine": _machine(),
    }


def _num(v: Any) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def gps_section(inputs: Inputs, aligned: Aligned, options: ReconstructOptions) -> dict[str, Any]:
    fit = aligned.gps
    final = np.linalg.norm(aligned.sim3.apply(aligned.src) - aligned.dst, axis=1)
    residuals = [{"image": img, "residual_m": float(r), "final_residual_m": float(rf), "inlier": bool(ok)}
                 for img, r, rf, ok in zip(aligned.images, fit.residuals_m, final, fit.inliers, strict=True)]
    return {
        "file": str(inputs.gps.path),
        "fixes_usable": len(inputs.gps.fixes),
        "rejected": inputs.gps.rejected,
        "outliers": [r["image"] for r in residuals if not r["inlier"]],
        "max_error_m": options.max_gps_error_m,
        "used": int(fit.inliers.sum()),
        "ransac_trials": fit.trials,
        "residual_rmse_inliers_m": fit.rmse_inliers_m,
        "residual_rmse_final_m": float(np.sqrt(np.mean(final[fit.inliers] ** 2))),
        "residuals": residuals,
        "registered_without_fix": [c for c in inputs.captures if c not in inputs.gps_enu],
        "sim3_enu_from_sfm": aligned.sim3.to_dict(),
        "mesh_refinement": aligned.refinement or None,
        "expected_accuracy": gps_uncertainty(aligned, options.gps_sigma_m),
        "method": "RANSAC over triples of centre↔fix pairs (metric threshold), Umeyama least squares on the inliers; "
                  "WGS84 → ENU with pyproj" + ("; the final similarity is the weighted fit over GCPs and these inliers "
                                               "(see gcp)" if aligned.gcp_used else ""),
    }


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
    from operators.reconstruct.gcp_fit import click_sigma_px

    fit = aligned.gcp_fit
    used = [t for t in aligned.gcp_tri if t.point is not None and t.name in fit.used]
    sigma_px = fit.sigma_ray_px or (click_sigma_px(used) if used else 0.0)
    sigma_rad = sigma_px * 2.0 * np.pi / g.size[0]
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


def compare_with_truth(project: Project, inputs: Inputs, model: Model, aligned: Aligned) -> dict[str, Any] | None:
    """Centre and rotation errors against ``truth/poses.json`` (demo sites), or None without it."""
    path = project.path("truth", "poses.json")
    if not path.is_file():
        return None
    try:
        truth = PoseSet.read(path).by_image()
    except InputError as exc:
        return {"error": str(exc)}
    images = [c for c in inputs.captures if c in model.poses and c in truth and truth[c].registered]
    if not images:
        return {"error": "no registered panorama appears in truth/poses.json"}
    est = [aligned.final_pose(c, model.poses[c]) for c in images]
    centres = np.array([c for _, c in est])
    true_c = np.array([truth[c].centre for c in images])
    rot_err = [rotation_angle_deg(r, truth[c].rotation) for (r, _), c in zip(est, images, strict=True)]
    out = {"file": str(path), "images": len(images), **_errors(centres, true_c, rot_err)}
    out["per_image"] = [{"image": c, "centre_err_m": float(np.linalg.norm(centres[i] - true_c[i])),
                         "rotation_err_deg": rot_err[i]} for i, c in enumerate(images)]
    out["after_best_fit_to_truth"] = _internal_accuracy(model, images, truth, aligned)
    gps_c = np.array([inputs.gps_enu[c] for c in images if c in inputs.gps_enu])
    gps_t = np.array([truth[c].centre for c in images if c in inputs.gps_enu])
    out["gps_error_rms_m"] = float(np.sqrt(np.mean(((gps_c - gps_t) ** 2).sum(1)))) if len(gps_c) else None
    return out


def _errors(centres: np.ndarray, true_c: np.ndarray, rot_err: list[float]) -> dict[str, float]:
    d = np.linalg.norm(centres - true_c, axis=1)
    return {"centre_rmse_m": float(np.sqrt(np.mean(d ** 2))), "centre_max_m": float(d.max()),
            "rotation_err_deg": float(np.mean(rot_err)), "rotation_err_max_deg": float(np.max(rot_err))}


def _internal_accuracy(model: Model, images: list[str], truth: dict, aligned: Aligned) -> dict[str, float] | None:
    """Errors after the best similarity from the SfM frame onto the truth centres: the SfM's own
    accuracy, with the georeferencing (GPS) error taken out."""
    from operators.reconstruct.frames import world_from_pano

    if len(images) < 3:
        return None
    src = np.array([model.poses[c].centre for c in images])
    true_c = np.array([truth[c].centre for c in images])
    try:
        sim = umeyama(src, true_c)
    except ValueError:
        return None
    rot = [rotation_angle_deg(sim.rotation @ world_from_pano(model.poses[c].rotation), truth[c].rotation)
           for c in images]
    return _errors(sim.apply(src), true_c, rot)


def _machine() -> dict[str, Any]:
    import os
    import platform

    return {"cpus": os.cpu_count(), "platform": platform.platform(), "note": "timings on a shared machine"}


def render_text(r: dict[str, Any]) -> str:
    """A short human-readable summary of the report."""
    def f(v: Any, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    lines = [
        f"reconstruct: {r['registered']}/{r['total']} panoramas registered ({r['model']['source']})",
        f"  reprojection error      {f(r['reprojection_error_px'], '.3f')} px, {r['model']['points3D']} sparse points",
        f"  GPS: {r['gps']['used']} fixes used, residual RMS {f(r['gps']['residual_rmse_inliers_m'], '.2f')} m "
        f"(threshold {r['gps']['max_error_m']:g} m)",
    ]
    if (e := r["gps"].get("expected_accuracy")) and not r.get("gcp"):
        lines.append(f"  expected accuracy of this GPS-only frame: centres σ {e['centre_sigma_median_m']:.2f} m "
                     f"median, rotation σ {e['rotation_sigma_deg']:.2f}° (add GCPs for better)")
    if r["gps"]["outliers"]:
        lines.append(f"  GPS outliers (not used): {', '.join(Path(x).name for x in r['gps']['outliers'])}")
    if r["gps"]["rejected"]:
        lines.append("  GPS fixes rejected: " + "; ".join(f"{Path(k).name}: {v}" for k, v in r["gps"]["rejected"].items()))
    lines += _gcp_lines(r.get("gcp"), f)
    if r["gps"].get("mesh_refinement") and not r["gps"]["mesh_refinement"].get("kept"):
        lines.append(f"  mesh refinement not kept: {r['gps']['mesh_refinement'].get('why')}")
    if p := r.get("photo_align"):
        if p["accepted"]:
            lines.append(f"  photometric refinement ({p['points']} mesh points, {p['observations']} views of them): "
                         f"rotations turned {p['rotation_deg_median']:.3f}° median ({p['rotation_deg_max']:.3f}° max), "
                         f"{p['common_rotation_deg']:.3f}° of it shared (the centres turned with it), centres moved "
                         f"{p.get('shift_m_median', 0.0):.3f} m median (heights {p.get('height_m_median_abs', 0.0):.3f} m); cost "
                         f"{p['cost_before']:.3g} → {p['cost_after']:.3g}"
                         + (f"; centres fitted again on {p['centre_pass_observations']} views away from silhouettes"
                            if p.get("centre_pass_observations") else ""))
        else:
            lines.append(f"  photometric refinement not kept: {p['why']}")
    if r["unregistered"]:
        lines.append(f"  not registered: {', '.join(Path(x).name for x in r['unregistered'])}")
    if r["truth"] and "centre_rmse_m" in r["truth"]:
        t = r["truth"]
        lines.append(f"  vs truth: centre RMSE {t['centre_rmse_m']:.2f} m (max {t['centre_max_m']:.2f}), "
                     f"rotation {t['rotation_err_deg']:.2f}° mean (max {t['rotation_err_max_deg']:.2f}°)")
        if t.get("after_best_fit_to_truth"):
            b = t["after_best_fit_to_truth"]
            lines.append(f"  SfM alone (best fit to truth): centre RMSE {b['centre_rmse_m']:.2f} m, "
                         f"rotation {b['rotation_err_deg']:.2f}° mean")
    if r["mesh"]:
        m = r["mesh"]
        lines.append(f"  mesh: {m['triangles']} triangles, read in the {m['frame_in_file']} frame, "
                     f"sparse points {f(m['sparse_to_mesh_median_m'].get(m['frame_in_file']), '.2f')} m from it (median)")
    times = ", ".join(f"{k[:-2]} {v:.1f}" for k, v in r["timings_s"].items() if k.endswith("_s") and k != "total_s")
    lines.append(f"  time {r['seconds']:.1f} s ({times}); Table I row: {r['table_i']['minutes']:.2f} min "
                 f"for {r['total']} panoramas (paper: 118 min for 174)")
    return "\n".join(lines) + "\n"


def _gcp_lines(g: dict[str, Any] | None, f) -> list[str]:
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
