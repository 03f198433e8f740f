"""The real world's meshes from the site layout: terrain, distant mountains, the pond, buildings, trees and the gate."""

from __future__ import annotations

import numpy as np

from operators.demo_site.terrain import (
    GATE_XY,
    STRUCTURE_PARTS,
    WATER_LEVEL,
    SiteLayout,
    smoothstep,
    waves,
)

from . import palace
from .geometry import MeshBuilder, PartMesh, box, cylinders, gable_prism, grid_faces


# ------------------------------------------------------------------- meshes
def terrain_mesh(layout: SiteLayout, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, uv) of the heightfield; uv maps the texture square to [0, 1]²."""
    half = layout.terrain_size / 2
    n = int(round(layout.terrain_size / cell)) + 1
    xs = np.linspace(-half, half, n)
    gx, gy = np.meshgrid(xs, xs)
    gz = layout.height(gx, gy)
    v = np.stack([gx, gy, gz], -1).reshape(-1, 3)
    uv = (v[:, :2] + layout.texture_size / 2) / layout.texture_size
    return v, grid_faces(n, n), uv


def mountain_mesh(layout: SiteLayout, eye_z: float, outer: float = 4000.0, n_angles: int = 256,
                  n_rings: int = 14) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, uv) of a coarse ring of distant hills around the terrain square.

    Its inner edge runs 12 m inside the square, 0.5 m under the terrain (hidden by it);
    seen from the site centre at ``eye_z`` the crest stands 2.5–4.5° above the horizon,
    the basin's surrounding mountains, so the HDRI's own distant ground never shows.
    """
    half = layout.terrain_size / 2 - 12.0
    a = 2 * np.pi * np.arange(n_angles) / n_angles
    dirs = np.stack([np.cos(a), np.sin(a)], -1)
    inner = dirs * (half / np.abs(dirs).max(axis=1))[:, None]
    r_in = np.linalg.norm(inner, axis=1)
    crest_r = 0.6 * outer
    mod = waves(layout.hills, 1000 * np.cos(a), 1000 * np.sin(a)) / max(np.abs(layout.hills[:, 3]).sum(), 1e-9)
    crest_el = np.radians(3.5 + 1.0 * mod)
    crest_z = eye_z + crest_r * np.tan(crest_el)
    t = np.linspace(0, 1, n_rings)[:, None]
    r = r_in[None] + (outer - r_in[None]) * t
    xy = dirs[None] * r[..., None]
    h_in = layout.height(inner[:, 0], inner[:, 1]) - 0.5
    ramp = smoothstep(np.clip((r - r_in[None]) / (crest_r - r_in[None]), 0, 1))
    z = h_in[None] + (crest_z[None] - h_in[None]) * ramp
    v = np.concatenate([xy.reshape(-1, 2), z.reshape(-1, 1)], 1)
    i, j = np.meshgrid(np.arange(n_angles), np.arange(n_rings - 1))
    i2 = (i + 1) % n_angles
    a0, b0 = j * n_angles + i, j * n_angles + i2
    a1, b1 = a0 + n_angles, b0 + n_angles
    f = np.concatenate([np.stack([a0, b0, b1], -1).reshape(-1, 3), np.stack([a0, b1, a1], -1).reshape(-1, 3)])
    uv = (v[:, :2] + layout.texture_size / 2) / layout.texture_size
    return v, f.astype(np.int64), uv


