"""Small numpy mesh toolkit for the demo site: boxes, prisms, cylinders, grids, and a builder.

Meshes are ``(vertices (n, 3) float64, faces (m, 3) int64)`` with counter-clockwise
faces seen from outside (right-handed, so normals point outwards). Nothing here
imports bpy; the Blender side turns parts into objects with ``foreach_set``.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray]

# 8 corners of the unit cube [0,1]^3 (index = x + 2y + 4z) and its 12 outward triangles.
_CUBE_V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
_CUBE_F = np.array([
    [0, 2, 1], [1, 2, 3],  # bottom (z=0), normal −z
    [4, 5, 6], [5, 7, 6],  # top, +z
    [0, 1, 4], [1, 5, 4],  # y=0, −y
    [2, 6, 3], [3, 6, 7],  # y=1, +y
    [0, 4, 2], [2, 4, 6],  # x=0, −x
    [1, 3, 5], [3, 7, 5],  # x=1, +x
], dtype=np.int64)


def box(lo, hi, bottom: bool = True) -> Mesh:
    """Axis-aligned box from corner ``lo`` to ``hi``; ``bottom=False`` drops the (hidden) base."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = lo + _CUBE_V * (hi - lo)
    f = _CUBE_F if bottom else _CUBE_F[2:]
    return v, f.copy()


def boxes(centres: np.ndarray, half: np.ndarray, bottom: bool = True) -> Mesh:
    """Many axis-aligned boxes at once: ``centres`` (k, 3) and half-extents (k, 3) or (3,)."""
    centres = np.atleast_2d(np.asarray(centres, float))
    half = np.broadcast_to(np.asarray(half, float), centres.shape)
    f0 = _CUBE_F if bottom else _CUBE_F[2:]
    v = centres[:, None, :] + (2 * _CUBE_V[None] - 1) * half[:, None, :]
    f = f0[None] + 8 * np.arange(len(centres))[:, None, None]
    return v.reshape(-1, 3), f.reshape(-1, 3)


def cylinders(bases: np.ndarray, radius: float | np.ndarray, height: float | np.ndarray,
              sides: int = 12, top: bool = True, taper: float = 1.0) -> Mesh:
    """Vertical cylinders (columns, trunks) standing on ``bases`` (k, 3), open at the bottom."""
    bases = np.atleast_2d(np.asarray(bases, float))
    k = len(bases)
    r = np.broadcast_to(np.asarray(radius, float), (k,))
    h = np.broadcast_to(np.asarray(height, float), (k,))
    a = 2 * np.pi * np.arange(sides) / sides
    ring = np.stack([np.cos(a), np.sin(a), np.zeros(sides)], -1)
    lower = bases[:, None] + ring[None] * r[:, None, None]
    upper = bases[:, None] + ring[None] * (r * taper)[:, None, None]
    upper[..., 2] += h[:, None]
    verts = [lower, upper]
    i = np.arange(sides)
    j = (i + 1) % sides
    f = np.concatenate([np.stack([i, j, sides + j], -1), np.stack([i, sides + j, sides + i], -1)])
    if top:
        centre = bases.copy()
        centre[:, 2] += h
        verts.append(centre[:, None])
        f = np.concatenate([f, np.stack([np.full(sides, 2 * sides), sides + i, sides + j], -1)])
    n_per = 2 * sides + (1 if top else 0)
    v = np.concatenate(verts, axis=1)
    faces = f[None] + n_per * np.arange(k)[:, None, None]
    return v.reshape(-1, 3), faces.reshape(-1, 3)


def gable_prism(lo, hi, ridge_h: float, along_x: bool = True) -> Mesh:
    """A gable roof over the rectangle ``lo..hi`` (x, y, z = eave height), ridge along x or y."""
    x0, y0, z0 = lo
    x1, y1 = hi[0], hi[1]
    if along_x:
        ym = 0.5 * (y0 + y1)
        v = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, ym, z0 + ridge_h], [x1, ym, z0 + ridge_h]]
        f = [[0, 1, 5], [0, 5, 4], [2, 3, 4], [2, 4, 5], [0, 4, 3], [1, 2, 5]]
    else:
        xm = 0.5 * (x0 + x1)
        v = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [xm, y0, z0 + ridge_h], [xm, y1, z0 + ridge_h]]
        f = [[1, 2, 5], [1, 5, 4], [3, 0, 4], [3, 4, 5], [0, 1, 4], [2, 3, 5]]
    return np.array(v, float), np.array(f, np.int64)


