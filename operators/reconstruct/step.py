"""``run_reconstruct`` and ``reconstruct_status``: step ``reconstruct`` as ``mrgrid run``, the CLI and the add-on call it (see the package's docstring)."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import write_json, write_text
from mrgrid.errors import InputError, MrgridError
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from operators.reconstruct.align import ransac_sim3
from operators.reconstruct.gcp import GcpSet, triangulate_gcps
from operators.reconstruct.gcp_fit import fit_with_gcps
from operators.reconstruct.icp import MeshAlign
from operators.reconstruct.inputs import Inputs, check_names, fingerprints, load_inputs
from operators.reconstruct.mesh import MeshFrame
from operators.reconstruct.model import Aligned, Model
from operators.reconstruct.models import PanoPoseSfm
from operators.reconstruct.options import STATE_FILE, STEP, ReconstructOptions


def reconstruct_status(project: Project, options: ReconstructOptions) -> StepStatus:
    """Complete when poses.json validates and state.json matches the current inputs and options."""
    try:
        inputs = load_inputs(project, options, verify=False)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    rec = project.path("reconstruction")
    state = _read_state(rec / STATE_FILE)
    if not state or state.get("fingerprint") != fingerprints(inputs, options)[1]:
        return StepStatus(False, "no reconstruction, or it is stale")
    try:
        poses = PoseSet.read(rec / "poses.json")
    except InputError as exc:
        return StepStatus(False, str(exc))
    return StepStatus(True, f"{len(poses.registered())}/{len(poses.panoramas)} panoramas registered")


def run_reconstruct(project: Project, options: ReconstructOptions, progress: Progress) -> StepResult:
    """SfM (or the existing model), GPS alignment, mesh import, outputs and report (module docstring)."""
    t_start = time.monotonic()
    options.validate()
    inputs = load_inputs(project, options)
    fp_sfm, fp_full = fingerprints(inputs, options)
    rec_dir = project.path("reconstruction")
    progress.set_total(8)
    timings: dict[str, float] = {}
    model = _get_model(project, inputs, options, fp_sfm, progress, timings)
    _check_registered(inputs, model, options)
    t0 = time.monotonic()
    aligned = _align(inputs, model.poses, options)
    progress.advance(note="GPS alignment")
    mesh = _import_mesh(inputs, options, model, aligned)
    timings["align_s"] = time.monotonic() - t0
    progress.advance(note="mesh")
    if options.photo_align and mesh is not None:
        t0 = time.monotonic()
        aligned.photo = _photo_align(inputs, options, model, aligned, mesh.mesh, progress)
        timings["photo_s"] = time.monotonic() - t0
    progress.advance(note="photometric refinement")
    t0 = time.monotonic()
    outputs = _write_outputs(project, inputs, model, aligned, mesh)
    timings["write_s"] = time.monotonic() - t0
    timings["total_s"] = time.monotonic() - t_start
    report = _report(project, inputs, options, model, aligned, mesh, timings)
    write_json(rec_dir / STATE_FILE, {"fingerprint": fp_full, "sfm_fingerprint": fp_sfm})
    write_text(project.path("reports", f"{STEP}.txt"), report_text(report))
    progress.advance(note="report")
    return StepResult(STEP, outputs=outputs, report=report, seconds=timings["total_s"])


def _read_state(path: Path) -> dict[str, Any] | None:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return d if isinstance(d, dict) else None


def _get_model(project: Project, inputs: Inputs, options: ReconstructOptions, fp_sfm: str,
               progress: Progress, timings: dict[str, float]) -> Model:
    from operators.reconstruct import pipeline

    if inputs.model_path is not None:
        model = pipeline.from_existing(project, inputs.captures, inputs.model_path)
        progress.advance(4, note="existing model")
        return model
    return pipeline.from_sfm(project, inputs, options, fp_sfm, progress, timings)


def _check_registered(inputs: Inputs, model: Model, options: ReconstructOptions) -> None:
    if len(model.poses) < options.min_registered:
        missing = [Path(c).name for c in inputs.captures if c not in model.poses]
        raise MrgridError(f"{len(model.poses)}/{len(inputs.captures)} panoramas registered, fewer than "
                          f"min_registered = {options.min_registered}; not registered: {', '.join(missing[:10])}"
                          f"{' …' if len(missing) > 10 else ''} (larger captures, a lower peak_threshold or "
                          "exhaustive matching may help)")


def _align(inputs: Inputs, poses: dict[str, PanoPoseSfm], options: ReconstructOptions) -> Aligned:
    images = [c for c in inputs.captures if c in poses and c in inputs.gps_enu]
    if len(images) < 3:
        raise MrgridError(f"only {len(images)} registered panorama(s) have a usable GPS fix; at least 3 are "
                          f"needed for the metric frame (registered: {len(poses)}, fixes: {len(inputs.gps_enu)})")
    src = np.array([poses[c].centre for c in images])
    dst = np.array([inputs.gps_enu[c] for c in images])
    try:
        fit = ransac_sim3(src, dst, options.max_gps_error_m, seed=options.seed)
    except ValueError as exc:
        raise MrgridError(f"GPS alignment failed: {exc} ({inputs.gps.path})") from None
    aligned = Aligned(fit.sim3, fit, images, src, dst)
    if inputs.gcps is not None:
        _align_gcps(inputs, poses, options, aligned)
    return aligned


def _align_gcps(inputs: Inputs, poses: dict[str, PanoPoseSfm], options: ReconstructOptions, aligned: Aligned) -> None:
    """Triangulate the GCPs in the SfM frame and refit ENU ← SfM to them and the GPS inliers (sfm/gcp.py)."""
    aligned.gps_sigma_m = options.gps_sigma_m
    gcps = inputs.gcps
    if options.gcp_target_m > 0:
        gcps = _refined_gcps(inputs, poses, options, aligned)
    aligned.gcp_tri = triangulate_gcps(gcps, poses, gcps.size, options.max_gcp_ray_px)
    inl = aligned.gps.inliers
    aligned.gcp_fit = fit_with_gcps(aligned.gcp_tri, inputs.gcps.enu, aligned.src[inl], aligned.dst[inl],
                                    aligned.gps.sim3, options.gcp_sigma_m, options.gps_sigma_m,
                                    options.max_gcp_error_m, set(check_names(options)),
                                    options.gcp_anisotropic, inputs.gcps.size[0])
    if aligned.gcp_fit.sim3 is not None:
        aligned.sim3 = aligned.gcp_fit.sim3


def _refined_gcps(inputs: Inputs, poses: dict[str, PanoPoseSfm], options: ReconstructOptions,
                  aligned: Aligned) -> GcpSet:
    """The GCP set with every click refined to its target's centre (``gcp_refine``); distances from the GPS frame."""
    from operators.reconstruct.gcp_refine import refine_clicks
    from operators.reconstruct.rig import vehicle_mask

    g = inputs.gcps
    ranges = {(o.image, o.gcp): float(np.linalg.norm(g.enu[o.gcp] - aligned.gps.sim3.apply(poses[o.image].centre)))
              for o in g.observations if o.image in poses}
    mask = vehicle_mask(inputs.mask_path, g.size, 0)
    report = refine_clicks(inputs.root, g.observations, ranges, options.gcp_target_m, mask,
                           options.gcp_refine_max_px)
    aligned.gcp_refine = report
    moved = {(c.image, c.gcp): c.refined for c in report.clicks}
    return dataclasses.replace(g, observations=[dataclasses.replace(o, x_px=moved[o.image, o.gcp][0],
                                                                    y_px=moved[o.image, o.gcp][1])
                                                for o in g.observations])


