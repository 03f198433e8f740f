"""The error budget (``mrgrid evaluate --budget``): which pipeline stage costs how much fidelity.

On the evaluation's viewpoints, one row per configuration, each substituting the truth for
one stage fewer than the row before, from the all-truth end to today's pipeline:

- R0: the reference rendered again with another seed (the reference's own noise floor);
- T0: MR cube maps rendered by Cycles from ``truth/`` at the grid points, lossless in the
  dataset (PNG colour, float depth), blended by the viewer on the truth mesh: the
  interpolation error and the faces' resolution alone;
- T1: + the simplified mesh (``simplify`` of the truth meshes) as the proxy;
- T2: + the package encoding (the project's colour and depth encodings);
- T3: + the bake (differential composite) of real views rendered from ``truth/``, with the
  true sun;
- T4: + real views from ``resample`` with the true poses, true mesh and captures whose sky is
  the true sky;
- T5: + the completed sky and the sun estimated from the captures (``sky/``);
- T6: + the survey mesh (``reconstruction/real_mesh.ply``) for resample, bake and proxy;
- T7: + the reconstructed poses: today's pipeline.

Each row is its own sub-project (``EVAL/budget/s040m/T3/``) whose folders link to the truth,
to the project's, or to the shared truth renders, and whose steps run unchanged: rows are
computed, never copied. Every row is measured on the views inside cells (the evaluation's)
and on the same views moved onto their nearest grid point (``@40m``: no interpolation), at
each budget spacing. Resumable: the truth renders are cached and each sub-project's steps
skip what is current. Evaluation only: none of this feeds the pipeline.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.grid import GridSpec
from mrgrid.meshes import real_mesh_path
from mrgrid.metrics import display_srgb, flip_mean
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import step
from mrgrid.views import read_view, view_filename

from .budget_truth import truth_views, write_truth_mesh, write_truth_sky_captures, write_truth_sun
from .evaluation import Evaluation, view_metrics
from .grids import (
    make_subproject,
    needed_points,
    run_if_incomplete,
    study_grid,
    study_steps,
    subproject_name,
)
from .reference import render_noise_twins, render_references
from .renders import render_views
from .viewpoints import View


@dataclass(frozen=True)
class Row:
    """One configuration of the budget: where each stage's input comes from."""

    name: str
    """R0, T0 … T7."""
    text: str
    """What it adds to the row before, for the report."""
    mr: str = "bake"
    """``truth`` (Cycles MR cubes) or ``bake``."""
    real: str = "resample"
    """``truth`` (Cycles real cubes) or ``resample`` (only when mr = bake)."""
    poses: str = "truth"
    """``truth`` (truth/poses.json) or ``reconstructed`` (the project's reconstruction)."""
    sky: str = "truth"
    """``truth`` (true sky captures and sun) or ``completed`` (the project's sky/)."""
    mesh: str = "truth"
    """Real mesh of resample, bake and simplify: ``truth`` or ``survey``."""
    proxy: str = "simplified"
    """``truth`` (not simplified) or ``simplified``."""
    lossless: bool = False
    """PNG colour and float depth instead of the project's package encodings."""


ROWS = (
    Row("T0", "truth MR cubes, truth mesh, lossless", mr="truth", proxy="truth", lossless=True),
    Row("T1", "+ simplified proxy mesh", mr="truth", lossless=True),
    Row("T2", "+ package encoding", mr="truth"),
    Row("T3", "+ bake from truth real views", real="truth"),
    Row("T4", "+ resample (true poses, sky, mesh)"),
    Row("T5", "+ completed sky, estimated sun", sky="completed"),
    Row("T6", "+ survey mesh", sky="completed", mesh="survey"),
    Row("T7", "+ reconstructed poses (today)", sky="completed", mesh="survey", poses="reconstructed"),
)
R0_TEXT = "reference vs itself, another seed"
SUBSETS = ("inside", "at_points")


def budget_spacings(ev: Evaluation) -> list[float]:
    """The budget's spacings: the option's, else the project's and 20 m (the issue's two)."""
    given = ev.options.budget_spacings_m
    own = float(ev.project.load().grid.spacing[0])
    return sorted(set(given or (own, 20.0)))


def _steps(ev: Evaluation, row: Row, pts: list[int]) -> dict[str, dict]:
    steps = {**study_steps(ev.project, ev.options, pts), "package": {"variants": ["mr"], "allow_missing": True}}
    if row.lossless:
        steps["package"].update(colour_encoding="png-srgb8", depth_encoding="exr-float32")
    return steps


def _links(ev: Evaluation, row: Row, shared: Path) -> dict[str, Path | None]:
    root = ev.project.root
    links: dict[str, Path | None] = {"reconstruction": None, "sky": None}
    links["reconstruction/poses.json"] = (root / "truth" / "poses.json" if row.poses == "truth"
                                          else ev.project.path("reconstruction", "poses.json"))
    links["reconstruction/real_mesh.ply"] = (root / "truth" / "real_mesh.ply" if row.mesh == "truth"
                                             else real_mesh_path(ev.project))
    if row.sky == "completed":
        links["sky"] = ev.project.path("sky")
    if row.mr == "truth":
        links["mr_views"] = shared / "truth_mr"
    if row.real == "truth":
        links["real_views"] = shared / "truth_real"
    return links


