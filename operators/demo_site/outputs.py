"""The demo site's files that need no Blender: GPS, GCPs and their observations, the survey and truth meshes."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from mrgrid.atomic import atomic_path, write_text
from mrgrid.conventions import encode_srgb8
from mrgrid.exr import write_exr
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.project import Project, ProjectSettings, Site
from operators.demo_site import ground
from operators.demo_site.plan import Plan

from . import figures, flight, gcp, palace, sun, survey
from .geometry import concat


# ----------------------------------------------------------------- pure outputs
def write_pure_outputs(project: Project, plan: Plan) -> list[Path]:
    o = plan.options
    settings = ProjectSettings(
        name=f"demo site (seed {o.seed})",
        site=Site(o.lat_deg, o.lon_deg, o.height_m, sun.iso_utc(plan.alignment.time_utc)),
        grid=plan.grid,
        # nothing here comes from the truth: the bake's sun lamp is the one complete-sky estimates
        # from the captures' shadows (sky/sun.json); truth/site.json keeps the true one to compare
        steps={"resample": {"face_size": o.view_face_size}, "bake": {"samples": o.bake_samples}},
    )
    project.create(settings, overwrite=True)
    truth = project.path("truth")
    truth.mkdir(parents=True, exist_ok=True)
    out = [project.settings_file]
    out.append(write_exr(truth / "sky.exr", plan.sky, half=False,
                         header={"mrgrid": "true sky: world equirect convention, linear Rec.709"}))
    albedo = ground.ground_albedo(plan.layout, o.texture_px, o.seed)
    out.append(figures.write_png(truth / "terrain_albedo.png", encode_srgb8(albedo)))
    mask = flight.vehicle_mask(o.width, o.height, o.mask_elevation_deg)
    out.append(figures.write_png(project.path("inputs", "mask.png"), (mask * 255).astype(np.uint8)))
    out.append(_write_gps(project.path("inputs", "gps.csv"), plan))
    if o.n_gcps:
        out.append(write_text(project.path("inputs", "gcp.csv"), gcp.gcp_csv(plan.gcps)))
    poses = PoseSet(
        [PanoPose(img, r, c, sun.iso_utc(t)) for img, r, c, t in
         zip(plan.images, plan.flight.world_from_pano, plan.flight.centres, plan.flight.times, strict=True)],
        source="truth (mrgrid demo-site)",
        extra={"note": "exact poses the captures were rendered with; never read by the pipeline"},
    )
    out.append(poses.write(truth / "poses.json"))
    return out


def _write_gps(path: Path, plan: Plan) -> Path:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["image", "lat_deg", "lon_deg", "height_m", "time_utc"])
    for img, (lat, lon, h), t in zip(plan.images, plan.flight.gps_wgs84, plan.flight.times, strict=True):
        w.writerow([img, f"{lat:.9f}", f"{lon:.9f}", f"{h:.3f}", sun.iso_utc(t)])
    return write_text(path, buf.getvalue())


def write_gcp_observations(project: Project, plan: Plan, meshes: dict) -> tuple[dict | None, list[Path]]:
    """``inputs/gcp_observations.csv`` (the clicks, visibility tested against the truth mesh) and the report."""
    o = plan.options
    if not o.n_gcps:
        return None, []
    real = _real_mesh(meshes)
    mask = flight.vehicle_mask(o.width, o.height, o.mask_elevation_deg)
    rows, dropped = gcp.observations(plan.gcps, plan.flight.world_from_pano, plan.flight.centres, plan.images,
                                     real, mask, o.gcp_click_sigma_px, o.seed)
    path = write_text(project.path("inputs", "gcp_observations.csv"), gcp.observations_csv(rows))
    err = plan.gcps.survey_enu - plan.gcps.true_enu
    report = {
        "n": o.n_gcps, "marker_m": o.gcp_marker_m, "survey_sigma_m": o.gcp_sigma_m,
        "click_sigma_px": o.gcp_click_sigma_px,
        "survey_error_rms_m": float(np.sqrt(np.mean((err ** 2).sum(1)))),
        "observations": len(rows), "dropped": dropped,
        "targets": [{"name": n, "true_enu": [float(v) for v in p],
                     "observed_in": sum(1 for r in rows if r[1] == n)}
                    for n, p in zip(plan.gcps.names, plan.gcps.true_enu, strict=True)],
        "how": "operators/demo_site/gcp.py: true projection through the truth pose + N(0, click_sigma_px), "
               "kept where not under the vehicle mask and not occluded (segment test on the truth mesh)",
    }
    return report, [path]


def _real_mesh(meshes: dict) -> tuple[np.ndarray, np.ndarray]:
    parts = [meshes["terrain"], meshes["mountains"], meshes["water"], meshes["structures"]]
    if "markers" in meshes:
        parts.append(meshes["markers"])
    return concat(parts)


def _write_ply(path: Path, v: np.ndarray, f: np.ndarray) -> Path:
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(v, float), np.asarray(f, np.int64), process=False)
    with atomic_path(path) as tmp:
        mesh.export(tmp, file_type="ply", encoding="binary")
    return path


def write_meshes(project: Project, plan: Plan, meshes: dict) -> tuple[dict, list[Path]]:
    o = plan.options
    real = _real_mesh(meshes)
    virtual = concat([(m.vertices @ flight.rot_z(rot).T + [x, y, 0.0], m.faces)
                      for _, m, rot, (x, y) in palace.buildings(o.palace_detail)])
    files = [_write_ply(project.path("truth", "real_mesh.ply"), *real),
             _write_ply(project.path("truth", "virtual_mesh.ply"), *virtual)]
    sv, sf = survey.make_survey(*real, o.survey_keep, o.survey_noise_m, o.seed)
    files.append(_write_ply(project.path("inputs", "real_mesh.ply"), sv, sf))
    reach = o.area_m / 2 + o.flight_margin_m
    err = survey.mesh_error((sv, sf), real, max_edge=2.0 * o.terrain_cell_m, n_samples=20000, seed=o.seed,
                            region=reach + 50.0)
    report = {
        "truth_real_triangles": int(len(real[1])), "truth_virtual_triangles": int(len(virtual[1])),
        "survey_triangles": int(len(sf)), "survey_keep": o.survey_keep, "survey_noise_m": o.survey_noise_m,
        "survey_error": err,
    }
    return report, files