def _import_mesh(inputs: Inputs, options: ReconstructOptions, model: Model, aligned: Aligned) -> Any | None:
    """The MeshImport in ENU, refining ``aligned`` on it when ``align_to_mesh``."""
    if inputs.mesh_path is None:
        return None
    from operators.reconstruct.mesh import import_mesh

    points_sfm = _sparse_points(model.equirect)
    centres = np.array([aligned.world_pose(p)[1] for p in model.poses.values()])
    imp = import_mesh(inputs.mesh_path, options.mesh_frame, aligned.sim3, centres, aligned.sim3.apply(points_sfm),
                      options.max_extent_ratio, options.max_mesh_fit_share, options.max_gps_error_m,
                      loaded=inputs.mesh)
    if options.mesh_align != MeshAlign.OFF and imp.report["frame_in_file"] == MeshFrame.SITE.value and len(points_sfm):
        from operators.reconstruct.icp import refine_on_mesh

        aligned.refinement = {"mode": options.mesh_align.value, **refine_on_mesh(
            imp.mesh, points_sfm, aligned, options.mesh_align, options.max_gps_error_m,
            max_gcp_error_m=options.max_gcp_error_m)}
    return imp


#: Captures wider than this are reduced (area average) for the photometric refinement.
PHOTO_MAX_WIDTH = 2048


