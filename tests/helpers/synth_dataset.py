"""A complete, valid mrgrid dataset with synthetic content that can be computed anywhere.

The scene (site ENU metres, +Z up): an infinite ground plane z = 0 with a 10 m
checkerboard, a sky whose colour depends on the direction only, and — in every variant
except ``real`` — a box "building" near the grid's centre (``SynthScene.box``). The
mesh holds a large ground quad plus the box (14 triangles). ``SynthScene.trace(origin,
dirs, with_box)`` gives the exact radial depth (metres, +inf = sky) and linear RGB
colour seen from any origin along any directions, so a viewer test can compare what it
renders at an arbitrary viewpoint with the truth. ``expected_strips`` gives what the
point files hold before encoding. Deterministic: the same call writes the same bytes.

Usage::

    from tests.helpers.synth_dataset import make_dataset
    manifest_path = make_dataset(tmp_path / "ds", GridSpec((0, 0), (20, 20), (2, 2), (50.0,)))
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_bytes
from mrgrid.conventions.cube import cube_dirs, cube_to_strip
from mrgrid.dataset import (
    ColourEncoding,
    DepthEncoding,
    FileRef,
    Manifest,
    Mesh,
    PointEntry,
    Provenance,
    Site,
    SiteOrigin,
    StepRecord,
    VariantFiles,
    Views,
    ViewVariant,
    write_manifest,
)
from mrgrid.encodings import COLOUR_CODECS, DEFAULT_DEPTH_PARAMS, DEPTH_CODECS
from mrgrid.grid import GridSpec
from mrgrid.pointfiles import write_colour, write_depth

FIXED_TIME = "2026-01-01T00:00:00Z"
GROUND_A = np.array([0.55, 0.45, 0.25])
GROUND_B = np.array([0.15, 0.30, 0.12])
BOX_COLOURS = np.array([[0.9, 0.8, 0.2], [0.2, 0.6, 0.9], [0.8, 0.15, 0.1]])  # hit on x, y, z faces
SKY = np.array([0.35, 0.55, 0.95])
LABELS = {"mr": "Mixed reality", "real": "Real only"}
KYOTO = SiteOrigin(35.014, 135.748, 50.0)


@dataclass(frozen=True)
class SynthScene:
    """Ground plane z = 0, sky, and an axis-aligned box ``[box_lo, box_hi]``."""

    box_lo: np.ndarray
    """Lowest corner of the box (3,), metres ENU."""
    box_hi: np.ndarray
    """Highest corner of the box (3,)."""
    tile_m: float = 10.0
    """Checkerboard square size on the ground."""

    @classmethod
    def for_grid(cls, grid: GridSpec) -> SynthScene:
        lo, hi = grid.bounds()
        centre, half = (lo[:2] + hi[:2]) / 2, np.maximum((hi[:2] - lo[:2]) * 0.3, 5.0)
        height = 0.4 * grid.levels[0]
        # Offsets keep the box faces off the grid points' coordinates (no 0/0 in tracing).
        return cls(np.array([*(centre - half + 0.123), 0.0]), np.array([*(centre + half + 0.071), height]))

    def trace(self, origin: np.ndarray, dirs: np.ndarray, with_box: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(radial depth (...), linear RGB (..., 3)) along unit ``dirs`` (..., 3) from ``origin`` (3,)."""
        o, d = np.asarray(origin, float), np.asarray(dirs, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_ground = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        colour = np.where(d[..., 2:] < 0, self._ground(o + d * np.where(np.isfinite(t_ground), t_ground, 0)[..., None]),
                          SKY * (0.6 + 0.4 * np.clip(d[..., 2:], 0, 1)))
        depth = t_ground
        if with_box:
            t_box, axis = self._box_hit(o, d)
            hit = t_box < depth
            depth = np.where(hit, t_box, depth)
            colour = np.where(hit[..., None], BOX_COLOURS[axis], colour)
        return depth, colour

    def _ground(self, p: np.ndarray) -> np.ndarray:
        check = (np.floor(p[..., 0] / self.tile_m) + np.floor(p[..., 1] / self.tile_m)) % 2
        return np.where(check[..., None] == 0, GROUND_A, GROUND_B)

    def _box_hit(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (self.box_lo - o) / d, (self.box_hi - o) / d
        t_min, t_max = np.minimum(t1, t2), np.maximum(t1, t2)
        t_near, t_far = t_min.max(axis=-1), t_max.min(axis=-1)
        hit = (t_near <= t_far) & (t_near > 0)
        return np.where(hit, t_near, np.inf), t_min.argmax(axis=-1)

    def mesh_glb(self, grid: GridSpec, margin_m: float = 1000.0) -> tuple[bytes, int]:
        """Binary glTF of the ground quad (grid box ± margin) and the box; (bytes, triangles).

        glTF is +Y up: glTF (x, y, z) = ENU (east, up, −north), as the manifest's mesh.axes says.
        """
        import trimesh

        lo, hi = grid.bounds()
        x0, y0, x1, y1 = lo[0] - margin_m, lo[1] - margin_m, hi[0] + margin_m, hi[1] + margin_m
        ground = trimesh.Trimesh([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]],
                                 [[0, 1, 2], [0, 2, 3]], process=False)
        box = trimesh.creation.box(bounds=np.stack([self.box_lo, self.box_hi]))
        mesh = trimesh.util.concatenate([ground, box])
        enu_to_gltf = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)
        mesh = trimesh.Trimesh(mesh.vertices @ enu_to_gltf.T, mesh.faces, process=False)
        return mesh.export(file_type="glb"), len(mesh.faces)


