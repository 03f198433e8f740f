"""A tiny synthetic bake project with an analytic truth (no bpy here).

Real world: a ground plane z = 0 (±100 m) and a real wall (a box) between the first
grid point and part of the virtual box; a sky with a bright sun disc. Virtual world: one
box (OBJ). The real views are computed by ray casting these shapes, so tests know for
every texel what it sees, whether the virtual box is in front of or behind the wall,
and which ground texels lie in the box's shadow.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrgrid.conventions import SKY_DEPTH, cube_dirs
from mrgrid.grid import GridSpec
from mrgrid.project import Project, ProjectSettings, Site
from mrgrid.views import ViewIndex, write_view

GROUND_HALF = 100.0
#: (lo, hi) corners of the virtual box and of the real wall, ENU metres.
BOX = (np.array([-3.0, 9.0, 0.0]), np.array([3.0, 15.0, 6.0]))
WALL = (np.array([-9.0, 5.0, 0.0]), np.array([-1.5, 5.5, 9.0]))
SUN = np.array([-0.35, 0.55, 0.76]) / np.linalg.norm([-0.35, 0.55, 0.76])
SUN_COS = np.cos(np.radians(9.0))
SUN_RADIANCE, SKY = 40.0, np.array([0.25, 0.4, 0.8])
GROUND_RGB, WALL_RGB = np.array([0.12, 0.16, 0.08]), np.array([0.3, 0.28, 0.25])
GRID = GridSpec(origin=(-5.0, 0.0), spacing=(10.0, 10.0), counts=(2, 1), levels=(6.0,))


def box_hit(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance along unit ``dirs`` (..., 3) from ``origin`` to the axis-aligned box, +inf on a miss."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - origin) / dirs
        t2 = (hi - origin) / dirs
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tmax >= np.maximum(tmin, 0)) & (tmax > 0)
    return np.where(hit, np.where(tmin > 0, tmin, tmax), np.inf)


def ground_hit(origin: np.ndarray, dirs: np.ndarray, half: float = GROUND_HALF) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / dirs[..., 2]
    p = origin + t[..., None] * dirs
    ok = (t > 0) & (np.abs(p[..., 0]) <= half) & (np.abs(p[..., 1]) <= half)
    return np.where(ok, t, np.inf)


@dataclass
class PointTruth:
    """What every texel of one grid point's cube sees."""

    t_ground: np.ndarray
    t_wall: np.ndarray
    t_box: np.ndarray
    in_box_shadow: np.ndarray
    """Ground texels (nearest real surface = ground) whose sun ray hits the virtual box."""

    @property
    def t_real(self) -> np.ndarray:
        return np.minimum(self.t_ground, self.t_wall)


def point_truth(position: np.ndarray, size: int, sun: np.ndarray = SUN, ground_half: float = GROUND_HALF) -> PointTruth:
    dirs = cube_dirs(size).astype(np.float64)
    tg, tw, tb = ground_hit(position, dirs, ground_half), box_hit(position, dirs, *WALL), box_hit(position, dirs, *BOX)
    ground_first = np.isfinite(tg) & (tg < tw)
    p = position + np.where(ground_first, tg, 0)[..., None] * dirs
    to_sun = np.broadcast_to(sun, p.shape)
    shadow = ground_first & np.isfinite(box_hit(p + 1e-3 * sun, to_sun, *BOX))
    return PointTruth(tg, tw, tb, shadow)


def real_view(position: np.ndarray, size: int, sun: np.ndarray = SUN, ground_half: float = GROUND_HALF,
              sun_radiance: float = SUN_RADIANCE) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (6,S,S,3), radial depth (6,S,S)) of the real world (ground, wall, sky with a sun disc
    of ``sun_radiance``)."""
    dirs = cube_dirs(size).astype(np.float64)
    tr = point_truth(position, size, sun, ground_half)
    sky = SKY * (0.6 + 0.4 * np.clip(dirs[..., 2:3], 0, 1)) + sun_radiance * (dirs @ sun > SUN_COS)[..., None]
    rgb = np.where(np.isfinite(tr.t_real)[..., None],
                   np.where((tr.t_wall < tr.t_ground)[..., None], WALL_RGB, GROUND_RGB), sky)
    depth = np.where(np.isfinite(tr.t_real), tr.t_real, SKY_DEPTH)
    return rgb.astype(np.float32), depth.astype(np.float32)


def _box_mesh(lo: np.ndarray, hi: np.ndarray, offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.box(bounds=np.stack([lo, hi]))
    return np.asarray(m.vertices), np.asarray(m.faces) + offset


def _write_obj(path: Path, v: np.ndarray, f: np.ndarray | None) -> Path:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in (f if f is not None else [])]
    path.write_text("\n".join(lines) + "\n")
    return path


def make_project(root: Path, size: int = 16, virtual: bool = True, sun: np.ndarray = SUN,
                 ground_half: float = GROUND_HALF, sun_lamp: float = 0.0, grid: GridSpec | None = None) -> Project:
    """A project folder: project.json, inputs/real_mesh.obj, inputs/virtual/box.obj, real_views/
    (the sky's sun disc towards ``sun``; the ground ± ``ground_half`` metres; ``grid``'s points, default ``GRID``). With ``sun_lamp`` > 0
    the sky has no disc and ``sky/sun.json`` gives the bake a sun lamp of that strength instead."""
    import trimesh

    grid = grid or GRID  # looked up now: tests may patch GRID
    project = Project(root).create(ProjectSettings("synthetic bake", Site(34.69, 135.8, 0.0, None), grid))
    n = 20
    xs = np.linspace(-ground_half, ground_half, n + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    gv = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=-1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    gf = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)])
    wv, wf = _box_mesh(*WALL, offset=len(gv))
    real = trimesh.Trimesh(np.concatenate([gv, wv]), np.concatenate([gf, wf]), process=False)
    real.export(project.path("inputs", "real_mesh.ply"))
    if virtual:
        project.path("virtual").mkdir(parents=True, exist_ok=True)
        _write_obj(project.path("virtual", "box.obj"), *_box_mesh(*BOX))
    idx_views = ViewIndex.open(project.path("real_views"), "real", grid, size, meta={"source": "synthetic"})
    for k in range(grid.n_points):
        rgb, depth = real_view(grid.position(k), size, sun, ground_half, 0.0 if sun_lamp else SUN_RADIANCE)
        write_view(idx_views.path(k), rgb, depth)
        idx_views.record(k, source="synthetic")
    if sun_lamp:
        from mrgrid.atomic import write_json

        project.path("sky").mkdir(parents=True, exist_ok=True)
        write_json(project.path("sky", "sun.json"), {"direction": [float(x) for x in sun], "strength": sun_lamp,
                                                     "irradiance_rgb": [sun_lamp] * 3, "colour": [1.0, 1.0, 1.0]})
    return project


def write_vertices_only_obj(path: Path) -> Path:
    """An OBJ with vertices and no faces: a virtual model without geometry."""
    return _write_obj(path, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), None)