def grid_faces(nx: int, ny: int) -> np.ndarray:
    """Triangles of an ``ny × nx`` vertex grid (row-major, x fastest), counter-clockwise from +z."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    a = (j * nx + i).ravel()
    b, c, d = a + 1, a + nx, a + nx + 1
    return np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).astype(np.int64)


def flip(mesh: Mesh) -> Mesh:
    """The same mesh with every face's orientation reversed."""
    v, f = mesh
    return v, f[:, ::-1].copy()


def transform(mesh: Mesh, rotation_z: float = 0.0, offset=(0.0, 0.0, 0.0)) -> Mesh:
    """Rotate about +z by ``rotation_z`` radians, then translate by ``offset``."""
    v, f = mesh
    c, s = np.cos(rotation_z), np.sin(rotation_z)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return v @ r.T + np.asarray(offset, float), f


def concat(meshes: list[Mesh]) -> Mesh:
    """One mesh from several (faces renumbered)."""
    meshes = [m for m in meshes if len(m[1])]
    if not meshes:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    offs = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    v = np.concatenate([m[0] for m in meshes])
    f = np.concatenate([m[1] + o for m, o in zip(meshes, offs, strict=True)])
    return v, f


def face_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit normals (m, 3) of the faces (zero for degenerate faces)."""
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


@dataclass
class PartMesh:
    """A mesh whose faces carry a part (material) index, plus optional vertex colours."""

    vertices: np.ndarray
    """(n, 3) float64 vertices."""
    faces: np.ndarray
    """(m, 3) int64 triangles."""
    part: np.ndarray
    """(m,) int index into ``parts`` per face."""
    parts: list[str]
    """Part (material) names."""
    colors: np.ndarray | None = None
    """(n, 3) linear RGB per vertex in [0, 1], or None."""

    @property
    def n_triangles(self) -> int:
        return len(self.faces)


@dataclass
class MeshBuilder:
    """Collects meshes per named part and joins them into one ``PartMesh``."""

    parts: list[str]
    """Allowed part names, in material-slot order."""
    _items: dict[str, list[tuple[Mesh, np.ndarray | None]]] = field(default_factory=lambda: defaultdict(list))

    def add(self, part: str, mesh: Mesh, color=None) -> None:
        """Add ``mesh`` to ``part``; ``color`` (3,) tints its vertices (default white)."""
        if part not in self.parts:
            raise KeyError(f"{part=} but expected one of {self.parts}")
        v, f = mesh
        c = None if color is None else np.broadcast_to(np.asarray(color, float), v.shape)
        self._items[part].append(((np.asarray(v, float), np.asarray(f, np.int64)), c))

    def extend(self, other: PartMesh, rotation_z: float = 0.0, offset=(0.0, 0.0, 0.0)) -> None:
        """Add every part of ``other``, transformed."""
        v, _ = transform((other.vertices, other.faces), rotation_z, offset)
        for k, name in enumerate(other.parts):
            sel = other.part == k
            if not sel.any():
                continue
            used = np.unique(other.faces[sel])
            remap = np.full(len(v), -1)
            remap[used] = np.arange(len(used))
            c = None if other.colors is None else other.colors[used]
            self.add(name, (v[used], remap[other.faces[sel]]), c)

    def build(self) -> PartMesh:
        vs, fs, ps, cs = [], [], [], []
        n = 0
        any_color = any(c is not None for items in self._items.values() for _, c in items)
        for k, name in enumerate(self.parts):
            for (v, f), c in self._items.get(name, []):
                vs.append(v)
                fs.append(f + n)
                ps.append(np.full(len(f), k))
                if any_color:
                    cs.append(np.ones_like(v) if c is None else c)
                n += len(v)
        if not vs:
            z = np.zeros((0, 3))
            return PartMesh(z, np.zeros((0, 3), np.int64), np.zeros(0, int), list(self.parts))
        colors = np.concatenate(cs) if any_color else None
        return PartMesh(np.concatenate(vs), np.concatenate(fs), np.concatenate(ps), list(self.parts), colors)