def expected_strips(grid: GridSpec, index: int, face_size: int, variant: str = "mr") -> tuple[np.ndarray, np.ndarray]:
    """(linear RGB (6S, S, 3), radial depth (6S, S)) of point ``index`` before encoding."""
    scene = SynthScene.for_grid(grid)
    depth, colour = scene.trace(grid.position(index), cube_dirs(face_size), with_box=variant != "real")
    return cube_to_strip(colour), cube_to_strip(depth)


def make_dataset(
    dir: str | Path, grid: GridSpec, face_size: int = 16, colour_encoding: str = "png-srgb8",
    depth_encoding: str = "png16-inverse", mesh: bool = True, *, variants: tuple[str, ...] = ("mr", "real"),
    missing: tuple[int, ...] = (), origin: SiteOrigin = KYOTO,
) -> Path:
    """Write a complete, valid dataset into ``dir``; returns the manifest's path.

    The first variant's depth is each point's shared depth; a variant seeing other
    geometry (``real`` has no box) gets its own depth file. ``missing`` indices get no
    files and are listed in ``missing_points``.
    """
    root = Path(dir)
    params = dict(DEFAULT_DEPTH_PARAMS[depth_encoding])
    cext, dext = COLOUR_CODECS[colour_encoding].extension, DEPTH_CODECS[depth_encoding].extension
    points = []
    for index in (n for n in range(grid.n_points) if n not in missing):
        stem = f"points/p{index:04d}"
        files, shared = {}, None
        for n, v in enumerate(variants):
            colour, depth = expected_strips(grid, index, face_size, v)
            write_colour(root / f"{stem}.{v}.colour{cext}", colour_encoding, colour)
            own = None
            if n == 0:
                write_depth(root / f"{stem}.depth{dext}", depth_encoding, depth, params)
                shared = FileRef.of(root, f"{stem}.depth{dext}")
            elif (v == "real") != (variants[0] == "real"):
                write_depth(root / f"{stem}.{v}.depth{dext}", depth_encoding, depth, params)
                own = FileRef.of(root, f"{stem}.{v}.depth{dext}")
            files[v] = VariantFiles(FileRef.of(root, f"{stem}.{v}.colour{cext}"), own)
        points.append(PointEntry(index, grid.ijk(index), tuple(grid.position(index)), files, shared))
    mesh_entry = None
    if mesh:
        data, triangles = SynthScene.for_grid(grid).mesh_glb(grid)
        write_bytes(root / "mesh.glb", data)
        mesh_entry = Mesh(FileRef.of(root, "mesh.glb"), triangles, "synthetic: ground quad + box")
    manifest = Manifest(
        site=Site(origin), grid=grid, face_size=face_size,
        colour=ColourEncoding(encoding=colour_encoding, colour_space=COLOUR_CODECS[colour_encoding].colour_space),
        depth=DepthEncoding(encoding=depth_encoding, params=params),
        views=Views(tuple(ViewVariant(v, LABELS.get(v, v)) for v in variants), variants[0]),
        points=tuple(points), missing_points=tuple(missing), mesh=mesh_entry,
        provenance=Provenance(steps=(StepRecord("synth", {"face_size": face_size}, FIXED_TIME, 0.0),)),
        created_utc=FIXED_TIME,
    )
    return write_manifest(manifest, root)


def tree_snapshot(root: str | Path) -> dict[str, tuple[int, int]]:
    """{relative path: (size, mtime_ns)} of everything under ``root``: compare to prove nothing was written."""
    root = Path(root)
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(root.rglob("*"))}
