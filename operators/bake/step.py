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


def bake_status(project: Project, options: BakeOptions) -> StepStatus:
    """Complete when every selected point has a valid MR view made from its current real view."""
    try:
        plan = plan_bake(project, options, for_writing=False)
    except InputError as exc:
        return StepStatus(False, str(exc))
    n = len(plan.selected)
    detail = f"{len(plan.done)}/{n} grid points baked"
    if plan.no_real:
        detail += f"; no real view for {format_points(plan.no_real)}"
    return StepStatus(not plan.todo and not plan.no_real, detail)


def run_bake(project: Project, options: BakeOptions, progress: Progress) -> StepResult:
    """Bake the selected points through the bpy module (``mrgrid bake PROJECT``)."""
    from operators.bake.blender import render as bake_render  # imports bpy

    return bake_render.run_bake_headless(project, options, progress)
