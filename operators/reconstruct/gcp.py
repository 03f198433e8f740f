"""Ground control points: read and validate them, triangulate them in the SfM frame, fit the metric frame.

Files (header first; extra columns are ignored)::

    inputs/gcp.csv               name,lat_deg,lon_deg,height_m        WGS84, ellipsoidal height (surveyed)
    inputs/gcp_observations.csv  image,gcp,x_px,y_px                  the target's centre clicked in a capture

``image`` is project-relative or a bare file name (as in gps.csv); pixel coordinates are
continuous, x right from the left edge, y down from the top edge (pixel (c, r) covers
[c, c+1) × [r, r+1)), in ``mrgrid.conventions``' equirect mapping. Any bad row — a missing
column, text or NaN where a number belongs, a name listed twice, an unknown image or
GCP, a pixel outside the image — is an ``InputError`` naming the file, line and field:
a control point is surveyed on purpose, so a broken one is never silently dropped.

Method (``docs/reconstruct.md``): each GCP is triangulated in the SfM frame from its
observations in registered panoramas (rays from the panorama centres through the
clicked pixels with the SfM rotations; linear least squares for the point nearest to
all rays, observations whose ray misses it by more than ``max_ray_px`` dropped, then
the ray residuals reported); fewer than 2 rays or rays within ``MIN_RAY_ANGLE_DEG`` of
parallel skip it, named. The similarity ENU ← SfM is then a weighted least-squares fit
(weighted Umeyama) over the GCPs (σ² = σ_gcp² + the triangulation's own variance) and
the GPS inliers (σ_gps); a GCP whose residual exceeds ``max_gcp_error_m`` is dropped,
named, and the fit redone. Pure numpy (+ pyproj through ``gps.enu_from_wgs84``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.conventions import dirs_from_equirect_px
from mrgrid.errors import InputError
from operators.reconstruct.gps import (
    WGS84_LIMITS,
    enu_from_wgs84,
    name_index,
    read_csv_rows,
    resolve_image,
)

GCP_COLUMNS = ("name", "lat_deg", "lon_deg", "height_m")
OBS_COLUMNS = ("image", "gcp", "x_px", "y_px")
#: A GCP whose rays all lie within this angle of each other has no usable depth.
MIN_RAY_ANGLE_DEG = 2.0


@dataclass(frozen=True)
class GcpObservation:
    """One click of a GCP's centre in a capture."""

    image: str
    """Capture path relative to the project root."""
    gcp: str
    """GCP name."""
    x_px: float
    y_px: float
    line: int
    """Line of the observations file (1 = header)."""


@dataclass
class GcpSet:
    """The surveyed control points and their observations, validated."""

    path: Path
    """gcp.csv."""
    obs_path: Path
    """gcp_observations.csv."""
    names: list[str]
    """GCP names, in file order."""
    lla: np.ndarray
    """(n, 3) latitude°, longitude°, ellipsoidal height m."""
    enu: dict[str, np.ndarray] = field(default_factory=dict)
    """Name → surveyed ENU position (filled by ``to_enu``)."""
    observations: list[GcpObservation] = field(default_factory=list)
    size: tuple[int, int] = (0, 0)
    """(width, height) of the captures the pixels refer to."""

    def to_enu(self, lat0: float, lon0: float, h0: float) -> None:
        enu = enu_from_wgs84(self.lla, lat0, lon0, h0)
        self.enu = {n: enu[i] for i, n in enumerate(self.names)}


def _number(path: Path, line: int, row: dict[str, str], key: str) -> float:
    text = row.get(key, "")
    if text == "":
        raise InputError(path, f"line {line}: {key} is empty", key)
    try:
        v = float(text)
    except ValueError:
        raise InputError(path, f"line {line}: expected a number, got {text!r}", key) from None
    if not math.isfinite(v):
        raise InputError(path, f"line {line}: {key} is {text}; a control point needs finite values", key)
    return v


def read_gcp_csv(path: str | Path) -> tuple[list[str], np.ndarray]:
    """(names, (n, 3) lat/lon/height) of a GCP file; InputError naming the line for any bad row."""
    path = Path(path)
    names, lla, seen = [], [], {}
    for line, row in read_csv_rows(path, GCP_COLUMNS, "GCP"):
        name = row.get("name", "")
        if not name:
            raise InputError(path, f"line {line}: empty GCP name", "name")
        if name in seen:
            raise InputError(path, f"line {line}: GCP {name!r} is listed again (first on line {seen[name]})", "name")
        seen[name] = line
        vals = []
        for key in ("lat_deg", "lon_deg", "height_m"):
            v = _number(path, line, row, key)
            if abs(v) > WGS84_LIMITS[key]:
                raise InputError(path, f"line {line}: {key} = {v:g} is beyond ±{WGS84_LIMITS[key]:g}", key)
            vals.append(v)
        names.append(name)
        lla.append(vals)
    return names, np.array(lla, float).reshape(-1, 3)


