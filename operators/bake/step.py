"""``run_bake`` and ``bake_status``: the step as ``mrgrid run``, the CLI and the add-on call it.

This module and its neighbours (``options``, ``plan``, ``composite``, ``exr_io``,
``farm``, ``bench``) import without bpy, so the step can be listed and checked without
Blender; ``run_bake`` imports the Blender half (``operators.bake.blender``) when it runs.
"""

from __future__ import annotations

from mrgrid.errors import InputError
from mrgrid.point_ranges import format_points
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from operators.bake.options import BakeOptions
from operators.bake.plan import plan_bake
from operators.bake.staleness import INSIDE, OUTSIDE

DEP_NAMES = set(INSIDE) | set(OUTSIDE)


def bake_status(project: Project, options: BakeOptions) -> StepStatus:
    """Complete when every selected point has a valid MR view made from its current real view."""
    try:
        plan = plan_bake(project, options, for_writing=False)
    except InputError as exc:
        return StepStatus(False, str(exc))
    n = len(plan.selected)
    detail = f"{len(plan.done)}/{n} grid points baked and current"
    if plan.todo:
        detail += "; to bake: " + why_listing(plan.reasons)
    if plan.no_real:
        detail += f"; no real view for {format_points(plan.no_real)}"
    return StepStatus(not plan.todo and not plan.no_real, detail)


def why_listing(reasons: dict[int, list[str]]) -> str:
    """``p 0-3, 7 (mesh, options); p 5 (never baked)``: points grouped by why they are to be baked."""
    groups: dict[tuple[str, ...], list[int]] = {}
    for n, why in sorted(reasons.items()):
        groups.setdefault(tuple(why), []).append(n)
    return "; ".join(f"p {format_points(pts)} ({', '.join(why)} changed)" if why and why[0] in DEP_NAMES
                     else f"p {format_points(pts)} ({', '.join(why)})" for why, pts in groups.items())


def run_bake(project: Project, options: BakeOptions, progress: Progress) -> StepResult:
    """Bake the selected points through the bpy module (``mrgrid bake PROJECT``); bad input (options,
    views, meshes, virtual models) fails before bpy is imported or anything is written."""
    from operators.bake.sources import check_sources

    plan = plan_bake(project, options)
    if plan.todo or options.save_blend:
        check_sources(project, plan.grid)
    from operators.bake.blender import render as bake_render  # imports bpy

    return bake_render.run_bake_headless(project, options, progress, first=plan)
