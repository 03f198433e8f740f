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
from operators.reconstruct.report_gcp import gcp_lines, gcp_section
from operators.reconstruct.uncertainty import gps_uncertainty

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
    lines += gcp_lines(r.get("gcp"), f)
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
