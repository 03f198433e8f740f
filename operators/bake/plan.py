"""Which grid points a bake renders and how a finished point is recorded (no bpy).

``plan_bake`` reads the grid, the real views and the MR views' index and says which of the
selected points are done, to do, or have no real view; ``record_point`` records a baked
point in ``mr_views/views.json``; ``report_dict`` is the step report.
"""

from __future__ import annotations

import logging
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
from operators.bake.options import BLEND_NAME, BakeOptions

log = logging.getLogger("mrgrid.bake")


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

    @property
    def face_size(self) -> int:
        return self.real.face_size


def blend_path(project: Project, options: BakeOptions) -> Path:
    """The .blend a headless bake opens (it may not exist: then the template is used)."""
    if options.blend is not None and str(options.blend):
        p = Path(options.blend)
        return p if p.is_absolute() else project.root / p
    return project.root / BLEND_NAME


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


def is_current(plan_real: ViewIndex, mr: ViewIndex, n: int) -> bool:
    """Point ``n``'s MR view exists, matches its digest, and was baked from the current real view."""
    rec = mr.points.get(n)
    real_rec = plan_real.points.get(n)
    if rec is None or real_rec is None or not mr.is_done(n):
        return False
    return rec.get("real_sha256") == real_rec.get("sha256")


def plan_bake(project: Project, options: BakeOptions, for_writing: bool = True) -> BakePlan:
    """Which points to bake; every input problem is an ``InputError`` naming file and field."""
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
    plan = BakePlan(grid, real, mr, selected)
    for n in selected:
        if not real.is_done(n):
            plan.no_real.append(n)
        elif not options.force and is_current(real, mr, n):
            plan.done.append(n)
        else:
            plan.todo.append(n)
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


@dataclass(frozen=True)
class SunLamp:
    """The sun lamp a bake set up from the template adds (``resolve_sun``)."""

    strength: float
    """Blender sun strength (irradiance); 0 = no sun."""
    colour: tuple[float, float, float]
    """Linear RGB."""
    direction: tuple[float, float, float] | None
    """Unit ENU vector towards the sun from the estimate; None = the solar position at the capture time."""
    source: str
    """Where it came from, for the report."""


def resolve_sun(project: Project, options: BakeOptions) -> SunLamp:
    """The sun of ``options``: the artist's strength and colour where set, else ``sky/sun.json``'s estimate."""
    path = project.path("sky", "sun.json")
    est = read_json(path) if path.is_file() else None
    has = bool(est and est.get("irradiance_rgb"))
    colour = tuple(options.sun_colour) if options.sun_colour else tuple(est["colour"]) if has else (1.0, 1.0, 1.0)
    direction = tuple(est["direction"]) if est and est.get("direction") else None
    if options.sun_strength is not None:
        src = "none (sun_strength 0)" if options.sun_strength == 0 else "sun_strength option"
        return SunLamp(float(options.sun_strength), colour, direction, src)
    if not has:
        why = "no sky/sun.json (run complete-sky)" if est is None else f"too few shadow pairs ({est.get('pairs', 0)})"
        log.warning("bake: no estimated sun: %s; baking without a sun lamp (set sun_strength to add one)", why)
        return SunLamp(0.0, colour, direction, f"none: {why}")
    return SunLamp(float(est["strength"]), colour, direction, f"estimated from the captures ({path})")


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
