"""The bake's renders: six cube faces per grid point, passes read back, MR composited (imports bpy).

``bake_steps`` is a generator that renders one face per step, so the same code runs to
completion headless (``run_bake_headless``, ``operators/bake/blender/batch.py``) and one face per timer
tick inside Blender (the add-on's modal operator, progress in the status bar, Esc to stop).
A point's file is written (atomically) and recorded only when its six faces are done;
cancelling or a crash loses at most the point in hand, and a re-run resumes.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass

import bpy
import numpy as np

from mrgrid.errors import InputError
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult
from operators.bake.blender import markers
from operators.bake.blender import scene as bake_scene
from operators.bake.blender.device import describe
from operators.bake.blender.faces import FaceRenderer, PointPasses
from operators.bake.blender.influence_scene import influence_scene
from operators.bake.blender.lighting import scene_suns
from operators.bake.blender.render_settings import blender_version
from operators.bake.blender.signature import scene_signature
from operators.bake.composite import differential_composite, influence_margin
from operators.bake.influence import InfluenceScene, Rect, face_rects, influence_mask, rect_fraction
from operators.bake.options import BakeOptions, blend_path
from operators.bake.plan import BakePlan, plan_bake, record_point, report_dict
from operators.bake.sun import SunLamp, resolve_sun

log = logging.getLogger("mrgrid.bake")


def composite_point(real_rgb: np.ndarray, real_depth: np.ndarray, p: PointPasses):
    """(MR rgb, MR depth, alpha, shadow factor (6, S, S, 3)) of one point (``differential_composite``)."""
    return differential_composite(real_rgb, real_depth, p.combined, p.shadow, p.noisy_shadow, p.z_radial)


def view_extras(alpha: np.ndarray, shadow: np.ndarray) -> dict[str, np.ndarray]:
    """Extra channels of an MR view: ``A``, ``shadow`` (mean factor) and ``shadow.R/G/B`` (the factor used)."""
    out = {"A": alpha, "shadow": shadow.mean(axis=-1)}
    out.update({f"shadow.{c}": shadow[..., i] for i, c in enumerate("RGB")})
    return out


@dataclass
class BakeEvent:
    """One step of ``bake_steps``: a face rendered, or a point written."""

    point: int
    """The grid point."""
    face: int
    """0..5 a face rendered; 6 the point's file written."""
    index: int
    """Position of the point in this run (0-based)."""
    total: int
    """Points to bake in this run."""


def bake_steps(scene: bpy.types.Scene, project: Project, options: BakeOptions, progress: Progress,
               plan: BakePlan | None = None, seconds: list[float] | None = None) -> Iterator[BakeEvent]:
    """Bake ``plan.todo`` in ``scene``, one face per step; see the module docstring."""
    plan = plan or plan_bake(project, options, scene_key=scene_signature(scene))
    if "scene" not in plan.deps:  # before the bake sets its camera and world image
        plan.deps["scene"] = scene_signature(scene)
    bake_scene.check_scene(scene)
    progress.set_total(len(plan.todo))
    if not plan.todo:
        return
    renderer = FaceRenderer(scene, plan.face_size, options)
    blender = blender_version()
    influence = None if options.full_frame else influence_scene(scene)
    try:
        for k, n in enumerate(plan.todo):
            t0 = time.perf_counter()
            real_rgb, real_depth, _ = renderer.io.read_view(plan.real.path(n))
            for f in render_point(renderer, influence, plan.grid.position(n), real_rgb, real_depth, options):
                progress.check()
                yield BakeEvent(n, f, k, len(plan.todo))
            rects = renderer.rects
            rgb, depth, alpha, shadow = composite_point(real_rgb, real_depth, renderer.passes())
            renderer.io.write_view(plan.mr.path(n), rgb, depth, extra=view_extras(alpha, shadow),
                       header={"mrgrid": f"MR view of grid point {n} (bake, {blender})"})
            dt = time.perf_counter() - t0
            record_point(plan.mr, n, real_sha256=plan.real.points[n]["sha256"], seconds=round(dt, 3),
                         samples=options.samples, adaptive=options.adaptive, denoise=options.denoise,
                         rendered_fraction=round(rect_fraction(rects, plan.face_size), 4),
                         rects=[list(r) if r is not None else None for r in rects],
                         deps={**plan.deps, "real": plan.real.points[n]["sha256"]},
                         baked_because=plan.reasons.get(n, []))
            if seconds is not None:
                seconds.append(dt)
            yield BakeEvent(n, 6, k, len(plan.todo))
            progress.advance(note=f"p{n:05d}")
    finally:
        renderer.close()


