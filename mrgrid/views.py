"""Offline grid-point views: the files of ``real_views/`` (resample) and ``mr_views/`` (bake).

One OpenEXR file per grid point, ``p<index:05d>.exr``, holding a cube map as one strip
image (6·S high, S wide; faces +X −X +Y −Y +Z −Z top to bottom in the GL layout of
``mrgrid.conventions``) with the channels

* ``R``, ``G``, ``B`` — linear scene-referred Rec.709 colour, half float;
* ``Z`` — radial distance in metres from the grid point along the texel's direction,
  float32, ``+inf`` for sky/background (``SKY_DEPTH``);
* optional extra channels a step records (the bake's virtual-object alpha ``A``, the
  shadow-catcher factor ``shadow`` and the per-channel factor it applied,
  ``shadow.R``/``shadow.G``/``shadow.B``), half float.

Half float tops out at 65504: a direct sun (≈ 2·10⁵ × the sky) does not fit in a view
file and is clipped in LDR captures anyway, so the bake's sun comes from the artist's
lights (paper §4.4), not from the real view.

Beside them ``views.json`` (the folder's index) lists each finished point with its
file's SHA-256 and size and the step's per-point metadata. A point is *done* exactly when
its file exists and matches the recorded digest: an interrupted write leaves no file
(atomic rename), a corrupt or foreign file fails the digest, and a re-run redoes only
points that are not done. Only one writer updates ``views.json`` (the step, or the farm
coordinator); workers only write point files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import sha256_file, write_json
from .conventions import SKY_DEPTH, cube_to_strip, strip_to_cube
from .errors import InputError
from .exr import read_exr, write_exr
from .grid import GridSpec
from .jsonio import read_json

VIEWS_FORMAT = "mrgrid-views"
VIEWS_VERSION = "1.0"
INDEX_FILE = "views.json"


def view_filename(index: int) -> str:
    """File name of grid point ``index``'s view."""
    return f"p{index:05d}.exr"


def write_view(path: str | Path, rgb: np.ndarray, depth: np.ndarray,
               extra: dict[str, np.ndarray] | None = None, header: dict[str, Any] | None = None) -> Path:
    """Write a cube view atomically: ``rgb`` (6,S,S,3) linear, ``depth`` (6,S,S) radial metres."""
    rgb, depth = np.asarray(rgb), np.asarray(depth)
    if rgb.ndim != 4 or rgb.shape[0] != 6 or rgb.shape[1] != rgb.shape[2] or rgb.shape[3] != 3:
        raise ValueError(f"{rgb.shape=} but expected a cube (6, S, S, 3)")
    if depth.shape != rgb.shape[:3]:
        raise ValueError(f"{depth.shape=} but expected {rgb.shape[:3]}")
    strip = cube_to_strip(rgb)
    chans = {"R": strip[..., 0], "G": strip[..., 1], "B": strip[..., 2], "Z": cube_to_strip(depth[..., None])[..., 0]}
    for name, a in (extra or {}).items():
        chans[name] = cube_to_strip(np.asarray(a)[..., None])[..., 0]
    return write_exr(path, chans, half=True, header=header, float_channels=("Z",))


def read_view(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(rgb (6,S,S,3), depth (6,S,S), extra channels {name: (6,S,S)}) of a view file."""
    chans = read_exr(path)
    missing = [c for c in "RGBZ" if c not in chans]
    if missing:
        raise InputError(path, f"not a grid-point view: missing channel(s) {missing}")
    h, w = chans["R"].shape
    if h != 6 * w:
        raise InputError(path, f"not a cube strip: {w}×{h} pixels, expected height = 6 × width")
    cube = lambda a: strip_to_cube(a[..., None])[..., 0]  # noqa: E731
    rgb = strip_to_cube(np.stack([chans[c] for c in "RGB"], axis=-1))
    extra = {k: cube(v) for k, v in chans.items() if k not in "RGBZ"}
    return rgb, cube(chans["Z"]), extra


@dataclass
class ViewIndex:
    """The index ``views.json`` of a views folder."""

    folder: Path
    """The views folder (``real_views/`` or ``mr_views/``)."""
    kind: str
    """``real`` or ``mr``."""
    grid: GridSpec
    """The grid the points belong to."""
    face_size: int
    """Cube face size S in texels."""
    points: dict[int, dict[str, Any]] = field(default_factory=dict)
    """Finished points by index: {file, sha256, bytes, ...per-point metadata}."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Step-level metadata (options, provenance)."""

    @classmethod
    def open(cls, folder: str | Path, kind: str, grid: GridSpec, face_size: int,
             meta: dict[str, Any] | None = None) -> ViewIndex:
        """Load the folder's index, or start a new one; an index for another grid or face
        size is refused (its points would be wrong), naming the file."""
        folder = Path(folder)
        idx = cls(folder, kind, grid, face_size, meta=dict(meta or {}))
        f = folder / INDEX_FILE
        if f.exists():
            d = read_json(f)
            if d.get("format") != VIEWS_FORMAT:
                raise InputError(f, f"expected format {VIEWS_FORMAT!r}", "format")
            old = GridSpec.from_dict(d.get("grid"), source=str(f))
            if old != grid or d.get("face_size") != face_size or d.get("kind") != kind:
                raise InputError(f, "was made for another grid, face size or kind; "
                                    "move the folder away to start over")
            idx.points = {int(k): v for k, v in d.get("points", {}).items()}
            idx.meta = {**d.get("meta", {}), **idx.meta}
        return idx

    def path(self, index: int) -> Path:
        return self.folder / view_filename(index)

    def is_done(self, index: int, verify: bool = True) -> bool:
        """True when point ``index`` is recorded and its file matches the recorded digest."""
        rec = self.points.get(index)
        p = self.path(index)
        if rec is None or not p.is_file() or p.stat().st_size != rec.get("bytes"):
            return False
        return not verify or sha256_file(p) == rec.get("sha256")

    def missing(self, verify: bool = True) -> list[int]:
        """Indices of grid points not done yet."""
        return [n for n in range(self.grid.n_points) if not self.is_done(n, verify)]

    def record(self, index: int, **meta: Any) -> None:
        """Record point ``index``'s existing file (digest computed now) and save the index."""
        p = self.path(index)
        self.points[index] = {"file": p.name, "sha256": sha256_file(p), "bytes": p.stat().st_size, **meta}
        self.save()

    def save(self) -> Path:
        return write_json(self.folder / INDEX_FILE, {
            "format": VIEWS_FORMAT, "version": VIEWS_VERSION, "kind": self.kind,
            "grid": self.grid.to_dict(), "face_size": self.face_size, "meta": self.meta,
            "points": {str(k): v for k, v in sorted(self.points.items())},
        })


__all__ = ["SKY_DEPTH", "ViewIndex", "read_view", "view_filename", "write_view"]
