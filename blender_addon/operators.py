"""The add-on's operators: thin wrappers over ``operators.bake.blender.scene`` / ``operators.bake.blender.render``.

Every operator reports bad input (``MrgridError``: a missing collection, a model without
geometry, a grid of 0 points, an unwritable folder …) with ``self.report({'ERROR'}, …)``
and returns ``{'CANCELLED'}``: the user sees one line, never a traceback. Each one works
in background mode (``blender -b``, the bpy module): the bake runs to completion in
``execute``; with a window it runs modal (``bake_operator``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import bpy

from mrgrid.errors import InputError, MrgridError
from mrgrid.progress import Progress
from mrgrid.project import Project

from .common import Reporting, project_from, settings

log = logging.getLogger("mrgrid.addon")


class MRGRID_OT_setup_project(Reporting, bpy.types.Operator):
    """Set the scene up for the project from the template: collections, camera, world, imports, grid"""

    bl_idname = "mrgrid.setup_project"
    bl_label = "Set Up Project"

    def run(self, context):
        from operators.bake.blender import markers
        from operators.bake.blender import scene as bake_scene

        s = settings(context)
        project = project_from(context)
        reimport, save, folder = s.reimport, s.save_blend, s.project_dir
        folder = folder or str(project.root)
        scene = context.scene
        if bake_scene.collection(scene, bake_scene.REAL) is None:
            bake_scene.build_template(scene, rename=False)  # first set-up: the template's content, in place
        scene.mrgrid.project_dir = folder
        sun = _sun(context, project)
        report = markers.setup_project(scene, project, reimport=reimport, sun_strength=sun.strength,
                                       sun_colour=sun.colour, sun_direction=sun.direction)
        saved = project.settings_file.parent / "project.blend"
        if save:
            bake_scene.save_blend(saved)
        load_step_options(scene.mrgrid, project)
        self.report({"INFO"}, f"set up {project.root}: real {report['imported_real'] or 'kept'}, virtual "
                    f"{report['imported_virtual'] or 'kept'}" + (f"; saved {saved}" if save else ""))
        return {"FINISHED"}


def _sun(context, project: Project):
    """The sun lamp of the Bake options' sun strength and colour (empty = the estimate, ``sky/sun.json``)."""
    from operators.bake.sun import resolve_sun

    return resolve_sun(project, settings(context).bake.to_options())


def load_step_options(s, project: Project) -> None:
    """Fill every step's options group from ``project.json`` (defaults where it says nothing)."""
    from mrgrid import steps

    from .props import step_group

    for info in steps.STEPS:
        step_group(s, info.name).from_options(info.options_for(project))


def _run_step(context, name: str) -> str:
    from mrgrid import steps

    from .props import step_group

    info = steps.step(name)
    if not info.available():
        raise MrgridError(f"the {name} step needs {', '.join(info.needs) or 'its module'}, not installed here")
    res = steps.run_step(info, project_from(context), step_group(settings(context), name).to_options(),
                         Progress.silent(name))
    return f"{name} ({res.seconds:.1f} s)"


class _StepOperator(Reporting):
    """An operator on one pipeline step, named by its ``step`` property."""

    bl_options = {"REGISTER"}

    step: bpy.props.StringProperty(name="Step", description="The step's name (mrgrid steps)")


class MRGRID_OT_run_step(_StepOperator, bpy.types.Operator):
    """Run one pipeline step on the project with the options shown in the panel (blocks until done)"""

    bl_idname = "mrgrid.run_step"
    bl_label = "Run Step"

    def run(self, context):
        self.report({"INFO"}, f"ran {_run_step(context, self.step)}")
        return {"FINISHED"}


