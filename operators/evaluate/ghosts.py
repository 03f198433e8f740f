"""The ghost study (``mrgrid evaluate P --ghosts``): transient vehicles against resample's robust blending.

On a demo site made with ``mrgrid demo-site --transient-vehicles N`` the captures see cars that stand
somewhere else in every capture; nothing else does (``operators.demo_site.transients``). At every grid
point, resample's real view is made twice, in sub-projects under ``evaluation/ghosts/``: robust blending
off and at ``ghost_tolerance``. Each is compared with a Cycles real view of the truth (no cars; the
budget's ``truth_views``) by FLIP over two regions: the *ghost* texels (the surface within 3 m of where a
car stood in any capture) and the *static* rest of the surface. The static texels of the two variants
are compared with each other too (robust blending should leave them alone). Resumable: the truth views
are cached by key, the sub-projects' resample skips what is current.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mrgrid.conventions import cube_dirs
from mrgrid.errors import InputError
from mrgrid.jsonio import read_json
from mrgrid.metrics import display_srgb, flip_map, masked_mean
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.views import ViewIndex, read_view

from .grids import make_subproject, run_if_incomplete
from .heights import table_cell


def ghost_tolerances(options) -> tuple[float, float]:
    return 0.0, float(options.ghost_tolerance)


def _cube_flip(ref: np.ndarray, test: np.ndarray) -> np.ndarray:
    """(6, S, S) FLIP of two (6, S, S, 3) linear cubes, each face as its own image."""
    return np.stack([flip_map(display_srgb(r), display_srgb(t)) for r, t in zip(ref, test, strict=True)])


def run_ghosts(ev, progress: Progress) -> dict[str, Any]:
    """The study (module docstring) for evaluation ``ev``; a JSON-ready dict for report.json["ghosts"]."""
    from mrgrid.steps import step
    from operators.demo_site.transients import ghost_texels
    from operators.evaluate.budget_truth import truth_views

    project, o = ev.project, ev.options
    site_json = project.path("truth", "site.json")
    transients = read_json(site_json).get("transients")
    if not transients:
        raise InputError(site_json, "no transient vehicles on this site: make it with "
                                    "`mrgrid demo-site --transient-vehicles N` for --ghosts")
    cars = np.array([p for per in transients["per_capture"].values() for p in per], float).reshape(-1, 4)
    grid = project.load().grid
    points = list(range(grid.n_points))
    face = o.face_size or step("resample").options_for(project).face_size
    folder = ev.out / "ghosts"
    truth = truth_views(project.root, grid, points, face, "real", o.budget_samples or o.reference_samples,
                        folder / "truth", progress)
    progress.advance(1, "ghosts: truth views")
    dirs = cube_dirs(face)
    views: dict[float, list[np.ndarray]] = {}
    rejected: dict[float, float] = {}
    for tol in ghost_tolerances(o):
        sub = Project(make_subproject(project.root, folder / f"robust-{tol:g}", grid,
                                      {"resample": {"face_size": face, "robust_tolerance": tol}}))
        run_if_incomplete(sub, "resample")
        progress.advance(1, f"ghosts: resample, robust {tol:g}")
        index = ViewIndex.open(sub.path("real_views"), "real", grid, face)
        views[tol] = [read_view(index.path(n))[0] for n in points]
        rejected[tol] = float(np.mean([index.points[n].get("rejected_fraction", 0.0) for n in points]))
    ref = [read_view(truth.path(n)) for n in points]
    ghost = [ghost_texels(grid.position(n), dirs, ref[n][1], cars) for n in points]
    static = [np.isfinite(ref[n][1]) & ~ghost[n] for n in points]
    rows = []
    for tol, imgs in views.items():
        f = [_cube_flip(ref[n][0], imgs[n]) for n in points]
        rows.append({"robust_tolerance": tol, "ghost_flip": masked_mean(f, ghost),
                     "static_flip": masked_mean(f, static), "rejected_fraction": rejected[tol]})
    off, on = (views[t] for t in ghost_tolerances(o))
    change = [_cube_flip(off[n], on[n]) for n in points]
    return {"vehicles": transients["vehicles"], "captures": len(transients["per_capture"]), "points": len(points),
            "face_size": face, "ghost_texels": int(sum(int(g.sum()) for g in ghost)),
            "static_texels": int(sum(int(s.sum()) for s in static)), "rows": rows,
            "static_change_flip": masked_mean(change, static), "ghost_change_flip": masked_mean(change, ghost)}


def ghosts_markdown(g: dict[str, Any]) -> list[str]:
    """The report.md section of the study."""
    lines = ["## Transient vehicles (ghost study)", "",
             f"{g['vehicles']} vehicles at another place in each of {g['captures']} captures; {g['points']} grid "
             f"points at {g['face_size']}²; FLIP of resample's real views against Cycles real views of the "
             f"truth without them, on {g['ghost_texels']} texels where a car stood and {g['static_texels']} others.",
             "", "| robust blending | FLIP where cars stood | FLIP elsewhere | weight left out |", "|---|---|---|---|"]
    for r in g["rows"]:
        label = "off" if r["robust_tolerance"] == 0 else f"tolerance {r['robust_tolerance']:g}"
        lines.append(f"| {label} | {table_cell(r['ghost_flip'])} | {table_cell(r['static_flip'])} | "
                     f"{table_cell(r['rejected_fraction'])} |")
    lines += ["", f"Robust against plain, FLIP on the static texels: {table_cell(g['static_change_flip'])} "
                  f"(where cars stood: {table_cell(g['ghost_change_flip'])}).", ""]
    return lines