def read_observations(path: str | Path, captures: list[str], gcp_names: list[str],
                      size: tuple[int, int]) -> list[GcpObservation]:
    """The observations; ``captures`` project-relative, ``size`` = (width, height) of the captures."""
    path = Path(path)
    names = name_index(captures)
    known = set(gcp_names)
    w, h = size
    out, seen = [], {}
    for line, row in read_csv_rows(path, OBS_COLUMNS, "GCP observation"):
        image = resolve_image(path, line, row.get("image") or "", names)
        gcp = row.get("gcp", "")
        if gcp not in known:
            raise InputError(path, f"line {line}: GCP {gcp!r} is not in the GCP file", "gcp")
        key = (image, gcp)
        if key in seen:
            raise InputError(path, f"line {line}: {gcp} in {Path(image).name} is listed again (first on line "
                                   f"{seen[key]})", "gcp")
        seen[key] = line
        x, y = _number(path, line, row, "x_px"), _number(path, line, row, "y_px")
        if not 0 <= x <= w:
            raise InputError(path, f"line {line}: x_px = {x:g} is outside the image (0 … {w})", "x_px")
        if not 0 <= y <= h:
            raise InputError(path, f"line {line}: y_px = {y:g} is outside the image (0 … {h})", "y_px")
        out.append(GcpObservation(image, gcp, x, y, line))
    return out


def load_gcps(gcp_path: Path, obs_path: Path, captures: list[str], size: tuple[int, int],
              origin: tuple[float, float, float]) -> GcpSet:
    """Read both files and convert the survey to ENU about ``origin`` (lat°, lon°, h)."""
    names, lla = read_gcp_csv(gcp_path)
    gcps = GcpSet(gcp_path, obs_path, names, lla, size=tuple(size))
    gcps.observations = read_observations(obs_path, captures, names, size)
    gcps.to_enu(*origin)
    return gcps


def triangulate_rays(centres: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point nearest to all rays (least squares) and each ray's perpendicular distance to it.

    ``centres`` (n, 3) ray origins, ``dirs`` (n, 3) directions (any length); raises
    ValueError when the rays are (nearly) parallel."""
    c = np.asarray(centres, float).reshape(-1, 3)
    d = np.asarray(dirs, float).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]  # (n, 3, 3) I - d dᵀ
    a = proj.sum(0)
    b = np.einsum("nij,nj->i", proj, c)
    ev = np.linalg.eigvalsh(a)
    if len(c) < 2 or ev[0] < len(c) * math.sin(math.radians(MIN_RAY_ANGLE_DEG) / 2) ** 2:
        raise ValueError("the rays are (nearly) parallel")
    x = np.linalg.solve(a, b)
    res = np.linalg.norm(np.einsum("nij,nj->ni", proj, x - c), axis=1)
    return x, res


@dataclass
class Triangulated:
    """One GCP triangulated in the SfM frame (or why not)."""

    name: str
    point: np.ndarray | None
    """(3,) SfM frame, or None when skipped."""
    images: list[str]
    """The observations used."""
    ray_residuals: np.ndarray
    """Perpendicular distance of each used ray to the point, SfM units."""
    ray_angles_px: np.ndarray
    """Angle between each used ray and the point, in capture pixels (2π / width each)."""
    dropped: list[str] = field(default_factory=list)
    """Observations dropped as outliers (image names)."""
    unregistered: int = 0
    """Observations in captures that did not register."""
    why: str = ""
    """Why it was skipped (empty when triangulated)."""
    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(n, 3) the used rays' origins (SfM frame)."""
    dirs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(n, 3) the used rays' unit directions (SfM frame)."""


def triangulate_gcps(gcps: GcpSet, poses: dict[str, Any], size: tuple[int, int],
                     max_ray_px: float = 5.0) -> list[Triangulated]:
    """Each GCP from its observations in registered panoramas; ``poses`` = capture → PanoPoseSfm."""
    from operators.reconstruct.frames import world_from_pano

    w, h = size
    out = []
    for name in gcps.names:
        obs = [o for o in gcps.observations if o.gcp == name]
        reg = [o for o in obs if o.image in poses]
        centres = np.array([poses[o.image].centre for o in reg], float).reshape(-1, 3)
        pano = dirs_from_equirect_px(np.array([[o.x_px, o.y_px] for o in reg], float).reshape(-1, 2), w, h)
        dirs = np.array([world_from_pano(poses[o.image].rotation) @ d for o, d in zip(reg, pano, strict=True)])
        keep = np.ones(len(reg), bool)
        t = Triangulated(name, None, [], np.zeros(0), np.zeros(0), unregistered=len(obs) - len(reg))
        while True:
            if keep.sum() < 2:
                t.why = (f"{int(keep.sum())} usable observation(s) in registered panoramas "
                         f"({len(obs)} in the file); at least 2 are needed")
                break
            try:
                x, res = triangulate_rays(centres[keep], dirs[keep])
            except ValueError as exc:
                t.why = f"bad geometry: {exc}"
                break
            ang = _ray_angles_px(centres, dirs, x, w)
            behind = np.einsum("ij,ij->i", x - centres, dirs) <= 0
            ang[behind] = np.inf
            worst = int(np.argmax(np.where(keep, ang, -1)))
            if ang[worst] > max_ray_px:
                keep[worst] = False
                t.dropped.append(reg[worst].image)
                continue
            t.point, t.images = x, [o.image for o, k in zip(reg, keep, strict=True) if k]
            t.ray_residuals, t.ray_angles_px = res, ang[keep]
            t.centres, t.dirs = centres[keep], dirs[keep] / np.linalg.norm(dirs[keep], axis=1, keepdims=True)
            break
        out.append(t)
    return out


def _ray_angles_px(centres: np.ndarray, dirs: np.ndarray, x: np.ndarray, width: int) -> np.ndarray:
    v = x[None] - centres
    ang = np.arctan2(np.linalg.norm(np.cross(v, dirs), axis=1), np.einsum("ij,ij->i", v, dirs))
    return np.degrees(ang) / (360.0 / width)
