"""``run_demo_site``: generate a demo heritage site as a ready project folder plus ``truth/``.

Order: plan every random choice (pure numpy), write the pure outputs (sky, ground
texture, mask, GPS, poses, project.json), build the palace in its own Blender session
and save it as a user's asset (``inputs/virtual/palace.blend`` + ``palace.glb``), build
the real world in a fresh session and *append* the palace from that asset (as a user
would), save ``truth/site.blend``, write the true and survey meshes, render the captures,
then the figures and ``truth/site.json``. Every file is written atomically.
"""

from __future__ import annotations

import csv
import io
import os
import platform
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import atomic_path, sha256_file, write_json, write_text
from mrgrid.conventions import encode_srgb8
from mrgrid.errors import InputError
from mrgrid.exr import write_exr
from mrgrid.grid import GridSpec
from mrgrid.options import options_to_dict
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.progress import Progress
from mrgrid.project import Project, ProjectSettings, Site

from . import figures, flight, gcp, palace, sun, survey, terrain
from .geometry import concat
from .options import PRESETS, DemoSiteOptions, Size

SITE_FORMAT = "mrgrid-demo-site"
SITE_VERSION = "1.0"


@dataclass
class DemoSiteResult:
    """What ``run_demo_site`` wrote."""

    root: Path
    """The project folder."""
    outputs: list[Path] = field(default_factory=list)
    """Every file written."""
    report: dict[str, Any] = field(default_factory=dict)
    """The contents of ``truth/site.json``."""
    seconds: float = 0.0
    """Wall time of the whole generation."""


@dataclass(frozen=True)
class Plan:
    """Every random choice of a site, drawn before anything is built."""

    options: DemoSiteOptions
    layout: terrain.SiteLayout
    sky: np.ndarray
    alignment: sun.SunAlignment
    flight: flight.Flight
    grid: GridSpec
    gcps: gcp.Gcps

    @property
    def images(self) -> list[str]:
        return [f"inputs/captures/c{i:03d}.png" for i in range(self.options.n_captures)]


def make_plan(options: DemoSiteOptions) -> Plan:
    """The site's layout, aligned sky, flight and grid (pure; no files written)."""
    o = options
    reach = o.area_m / 2 + o.flight_margin_m
    layout = terrain.make_layout(o.seed, o.terrain_size_m, o.texture_size_m, reach, o.altitude_m, o.n_trees)
    hdri = sun.read_rgb_exr(sun.hdri_path(o.hdri))
    sky, alignment = sun.align_sky(hdri, o.hdri, date.fromisoformat(o.date), o.lat_deg, o.lon_deg, o.height_m,
                                   o.afternoon)
    fl = flight.make_flight(o, alignment.time_utc)
    grid = GridSpec.centred((o.area_m, o.area_m), o.grid_spacing_m, o.altitude_m)
    gcps = gcp.plan_gcps(o, layout, fl.centres)
    return Plan(o, layout, sky, alignment, fl, grid, gcps)


