"""Which grid points a bake renders and how a finished point is recorded (no bpy).

``plan_bake`` reads the grid, the real views and the MR views' index and says which of the
selected points are done, to do, or have no real view; ``record_point`` records a baked
point in ``mr_views/views.json``; ``report_dict`` is the step report.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.jsonio import read_json
from mrgrid.point_ranges import format_points, parse_points
from mrgrid.project import Project
from mrgrid.views import INDEX_FILE, ViewIndex
from operators.bake.options import BakeOptions


@dataclass
class BakePlan:
    """What a bake run will do, decided before Blender is touched."""

    grid: GridSpec
    """The project's grid."""
    real: ViewIndex
    """The real views (input)."""
    mr: ViewIndex
    """The MR views (output), opened for the same grid and face size."""
    selected: list[int]
    """The points asked for."""
    todo: list[int] = field(default_factory=list)
    """Selected points to bake now (missing, invalid, stale, or forced)."""
    done: list[int] = field(default_factory=list)
    """Selected points already baked from the current real view."""
    no_real: list[int] = field(default_factory=list)
    """Selected points whose real view is missing (resample them first)."""
    reasons: dict[int, list[str]] = field(default_factory=dict)
    """Why each point to bake is to be baked (``operators.bake.staleness``: what changed, or "forced")."""
    deps: dict[str, str] = field(default_factory=dict)
    """The dependencies every point baked now records (``real`` added per point)."""

    @property
    def face_size(self) -> int:
        return self.real.face_size




def open_real_index(project: Project, grid: GridSpec) -> ViewIndex:
    """The real views' index; ``InputError`` (naming the file) when resample has not run."""
    f = project.path("real_views", INDEX_FILE)
    d = read_json(f, missing_hint="run `mrgrid resample` first")
    size = d.get("face_size") if isinstance(d, dict) else None
    if not isinstance(size, int) or size < 1:
        raise InputError(f, f"expected a positive integer, got {size!r}", "face_size")
    return ViewIndex.open(f.parent, "real", grid, size)


def check_writable(folder: Path) -> None:
    """``InputError`` unless files can be created in ``folder`` (created if missing)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".mrgrid-write-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(folder, f"cannot write the output folder ({exc.strerror or exc})") from None


def point_reasons(plan: BakePlan, n: int, compare: tuple[str, ...]) -> list[str]:
    """Why point ``n`` must be baked ([] = its MR view is current): missing or changed file, or a
    dependency changed (``operators.bake.staleness``)."""
    from operators.bake.staleness import stale_reasons

    if n not in plan.mr.points:
        return ["never baked"]
    if not plan.mr.is_done(n):
        return ["MR view missing or not the one recorded"]
    want = {**plan.deps, "real": plan.real.points[n]["sha256"]}
    return stale_reasons(plan.mr.points[n], want, compare)


def plan_bake(project: Project, options: BakeOptions, for_writing: bool = True,
              scene_key: str | None = None, deps: dict[str, str] | None = None) -> BakePlan:
    """Which points to bake and why; every input problem is an ``InputError`` naming file and field.

    Outside Blender the scene is judged by its file (``scene_file``); inside it, pass the live
    scene's signature as ``scene_key`` (``operators.bake.blender.signature``); ``deps``: the file
    dependencies (``staleness.dependencies``) when a plan of the same run already hashed them."""
    from operators.bake.staleness import INSIDE, OUTSIDE, dependencies

    options.check(project.settings_file)
    settings = project.load()
    grid = settings.grid
    try:
        selected = parse_points(options.points, grid.n_points)
    except ValueError as exc:
        raise InputError(None, str(exc), "points") from None
    real = open_real_index(project, grid)
    out = project.path("mr_views")
    if for_writing:
        check_writable(out)
    mr = ViewIndex.open(out, "mr", grid, real.face_size)
    plan = BakePlan(grid, real, mr, selected, deps=dict(deps) if deps is not None else dependencies(project, options))
    compare = OUTSIDE
    if scene_key is not None:
        plan.deps["scene"], compare = scene_key, INSIDE
    for n in selected:
        if not real.is_done(n):
            plan.no_real.append(n)
            continue
        why = ["forced"] if options.force else point_reasons(plan, n, compare)
        if why:
            plan.todo.append(n)
            plan.reasons[n] = why
        else:
            plan.done.append(n)
    return plan


def record_point(mr: ViewIndex, n: int, **meta: Any) -> None:
    """Record point ``n`` in ``mr_views/views.json`` without losing other writers' points.

    Farm workers bake disjoint ``--points`` ranges into one project at the same time;
    each re-reads the index under an exclusive lock (``fcntl.flock`` on
    ``views.json.lock``; no lock where the platform has none) and adds its point, so the
    last writer never drops the others' records.
    """
    lock_path = mr.folder / (INDEX_FILE + ".lock")
    with open(lock_path, "a", encoding="utf-8") as fh:
        try:
            import fcntl

            fcntl.flock(fh, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - Windows
            pass
        fresh = ViewIndex.open(mr.folder, mr.kind, mr.grid, mr.face_size)
        mr.points = {**fresh.points, **{k: v for k, v in mr.points.items() if k not in fresh.points}}
        mr.record(n, **meta)


def report_dict(plan: BakePlan, baked: list[int], seconds: list[float], options: BakeOptions,
                blender: str) -> dict[str, Any]:
    """The step report (``reports/bake.json``)."""
    from mrgrid.options import options_to_dict

    mean = sum(seconds) / len(seconds) if seconds else None
    return {
        "points_selected": format_points(plan.selected),
        "points_baked": format_points(baked),
        "points_already_done": format_points(plan.done),
        "points_without_real_view": format_points(plan.no_real),
        "face_size": plan.face_size,
        "seconds_per_point": mean,
        "options": options_to_dict(options),
        "blender": blender,
    }
