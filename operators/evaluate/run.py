"""``run_evaluate``: the whole evaluation of a demo project, resumable (see the package docstring)."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import STEPS, run_pipeline
from operators.evaluate.evaluation import Evaluation, evaluation_folder, view_metrics

from .grids import (
    make_subproject,
    needed_points,
    run_if_incomplete,
    study_grid,
    study_steps,
    subproject_name,
)
from .options import EvaluateOptions
from .reference import render_references, truth_blend
from .renders import CONFIGS, render_views
from .viewpoints import make_views

log = logging.getLogger("mrgrid.evaluate")

#: The steps a study grid runs (the project's reconstruction and sky are shared).
STUDY_STEPS = ("resample", "bake", "simplify", "package")
REGIONS = ("all", "virtual", "real")


def virtual_target(project: Project) -> np.ndarray:
    """Where the views look: the centre of the virtual model's box (truth/virtual_mesh.ply), else the grid's."""
    import trimesh

    path = project.path("truth", "virtual_mesh.ply")
    if path.is_file():
        try:
            return np.asarray(trimesh.load(path, process=False).bounds, float).mean(axis=0)
        except Exception as exc:  # noqa: BLE001 - one line naming the file
            raise InputError(path, f"cannot read the virtual model's mesh: {type(exc).__name__}: {exc}") from exc
    lo, hi = project.load().grid.bounds()
    return (np.asarray(lo) + np.asarray(hi)) / 2


def run_evaluate(project: Project, options: EvaluateOptions, progress: Progress) -> Evaluation:
    """Run the pipeline where needed, then the references, the study, the baselines and the report."""
    from .report import write_report

    options.validate()
    truth_blend(project.root)
    grid = project.load().grid
    ev = Evaluation(project, options, evaluation_folder(project, options), [])
    ev.out.mkdir(parents=True, exist_ok=True)
    ev.views = make_views(grid, virtual_target(project), options)
    study = [study_grid(grid, s) for s in options.spacings_m]
    needed = [needed_points(g, np.array([v.position for v in ev.views])) for g in study]
    budget_units = 0
    if options.budget:
        from .budget import ROWS, budget_spacings

        budget_units = (len(ROWS) + len(ev.views)) * len(budget_spacings(ev))  # rows, grid-point references
    ghost_units = (3 if options.ghosts else 0) + (options.live_views if options.live else 0)
    progress.set_total(1 + len(ev.views) + sum(len(STUDY_STEPS) for _ in study) + 3 + budget_units + ghost_units)

    t = time.monotonic()
    run_pipeline(project, progress_mode="none")
    ev.seconds["pipeline"] = time.monotonic() - t
    progress.advance(1, "pipeline")

    t = time.monotonic()
    ev.references = render_references(project.root, ev.views, options, ev.out / "reference", progress)
    ev.seconds["references"] = time.monotonic() - t

    from online_viewer.headless import create_context

    ctx = create_context()
    try:
        t = time.monotonic()
        for g, pts in zip(study, needed, strict=True):
            ev.grids.append(_study_one(ev, ctx, g, pts, progress))
        ev.seconds["grid_study"] = time.monotonic() - t
        t = time.monotonic()
        _baselines(ev, ctx, progress)
        ev.seconds["baselines"] = time.monotonic() - t
        _optional_studies(ev, ctx, progress)
    finally:
        ctx.release()
    ev.stage_seconds = stage_seconds(project)
    if options.viewer_fps:
        t = time.monotonic()
        ev.viewer_fps = _viewer_fps(ev)
        ev.seconds["viewer_fps"] = time.monotonic() - t
    progress.advance(1, "viewer fps")
    write_report(ev)
    progress.advance(1, "report")
    return ev


def _optional_studies(ev: Evaluation, ctx, progress: Progress) -> None:
    """The error budget (``--budget``) and the ghost study (``--ghosts``), when asked for."""
    if ev.options.budget:
        from .budget import run_budget

        t = time.monotonic()
        ev.budget = run_budget(ev, ctx, progress)
        ev.seconds["budget"] = time.monotonic() - t
    if ev.options.ghosts:
        from .ghosts import run_ghosts

        t = time.monotonic()
        ev.ghosts = run_ghosts(ev, progress)
        ev.seconds["ghosts"] = time.monotonic() - t
    if ev.options.live:
        from .live import run_live

        t = time.monotonic()
        ev.live = run_live(ev, ctx, progress)
        ev.seconds["live"] = time.monotonic() - t


def _measure(ev: Evaluation, label: str, images: dict[str, np.ndarray]) -> None:
    ev.images[label] = images
    ev.per_view[label] = view_metrics(ev, images, ev.views)


def _study_one(ev: Evaluation, ctx, g: GridSpec, pts: list[int], progress: Progress) -> dict[str, Any]:
    """Resample, bake, simplify and package one study grid (only ``pts``), then render and measure it."""
    o, parent = ev.options, ev.project
    folder = ev.out / "grids" / subproject_name(g.spacing[0])
    sub = Project(make_subproject(parent.root, folder, g, study_steps(parent, o, pts)))
    for name in STUDY_STEPS:
        progress.check()
        run_if_incomplete(sub, name)
        progress.advance(1, f"{g.spacing[0]:g} m {name}")
    seconds = {k: v for k, v in stage_seconds(sub).items() if k in STUDY_STEPS}
    label = f"grid-{g.spacing[0]:g}"
    _measure(ev, label, render_views(ctx, sub.path("online"), ev.views, o.width, o.height, o.fov_y_deg,
                                     ["method"], o.view_filter)["method"])
    return {"label": label, "spacing_m": float(g.spacing[0]), "grid": g.to_dict(), "points_in_grid": g.n_points,
            "points_rendered": len(pts), "folder": str(folder), "seconds": seconds,
            "dataset": str(sub.path("online"))}


def _baselines(ev: Evaluation, ctx, progress: Progress) -> None:
    """The full method and the baselines on the project's own dataset (its spacing)."""
    o = ev.options
    online = ev.project.path("online")
    configs = ["method", *[b for b in o.baselines if b in CONFIGS]]
    for label, images in render_views(ctx, online, ev.views, o.width, o.height, o.fov_y_deg, configs,
                                      o.view_filter).items():
        _measure(ev, label, images)
    progress.advance(1, "baselines")
    if "textured_mesh" in o.baselines:
        from .textured import render_textured_baseline

        _measure(ev, "textured_mesh", render_textured_baseline(ctx, ev.project, ev.views, o, ev.out / "textured"))
    progress.advance(1, "textured mesh")


