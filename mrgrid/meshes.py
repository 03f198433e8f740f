"""Meshes of a project: load the real and virtual models, check them, merge, write glTF.

Every mesh here is a ``trimesh.Trimesh`` in the **site ENU frame** (metres, +X east,
+Y north, +Z up), whatever the file stored. Inputs (``mrgrid.project`` layout):

- ``inputs/real_mesh.ply|obj|glb`` — the dense real-world mesh (MVS output);
- ``inputs/virtual/*.glb|gltf|obj|ply`` — the virtual model(s). A ``.blend`` cannot be
  read without Blender: export it from Blender as glTF (File › Export › glTF 2.0, +Y up)
  into the same folder. ``.fbx`` likewise.

Axes: PLY and OBJ files are read as ENU as they are. glTF files are Y-up by the glTF
specification, so ``gltf_from_enu`` / ``enu_from_gltf`` own the one axis change of the
project, glTF (x, y, z) = ENU (east, up, −north) (``mesh.axes = "gltf-y-up"`` in the
dataset manifest, docs/dataset-format.md): a glb read here or written by
``write_glb`` round-trips to the same ENU vertices.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mrgrid.atomic import atomic_path
from mrgrid.errors import InputError

if TYPE_CHECKING:
    import trimesh

#: glTF (x, y, z) = ENU (east, up, −north): ``v_gltf = GLTF_FROM_ENU @ v_enu``.
GLTF_FROM_ENU = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: Suffixes read as meshes; glTF ones are converted from Y-up.
MESH_SUFFIXES = (".ply", ".obj", ".glb", ".gltf")
GLTF_SUFFIXES = (".glb", ".gltf")
#: Suffixes of models that need their authoring tool to export them first.
NEEDS_EXPORT = {".blend": "Blender", ".fbx": "an FBX-capable tool (Blender imports FBX)",
                ".max": "3ds Max", ".ma": "Maya", ".mb": "Maya"}


def gltf_from_enu(points_enu: np.ndarray) -> np.ndarray:
    """(N, 3) ENU metres → glTF Y-up coordinates (x, y, z) = (east, up, −north)."""
    return np.asarray(points_enu, dtype=np.float64) @ GLTF_FROM_ENU.T


def enu_from_gltf(points_gltf: np.ndarray) -> np.ndarray:
    """(N, 3) glTF Y-up coordinates → ENU metres (the inverse of ``gltf_from_enu``)."""
    return np.asarray(points_gltf, dtype=np.float64) @ GLTF_FROM_ENU


@dataclass
class MeshStats:
    """What a mesh check found (reported, never silently fixed)."""

    triangles: int
    """Triangle count."""
    vertices: int
    """Vertex count."""
    degenerate_faces: int
    """Faces with (near) zero area."""
    boundary_edges: int
    """Edges used by one face only (holes and open borders)."""
    non_manifold_edges: int
    """Edges used by more than two faces."""
    bounds_enu: list[list[float]]
    """[[min x, y, z], [max x, y, z]] in metres."""

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def mesh_stats(mesh: trimesh.Trimesh) -> MeshStats:
    """Counts of the mesh's faces, vertices, degenerate faces and open/non-manifold edges."""
    faces = np.asarray(mesh.faces)
    if len(faces) == 0:
        return MeshStats(0, len(mesh.vertices), 0, 0, 0, [[0.0] * 3, [0.0] * 3])
    _, counts = np.unique(np.sort(mesh.edges_sorted, axis=1), axis=0, return_counts=True)
    return MeshStats(
        triangles=len(faces), vertices=len(mesh.vertices),
        degenerate_faces=int((mesh.area_faces <= 1e-12).sum()),
        boundary_edges=int((counts == 1).sum()), non_manifold_edges=int((counts > 2).sum()),
        bounds_enu=np.asarray(mesh.bounds, dtype=float).tolist(),
    )


