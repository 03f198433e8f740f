"""The Bake Grid operator: background bakes run to completion; with a window it runs modal,
one cube face per timer tick, with progress in the status bar and Esc to stop after the
face in hand (finished points stay written)."""

from __future__ import annotations

import time

import bpy

from mrgrid.errors import MrgridError
from mrgrid.progress import Cancelled, Progress

from .common import Reporting, project_from, settings


class MRGRID_OT_bake(Reporting, bpy.types.Operator):
    """Bake the MR views of the selected grid points (resumes; Esc stops after the face in hand)"""

    bl_idname = "mrgrid.bake"
    bl_label = "Bake Grid"
    bl_options = {"REGISTER"}

    _timer = None
    _steps = None
    _progress: Progress | None = None
    _lock = None

    def run(self, context):
        from mrgrid.lock import project_lock
        from operators.bake.blender import render as bake_render

        progress = Progress("bake", 0, mode="none")
        project = project_from(context)
        with project_lock(project.root, "Blender panel: Bake Grid"):
            res = bake_render.run_bake_in_scene(context.scene, project, settings(context).bake.to_options(), progress)
        r = res.report
        self.report({"INFO"}, f"baked {r['points_baked'] or 'nothing'} (already done: "
                    f"{r['points_already_done'] or 'none'}) in {res.seconds:.1f} s")
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        from mrgrid import lock
        from operators.bake.blender import render as bake_render
        from operators.bake.blender.signature import scene_signature
        from operators.bake.plan import plan_bake

        try:
            project = project_from(context)
            options = settings(context).bake.to_options()
            self._lock = lock.acquire(project.root, "Blender panel: Bake Grid")  # until _finish
        except MrgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        try:
            plan = plan_bake(project, options, scene_key=scene_signature(context.scene))
            self._progress = Progress("bake", 0, mode="none")
            self._steps = bake_render.bake_steps(context.scene, project, options, self._progress, plan)
            self._total = max(1, 7 * len(plan.todo))
        except MrgridError as exc:
            lock.release(self._lock)
            self._lock = None
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._t0, self._done = time.monotonic(), 0
        wm = context.window_manager
        wm.progress_begin(0, self._total)
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._progress.cancel_event.set()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            ev = next(self._steps)
        except StopIteration:
            self._finish(context)
            self.report({"INFO"}, f"bake finished in {time.monotonic() - self._t0:.0f} s")
            return {"FINISHED"}
        except (MrgridError, Cancelled) as exc:
            self._finish(context)
            self.report({"WARNING"} if isinstance(exc, Cancelled) else {"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._done += 1
        context.window_manager.progress_update(self._done)
        what = "written" if ev.face == 6 else f"face {ev.face + 1}/6"
        context.workspace.status_text_set(
            f"mrgrid bake: point {ev.point} ({ev.index + 1}/{ev.total}) {what} — Esc to stop")
        return {"RUNNING_MODAL"}

    def _finish(self, context) -> None:
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        if self._steps is not None:
            self._steps.close()
        if self._lock is not None:
            from mrgrid import lock

            lock.release(self._lock)
            self._lock = None


class MRGRID_OT_check_bake(Reporting, bpy.types.Operator):
    """Which grid points are baked and current, and why the others must be baked (the live scene, the inputs, the options)"""

    bl_idname = "mrgrid.check_bake"
    bl_label = "Check Stale Points"
    bl_options = {"REGISTER"}

    def run(self, context):
        from operators.bake.blender.signature import scene_signature
        from operators.bake.plan import plan_bake
        from operators.bake.step import why_listing

        plan = plan_bake(project_from(context), settings(context).bake.to_options(), for_writing=False,
                         scene_key=scene_signature(context.scene))
        text = f"{len(plan.done)}/{len(plan.selected)} current"
        if plan.todo:
            text += "; stale: " + why_listing(plan.reasons)
        if plan.no_real:
            text += f"; {len(plan.no_real)} without a real view"
        settings(context).bake_check = text
        self.report({"INFO"}, text)
        return {"FINISHED"}


classes = (MRGRID_OT_bake, MRGRID_OT_check_bake)

register, unregister = bpy.utils.register_classes_factory(classes)
