"""The add-on's operators: thin wrappers over ``operators.bake.blender.scene`` / ``operators.bake.blender.render``.

Every operator reports bad input (``MrgridError``: a missing collection, a model without
geometry, a grid of 0 points, an unwritable folder …) with ``self.report({'ERROR'}, …)``
and returns ``{'CANCELLED'}``: the user sees one line, never a traceback. Each one works
in background mode (``blender -b``, the bpy module): the bake runs to completion in
``execute``; with a window it runs modal, one cube face per timer tick, with progress in
the status bar and Esc to stop after the face in hand (finished points stay written).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import bpy

from mrgrid.errors import InputError, MrgridError
from mrgrid.progress import Cancelled, Progress
from mrgrid.project import Project

log = logging.getLogger("mrgrid.addon")


def settings(context) -> bpy.types.PropertyGroup:
    return context.scene.mrgrid


def project_from(context) -> Project:
    """The panel's project folder, else the one recorded in the scene, else the .blend's folder."""
    from operators.bake.blender import scene as bake_scene

    folder = settings(context).project_dir
    if folder:
        p = Project(bpy.path.abspath(folder))
        p.load()  # InputError naming project.json when it is not a project
        return p
    found = bake_scene.project_of_scene(context.scene)
    if found is None:
        raise InputError(None, "no project: choose the project folder (with project.json) in the mrgrid panel")
    return found


class _Reporting:
    """``execute`` calls ``run`` and turns any exception into one reported line."""

    bl_options = {"REGISTER", "UNDO"}

    def run(self, context) -> set[str]:  # pragma: no cover - overridden
        raise NotImplementedError

    def execute(self, context):
        try:
            return self.run(context)
        except (MrgridError, Cancelled) as exc:
            self.report({"ERROR"}, str(exc))
        except Exception as exc:  # noqa: BLE001 - the user gets one line; the console the traceback
            log.exception("mrgrid operator %s failed", self.bl_idname)
            self.report({"ERROR"}, f"internal error: {type(exc).__name__}: {exc} (traceback in the console)")
        return {"CANCELLED"}


class MRGRID_OT_setup_project(_Reporting, bpy.types.Operator):
    """Set the scene up for the project from the template: collections, camera, world, imports, grid"""

    bl_idname = "mrgrid.setup_project"
    bl_label = "Set Up Project"

    def run(self, context):
        from operators.bake.blender import importer as bake_import
        from operators.bake.blender import scene as bake_scene

        s = settings(context)
        project = project_from(context)
        reimport, save, sun, folder = s.reimport, s.save_blend, s.sun_strength, s.project_dir
        folder = folder or str(project.root)
        scene = context.scene
        if bake_scene.collection(scene, bake_scene.REAL) is None:
            bake_scene.build_template(scene, rename=False)  # first set-up: the template's content, in place
        scene.mrgrid.project_dir = folder
        report = bake_import.setup_project(scene, project, reimport=reimport, sun_strength=sun)
        saved = project.settings_file.parent / "project.blend"
        if save:
            bake_scene.save_blend(saved)
        options = project.load().steps.get("bake")
        if options:
            from mrgrid.options import options_from_dict

            scene.mrgrid.bake.from_options(options_from_dict(scene.mrgrid.bake.options_class, options))
        self.report({"INFO"}, f"set up {project.root}: real {report['imported_real'] or 'kept'}, virtual "
                    f"{report['imported_virtual'] or 'kept'}" + (f"; saved {saved}" if save else ""))
        return {"FINISHED"}


class _FileOperator(_Reporting):
    filepath: bpy.props.StringProperty(subtype="FILE_PATH", options={"SKIP_SAVE"})

    def invoke(self, context, event):
        if self.filepath or bpy.app.background:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class MRGRID_OT_import_real(_FileOperator, bpy.types.Operator):
    """Import the dense real mesh into the Real collection as a shadow catcher (default: PROJECT/inputs/real_mesh.*)"""

    bl_idname = "mrgrid.import_real"
    bl_label = "Import Real Mesh"

    def run(self, context):
        from operators.bake.blender import importer as bake_import

        project = project_from(context)
        path = Path(bpy.path.abspath(self.filepath)) if self.filepath else bake_import.real_mesh_source(project)
        if path is None:
            raise InputError(project.path("inputs"), "no real_mesh.ply/.obj/.glb/.gltf/.fbx/.stl")
        obs = bake_import.import_real_mesh(context.scene, path, project)
        self.report({"INFO"}, f"imported {len(obs)} object(s) from {path.name} into Real")
        return {"FINISHED"}


class MRGRID_OT_import_virtual(_FileOperator, bpy.types.Operator):
    """Import a virtual model (.blend appended; glTF, FBX, OBJ imported) into Virtual (default: PROJECT/inputs/virtual/*)"""

    bl_idname = "mrgrid.import_virtual"
    bl_label = "Import Virtual Model"

    def run(self, context):
        from operators.bake.blender import importer as bake_import

        project = project_from(context)
        paths = [Path(bpy.path.abspath(self.filepath))] if self.filepath else bake_import.virtual_sources(project)
        if not paths:
            raise InputError(project.path("virtual"), "no virtual model (.blend, .glb, .gltf, .fbx, .obj)")
        names = [bake_import.import_virtual(context.scene, p, project).name for p in paths]
        self.report({"INFO"}, f"imported {', '.join(names)} into Virtual")
        return {"FINISHED"}


class MRGRID_OT_import_poses(_FileOperator, bpy.types.Operator):
    """Show the capture poses (default: PROJECT/reconstruction/poses.json) as arrows in Captures"""

    bl_idname = "mrgrid.import_poses"
    bl_label = "Import Poses"

    def run(self, context):
        from operators.bake.blender import importer as bake_import

        project = project_from(context)
        path = Path(bpy.path.abspath(self.filepath)) if self.filepath else project.path("reconstruction", "poses.json")
        obs = bake_import.import_poses(context.scene, path)
        self.report({"INFO"}, f"{len(obs)} capture poses from {path.name}")
        return {"FINISHED"}


class MRGRID_OT_setup_lighting(_Reporting, bpy.types.Operator):
    """Add the world light's environment chain where missing (and, the first time, a sun at the capture time); your lights, strength and rotation stay"""

    bl_idname = "mrgrid.setup_lighting"
    bl_label = "Set Up Lighting"

    def run(self, context):
        from operators.bake.blender import scene as bake_scene

        project = project_from(context)
        r = bake_scene.setup_lighting(context.scene, project, settings(context).sun_strength)
        self.report({"INFO"}, f"world {r['world']}" + (" created" if r["world_created"] else " kept")
                    + (f"; added {', '.join(r['lights_added'])}" if r["lights_added"] else ""))
        return {"FINISHED"}


class MRGRID_OT_show_grid(_Reporting, bpy.types.Operator):
    """Show the project's grid points as spheres in the Grid collection"""

    bl_idname = "mrgrid.show_grid"
    bl_label = "Show Grid Points"

    def run(self, context):
        from operators.bake.blender import importer as bake_import

        grid = project_from(context).load().grid
        obs = bake_import.show_grid(context.scene, grid)
        self.report({"INFO"}, f"{len(obs)} grid points ({grid.counts[0]}×{grid.counts[1]}×{len(grid.levels)})")
        return {"FINISHED"}


class MRGRID_OT_preview_point(_Reporting, bpy.types.Operator):
    """Render one grid point's MR view at preview quality into the image 'mrgrid_preview' (nothing is written)"""

    bl_idname = "mrgrid.preview_point"
    bl_label = "Preview Grid Point"

    def run(self, context):
        from operators.bake.blender import preview as bake_preview

        s = settings(context)
        img = bake_preview.preview_point(context.scene, project_from(context), s.bake.to_options(),
                                         s.preview_point, s.preview_samples)
        for area in getattr(context.screen, "areas", []) if context.screen else []:
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = img
        self.report({"INFO"}, f"preview of grid point {s.preview_point} in image {img.name!r}")
        return {"FINISHED"}


class MRGRID_OT_bake(_Reporting, bpy.types.Operator):
    """Bake the MR views of the selected grid points (resumes; Esc stops after the face in hand)"""

    bl_idname = "mrgrid.bake"
    bl_label = "Bake Grid"
    bl_options = {"REGISTER"}

    _timer = None
    _steps = None
    _progress: Progress | None = None

    def run(self, context):
        from operators.bake.blender import render as bake_render

        progress = Progress("bake", 0, mode="none")
        res = bake_render.run_bake_in_scene(context.scene, project_from(context), settings(context).bake.to_options(),
                                            progress)
        r = res.report
        self.report({"INFO"}, f"baked {r['points_baked'] or 'nothing'} (already done: "
                    f"{r['points_already_done'] or 'none'}) in {res.seconds:.1f} s")
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            from operators.bake.blender import render as bake_render
            from operators.bake.plan import plan_bake

            project = project_from(context)
            options = settings(context).bake.to_options()
            plan = plan_bake(project, options)
            self._progress = Progress("bake", 0, mode="none")
            self._steps = bake_render.bake_steps(context.scene, project, options, self._progress, plan)
            self._total = max(1, 7 * len(plan.todo))
        except MrgridError as exc:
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


class MRGRID_OT_export(_Reporting, bpy.types.Operator):
    """Export for the online viewer: run the simplify and package steps on the project"""

    bl_idname = "mrgrid.export"
    bl_label = "Export for Viewer"

    def run(self, context):
        from mrgrid import steps

        project = project_from(context)
        done = []
        for name in ("simplify", "package"):
            info = steps.step(name)
            if not info.available():
                raise MrgridError(f"the {name} step needs {', '.join(info.needs) or 'its module'}, not installed here")
            steps.run_step(info, project, info.options_for(project), Progress.silent(name))
            done.append(name)
        self.report({"INFO"}, f"exported {project.path('online')} ({', '.join(done)})")
        return {"FINISHED"}


classes = (
    MRGRID_OT_setup_project,
    MRGRID_OT_import_real,
    MRGRID_OT_import_virtual,
    MRGRID_OT_import_poses,
    MRGRID_OT_setup_lighting,
    MRGRID_OT_show_grid,
    MRGRID_OT_preview_point,
    MRGRID_OT_bake,
    MRGRID_OT_export,
)

register, unregister = bpy.utils.register_classes_factory(classes)
