"""The dense real mesh: import from any MVS tool, validate, bring into the site frame.

Reading (PLY/OBJ as they are, glTF +Y up converted to ENU) and the basic refusals
(missing, unreadable, no triangles, NaN/inf vertices) are ``mrgrid.meshes.load_mesh``.
On top of that, against the reconstruction:

* degenerate (zero-area) faces are counted and dropped; a mesh made mostly of them is refused;
* **frame**: a mesh from an MVS run on the SfM model is in the reconstruction's frame and
  is moved by the GPS similarity; one already georeferenced is in the site frame
  (``MeshFrame``; ``auto`` picks the frame in which the sparse points lie on the mesh, and
  the site frame when the two agree to the GPS threshold, i.e. the model was georeferenced);
* **extent**: the mesh's robust extent (the box of the central half of its vertices) must
  be within a factor ``max_extent_ratio`` of the cameras' (their spread or their height
  above the mesh): a mesh in millimetres is 1000× too large and is refused with the
  likely unit named;
* **fit**: the median distance of the sparse points to the surface is reported, and a
  mesh that the sparse points do not lie on is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.atomic import atomic_path
from mrgrid.errors import InputError
from operators.reconstruct.align import Sim3

if TYPE_CHECKING:
    import trimesh

#: A mesh whose faces are more than this share degenerate is refused.
MAX_DEGENERATE_SHARE = 0.5
#: Sparse points used for the fit and frame checks.
FIT_POINTS = 400
_UNITS = ((1000.0, "millimetres"), (100.0, "centimetres"), (1 / 1000.0, "kilometres"))


class MeshFrame(StrEnum):
    """Which frame the input mesh's coordinates are in."""

    AUTO = "auto"
    """Decide from the sparse points: the frame in which they lie on the mesh."""
    SITE = "site"
    """Site ENU metres already (a georeferenced survey, or MVS run on the ENU model this step writes)."""
    RECONSTRUCTION = "reconstruction"
    """The SfM model's own frame (MVS run on the unaligned model): moved by the GPS similarity."""


@dataclass
class MeshImport:
    """The mesh in the site frame and what was checked."""

    mesh: Any
    """trimesh.Trimesh in ENU metres, degenerate faces dropped."""
    report: dict[str, Any]
    """Stats, frame decision, extent and fit figures."""


def check_mesh(path: Path) -> Any:
    """The mesh file read and checked on its own (readable, triangles, finite vertices, few
    degenerate faces); ``InputError`` naming the file. Runs before SfM (``load_inputs``)."""
    from mrgrid import meshes

    loaded = meshes.load_mesh(path)
    stats = meshes.mesh_stats(loaded)
    if stats.degenerate_faces > MAX_DEGENERATE_SHARE * stats.triangles:
        raise InputError(path, f"{stats.degenerate_faces} of {stats.triangles} faces are degenerate (zero area)")
    return loaded


def import_mesh(
    path: Path, frame: MeshFrame, enu_from_sfm: Sim3, centres_enu: np.ndarray,
    points_enu: np.ndarray, max_extent_ratio: float, max_fit_share: float, same_frame_m: float = 10.0,
    loaded: Any = None,
) -> MeshImport:
    """Load ``path`` (any of mrgrid.meshes.MESH_SUFFIXES; or take ``loaded``, ``check_mesh``'s
    result), validate it against the cameras and return it in ENU.

    With ``frame`` auto, a similarity that moves no camera by more than ``same_frame_m`` (the
    SfM model is already georeferenced) cannot tell the frames apart: the file is read as site."""
    from mrgrid import meshes

    loaded = check_mesh(path) if loaded is None else loaded
    stats = meshes.mesh_stats(loaded)
    mesh, dropped = meshes.clean(loaded)
    scale = _camera_scale(centres_enu)
    if frame == MeshFrame.AUTO and _moves_at_most(enu_from_sfm, centres_enu, same_frame_m):
        frame = MeshFrame.SITE
    chosen, fit = _choose_frame(path, mesh, frame, enu_from_sfm, points_enu)
    if chosen == MeshFrame.RECONSTRUCTION:
        mesh.vertices = enu_from_sfm.apply(mesh.vertices)
    extent = _check_extent(path, mesh, centres_enu, scale, max_extent_ratio)
    fit_m = fit.get(chosen.value)
    if fit_m is not None and fit_m > max_fit_share * extent["camera_scale_m"]:
        raise InputError(path, f"the sparse points lie {fit_m:.1f} m (median) from the mesh in the {chosen.value} "
                               "frame: wrong frame or units? (set mesh_frame, or check the export)")
    report = {
        "path": str(path), "frame_in_file": chosen.value, "frame_option": frame.value,
        "triangles": stats.triangles, "vertices": stats.vertices, "degenerate_faces_dropped": dropped,
        "boundary_edges": stats.boundary_edges, "non_manifold_edges": stats.non_manifold_edges,
        "sparse_to_mesh_median_m": fit, **extent,
    }
    return MeshImport(mesh, report)


