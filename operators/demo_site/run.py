"""``run_demo_site``: generate a demo heritage site as a ready project folder plus ``truth/``.

Order: plan every random choice (pure numpy), write the pure outputs (sky, ground
texture, mask, GPS, poses, project.json), build the palace in its own Blender session
and save it as a user's asset (``inputs/virtual/palace.blend`` + ``palace.glb``), make the
live objects (``live_objects``: animated glTF walkers and a cart in ``inputs/live/*.glb``, each
built in a scratch scene of its own, and ``scene.json`` beside them), build the real world in
a fresh session and *append* the palace from that asset (as a user would), save
``truth/site.blend``, write the true and survey meshes, render the captures, then the
figures and ``truth/site.json``. Every file is written atomically.
"""

from __future__ import annotations

import os
import platform
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import sha256_file, write_json, write_text
from mrgrid.errors import InputError
from mrgrid.images import EXPOSURE_FILE
from mrgrid.jsonio import read_json
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import FOLDERS, Project
from operators.demo_site.outputs import write_gcp_observations, write_meshes, write_pure_outputs
from operators.demo_site.plan import Plan, make_plan

from . import figures, flight, live_scene, palace, sun, terrain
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


def existing_site(out: str | Path, options: DemoSiteOptions) -> bool:
    """True when ``out`` holds a finished demo site made with exactly ``options`` (``mrgrid demo`` and
    ``mrgrid bench reconstruct`` reuse it); InputError naming ``out`` when it holds one made otherwise."""
    out = Path(out)
    site = out / "truth" / "site.json"
    if not (out / "project.json").is_file() or not site.is_file():
        return False
    made, want = read_json(site).get("options") or {}, options_to_dict(options)
    default = options_to_dict(type(options)())
    # an option added since the site was made counts as its default then
    if {**{k: v for k, v in default.items() if k not in made}, **made} != want:
        raise InputError(out, "holds a demo site made with other options (size or seed); "
                              "choose another --out or remove it")
    return True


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
        outputs += write_pure_outputs(project, plan)
    from operators.demo_site.blender import capture, scene  # bpy from here on

    with _timed(timings, "palace_s"):
        outputs += capture.build_palace_asset(project, plan)
    progress.advance(note="palace")
    if options.live_objects:  # before the truth scene: build_site starts a fresh session
        with _timed(timings, "live_s"):
            outputs += _write_live_objects(project, plan)
    with _timed(timings, "site_s"):
        meshes, site_files = capture.build_site(project, plan)
        outputs += site_files
    with _timed(timings, "meshes_s"):
        mesh_report, mesh_files = write_meshes(project, plan, meshes)
        outputs += mesh_files
    with _timed(timings, "gcp_s"):
        gcp_report, gcp_files = write_gcp_observations(project, plan, meshes)
        outputs += gcp_files
    progress.advance(note="site")
    with _timed(timings, "captures_s"):
        stops = []
        for i, image in enumerate(plan.images):
            if options.transient_vehicles:
                capture.place_transients(plan.transients[i])
            path, s = capture.render_capture(project, plan, i, image)
            outputs.append(path)
            stops.append(s)
            progress.advance(note=Path(image).name)
        capture.remove_transients()
        rows = "".join(f"{image},{s:g}\n" for image, s in zip(plan.images, stops, strict=True))
        outputs.append(write_text(project.path("inputs", EXPOSURE_FILE), "image,exposure_stops\n" + rows))
    with _timed(timings, "figures_s"):
        outputs += _write_figures(project, plan)
    progress.advance(note="figures")
    timings["total_s"] = round(time.perf_counter() - t0, 2)
    report = _report(project, plan, mesh_report, timings, scene.blender_version())
    report["gcp"] = gcp_report
    if options.transient_vehicles:
        from operators.demo_site.transients import VEHICLE_SIZE_M

        report["transients"] = {"vehicles": options.transient_vehicles, "size_m": list(VEHICLE_SIZE_M),
                                "per_capture": {img: np.round(plan.transients[i], 3).tolist()
                                                for i, img in enumerate(plan.images)},
                                "note": "x, y, z, heading° of each vehicle; seen by the captures only"}
    outputs.append(write_json(project.path("truth", "site.json"), report))
    return DemoSiteResult(project.root, outputs, report, timings["total_s"])


def _write_live_objects(project: Project, plan: Plan) -> list[Path]:
    """``inputs/live/*.glb`` (built in scratch scenes: no truth scene ever holds them) and ``scene.json``."""
    from operators.demo_site.blender import live_assets

    folder = project.path(live_scene.LIVE_ROLE)
    return [*live_assets.build_live_assets(folder), live_scene.write_live_scene(project, plan)]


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
        "live_objects": _live_report(plan) if o.live_objects else None,
        "timings": timings,
        "files": files,
    }


def _live_report(plan: Plan) -> dict:
    scene = live_scene.live_scene(plan)
    return {"scene": f"{FOLDERS[live_scene.LIVE_ROLE]}/{live_scene.SCENE_FILE}", "models": scene["models"],
            "objects": [o["name"] for o in scene["objects"]],
            "note": "animated glTF models for the viewers (docs/live-objects.md); the captures and truth/ never see them"}


__all__ = ["DemoSiteResult", "Plan", "make_plan", "run_demo_site", "write_figures"]
