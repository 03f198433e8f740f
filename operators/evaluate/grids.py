"""The grid-size study's grids and sub-projects.

For each spacing the study uses a grid that covers the project grid's extent (the
area the viewpoints are drawn from) with that spacing, centred on it, at the
project's levels: ``n = ceil(extent / spacing) + 1`` points an axis (at least 2, so
every viewpoint lies in a cell). Only the points that neighbour some viewpoint (its
cell's 4 or 8 corners) are resampled and baked: the viewer blends no other point
there, so the images are exactly those of the whole grid, and the data amount of the
whole grid is counted from the bytes a point actually takes.

A sub-project (``EVAL/grids/s020m/``) is an ordinary project folder whose
``project.json`` has the study grid, and whose inputs, reconstruction, sky and truth
are links to the project's: the steps run on it unchanged and write their own
real_views, mr_views and online dataset.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.grid import GridSpec
from mrgrid.jsonio import read_json
from mrgrid.point_ranges import format_points
from mrgrid.project import PROJECT_FILE

__all__ = ["artist_blend", "format_points", "make_subproject", "needed_points", "run_if_incomplete", "study_grid",
           "study_steps", "subproject_name"]

#: Project folders the sub-projects share with the project (links).
SHARED = ("inputs", "reconstruction", "sky", "truth")


def study_grid(base: GridSpec, spacing: float) -> GridSpec:
    """A grid of ``spacing`` covering ``base``'s extent, centred on it, at ``base``'s levels."""
    origin, counts = [], []
    for axis in range(2):
        extent = (base.counts[axis] - 1) * base.spacing[axis]
        n = max(2, math.ceil(extent / spacing - 1e-9) + 1)
        centre = base.origin[axis] + extent / 2.0
        origin.append(round(centre - (n - 1) * spacing / 2.0, 6))
        counts.append(n)
    return GridSpec(origin=(origin[0], origin[1]), spacing=(float(spacing), float(spacing)),
                    counts=(counts[0], counts[1]), levels=tuple(base.levels))


def needed_points(grid: GridSpec, positions: np.ndarray) -> list[int]:
    """Grid points that are a corner of the cell of some position (sorted)."""
    out: set[int] = set()
    for p in np.asarray(positions, float).reshape(-1, 3):
        out.update(int(i) for i in grid.cell(p).indices)
    return sorted(out)


def subproject_name(spacing: float) -> str:
    return f"s{spacing:05.1f}m".replace(".", "_") if spacing != int(spacing) else f"s{int(spacing):03d}m"


def make_subproject(parent: Path, folder: Path, grid: GridSpec, steps: dict,
                    links: dict[str, Path | None] | None = None) -> Path:
    """Write (or refresh) the sub-project at ``folder``: project.json with ``grid`` and ``steps``, links.

    Each folder of ``SHARED`` links to the project's; ``links`` overrides or adds entries by
    path relative to ``folder``: a Path links there, None makes a real folder (to fill)."""
    folder.mkdir(parents=True, exist_ok=True)
    settings = copy.deepcopy(read_json(parent / PROJECT_FILE))
    settings["name"] = f"{settings.get('name', parent.name)} — grid study {grid.spacing[0]:g} m"
    settings["grid"] = grid.to_dict()
    merged = copy.deepcopy(settings.get("steps", {}))
    for name, values in steps.items():
        merged.setdefault(name, {}).update(values)
    settings["steps"] = merged
    wanted: dict[str, Path | None] = {name: parent / name for name in SHARED}
    wanted.update(links or {})
    for name, src in wanted.items():
        link = folder / name
        if src is None:
            if link.is_symlink():
                link.unlink()
            link.mkdir(parents=True, exist_ok=True)
        elif src.exists():
            link.parent.mkdir(parents=True, exist_ok=True)
            _link(link, src.resolve())
    if not (folder / PROJECT_FILE).is_file() or read_json(folder / PROJECT_FILE) != settings:
        write_json(folder / PROJECT_FILE, settings)
    return folder


def _link(link: Path, src: Path) -> None:
    if link.is_symlink() and Path(os.readlink(link)) == src:
        return
    if link.is_symlink() or link.is_file():
        link.unlink()
    elif link.exists():
        raise FileExistsError(f"{link} exists and is not the link to {src} this study makes")
    link.symlink_to(src, target_is_directory=src.is_dir())


def artist_blend(project) -> Path | None:
    """The .blend the project's bake uses (absolute), or None for the template.

    ``steps.bake.blend`` when set (relative paths are the project's, so they are made absolute
    for the sub-projects), else PROJECT/project.blend when there is one."""
    given = project.load().steps.get("bake", {}).get("blend")
    if given:
        p = Path(given)
        return p if p.is_absolute() else project.root / p
    own = project.root / "project.blend"
    return own if own.is_file() else None


def study_steps(project, options, pts: list[int]) -> dict[str, dict]:
    """``steps`` of a sub-project that resamples, bakes and packages only ``pts``: the evaluation's face
    size and bake samples where set, and the artist's .blend the project's bake uses (``artist_blend``)."""
    steps: dict[str, dict] = {"resample": {"points": pts}, "bake": {"points": format_points(pts)},
                              "package": {"allow_missing": True}}  # the points no view needs are not made
    if options.face_size:
        steps["resample"]["face_size"] = options.face_size
    if options.bake_samples:
        steps["bake"]["samples"] = options.bake_samples
    blend = artist_blend(project)
    if blend is not None:
        steps["bake"]["blend"] = str(blend)  # the artist's lighting, as the project's bake used it
    return steps


def run_if_incomplete(sub, name: str) -> None:
    """Run step ``name`` of sub-project ``sub`` with its project.json options unless its status is complete."""
    from mrgrid.progress import Progress
    from mrgrid.steps import run_step, step

    info = step(name)
    opts = info.options_for(sub)
    if not info.load("status")(sub, opts).complete:
        run_step(info, sub, opts, Progress.silent(name))