def _proxy(sub: Project, row: Row, made: dict[str, Path], progress: Progress) -> None:
    """online/mesh.glb: the truth meshes, or simplify's (run once per real mesh, then copied)."""
    from operators.simplify.step import MESH_FILE, STATE_FILE

    online = sub.path("online")
    online.mkdir(parents=True, exist_ok=True)
    if row.proxy == "truth":
        write_truth_mesh(sub.root, online)
        return
    if row.mesh in made:
        for name in (MESH_FILE, STATE_FILE):
            if not (online / name).is_file() or (online / name).read_bytes() != (made[row.mesh] / name).read_bytes():
                shutil.copyfile(made[row.mesh] / name, online / name)
        return
    _run(sub, "simplify", progress)
    made[row.mesh] = online


def _run(sub: Project, name: str, progress: Progress) -> None:
    progress.check()
    run_if_incomplete(sub, name)


def _row_dataset(ev: Evaluation, row: Row, g: GridSpec, pts: list[int], shared: Path, made: dict[str, Path],
                 progress: Progress) -> Path:
    folder = shared / row.name
    sub = Project(make_subproject(ev.project.root, folder, g, _steps(ev, row, pts),
                                  _links(ev, row, shared)))
    if row.sky == "truth" and row.mr == "bake":
        write_truth_sun(ev.project.root, sub.path("sky"))
        if row.real == "resample":
            write_truth_sky_captures(ev.project.root, sub.path("sky"), progress)
    if row.mr == "bake":
        if row.real == "resample":
            _run(sub, "resample", progress)
        _run(sub, "bake", progress)
    _proxy(sub, row, made, progress)
    _run(sub, "package", progress)
    return sub.path("online")


def run_budget(ev: Evaluation, ctx, progress: Progress) -> dict[str, Any]:
    """Every row at every budget spacing, measured (see the module docstring); ``report.json``'s ``budget``."""
    from .report import summarise

    o, root = ev.options, ev.project.root
    out: dict[str, Any] = {"rows": {r.name: r.text for r in ROWS} | {"R0": R0_TEXT}, "spacings": []}
    size = o.face_size or _resample_face_size(ev)
    for spacing in budget_spacings(ev):
        g = study_grid(ev.project.load().grid, spacing)
        at_points = [v.at_grid_point(g) for v in ev.views]
        ev.references.update(render_references(root, at_points, o, ev.out / "reference", progress))
        views = {"inside": ev.views, "at_points": at_points}
        pts = needed_points(g, np.array([v.position for v in ev.views + at_points]))
        shared = ev.out / "budget" / subproject_name(spacing)
        truth_views(root, g, pts, size, "mr", o.budget_samples or o.reference_samples, shared / "truth_mr", progress)
        truth_views(root, g, pts, size, "real", o.budget_samples or o.reference_samples, shared / "truth_real",
                    progress)
        twins = render_noise_twins(root, ev.views + at_points, o, ev.out / "reference_seed", progress)
        per_view = {"R0": view_metrics(ev, twins, ev.views + at_points)}
        strips = {v.name: {"reference": ev.references[v.name].srgb8, "R0": twins[v.name]}
                  for v in (ev.views[0], at_points[0])}
        made: dict[str, Path] = {}
        stages: dict[str, dict[str, float | None]] = {}
        for row in ROWS:
            online = _row_dataset(ev, row, g, pts, shared, made, progress)
            stages[row.name] = stage_views(shared, row, pts)
            images = render_views(ctx, online, ev.views + at_points, o.width, o.height, o.fov_y_deg,
                                  ["method"], o.view_filter)["method"]
            per_view[row.name] = view_metrics(ev, images, ev.views + at_points)
            for name, tiles in strips.items():
                tiles[row.name] = images[name]
            progress.advance(1, f"budget {spacing:g} m {row.name}")
        out["spacings"].append(_table(spacing, per_view, views, summarise, pts) | {"views": stages})
        ev.budget_images.update({f"{spacing:g}m_{name.replace('@', '_at')}": t for name, t in strips.items()})
    return out


def stage_views(shared: Path, row: Row, pts: list[int]) -> dict[str, float | None]:
    """Mean FLIP of the row's own grid-point views against the truth's, face by face, before the viewer:
    ``real`` (its resampled real views vs ``truth_real``) and ``mr`` (its baked MR views vs ``truth_mr``);
    None where the row takes that kind from the truth."""
    out: dict[str, float | None] = {"real": None, "mr": None}
    if row.mr != "bake":
        return out
    kinds = ("mr", "real") if row.real == "resample" else ("mr",)
    for kind in kinds:
        errs = []
        for n in pts:
            name = view_filename(n)
            test = read_view(shared / row.name / f"{kind}_views" / name)[0]
            truth = read_view(shared / f"truth_{kind}" / name)[0]
            errs += [flip_mean(display_srgb(truth[f]), display_srgb(test[f])) for f in range(6)]
        out[kind] = float(np.mean(errs))
    return out


def _resample_face_size(ev: Evaluation) -> int:
    return int(step("resample").options_for(ev.project).face_size)


def _table(spacing: float, per_view: dict[str, dict], views: dict[str, list[View]], summarise, pts: list[int]
           ) -> dict[str, Any]:
    rows, prev = [], None
    for name, pv in per_view.items():
        row: dict[str, Any] = {"name": name}
        for subset, vs in views.items():
            row[subset] = summarise(pv, vs)
        if prev is not None and name != "T0":
            row["delta"] = {s: _delta(row[s], prev[s]) for s in SUBSETS}
        rows.append(row)
        prev = row
    return {"spacing_m": spacing, "points": pts, "rows": rows}


def _delta(a: dict, b: dict) -> dict[str, float | None]:
    def d(x, y):
        return None if x is None or y is None else float(x - y)

    out = {k: d(a[k], b[k]) for k in ("flip_mean", "psnr_db", "ssim")}
    for region in ("virtual", "real"):
        out[f"flip_{region}"] = d(a[region]["flip"], b[region]["flip"])
    return out