def _prepare_folder(out_dir: str | Path, overwrite: bool) -> Project:
    root = Path(out_dir)
    project = Project(root)
    if project.exists() and not overwrite:
        raise InputError(project.settings_file, "already exists; choose another --out or pass --overwrite")
    if root.exists() and not root.is_dir():
        raise InputError(root, "exists and is not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = root / ".mrgrid-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(root, f"cannot write the output folder ({exc.strerror or exc})") from None
    return project


@contextmanager
def _timed(timings: dict[str, float], name: str):
    t0 = time.perf_counter()
    yield
    timings[name] = round(time.perf_counter() - t0, 2)


def run_demo_site(out_dir: str | Path, options: DemoSiteOptions | None = None, progress: Progress | None = None,
                  overwrite: bool = False) -> DemoSiteResult:
    """Generate the demo site described by ``options`` (default: the ``tiny`` preset) into ``out_dir``."""
    options = options or PRESETS[Size.TINY]
    options.check(out_dir)
    project = _prepare_folder(out_dir, overwrite)
    progress = progress or Progress.silent("demo-site")
    progress.set_total(options.n_captures + 3)
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    outputs: list[Path] = []
    with _timed(timings, "plan_s"):
        plan = make_plan(options)
    with _timed(timings, "inputs_s"):
        outputs += _write_pure_outputs(project, plan)
    from operators.demo_site.blender import capture, scene  # bpy from here on

    with _timed(timings, "palace_s"):
        outputs += capture.build_palace_asset(project, plan)
    progress.advance(note="palace")
    with _timed(timings, "site_s"):
        meshes, site_files = capture.build_site(project, plan)
        outputs += site_files
    with _timed(timings, "meshes_s"):
        mesh_report, mesh_files = _write_meshes(project, plan, meshes)
        outputs += mesh_files
    with _timed(timings, "gcp_s"):
        gcp_report, gcp_files = _write_gcp_observations(project, plan, meshes)
        outputs += gcp_files
    progress.advance(note="site")
    with _timed(timings, "captures_s"):
        for i, image in enumerate(plan.images):
            outputs.append(capture.render_capture(project, plan, i, image))
            progress.advance(note=Path(image).name)
    with _timed(timings, "figures_s"):
        outputs += _write_figures(project, plan)
    progress.advance(note="figures")
    timings["total_s"] = round(time.perf_counter() - t0, 2)
    report = _report(project, plan, mesh_report, timings, scene.blender_version())
    report["gcp"] = gcp_report
    outputs.append(write_json(project.path("truth", "site.json"), report))
    return DemoSiteResult(project.root, outputs, report, timings["total_s"])


# ----------------------------------------------------------------- pure outputs
def _write_pure_outputs(project: Project, plan: Plan) -> list[Path]:
    o = plan.options
    settings = ProjectSettings(
        name=f"demo site (seed {o.seed})",
        site=Site(o.lat_deg, o.lon_deg, o.height_m, sun.iso_utc(plan.alignment.time_utc)),
        grid=plan.grid,
        steps={"resample": {"face_size": o.view_face_size},
               # the sun a cube view cannot carry comes from a lamp, as the paper's artists did
               "bake": {"samples": o.bake_samples, "sun_strength": round(sun.sun_irradiance(plan.sky), 3)}},
    )
    project.create(settings, overwrite=True)
    truth = project.path("truth")
    truth.mkdir(parents=True, exist_ok=True)
    out = [project.settings_file]
    out.append(write_exr(truth / "sky.exr", plan.sky, half=False,
                         header={"mrgrid": "true sky: world equirect convention, linear Rec.709"}))
    albedo = terrain.ground_albedo(plan.layout, o.texture_px, o.seed)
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


def _write_gcp_observations(project: Project, plan: Plan, meshes: dict) -> tuple[dict | None, list[Path]]:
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


def _write_meshes(project: Project, plan: Plan, meshes: dict) -> tuple[dict, list[Path]]:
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


# ----------------------------------------------------------------- figures
def write_figures(project_root: str | Path) -> list[Path]:
    """Redraw ``truth/figures/`` of an existing demo project from its truth scene and options."""
    import json

    from mrgrid.options import options_from_dict
    from operators.demo_site.blender import reference

    root = Path(project_root)
    site = json.loads((root / "truth" / "site.json").read_text(encoding="utf-8"))
    plan = make_plan(options_from_dict(DemoSiteOptions, site["options"], source=str(root / "truth" / "site.json")))
    reference.open_truth_scene(root)
    return _write_figures(Project(root), plan)


def _write_figures(project: Project, plan: Plan) -> list[Path]:
    from PIL import Image

    from operators.demo_site.blender import capture

    o = plan.options
    figs = project.path("truth", "figures")
    imgs = [np.asarray(Image.open(project.root / p).convert("RGB")) for p in plan.images]
    mask = flight.vehicle_mask(o.width, o.height, o.mask_elevation_deg)
    sheet = figures.contact_sheet(imgs, [f"{Path(p).stem}  z={c[2]:.1f} m" for p, c in
                                         zip(plan.images, plan.flight.centres, strict=True)],
                                  mask=mask, thumb_w=200 if o.n_captures <= 12 else 160)
    out = [figs / "contact_sheet.png"]
    figures.save_small_png(out[0], sheet)
    half = min(o.texture_size_m / 2, o.area_m / 2 + o.flight_margin_m + 90.0)
    top = capture.render_top_view(half, 512 if o.n_captures <= 12 else 768, 8 if o.n_captures <= 12 else 16)
    x0, y0, x1, y1 = palace.COMPOUND
    ann = figures.annotate_top_view(top, half, plan.flight.centres, plan.flight.gps_enu, plan.grid.positions()[:, :2],
                                    [(x0, y0, x1, y1)], f"demo site seed {o.seed}: {o.n_captures} captures, "
                                    f"{plan.grid.counts[0]}x{plan.grid.counts[1]} grid")
    out.append(figs / "top_view.png")
    figures.save_small_png(out[1], ann)
    return out


# ----------------------------------------------------------------- report
def _report(project: Project, plan: Plan, mesh_report: dict, timings: dict, blender: str) -> dict:
    o = plan.options
    fl = plan.flight
    err = fl.gps_enu - fl.centres
    files = {}
    for p in sorted(project.root.rglob("*")):
        if p.is_file() and p.name != "site.json":
            rel = p.relative_to(project.root).as_posix()
            files[rel] = {"bytes": p.stat().st_size, "sha256": sha256_file(p)}
    return {
        "format": SITE_FORMAT, "version": SITE_VERSION,
        "note": "ground truth of a synthetic demo site; never read by the pipeline",
        "options": options_to_dict(o),
        "site": {"origin_wgs84": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "height_m": o.height_m},
                 "capture_time_utc": sun.iso_utc(plan.alignment.time_utc), "local_date": o.date},
        "sun": plan.alignment.to_dict(),
        "grid": plan.grid.to_dict(),
        "flight": {
            "n_captures": o.n_captures, "resolution": [o.width, o.height],
            "mean_altitude_m": float(fl.centres[:, 2].mean()),
            "altitude_range_m": [float(fl.centres[:, 2].min()), float(fl.centres[:, 2].max())],
            "duration_s": float((fl.times[-1] - fl.times[0]).total_seconds()),
            "gps_error_rms_m": {"east": float(np.sqrt((err[:, 0] ** 2).mean())),
                                "north": float(np.sqrt((err[:, 1] ** 2).mean())),
                                "up": float(np.sqrt((err[:, 2] ** 2).mean()))},
            "camera": "Cycles equirectangular panoramic camera, world_from_cam = world_from_pano @ "
                      "mrgrid.conventions.equirect_world_from_cam()",
        },
        "vehicle": {"mask": "inputs/mask.png (white = missing)", "elevation_above_deg": o.mask_elevation_deg,
                    "struts_azimuth_deg": list(flight.STRUT_AZIMUTHS_DEG),
                    "strut_half_width_deg": flight.STRUT_HALF_WIDTH_DEG, "strut_low_deg": flight.STRUT_LOW_DEG,
                    "how": "painted into each capture after rendering (same pixels in every image)"},
        "meshes": mesh_report,
        "real_world": {"buildings": len(plan.layout.buildings), "trees": int(len(plan.layout.trees)),
                       "gate_xy": list(terrain.GATE_XY), "pond": list(plan.layout.pond),
                       "water_level_m": terrain.WATER_LEVEL},
        "render": {"engine": "Cycles CPU", "blender": blender, "samples": o.samples, "denoiser": "OpenImageDenoise",
                   "seed": o.seed, "threads": o.threads, "machine": f"{platform.machine()} {os.cpu_count()} cpus"},
        "timings": timings,
        "files": files,
    }


__all__ = ["DemoSiteResult", "Plan", "make_plan", "run_demo_site", "write_figures"]