def _moves_at_most(enu_from_sfm: Sim3, centres_enu: np.ndarray, dist_m: float) -> bool:
    """True when ENU and the SfM frame agree to ``dist_m`` at the cameras."""
    c = np.asarray(centres_enu, float).reshape(-1, 3)
    return bool(len(c)) and float(np.max(np.linalg.norm(enu_from_sfm.inverse().apply(c) - c, axis=1))) <= dist_m


def _camera_scale(centres: np.ndarray) -> float:
    c = np.asarray(centres, float).reshape(-1, 3)
    return float(np.linalg.norm(c.max(0) - c.min(0))) if len(c) > 1 else 0.0


def _choose_frame(
    path: Path, mesh: trimesh.Trimesh, frame: MeshFrame, enu_from_sfm: Sim3, points_enu: np.ndarray,
) -> tuple[MeshFrame, dict[str, float | None]]:
    """The frame to read the file in, and the median sparse-point distance in each candidate (m, ENU)."""
    pts = _subsample(points_enu, FIT_POINTS)
    fit: dict[str, float | None] = {"site": None, "reconstruction": None}
    if len(pts) == 0:
        if frame == MeshFrame.AUTO:
            return MeshFrame.SITE, fit  # nothing to compare with: georeferenced is the safe reading
        return frame, fit
    if frame in (MeshFrame.AUTO, MeshFrame.SITE):
        fit["site"] = median_distance(mesh, pts)
    if frame in (MeshFrame.AUTO, MeshFrame.RECONSTRUCTION):
        # distances in the SfM frame, scaled to metres
        fit["reconstruction"] = median_distance(mesh, enu_from_sfm.inverse().apply(pts)) * enu_from_sfm.scale
    if frame != MeshFrame.AUTO:
        return frame, fit
    return (MeshFrame.RECONSTRUCTION if fit["reconstruction"] < 0.5 * fit["site"] else MeshFrame.SITE), fit


def _subsample(points: np.ndarray, n: int) -> np.ndarray:
    pts = np.asarray(points, float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) <= n:
        return pts
    return pts[np.random.default_rng(0).choice(len(pts), n, replace=False)]


def median_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> float:
    """Median distance of ``points`` to the surface (``mrgrid.meshes.closest_points``)."""
    from mrgrid.meshes import closest_points

    return float(np.median(closest_points(mesh, points)[0]))


def _check_extent(path: Path, mesh: trimesh.Trimesh, centres: np.ndarray, scale: float, max_ratio: float) -> dict:
    v = np.asarray(mesh.vertices, float)
    lo, hi = np.percentile(v, 25, axis=0), np.percentile(v, 75, axis=0)
    extent = float(np.linalg.norm(hi - lo))
    height = float(np.median(np.asarray(centres, float)[:, 2]) - np.median(v[:, 2])) if len(centres) else 0.0
    cam = max(scale, height, 1.0)  # a negative height (cameras "below" the mesh) is no scale
    ratio = extent / cam
    out = {"robust_extent_m": extent, "camera_scale_m": cam, "extent_ratio": ratio,
           "camera_height_above_mesh_m": height}
    if not (1.0 / max_ratio <= ratio <= max_ratio):
        unit = min(_UNITS, key=lambda u: abs(np.log(ratio / u[0])))[1]
        raise InputError(path, f"implausible extent: the central half of the mesh spans {extent:.3g} m but the "
                               f"cameras {cam:.3g} m (×{ratio:.3g}); is it in {unit}? Export it in metres")
    return out


def write_ply(path: Path, mesh: trimesh.Trimesh) -> Path:
    """Write a mesh as binary PLY, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(mesh.export(file_type="ply", encoding="binary"))
    return Path(path)