def real_mesh_path(project) -> Path:
    """The dense real mesh every step reads: ``reconstruction/real_mesh.ply`` (validated and in
    the site frame, written by reconstruct) when present, else the one ``inputs/real_mesh.*``."""
    checked = project.path("reconstruction", "real_mesh.ply")
    if checked.is_file():
        return checked
    found = [p for s in MESH_SUFFIXES if (p := project.path("inputs", f"real_mesh{s}")).is_file()]
    if not found:
        raise InputError(project.path("inputs"), "no dense real mesh (expected real_mesh with one of "
                                                 f"{', '.join(MESH_SUFFIXES)})")
    if len(found) > 1:
        raise InputError(found[1], f"more than one real mesh ({', '.join(p.name for p in found)}); keep one")
    return found[0]


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """One file as a single triangle mesh in ENU; ``InputError`` naming the file when it
    is missing, unreadable, needs exporting first, or holds no triangles."""
    import trimesh

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in NEEDS_EXPORT:
        raise InputError(path, f"{suffix} files need {NEEDS_EXPORT[suffix]} to read; export the model "
                               "as glTF 2.0 (.glb, +Y up) into the same folder (the add-on's export does this)")
    if suffix not in MESH_SUFFIXES:
        raise InputError(path, f"unsupported mesh format {suffix!r}; expected one of {', '.join(MESH_SUFFIXES)}")
    if not path.is_file():
        raise InputError(path, "mesh file not found")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for a broken file
        raise InputError(path, f"not a readable mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(path, "holds no triangles (empty mesh, or points/lines only)")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(vertices).all():
        raise InputError(path, "has NaN or infinite vertex coordinates")
    if suffix in GLTF_SUFFIXES:
        vertices = enu_from_gltf(vertices)
    return trimesh.Trimesh(vertices, np.asarray(loaded.faces), process=False)


#: Largest extent of a site mesh along any axis, metres: a larger one is in the wrong units (millimetres?) or frame.
MAX_SITE_EXTENT_M = 100_000.0
#: Smallest share of the grid's extent (along x and y) the real mesh spans: a smaller one is in the wrong units.
MIN_GRID_SHARE = 0.5


def check_site_mesh(mesh: trimesh.Trimesh, path: str | Path, grid=None) -> None:
    """``InputError`` naming ``path`` when an ENU mesh cannot be in metres in the site frame: larger than
    ``MAX_SITE_EXTENT_M``, or (with the project's ``grid``, for the real mesh) beside the grid's box or
    spanning less than ``MIN_GRID_SHARE`` of it (wrong units, e.g. kilometres, or the wrong frame)."""
    lo, hi = (np.asarray(b, dtype=float) for b in mesh.bounds)
    span = hi - lo
    if span.max() > MAX_SITE_EXTENT_M:
        raise InputError(path, f"spans {span.max() / 1000:,.0f} km, more than a site's "
                               f"{MAX_SITE_EXTENT_M / 1000:,.0f} km: wrong units (millimetres?) or frame; "
                               "a mesh is in metres, in the site's ENU frame")
    if grid is None:
        return
    glo, ghi = grid.bounds()
    where = f"x {lo[0]:.4g} … {hi[0]:.4g} m, y {lo[1]:.4g} … {hi[1]:.4g} m"
    grid_at = f"x {glo[0]:.4g} … {ghi[0]:.4g} m, y {glo[1]:.4g} … {ghi[1]:.4g} m"
    if (np.minimum(hi[:2], ghi[:2]) < np.maximum(lo[:2], glo[:2])).any():
        raise InputError(path, f"lies at {where}, beside the grid at {grid_at}: wrong frame or units")
    if (span[:2] < MIN_GRID_SHARE * (ghi[:2] - glo[:2])).any():
        raise InputError(path, f"spans only {span[0]:.3g} m × {span[1]:.3g} m, less than half the grid's "
                               f"{ghi[0] - glo[0]:.4g} m × {ghi[1] - glo[1]:.4g} m: wrong units (kilometres?)")


def merge(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """One mesh holding every input's triangles (same frame), duplicate vertices welded."""
    import trimesh

    if not meshes:
        raise ValueError("merge needs at least one mesh")
    out = trimesh.util.concatenate(meshes)
    out.merge_vertices()
    return out


def clean(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int]:
    """The mesh without degenerate and duplicate faces and unused vertices; (mesh, faces dropped)."""
    import trimesh

    m = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    n = len(m.faces)
    m.update_faces(m.nondegenerate_faces(height=1e-9))
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    return m, n - len(m.faces)


def write_glb(path: str | Path, mesh_enu: trimesh.Trimesh) -> Path:
    """Write an ENU mesh as binary glTF with glTF's axes (``gltf_from_enu``), atomically."""
    import trimesh

    out = trimesh.Trimesh(gltf_from_enu(mesh_enu.vertices).astype(np.float32), mesh_enu.faces, process=False)
    with atomic_path(path) as tmp:
        tmp.write_bytes(out.export(file_type="glb"))
    return Path(path)


def closest_points(mesh: trimesh.Trimesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance, triangle index) from each of ``points`` (N, 3) to the nearest point of ``mesh``'s surface:
    libigl's AABB tree (``igl.point_mesh_squared_distance``), exact like trimesh's closest_point and
    about 300× faster (20 000 points on the tiny site's 1 465-triangle proxy: 0.04 s against 12 s)."""
    import igl

    if len(mesh.faces) == 0:
        raise ValueError("closest_points needs a mesh with at least one triangle")
    d2, tri, _ = igl.point_mesh_squared_distance(
        np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        np.ascontiguousarray(mesh.faces, dtype=np.int64))
    return np.sqrt(np.maximum(d2, 0.0)), np.asarray(tri, dtype=np.int64)
