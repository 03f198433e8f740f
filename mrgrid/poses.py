"""Panorama poses: the file ``reconstruction/poses.json`` (and the demo site's ``truth/poses.json``).

A panorama's frame is the frame in which its equirectangular image follows the
world equirect convention of ``mrgrid.conventions`` exactly; its pose maps that
frame into the site ENU frame::

    dirs_in_world = world_from_pano.rotation @ dirs_in_pano
    x_in_world    = world_from_pano.rotation @ x_in_pano + world_from_pano.centre

So a panorama with the identity rotation was captured with its image columns and
rows aligned to the world (east/north/up) exactly as the convention says, and
``centre`` is the camera centre in ENU metres. File format::

    {"format": "mrgrid-poses", "version": "1.0", "frame": "ENU",
     "source": "pycolmap 4.2.1 + GPS" | "truth" | ...,
     "panoramas": [{"image": "inputs/captures/c000.png", "registered": true,
                    "rotation": [[...], [...], [...]], "centre": [x, y, z],
                    "time_utc": "2026-...Z" (optional)}, ...]}

Image paths are relative to the project root. Unregistered panoramas are listed with
``registered: false`` and no pose, so later steps can say which captures they lack.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_json
from .errors import InputError
from .jsonio import read_json

POSES_FORMAT = "mrgrid-poses"
POSES_VERSION = "1.0"


@dataclass
class PanoPose:
    """One panorama and its pose in the site ENU frame."""

    image: str
    """Image path relative to the project root."""
    rotation: np.ndarray | None
    """world_from_pano rotation (3, 3), orthonormal with det +1; None when unregistered."""
    centre: np.ndarray | None
    """Camera centre (3,) in ENU metres; None when unregistered."""
    time_utc: str | None = None
    """Capture time of this image (ISO 8601 UTC), where known."""

    @property
    def registered(self) -> bool:
        return self.rotation is not None


@dataclass
class PoseSet:
    """All panoramas of a project with their poses."""

    panoramas: list[PanoPose]
    """In capture order."""
    source: str = ""
    """What produced the poses (tool and version, or "truth")."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Producer-specific metadata kept verbatim (e.g. the GPS alignment's Sim3)."""

    def registered(self) -> list[PanoPose]:
        return [p for p in self.panoramas if p.registered]

    def by_image(self) -> dict[str, PanoPose]:
        return {p.image: p for p in self.panoramas}

    def to_dict(self) -> dict[str, Any]:
        pans = []
        for p in self.panoramas:
            d: dict[str, Any] = {"image": p.image, "registered": p.registered}
            if p.registered:
                d["rotation"] = np.asarray(p.rotation, float).tolist()
                d["centre"] = np.asarray(p.centre, float).tolist()
            if p.time_utc:
                d["time_utc"] = p.time_utc
            pans.append(d)
        return {"format": POSES_FORMAT, "version": POSES_VERSION, "frame": "ENU",
                "source": self.source, "extra": self.extra, "panoramas": pans}

    def write(self, path: str | Path) -> Path:
        """Write atomically."""
        return write_json(path, self.to_dict())

    @classmethod
    def read(cls, path: str | Path) -> PoseSet:
        """Read and validate; errors name the file and the field (``panoramas[3].rotation``)."""
        path = Path(path)
        d = read_json(path, missing_hint="run `mrgrid reconstruct` first")
        if not isinstance(d, dict) or d.get("format") != POSES_FORMAT:
            raise InputError(path, f"expected format {POSES_FORMAT!r}", "format")
        if str(d.get("version", "")).split(".")[0] != POSES_VERSION.split(".")[0]:
            raise InputError(path, f"unsupported version {d.get('version')!r}", "version")
        if d.get("frame") != "ENU":
            raise InputError(path, f"expected 'ENU', got {d.get('frame')!r}", "frame")
        pans = d.get("panoramas")
        if not isinstance(pans, list):
            raise InputError(path, "expected a list", "panoramas")
        out = [_parse_pano(p, path, f"panoramas[{n}]") for n, p in enumerate(pans)]
        return cls(out, source=str(d.get("source", "")), extra=dict(d.get("extra") or {}))


def _parse_pano(p: Any, path: Path, where: str) -> PanoPose:
    if not isinstance(p, dict) or not isinstance(p.get("image"), str):
        raise InputError(path, "expected an object with an 'image' path", where)
    if not p.get("registered", True):
        return PanoPose(p["image"], None, None, p.get("time_utc"))
    try:
        r = np.asarray(p["rotation"], dtype=float)
        c = np.asarray(p["centre"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise InputError(path, "a registered panorama needs 'rotation' (3×3) and 'centre' (3)", where) from None
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise InputError(path, f"expected a finite 3×3 matrix, got shape {r.shape}", f"{where}.rotation")
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-5) or np.linalg.det(r) < 0:
        raise InputError(path, "not a rotation (R Rᵀ ≠ I or det < 0)", f"{where}.rotation")
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise InputError(path, f"expected 3 finite numbers, got {c.tolist()!r}", f"{where}.centre")
    return PanoPose(p["image"], r, c, p.get("time_utc"))