class MRGRID_OT_save_step_options(_StepOperator, bpy.types.Operator):
    """Write the panel's options of a step into project.json, where mrgrid run and blender -b read them"""

    bl_idname = "mrgrid.save_step_options"
    bl_label = "Save to project.json"

    def run(self, context):
        from mrgrid import steps
        from mrgrid.atomic import write_json
        from mrgrid.jsonio import read_json
        from mrgrid.options import options_to_dict

        from .props import step_group

        project = project_from(context)
        steps.step(self.step)  # an unknown name is an error naming the known ones
        opts = options_to_dict(step_group(settings(context), self.step).to_options())
        raw = read_json(project.settings_file)  # every other key of project.json kept as it is
        raw["steps"] = {**raw.get("steps", {}), self.step: opts}
        write_json(project.settings_file, raw)
        project.load()  # still valid
        self.report({"INFO"}, f"saved the {self.step} options to {project.settings_file}")
        return {"FINISHED"}


class _FileOperator(Reporting):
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
        from operators.bake import sources
        from operators.bake.blender import importer as bake_import

        project = project_from(context)
        path = Path(bpy.path.abspath(self.filepath)) if self.filepath else sources.real_mesh_source(project)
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
        from operators.bake import sources
        from operators.bake.blender import importer as bake_import

        project = project_from(context)
        paths = [Path(bpy.path.abspath(self.filepath))] if self.filepath else sources.virtual_sources(project)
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
        from operators.bake.blender import markers

        project = project_from(context)
        path = Path(bpy.path.abspath(self.filepath)) if self.filepath else project.path("reconstruction", "poses.json")
        obs = markers.import_poses(context.scene, path)
        self.report({"INFO"}, f"{len(obs)} capture poses from {path.name}")
        return {"FINISHED"}


class MRGRID_OT_setup_lighting(Reporting, bpy.types.Operator):
    """Add the world light's environment chain where missing (and, the first time, a sun at the capture time); your lights, strength and rotation stay"""

    bl_idname = "mrgrid.setup_lighting"
    bl_label = "Set Up Lighting"

    def run(self, context):
        from operators.bake.blender import lighting

        project = project_from(context)
        sun = _sun(context, project)
        r = lighting.setup_lighting(context.scene, project, sun.strength, sun_colour=sun.colour,
                                    sun_direction=sun.direction)
        self.report({"INFO"}, f"world {r['world']}" + (" created" if r["world_created"] else " kept")
                    + (f"; added {', '.join(r['lights_added'])}" if r["lights_added"] else ""))
        return {"FINISHED"}


class MRGRID_OT_show_grid(Reporting, bpy.types.Operator):
    """Show the project's grid points as spheres in the Grid collection"""

    bl_idname = "mrgrid.show_grid"
    bl_label = "Show Grid Points"

    def run(self, context):
        from operators.bake.blender import markers

        grid = project_from(context).load().grid
        obs = markers.show_grid(context.scene, grid)
        self.report({"INFO"}, f"{len(obs)} grid points ({grid.counts[0]}×{grid.counts[1]}×{len(grid.levels)})")
        return {"FINISHED"}


class MRGRID_OT_preview_point(Reporting, bpy.types.Operator):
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


class MRGRID_OT_export(Reporting, bpy.types.Operator):
    """Export for the online viewer: run the simplify and package steps with the panel's options"""

    bl_idname = "mrgrid.export"
    bl_label = "Export for Viewer"

    def run(self, context):
        done = [_run_step(context, name) for name in ("simplify", "package")]
        self.report({"INFO"}, f"exported {project_from(context).path('online')}: {', '.join(done)}")
        return {"FINISHED"}


classes = (
    MRGRID_OT_setup_project,
    MRGRID_OT_import_real,
    MRGRID_OT_import_virtual,
    MRGRID_OT_import_poses,
    MRGRID_OT_setup_lighting,
    MRGRID_OT_show_grid,
    MRGRID_OT_preview_point,
    MRGRID_OT_export,
    MRGRID_OT_run_step,
    MRGRID_OT_save_step_options,
)

register, unregister = bpy.utils.register_classes_factory(classes)
