"""Big grids for the viewer's streaming tests and bench: a large grid made fast by hard-linking a small one's files.

``replicate_dataset(src, out, counts)`` writes an ``nx × ny`` grid over the same box as
the dataset ``src`` whose every point hard-links the files of ``src``'s nearest point
(views do not match their positions: for open-time, streaming and memory tests). The
manifest is written without re-validating 1681 points (it is valid by construction;
``mrgrid validate`` or ``ViewerDataset.open(validate="sync")`` checks it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.dataset import (
    FileRef,
    Manifest,
    PointEntry,
    VariantFiles,
    manifest_to_dict,
    read_manifest,
)
from mrgrid.grid import GridSpec


def _link(src_root: Path, out_root: Path, ref: FileRef, path: str) -> FileRef:
    target = out_root / path
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(src_root / ref.path, target)
        except OSError:
            target.write_bytes((src_root / ref.path).read_bytes())
    return FileRef(path, ref.sha256, ref.bytes)


def _suffix(ref: FileRef) -> str:
    return Path(ref.path).suffix


def replicate_dataset(src: str | Path, out: str | Path, counts: tuple[int, int]) -> Path:
    """Write the replicated dataset (module docstring); returns its manifest path."""
    src_manifest = read_manifest(src)
    src_root = Path(src) if Path(src).is_dir() else Path(src).parent
    out = Path(out)
    lo, hi = src_manifest.grid.bounds()
    spacing = tuple(float((hi[a] - lo[a]) / max(counts[a] - 1, 1)) or 1.0 for a in (0, 1))
    grid = GridSpec((float(lo[0]), float(lo[1])), spacing, counts, src_manifest.grid.levels)  # type: ignore[arg-type]
    have = sorted(src_manifest.points, key=lambda e: e.index)
    have_pos = np.array([src_manifest.grid.position(e.index) for e in have])
    points = []
    for index in range(grid.n_points):
        entry = have[int(np.argmin(np.linalg.norm(have_pos - grid.position(index), axis=1)))]
        stem = f"points/p{index:05d}"
        files = {}
        for name, vf in entry.variants.items():
            colour = _link(src_root, out, vf.colour, f"{stem}.{name}.colour{_suffix(vf.colour)}")
            depth = None if vf.depth is None else _link(src_root, out, vf.depth, f"{stem}.{name}.depth{_suffix(vf.depth)}")
            files[name] = VariantFiles(colour, depth)
        shared = None if entry.depth is None else _link(src_root, out, entry.depth, f"{stem}.depth{_suffix(entry.depth)}")
        points.append(PointEntry(index, grid.ijk(index), tuple(float(x) for x in grid.position(index)),
                                 files, shared))
    mesh = src_manifest.mesh
    if mesh is not None:
        _link(src_root, out, mesh.file, mesh.file.path)
    big = Manifest(site=src_manifest.site, grid=grid, face_size=src_manifest.face_size,
                   colour=src_manifest.colour, depth=src_manifest.depth, views=src_manifest.views,
                   points=tuple(points), mesh=mesh, provenance=src_manifest.provenance,
                   created_utc=src_manifest.created_utc)
    return write_json(out / "manifest.json", manifest_to_dict(big))