def render_point(renderer: FaceRenderer, influence: InfluenceScene | None, position: np.ndarray,
                 real_rgb: np.ndarray, real_depth: np.ndarray, options: BakeOptions) -> Iterator[int]:
    """Light the world with the real view and render the six faces' regions, yielding each face's index.

    When no face has a region nothing is rendered and the world light is not even made."""
    s = real_depth.shape[1]
    rects: list[Rect | None] = [(0, s, 0, s)] * 6 if influence is None else face_rects(
        influence_mask(influence.lit_by(real_rgb), position, real_depth, options.influence_tolerance,
                       influence_margin(s)))
    if any(r is not None for r in rects):
        renderer.set_environment(renderer.world_equirect(real_rgb))
    for f in range(6):
        renderer.render_face(position, f, rects[f])
        yield f


def previous_sun_lamps(project: Project) -> list | None:
    """The sun lamps the last bake recorded (a run that bakes nothing keeps them for package)."""
    from mrgrid.jsonio import read_json

    try:
        rep = read_json(project.report_path("bake"))
    except Exception:  # noqa: BLE001 - no or unreadable report: unknown
        return None
    return rep.get("sun_lamps") if isinstance(rep, dict) else None


def open_for_bake(project: Project, options: BakeOptions) -> SunLamp | None:
    """Open the project's .blend (None), or the template set up in memory (the sun lamp it was given)."""
    blend = blend_path(project, options)
    if blend.is_file():
        bake_scene.open_blend(blend)
        return None
    if options.blend is not None and str(options.blend):
        raise InputError(blend, "the .blend given with --blend does not exist")
    bake_scene.open_template()
    sun = resolve_sun(project, options)
    if sun.strength == 0 and sun.source.startswith("none:"):
        log.warning("bake: no estimated sun (%s); baking without a sun lamp (set sun_strength to add one)",
                    sun.source[6:])
    markers.setup_project(bpy.context.scene, project, sun_strength=sun.strength, sun_colour=sun.colour,
                          sun_direction=sun.direction)
    return sun


def run_bake_in_scene(scene: bpy.types.Scene, project: Project, options: BakeOptions,
                      progress: Progress, deps: dict[str, str] | None = None) -> StepResult:
    """Bake in the current file's ``scene`` (batch script, add-on's background execute); ``deps``: the
    file dependencies a plan made just before already hashed (``plan_bake``)."""
    plan = plan_bake(project, options, scene_key=scene_signature(scene), deps=deps)
    if not plan.todo and not plan.done:
        raise InputError(project.path("real_views"), "no real view for any selected point "
                         f"({options.points or 'all'}); run `mrgrid resample` first")
    seconds: list[float] = []
    t0 = time.perf_counter()
    for _ in bake_steps(scene, project, options, progress, plan, seconds):
        pass
    baked = [n for n in plan.todo if n in plan.mr.points]
    report = {**report_dict(plan, baked, seconds, options, blender_version()), "cycles_device": describe(scene),
              "sun_lamps": scene_suns(scene)}
    return StepResult("bake", outputs=[plan.mr.path(n) for n in plan.selected if n in plan.mr.points],
                      report=report, seconds=time.perf_counter() - t0)


def run_bake_headless(project: Project, options: BakeOptions, progress: Progress,
                      first: BakePlan | None = None) -> StepResult:
    """``mrgrid bake PROJECT``: open the .blend (or the template, set up in memory) and bake; ``first``:
    the plan ``run_bake`` made (and checked the inputs of) just before."""
    if first is None:
        first = plan_bake(project, options)  # fail on bad input before loading anything
    if first.done and not first.todo and not options.save_blend:  # nothing changed: Blender is not started
        report = {**report_dict(first, [], [], options, blender_version()), "cycles_device": None,
                  "sun_lamps": previous_sun_lamps(project)}
        return StepResult("bake", outputs=[first.mr.path(n) for n in first.done], report=report, seconds=0.0)
    sun = open_for_bake(project, options)
    result = run_bake_in_scene(bpy.context.scene, project, options, progress, deps=first.deps)
    result.report["sun"] = {"strength": sun.strength, "colour": list(sun.colour), "source": sun.source} \
        if sun is not None else {"source": f"the artist's scene ({blend_path(project, options).name}): its own lights"}
    if options.save_blend:
        bake_scene.save_blend(blend_path(project, options))
    return result


__all__ = ["bake_steps", "composite_point", "render_point", "run_bake_headless",
           "run_bake_in_scene"]
