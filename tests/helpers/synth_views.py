"""Synthetic offline view folders (``real_views/``, ``mr_views/``) and meshes for step tests.

``make_project`` writes a project whose views come from ``synth_dataset.SynthScene``
(ground plane + box building; ``real`` without the box), so packaged files can be
compared with the exact float views. ``write_views`` fills one folder through
``mrgrid.views.write_view`` and records every point in ``views.json`` except ``skip``.

Usage::

    project = make_project(tmp_path / "p", face_size=16, skip={"mr": [3]})
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from mrgrid.conventions.cube import cube_dirs
from mrgrid.grid import GridSpec
from mrgrid.project import Project, ProjectSettings, Site
from mrgrid.views import ViewIndex, write_view

from .synth_dataset import SynthScene

GRID = GridSpec((0.0, 0.0), (20.0, 20.0), (2, 2), (30.0,))


def view_arrays(grid: GridSpec, index: int, face_size: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (6, S, S, 3) linear, depth (6, S, S) radial) of the synthetic scene at point ``index``."""
    depth, colour = SynthScene.for_grid(grid).trace(grid.position(index), cube_dirs(face_size), with_box=kind != "real")
    return colour.astype(np.float32), depth.astype(np.float32)


def write_views(folder: Path, kind: str, grid: GridSpec, face_size: int, skip: Iterable[int] = ()) -> ViewIndex:
    """Write and record every point's view of ``kind`` except ``skip``."""
    idx = ViewIndex.open(folder, kind, grid, face_size, meta={"source": "tests.helpers.synth_views"})
    for n in range(grid.n_points):
        if n in set(skip):
            continue
        rgb, depth = view_arrays(grid, n, face_size, kind)
        write_view(idx.path(n), rgb, depth)
        idx.record(n)
    return idx


def make_project(root: Path, grid: GridSpec = GRID, face_size: int = 16, kinds: tuple[str, ...] = ("mr", "real"),
                 skip: dict[str, list[int]] | None = None, meshes: bool = True) -> Project:
    """A project with synthetic views of ``kinds`` and (optionally) a real mesh and a virtual model."""
    project = Project(root).create(ProjectSettings("synth", Site(35.0, 135.0, 0.0), grid))
    for kind in kinds:
        write_views(project.path(f"{kind}_views"), kind, grid, face_size, (skip or {}).get(kind, ()))
    if meshes:
        write_meshes(project, grid)
    return project


def terrain_mesh(centre=(0.0, 0.0), half: float = 100.0, n: int = 24, amplitude: float = 3.0):
    """A gently undulating height-field grid (n × n vertices) around ``centre``, ENU metres."""
    import trimesh

    x, y = np.meshgrid(np.linspace(-half, half, n) + centre[0], np.linspace(-half, half, n) + centre[1])
    z = amplitude * np.sin(x / 30) * np.cos(y / 25)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return trimesh.Trimesh(np.stack([x.ravel(), y.ravel(), z.ravel()], 1), faces, process=False)


def write_meshes(project: Project, grid: GridSpec = GRID) -> None:
    """inputs/real_mesh.ply (a height-field terrain) and inputs/virtual/box.glb (a sphere in the box's place)."""
    import trimesh

    from mrgrid.meshes import write_glb

    lo, hi = grid.bounds()
    ground = terrain_mesh(((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2), half=max(hi[0] - lo[0], 40.0) + 40)
    project.path("inputs").mkdir(parents=True, exist_ok=True)
    ground.export(project.path("inputs", "real_mesh.ply"))
    scene = SynthScene.for_grid(grid)
    box = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    box.apply_scale((scene.box_hi - scene.box_lo) / 2)
    box.apply_translation((scene.box_hi + scene.box_lo) / 2)
    write_glb(project.path("virtual", "box.glb"), box)
