"""The project folder: one documented layout that every step reads and writes.

::

    PROJECT/
      project.json            settings: site origin (WGS84), capture time, grid, step options
      inputs/
        captures/             360° equirectangular captures, 8-bit sRGB (*.jpg, *.png)
        gps.csv               GPS fixes: image,lat_deg,lon_deg,height_m,time_utc (image = the
                              capture path relative to the project root, as in poses.json)
        mask.png              vehicle-occluded region of every capture (white = missing)
        real_mesh.ply|obj|glb dense real-world mesh from an MVS tool (optional)
        virtual/              the virtual model(s): .blend, .glb/.gltf, .fbx, .obj
      reconstruction/         reconstruct: poses.json, sparse points, the COLMAP model
      sky/                    complete-sky: completed HDR captures (EXR), sky images, report
      real_views/             resample: real-world cube maps (colour + depth) per grid point
      mr_views/               bake: MR cube maps per grid point
      online/                 simplify + package: the online dataset (manifest.json, mesh, points)
      reports/                one JSON (+ text) report per step
      logs/                   one log per step run
      truth/                  demo sites only: ground truth, never read by the pipeline

Every step writes only inside its own folder (and its report and log), atomically,
so a step is complete exactly when its outputs exist and validate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from .atomic import write_json
from .errors import InputError
from .grid import GridSpec
from .jsonio import read_json

PROJECT_FORMAT = "mrgrid-project"
PROJECT_VERSION = "1.0"
PROJECT_FILE = "project.json"

#: Folder of each role, relative to the project root (the layout above).
FOLDERS: dict[str, str] = {
    "inputs": "inputs",
    "captures": "inputs/captures",
    "virtual": "inputs/virtual",
    "live": "inputs/live",
    "reconstruction": "reconstruction",
    "sky": "sky",
    "real_views": "real_views",
    "mr_views": "mr_views",
    "online": "online",
    "reports": "reports",
    "logs": "logs",
    "truth": "truth",
}


@dataclass
class Site:
    """Where and when the site was captured."""

    lat_deg: float
    """WGS84 latitude of the site origin (ENU frame origin), degrees north."""
    lon_deg: float
    """WGS84 longitude of the site origin, degrees east."""
    height_m: float = 0.0
    """WGS84 ellipsoidal height of the site origin, metres."""
    capture_time_utc: str | None = None
    """ISO 8601 time of the capture flight (UTC), for the solar position; None if unknown."""


@dataclass
class ProjectSettings:
    """The contents of ``project.json``."""

    name: str
    """Human-readable project name."""
    site: Site
    """Site origin and capture time."""
    grid: GridSpec
    """The grid of viewpoints at which MR views are pre-rendered."""
    steps: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per-step option overrides, by step name (``{"resample": {"face_size": 256}}``)."""

    def to_dict(self) -> dict[str, Any]:
        s = self.site
        return {
            "format": PROJECT_FORMAT,
            "version": PROJECT_VERSION,
            "name": self.name,
            "site": {
                "origin_wgs84": {"lat_deg": s.lat_deg, "lon_deg": s.lon_deg, "height_m": s.height_m},
                "capture_time_utc": s.capture_time_utc,
            },
            "grid": self.grid.to_dict(),
            "steps": self.steps,
        }

    @classmethod
    def from_dict(cls, d: Any, source: str | None = None) -> ProjectSettings:
        if not isinstance(d, dict):
            raise InputError(source, "expected a JSON object")
        if d.get("format") != PROJECT_FORMAT:
            raise InputError(source, f"expected {PROJECT_FORMAT!r}, got {d.get('format')!r}", "format")
        if str(d.get("version", "")).split(".")[0] != PROJECT_VERSION.split(".")[0]:
            raise InputError(source, f"unsupported version {d.get('version')!r} (this mrgrid reads {PROJECT_VERSION})", "version")
        site = _parse_site(d.get("site"), source)
        grid = GridSpec.from_dict(d.get("grid"), source=source, field="grid")
        steps = d.get("steps", {})
        if not isinstance(steps, dict) or not all(isinstance(v, dict) for v in steps.values()):
            raise InputError(source, "expected an object of objects", "steps")
        return cls(name=str(d.get("name", "")), site=site, grid=grid, steps=steps)


def _parse_site(d: Any, source: str | None) -> Site:
    if not isinstance(d, dict) or not isinstance(d.get("origin_wgs84"), dict):
        raise InputError(source, "missing field", "site.origin_wgs84")
    o = d["origin_wgs84"]
    vals = {}
    for key, lim in (("lat_deg", 90.0), ("lon_deg", 180.0), ("height_m", 1e5)):
        v = o.get(key, 0.0 if key == "height_m" else None)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > lim:
            raise InputError(source, f"expected a finite number within ±{lim:g}, got {v!r}", f"site.origin_wgs84.{key}")
        vals[key] = float(v)
    t = d.get("capture_time_utc")
    if t is not None:
        try:
            datetime.fromisoformat(str(t).replace("Z", "+00:00"))
        except ValueError:
            raise InputError(source, f"expected an ISO 8601 time, got {t!r}", "site.capture_time_utc") from None
    return Site(capture_time_utc=t, **vals)


class Project:
    """A project folder (see the module docstring for the layout)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def path(self, role: str, *parts: str) -> Path:
        """Path of a role's folder (``FOLDERS``), or of a file inside it."""
        return self.root.joinpath(FOLDERS[role], *parts)

    @property
    def settings_file(self) -> Path:
        return self.root / PROJECT_FILE

    def exists(self) -> bool:
        return self.settings_file.is_file()

    def load(self) -> ProjectSettings:
        """Read and validate ``project.json``; errors name the file and field."""
        f = self.settings_file
        if not f.is_file():
            raise InputError(self.root, f"not a mrgrid project (no {PROJECT_FILE}); create one with `mrgrid init`")
        return ProjectSettings.from_dict(read_json(f), source=str(f))

    def save(self, settings: ProjectSettings, overwrite: bool = False) -> Path:
        """Write ``project.json`` atomically; refuses to replace one unless ``overwrite``."""
        if self.settings_file.exists() and not overwrite:
            raise InputError(self.settings_file, "already exists (pass overwrite to replace it)")
        return write_json(self.settings_file, settings.to_dict())

    def create(self, settings: ProjectSettings, overwrite: bool = False) -> Project:
        """Write ``project.json`` and create every folder of the layout."""
        self.save(settings, overwrite=overwrite)
        for rel in FOLDERS.values():
            if rel != "truth":
                (self.root / rel).mkdir(parents=True, exist_ok=True)
        return self

    def report_path(self, step: str) -> Path:
        return self.path("reports", f"{step}.json")

    def log_path(self, step: str) -> Path:
        return self.path("logs", f"{step}.log")
