"""A synthetic site whose every view is known exactly: tests and ``mrgrid bench resample``.

World (site ENU metres, +Z up): the ground plane z = 0 with a procedural texture (a 16 m
checker and 3 m stripes, so blur and misregistration show), a few boxes
("buildings") with banded walls, and a sky that varies with elevation and azimuth.
``SynthSite.trace(origin, dirs)`` ray-traces it in numpy: (radial depth, linear RGB).
Colours stay within 0…1 so 8-bit sRGB captures hold them (to the codes' precision).

``write_site(root, ...)`` writes a resample-ready project: ``project.json`` (grid),
``inputs/captures/cNNN.png`` (8-bit sRGB equirects in each capture's pano frame, the
vehicle painted black over ``inputs/mask.png``), ``reconstruction/poses.json`` (the true
poses), ``inputs/real_mesh.ply`` (the ground tessellated over ``mesh_extent_m`` plus the
boxes, with optional vertex noise like an MVS mesh) and, with ``completed``,
``sky/captures/cNNN.exr`` (what a perfect complete-sky would give: the linear view, the
masked sky filled with the true sky). The truth at a grid point is
``truth_view(site, g, S)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrgrid.conventions import cube_dirs, encode_srgb8, equirect_dirs
from mrgrid.exr import write_exr
from mrgrid.grid import GridSpec
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.project import Project, ProjectSettings, Site

SKY_ZENITH = np.array([0.20, 0.35, 0.80])
SKY_HORIZON = np.array([0.70, 0.78, 0.90])
GROUND_A = np.array([0.45, 0.38, 0.22])
GROUND_B = np.array([0.18, 0.32, 0.14])


@dataclass(frozen=True)
class Box:
    """An axis-aligned box standing on the ground."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    colour: tuple[float, float, float]


def default_boxes() -> tuple[Box, ...]:
    return (
        Box((-18.3, -9.1, 0.0), (-4.2, 7.7, 14.3), (0.80, 0.62, 0.40)),
        Box((9.4, -21.7, 0.0), (24.1, -12.2, 22.6), (0.55, 0.60, 0.72)),
        Box((12.2, 11.3, 0.0), (19.9, 27.8, 8.4), (0.75, 0.35, 0.28)),
    )