def water_mesh(layout: SiteLayout, sides: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A flat polygon over the pond at ``WATER_LEVEL`` (the terrain hides it outside the basin)."""
    cx, cy, rx, ry = layout.pond
    a = 2 * np.pi * np.arange(sides) / sides
    ring = np.stack([cx + 1.15 * rx * np.cos(a), cy + 1.15 * ry * np.sin(a), np.full(sides, WATER_LEVEL)], -1)
    v = np.concatenate([[[cx, cy, WATER_LEVEL]], ring])
    i = np.arange(sides)
    f = np.stack([np.zeros(sides, int), 1 + i, 1 + (i + 1) % sides], -1)
    return v, f


def structures_mesh(layout: SiteLayout, gate_detail: float = 0.5) -> PartMesh:
    """Present-day buildings, trees and the reconstructed gate as one part-indexed mesh."""
    mb = MeshBuilder(STRUCTURE_PARTS)
    for b in layout.buildings:
        z = float(np.min(layout.height(b.x + np.array([-1, 1, 1, -1]) * b.w / 2,
                                       b.y + np.array([-1, -1, 1, 1]) * b.d / 2)))
        lo = (b.x - b.w / 2, b.y - b.d / 2, z - 1.0)
        hi = (b.x + b.w / 2, b.y + b.d / 2, z + b.h)
        mb.add("wall", box(lo, hi, bottom=False), b.wall)
        if b.gable:
            along_x = b.w >= b.d
            ov = 0.6
            rlo = (lo[0] - ov, lo[1] - ov, hi[2])
            rhi = (hi[0] + ov, hi[1] + ov)
            mb.add("roof", gable_prism(rlo, rhi, 0.3 * min(b.w, b.d), along_x), b.roof)
        else:
            mb.add("roof", box((lo[0], lo[1], hi[2]), (hi[0], hi[1], hi[2] + 0.6), bottom=False), b.roof)
    t = layout.trees
    if len(t):
        ground = layout.height(t[:, 0], t[:, 1])
        trunk_h = t[:, 2] * 0.45
        bases = np.stack([t[:, 0], t[:, 1], ground - 0.5], -1)
        mb.add("trunk", cylinders(bases, 0.12 + 0.02 * t[:, 2], trunk_h + 0.5, sides=6, top=False),
               (0.09, 0.06, 0.04))
        crown_v, crown_f, crown_c = _crowns(t, ground + trunk_h)
        mb.add("crown", (crown_v, crown_f), crown_c)
    gate = palace.hall(palace.HallSpec(5, 2, bay_m=5.0, podium_m=1.6, column_m=7.5, column_d_m=0.8,
                                       overhang_m=4.0, walls="centre"), gate_detail)
    gz = float(layout.height(*GATE_XY))
    mb.extend(gate, 0.0, (GATE_XY[0], GATE_XY[1], gz))
    return mb.build()


def _crowns(t: np.ndarray, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lumpy ellipsoid crowns (one low-poly UV sphere per tree), colours per vertex."""
    nu, nv = 9, 6
    u = 2 * np.pi * np.arange(nu) / nu
    v = np.pi * (np.arange(1, nv) / nv)
    ring = np.stack([np.outer(np.sin(v), np.cos(u)), np.outer(np.sin(v), np.sin(u)),
                     np.repeat(np.cos(v)[:, None], nu, 1)], -1).reshape(-1, 3)
    unit = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]])
    nr = nv - 1
    faces = []
    for i in range(nu):
        j = (i + 1) % nu
        faces.append([0, 1 + i, 1 + j])
        for r in range(nr - 1):
            a, b = 1 + r * nu + i, 1 + r * nu + j
            c, d = a + nu, b + nu
            faces += [[a, c, d], [a, d, b]]
        last = 1 + (nr - 1) * nu
        faces.append([last + i, len(unit) - 1, last + j])
    f0 = np.array(faces, np.int64)
    k = len(t)
    # deterministic lumps from the tree's own numbers (no extra random draws)
    phase = (t[:, 0] * 12.9898 + t[:, 1] * 78.233) % (2 * np.pi)
    lump = 1 + 0.18 * np.sin(3 * np.arctan2(unit[None, :, 1], unit[None, :, 0]) + phase[:, None]) * \
        np.cos(2 * unit[None, :, 2] + phase[:, None])
    rad = t[:, 3][:, None, None]
    centre = np.stack([t[:, 0], t[:, 1], z0 + t[:, 3] * 0.9], -1)[:, None, :]
    verts = centre + unit[None] * lump[..., None] * rad * np.array([1, 1, 1.2])
    faces_all = f0[None] + len(unit) * np.arange(k)[:, None, None]
    shade = 0.75 + 0.25 * (unit[None, :, 2] + 1) / 2
    colors = t[:, None, 4:7] * shade[..., None]
    return verts.reshape(-1, 3), faces_all.reshape(-1, 3), colors.reshape(-1, 3)
