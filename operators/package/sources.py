"""What ``package`` reads: the baked and real views of every point (``mrgrid.views``), which are missing and why, and the depth range they span."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import sha256_file
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.jsonio import read_json
from mrgrid.project import Project
from mrgrid.views import INDEX_FILE, ViewIndex, read_view
from operators.package.options import VARIANT_SOURCES, PackageOptions


# --------------------------------------------------------------------------- sources
@dataclass
class Sources:
    """The views folders of the requested variants, and which points each can give."""

    grid: GridSpec
    """The project's grid."""
    face_size: int
    """Cube face size S shared by every source."""
    indexes: dict[str, ViewIndex]
    """views.json of each variant."""
    absent: dict[int, list[str]]
    """Grid points at least one variant lacks, with the reasons."""

    @property
    def present(self) -> list[int]:
        return [n for n in range(self.grid.n_points) if n not in self.absent]


def open_sources(project: Project, options: PackageOptions) -> Sources:
    """Open every variant's views folder; InputError naming the folder when one is unusable."""
    grid = project.load().grid
    indexes, sizes = {}, {}
    for v in options.variants:
        folder = project.path(VARIANT_SOURCES[v][0])
        f = folder / INDEX_FILE
        if not f.is_file():
            raise InputError(folder, f"no {INDEX_FILE}: run the step that makes {folder.name}/ first "
                                     f"(or leave the '{v}' variant out with --variants)")
        sizes[v] = read_json(f).get("face_size")
        if not isinstance(sizes[v], int) or sizes[v] < 1:
            raise InputError(f, f"expected a face size ≥ 1, got {sizes[v]!r}", "face_size")
        indexes[v] = ViewIndex.open(folder, v, grid, sizes[v])
    if len(set(sizes.values())) > 1:
        raise InputError(project.root, f"the views folders have different face sizes {sizes}")
    absent: dict[int, list[str]] = {}
    for v, idx in indexes.items():
        for n in range(grid.n_points):
            if (why := _absent_reason(idx, n)) is not None:
                absent.setdefault(n, []).append(f"{v}: {why}")
    return Sources(grid, next(iter(sizes.values())), indexes, absent)


def _absent_reason(idx: ViewIndex, n: int) -> str | None:
    rec, p = idx.points.get(n), idx.path(n)
    rel = f"{idx.folder.name}/{p.name}"
    if rec is None:
        return f"{rel} not recorded in {INDEX_FILE} (not made yet)"
    if not p.is_file():
        return f"{rel} recorded but the file is missing"
    if p.stat().st_size != rec.get("bytes") or sha256_file(p) != rec.get("sha256"):
        return f"{rel} differs from the digest in {INDEX_FILE} (corrupt or replaced)"
    return None


def depth_range(sources: Sources, points: list[int], cache: dict[str, Any]) -> tuple[float, float]:
    """(smallest, largest finite) depth over the points' views; ``cache`` keyed by file digest."""
    lo, hi = np.inf, 0.0
    for n in points:
        for idx in sources.indexes.values():
            key = idx.points[n]["sha256"]
            if key not in cache:
                _, d, _ = read_source_view(idx.path(n))
                fin = d[np.isfinite(d)]
                cache[key] = [float(fin.min()), float(fin.max())] if fin.size else [np.inf, 0.0]
            lo, hi = min(lo, cache[key][0]), max(hi, cache[key][1])
    if not np.isfinite(lo):
        lo, hi = 1.0, 2.0  # all sky: any parameters decode sky
    return lo, hi


def depth_params(options: PackageOptions, lo: float, hi: float) -> dict[str, float]:
    """The manifest's depth.params from the options or the measured depth range."""
    if options.depth_encoding == "exr-float32":
        return {}
    near = options.near_m if options.near_m is not None else _round_down(0.9 * lo)
    if options.depth_encoding == "png16-inverse":
        return {"near_m": near}
    far = options.far_m if options.far_m is not None else _round_up(1.1 * hi)
    return {"near_m": near, "far_m": max(far, near * 1.001)}


def _round_down(x: float) -> float:
    e = 10.0 ** np.floor(np.log10(x) - 1)
    return float(max(np.floor(x / e) * e, e))


def _round_up(x: float) -> float:
    e = 10.0 ** np.floor(np.log10(x) - 1)
    return float(np.ceil(x / e) * e)


def read_source_view(path: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    try:
        return read_view(path)
    except InputError:
        raise
    except Exception as exc:  # a library error on a file that matched its digest
        raise InputError(path, f"cannot read the view ({type(exc).__name__}: {exc})") from None
