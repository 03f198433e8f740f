"""Grid and capture markers in the scene, and the project set-up that imports everything."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import bpy
import numpy as np
from mathutils import Matrix

from mrgrid.grid import GridSpec
from mrgrid.project import Project
from operators.bake.blender.importer import (
    import_real_mesh,
    import_virtual,
    real_meshes,
    remove_objects,
)
from operators.bake.blender.lighting import setup_lighting
from operators.bake.blender.scene import (
    CAPTURES,
    GRID,
    REAL,
    ROLE,
    VIRTUAL,
    ensure_camera,
    ensure_collections,
    set_project,
    tag,
)
from operators.bake.sources import real_mesh_source, virtual_sources


# ----------------------------------------------------------------- markers
def _replace_markers(col: bpy.types.Collection, role: str) -> None:
    remove_objects([ob for ob in col.objects if ob.get(ROLE) == role])


def _empty(name: str, col: bpy.types.Collection, role: str, matrix: np.ndarray, display: str,
           size: float) -> bpy.types.Object:
    ob = bpy.data.objects.new(name, None)
    ob.empty_display_type = display
    ob.empty_display_size = size
    ob.matrix_world = Matrix(np.asarray(matrix, float).tolist())
    ob.hide_render = True
    tag(ob, role)
    col.objects.link(ob)
    return ob


def show_grid(scene: bpy.types.Scene, grid: GridSpec) -> list[bpy.types.Object]:
    """One sphere empty per grid point (``p00000`` …) in ``Grid``; replaces the previous markers."""
    col = ensure_collections(scene)[GRID]
    _replace_markers(col, "grid_point")
    size = max(0.5, min(grid.spacing) / 20)
    out = []
    for n in range(grid.n_points):
        m = np.eye(4)
        m[:3, 3] = grid.position(n)
        ob = _empty(f"p{n:05d}", col, "grid_point", m, "SPHERE", size)
        ob["mrgrid_index"] = n
        out.append(ob)
    return out


def import_poses(scene: bpy.types.Scene, poses_path: Path) -> list[bpy.types.Object]:
    """The registered capture poses as arrow empties in ``Captures`` (pano frame axes)."""
    from mrgrid.poses import PoseSet

    poses = PoseSet.read(poses_path)
    col = ensure_collections(scene)[CAPTURES]
    _replace_markers(col, "capture_pose")
    out = []
    for p in poses.registered():
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = p.rotation, p.centre
        out.append(_empty(Path(p.image).stem, col, "capture_pose", m, "ARROWS", 2.0))
    return out


# ----------------------------------------------------------------- set-up
def setup_project(scene: bpy.types.Scene, project: Project, reimport: bool = False,
                  sun_strength: float = 0.0, sun_colour: tuple[float, float, float] = (1.0, 1.0, 1.0),
                  sun_direction: tuple[float, float, float] | None = None) -> dict[str, Any]:
    """Make ``scene`` ready to bake ``project``: structure, imports, lighting, grid markers.

    Imports run when their collection is empty, or with ``reimport`` (replacing only the
    previous import of the same file). Lighting and everything else the artist made stay.
    """
    settings = project.load()
    cols = ensure_collections(scene)
    ensure_camera(scene)
    set_project(scene, project)
    report: dict[str, Any] = {"imported_real": [], "imported_virtual": []}
    src = real_mesh_source(project)
    if src is not None and (reimport or not real_meshes(cols[REAL])):
        report["imported_real"] = [ob.name for ob in import_real_mesh(scene, src, project)]
    virtual_empty = not any(True for _ in cols[VIRTUAL].all_objects)
    if reimport or virtual_empty:
        for p in virtual_sources(project):
            report["imported_virtual"].append(import_virtual(scene, p, project).name)
    report["lighting"] = setup_lighting(scene, project, sun_strength, sun_colour=sun_colour,
                                        sun_direction=sun_direction)
    show_grid(scene, settings.grid)
    poses = project.path("reconstruction", "poses.json")
    if poses.is_file():
        import_poses(scene, poses)
    return report
