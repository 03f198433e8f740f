"""What every operator of the add-on shares: the scene's settings, the project, one-line error reports."""

from __future__ import annotations

import logging

import bpy

from mrgrid.errors import InputError, MrgridError
from mrgrid.progress import Cancelled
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


class Reporting:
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