def _photo_align(inputs: Inputs, options: ReconstructOptions, model: Model, aligned: Aligned, mesh: Any,
                 progress: Progress) -> Any:
    """Every registered panorama's rotation refined on the mesh (``photo.refine_photometric``)."""
    from mrgrid.images import EXPOSURE_FILE, read_exposures
    from operators.complete_sky.inputs import read_capture
    from operators.reconstruct.photo import PhotoAlignSettings, luminance, refine_photometric
    from operators.reconstruct.rig import vehicle_mask

    names = [c for c in inputs.captures if c in model.poses]
    stops = read_exposures(inputs.root / "inputs" / EXPOSURE_FILE)
    lum, valid, mask = [], [], None
    for c in names:
        progress.check()
        img, saturated = read_capture(inputs.root / c, 255, stops.get(c, 0.0))
        if mask is None:
            mask = vehicle_mask(inputs.mask_path, (img.shape[1], img.shape[0]), options.mask_dilate_px)
        y, ok = luminance(img), ~mask & ~saturated
        if y.shape[1] > PHOTO_MAX_WIDTH:  # 0.18° a pixel is enough, and 3 copies of each stay in memory
            import cv2

            size = (PHOTO_MAX_WIDTH, PHOTO_MAX_WIDTH // 2)
            y = cv2.resize(y, size, interpolation=cv2.INTER_AREA)
            ok = cv2.resize((~ok).astype(np.float32), size, interpolation=cv2.INTER_AREA) == 0
        lum.append(y)
        valid.append(ok)
    poses = [aligned.world_pose(model.poses[c]) for c in names]
    return refine_photometric(names, [r for r, _ in poses], [c for _, c in poses], lum, valid, mesh,
                              PhotoAlignSettings(max_points=options.photo_max_points, fit_height=options.photo_fit_height,
                                                 fit_position=options.photo_fit_position,
                                                 highpass_px=options.photo_highpass_px,
                                                 gcp_weight=options.photo_gcp_weight,
                                                 silhouette_deg=options.photo_silhouette_deg),
                              check=progress.check, anchors=_photo_anchors(inputs, options, model, aligned, names))


def _photo_anchors(inputs: Inputs, options: ReconstructOptions, model: Model, aligned: Aligned,
                   names: list[str]) -> list[Any] | None:
    """Each panorama's rays to the GCPs of the GCP fit (``photo.Anchor``; not the check points nor the rejected),
    in its pano frame at the pose the refinement starts from; None without a GCP fit."""
    from operators.reconstruct.gcp_fit import click_sigma_rad
    from operators.reconstruct.photo import Anchor

    fit = aligned.gcp_fit
    if fit is None or fit.sim3 is None or inputs.gcps is None:
        return None
    used = [t for t in aligned.gcp_tri if t.name in fit.used]
    click_rad = click_sigma_rad(fit, aligned.gcp_tri, inputs.gcps.size[0])
    rays: dict[str, list[tuple[np.ndarray, np.ndarray, float]]] = {n: [] for n in names}
    for t in used:
        x = inputs.gcps.enu[t.name]
        for image, d in zip(t.images, t.dirs, strict=True):
            if image not in rays:
                continue
            c = aligned.world_pose(model.poses[image])[1]
            survey = options.gcp_sigma_m / max(float(np.linalg.norm(x - c)), 1e-3)
            rays[image].append((x, aligned.pano_dirs(model.poses[image], d)[0], float(np.hypot(click_rad, survey))))
    return [Anchor(np.array([p for p, _, _ in v]).reshape(-1, 3), np.array([d for _, d, _ in v]).reshape(-1, 3),
                   np.array([e for _, _, e in v])) if v else None for v in (rays[n] for n in names)]


def _sparse_points(model: Any) -> np.ndarray:
    pts = [p.xyz for p in model.points3D.values() if p.track.length() >= 2]
    return np.asarray(pts, float).reshape(-1, 3)


def _write_outputs(project: Project, inputs: Inputs, model: Model, aligned: Aligned, mesh: Any | None) -> list[Path]:
    from operators.reconstruct import pipeline

    rec_dir = project.path("reconstruction")
    out = pipeline.write_models(rec_dir, model, aligned.sim3)
    out.append(_write_poses(rec_dir / "poses.json", inputs, model, aligned))
    if mesh is not None:
        from operators.reconstruct.mesh import write_ply

        out.append(write_ply(rec_dir / "real_mesh.ply", mesh.mesh))
    return out


def _write_poses(path: Path, inputs: Inputs, model: Model, aligned: Aligned) -> Path:
    panos = []
    for image in inputs.captures:
        time_utc = inputs.gps.times.get(image)
        if image in model.poses:
            r, c = aligned.final_pose(image, model.poses[image])
            panos.append(PanoPose(image, r, c, time_utc))
        else:
            panos.append(PanoPose(image, None, None, time_utc))
    extra = {"enu_from_sfm": aligned.sim3.to_dict(), "model": model.source,
             "gps_outliers": [img for img, ok in zip(aligned.images, aligned.gps.inliers, strict=True) if not ok],
             "gcp_used": aligned.gcp_fit.used if aligned.gcp_used else []}
    return PoseSet(panos, source=_source_label(model), extra=extra).write(path)


def _source_label(model: Model) -> str:
    try:
        from importlib.metadata import version

        v = version("pycolmap")
    except Exception:  # noqa: BLE001 - metadata may be missing in odd installs
        v = "?"
    return f"pycolmap {v} + GPS ({model.source})"


def _report(project: Project, inputs: Inputs, options: ReconstructOptions, model: Model, aligned: Aligned,
            mesh: Any | None, timings: dict[str, float]) -> dict[str, Any]:
    from operators.reconstruct.report import build_report

    return build_report(project, inputs, options, model, aligned, mesh, timings)


def report_text(report: dict[str, Any]) -> str:
    from operators.reconstruct.report import render_text

    return render_text(report)