@dataclass(frozen=True)
class SynthSite:
    """The analytic world (module docstring)."""

    boxes: tuple[Box, ...] = field(default_factory=default_boxes)

    def sky(self, dirs: np.ndarray) -> np.ndarray:
        """Linear RGB (..., 3) of the sky along unit ``dirs`` (..., 3)."""
        z = np.clip(dirs[..., 2:3], 0.0, 1.0)
        az = np.arctan2(dirs[..., 1:2], dirs[..., 0:1])
        base = SKY_HORIZON + (SKY_ZENITH - SKY_HORIZON) * np.sqrt(z)
        return np.clip(base * (1.0 + 0.12 * np.cos(3 * az) * (1 - z)), 0.0, 1.0)

    def ground(self, p: np.ndarray) -> np.ndarray:
        """Linear RGB (..., 3) of the ground at points ``p`` (..., 3)."""
        x, y = p[..., 0], p[..., 1]
        check = ((np.floor(x / 16.0) + np.floor(y / 16.0)) % 2)[..., None]
        base = np.where(check == 0, GROUND_A, GROUND_B)
        stripes = 0.75 + 0.25 * np.sign(np.sin(2 * np.pi * (x + 0.6 * y) / 3.0))[..., None]
        return np.clip(base * stripes, 0.0, 1.0)

    def wall(self, box: Box, p: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Linear RGB of a box's face at ``p``: floors every 3 m, windows every 2.5 m, a darker roof."""
        c = np.asarray(box.colour)
        along = np.where(axis == 0, p[..., 1], p[..., 0])
        floors = 0.8 + 0.2 * (np.mod(p[..., 2], 3.0) < 2.0)
        windows = np.where((np.mod(along, 2.5) < 1.2) & (np.mod(p[..., 2], 3.0) < 2.0), 0.55, 1.0)
        roof = 0.6 + 0.15 * np.sin(2 * np.pi * (p[..., 0] + p[..., 1]) / 1.5)
        shade = np.where(axis == 2, roof, floors * windows)
        return np.clip(c * shade[..., None], 0.0, 1.0)

    def trace(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(radial depth (...) with +inf for sky, linear RGB (..., 3)) along unit ``dirs`` from ``origin``."""
        o, d = np.asarray(origin, float).reshape(3), np.asarray(dirs, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        best = np.where(t > 0, t, np.inf)
        which = np.full(best.shape, -1)
        axis = np.zeros(best.shape, int)
        for n, box in enumerate(self.boxes):
            tb, ab = _box_hit(o, d, np.asarray(box.lo), np.asarray(box.hi))
            closer = tb < best
            best, which, axis = np.where(closer, tb, best), np.where(closer, n, which), np.where(closer, ab, axis)
        p = o + d * np.where(np.isfinite(best), best, 0.0)[..., None]
        colour = np.where(np.isfinite(best)[..., None], self.ground(p), self.sky(d))
        for n, box in enumerate(self.boxes):
            colour = np.where((which == n)[..., None], self.wall(box, p, axis), colour)
        return best, colour

    def mesh(self, extent_m: float, cell_m: float, noise_m: float = 0.0, seed: int = 0
             ) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3), faces (F, 3)): the ground over ±``extent_m`` in ``cell_m`` cells and the boxes.

        ``noise_m`` adds Gaussian noise to every vertex (an MVS-like error). Faces wind
        counter-clockwise seen from outside (outward normals).
        """
        import trimesh

        n = max(int(round(2 * extent_m / cell_m)), 1)
        g = np.linspace(-extent_m, extent_m, n + 1)
        gx, gy = np.meshgrid(g, g, indexing="xy")
        verts = [np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=-1)]
        i = np.arange(n)
        a = (i[None, :] + (n + 1) * i[:, None]).ravel()
        faces = [np.concatenate([np.stack([a, a + 1, a + n + 2], -1), np.stack([a, a + n + 2, a + n + 1], -1)])]
        count = len(verts[0])
        for box in self.boxes:
            b = trimesh.creation.box(bounds=np.array([box.lo, box.hi]))
            b = b.subdivide().subdivide()
            verts.append(np.asarray(b.vertices))
            faces.append(np.asarray(b.faces) + count)
            count += len(b.vertices)
        v = np.concatenate(verts)
        if noise_m > 0:
            v = v + np.random.default_rng(seed).normal(0.0, noise_m, v.shape)
        return v, np.concatenate(faces)


def _box_hit(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    t_min, t_max = np.fmin(t1, t2), np.fmax(t1, t2)
    t_near, t_far = t_min.max(axis=-1), t_max.min(axis=-1)
    hit = (t_near <= t_far) & (t_near > 1e-9)
    return np.where(hit, t_near, np.inf), t_min.argmax(axis=-1)


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """world_from_pano = Rz(yaw) Ry(pitch) Rx(roll), radians."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def vehicle_mask(width: int, elevation_deg: float) -> np.ndarray:
    """(H, W) bool: the pano-frame cap above ``elevation_deg`` (the vehicle above the camera)."""
    return equirect_dirs(width, width // 2)[..., 2] > np.sin(np.radians(elevation_deg))


def capture_poses(n: int, area_m: float, altitude_m: float, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(world_from_pano, centre) of ``n`` captures scattered over ±``area_m``/2 around ``altitude_m``."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        c = np.array([*rng.uniform(-area_m / 2, area_m / 2, 2), altitude_m + rng.uniform(-3, 3)])
        r = rotation(rng.uniform(0, 2 * np.pi), np.radians(rng.normal(0, 2)), np.radians(rng.normal(0, 2)))
        out.append((r, c))
    return out


def render_capture(site: SynthSite, world_from_pano: np.ndarray, centre: np.ndarray, width: int,
                   supersample: int = 2) -> np.ndarray:
    """Linear RGB equirect (H, W, 3) of the site seen by a capture (its pano frame), box-filtered
    over ``supersample``² rays per pixel."""
    n = int(supersample)
    fine = equirect_dirs(width * n, width * n // 2) @ np.asarray(world_from_pano, float).T
    rgb = site.trace(centre, fine)[1]
    return rgb.reshape(width // 2, n, width, n, 3).mean(axis=(1, 3)).astype(np.float32)


def truth_view(site: SynthSite, point: np.ndarray, size: int, supersample: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(linear RGB (6, S, S, 3) box-filtered over ``supersample``² rays per texel, radial depth
    (6, S, S) at the texel centres) of the site seen from ``point``: what resample should give."""
    n = int(supersample)
    depth = site.trace(point, cube_dirs(size))[0]
    fine = site.trace(point, cube_dirs(size * n))[1]
    return fine.reshape(6, size, n, size, n, 3).mean(axis=(2, 4)).astype(np.float32), depth.astype(np.float32)


def write_site(
    root: str | Path, grid: GridSpec, n_captures: int = 12, width: int = 256, area_m: float | None = None,
    mesh_extent_m: float = 400.0, mesh_cell_m: float = 8.0, mesh_noise_m: float = 0.0,
    mask_elevation_deg: float = 60.0, completed: bool = False, seed: int = 1, site: SynthSite | None = None,
    supersample: int = 2, transients: dict[int, tuple[Box, ...]] | None = None,
) -> tuple[Project, SynthSite]:
    """Write the resample-ready synthetic project (module docstring) and return it with its world.

    ``transients``: capture index → boxes seen by that capture only (cars that moved between
    captures); the mesh and the truth (the returned world) are without them."""
    from PIL import Image

    site = site or SynthSite()
    lo, hi = grid.bounds()
    area = area_m if area_m is not None else float(max(hi[:2] - lo[:2])) + 20.0
    project = Project(root).create(ProjectSettings("synthetic VDTM site", Site(34.69, 135.80, 60.0,
                                                                              "2026-05-01T01:30:00Z"), grid))
    mask = vehicle_mask(width, mask_elevation_deg)
    Image.fromarray((mask * 255).astype(np.uint8)).save(project.path("inputs", "mask.png"))
    panos = []
    for n, (r, c) in enumerate(capture_poses(n_captures, area, float(grid.levels[0]), seed)):
        image = f"inputs/captures/c{n:03d}.png"
        seen = SynthSite(site.boxes + tuple((transients or {}).get(n, ())))
        lin = render_capture(seen, r, c, width, supersample)
        if completed:
            write_exr(project.path("sky", "captures", f"c{n:03d}.exr"), lin, half=True)
        lin[mask] = 0.0
        project.path("captures").mkdir(parents=True, exist_ok=True)
        Image.fromarray(encode_srgb8(lin)).save(project.root / image)
        panos.append(PanoPose(image, r, c))
    PoseSet(panos, source="truth (synthetic)").write(project.path("reconstruction", "poses.json"))
    v, f = site.mesh(mesh_extent_m, mesh_cell_m, mesh_noise_m, seed)
    _write_ply(project.path("inputs", "real_mesh.ply"), v, f)
    return project, site


def _write_ply(path: Path, v: np.ndarray, f: np.ndarray) -> Path:
    import trimesh

    from mrgrid.atomic import atomic_path

    with atomic_path(path) as tmp:
        trimesh.Trimesh(v, f, process=False).export(tmp, file_type="ply", encoding="binary")
    return path
