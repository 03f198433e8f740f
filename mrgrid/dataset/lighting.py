"""``lighting.json`` of an online dataset: the sun and each point's irradiance probe (no bpy).

Format ``mrgrid-lighting`` version 1 (docs/live-objects.md): ``sun`` = the sun lamp the bake
lit the virtual model with (direction towards it, irradiance per channel in the views'
units × sr), or null; ``variants[V][i]`` = the 9 × 3 SH coefficients (``mrgrid.irradiance``)
of manifest point i's view V, projected from the stored (decoded) colour. ``sha256``
records the colour file each probe came from, so ``write_lighting`` recomputes only the
points whose files changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.conventions.cube import strip_to_cube
from mrgrid.errors import InputError
from mrgrid.irradiance import project_cube
from mrgrid.jsonio import read_json

FORMAT, VERSION, FILE = "mrgrid-lighting", 1, "lighting.json"


@dataclass(frozen=True)
class Sun:
    direction: tuple[float, float, float]
    """Unit ENU vector towards the sun."""
    irradiance_rgb: tuple[float, float, float]
    """Per linear channel, views' units × sr."""
    source: str = ""


@dataclass
class Lighting:
    """A parsed ``lighting.json``."""

    sun: Sun | None
    probes: dict[str, list[np.ndarray | None]]
    """Variant → per manifest point (9, 3) coefficients or None."""
    sha256: dict[str, list[str | None]]

    def probe(self, variant: str, point_order: int) -> np.ndarray | None:
        """Manifest point ``point_order``'s probe of ``variant``; None out of range (e.g. −1: no such point)."""
        rows = self.probes.get(variant)
        return rows[point_order] if rows is not None and 0 <= point_order < len(rows) else None


def _sun(d: Any, src: str) -> Sun | None:
    if d is None:
        return None
    try:
        direction = np.asarray(d["direction"], float).reshape(3)
        rgb = np.asarray(d["irradiance_rgb"], float).reshape(3)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(src, f"sun: expected direction [3] and irradiance_rgb [3] ({exc})") from exc
    norm = float(np.linalg.norm(direction))
    if not (math.isfinite(norm) and norm > 0 and np.all(np.isfinite(rgb)) and np.all(rgb >= 0)):
        raise InputError(src, "sun: direction must be a non-zero vector and irradiance_rgb ≥ 0")
    return Sun(tuple(direction / norm), tuple(rgb), str(d.get("source", "")))  # type: ignore[arg-type]


def read_lighting(path: str | Path) -> Lighting:
    """Read and check ``lighting.json`` (errors name the file and field)."""
    path = Path(path)
    d = read_json(path)
    src = str(path)
    if not isinstance(d, dict) or d.get("format") != FORMAT or d.get("version") != VERSION:
        raise InputError(src, f"not a lighting file: expected format {FORMAT!r} version {VERSION}")
    probes: dict[str, list[np.ndarray | None]] = {}
    for variant, rows in (d.get("variants") or {}).items():
        try:
            probes[variant] = [None if r is None else np.asarray(r, float).reshape(9, 3) for r in rows]
        except (TypeError, ValueError) as exc:
            raise InputError(src, f"variants.{variant}: each probe must be 27 numbers or null ({exc})") from exc
    return Lighting(_sun(d.get("sun"), src), probes, dict(d.get("sha256") or {}))


def sun_dict(sun: Sun | None) -> dict[str, Any] | None:
    if sun is None:
        return None
    return {"direction": [round(float(x), 6) for x in sun.direction],
            "irradiance_rgb": [round(float(x), 6) for x in sun.irradiance_rgb], "source": sun.source}


def write_lighting(dataset_dir: str | Path, manifest, sun: Sun | None) -> Path:
    """Compute (or reuse) every point's probes from ``manifest``'s colour files; write atomically."""
    from mrgrid.pointfiles import read_colour

    dataset_dir = Path(dataset_dir)
    old = None
    if (dataset_dir / FILE).is_file():
        try:
            old = read_lighting(dataset_dir / FILE)
        except InputError:
            old = None
    variants: dict[str, list[Any]] = {}
    shas: dict[str, list[Any]] = {}
    for variant in [v.name for v in manifest.views.variants]:
        rows, digests = [], []
        for k, point in enumerate(manifest.points):
            files = point.variants.get(variant)
            if files is None:
                rows.append(None)
                digests.append(None)
                continue
            ref = files.colour
            prev = old.probe(variant, k) if old is not None and _sha(old, variant, k) == ref.sha256 else None
            if prev is None:
                cube = strip_to_cube(read_colour(dataset_dir / ref.path, manifest.colour.encoding))
                prev = project_cube(cube)
            rows.append([round(float(x), 7) for x in np.asarray(prev).reshape(-1)])
            digests.append(ref.sha256)
        variants[variant], shas[variant] = rows, digests
    return write_json(dataset_dir / FILE, {"format": FORMAT, "version": VERSION, "sun": sun_dict(sun),
                                           "variants": variants, "sha256": shas})


def _sha(old: Lighting, variant: str, k: int) -> str | None:
    rows = old.sha256.get(variant) or []
    return rows[k] if k < len(rows) else None