def stage_seconds(project: Project) -> dict[str, Any]:
    """Seconds of each pipeline step's last run (reports/<step>.json), with per-point figures where reported."""
    from mrgrid.jsonio import read_json

    out: dict[str, Any] = {}
    for info in STEPS:
        path = project.report_path(info.name)
        if not path.is_file():
            continue
        r = read_json(path)
        row = {"seconds": r.get("seconds")}
        for key in ("seconds_per_point", "points_baked", "points_resampled"):
            if r.get(key) is not None:
                row[key] = r[key]
        out[info.name] = row
    return out


def _viewer_fps(ev: Evaluation) -> dict[str, Any]:
    """Table II on this machine: the viewer bench on the project's dataset, shortened."""
    from online_viewer.bench import bench_viewer
    from online_viewer.options import ViewerOptions

    full = _full_mesh(ev)
    n = ev.options.fps_frames
    r = bench_viewer(ev.project.path("online"), ViewerOptions(), full_mesh=full, frames=n,
                     full_frames=max(2, n // 4), rounds=1)
    keep = ("idle_estimate_fps", "width", "height", "frames", "triangles", "load_average_before_after",
            "cpu_count", "renderer")
    return {k: v for k, v in r.items() if k.endswith("_fps") or k.startswith("ibr_to_") or k in keep}


def _full_mesh(ev: Evaluation) -> Path | None:
    """The unsimplified real + virtual mesh (ENU PLY) for the bench's *_full columns, made once."""
    import trimesh

    from mrgrid.meshes import real_mesh_path

    out = ev.out / "full_mesh.ply"
    if out.is_file():
        return out
    virtual = ev.project.path("truth", "virtual_mesh.ply")
    try:
        parts = [trimesh.load(real_mesh_path(ev.project), force="mesh", process=False)]
        if virtual.is_file():
            parts.append(trimesh.load(virtual, force="mesh", process=False))
    except Exception as exc:  # noqa: BLE001 - the fps columns are optional
        log.warning("no full mesh for the viewer's *_full columns: %s", exc)
        return None
    from mrgrid.atomic import atomic_path

    merged = trimesh.util.concatenate(parts)
    with atomic_path(out) as tmp:
        merged.export(tmp, file_type="ply")
    return out
