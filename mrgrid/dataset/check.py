"""Checking a dataset on disk: the manifest, then every file it names. Reads only.

``check_dataset`` is what ``mrgrid validate`` runs: it reports every missing, resized,
corrupt (SHA-256) or wrongly sized image file (``mrgrid.dataset.io.verify_files``), not
just the first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrgrid.dataset.io import load_json, manifest_file_refs, manifest_from_dict, verify_files
from mrgrid.dataset.model import Manifest, manifest_path
from mrgrid.dataset.schema import Issue
from mrgrid.dataset.validation import validate_manifest
from mrgrid.errors import InputError


def manifest_summary(m: Manifest) -> str:
    """One line: grid, points, encodings, variants, mesh."""
    nx, ny, nz = m.grid.shape
    params = "".join(f" {k}={v:g}" for k, v in m.depth.params.items())
    mesh = f"mesh {m.mesh.triangles} triangles" if m.mesh else "no mesh"
    return (f"mrgrid-dataset {m.version}: grid {nx}×{ny}×{nz} ({m.grid.n_points} points, "
            f"{len(m.missing_points)} missing), face {m.face_size}, colour {m.colour.encoding}, "
            f"depth {m.depth.encoding}{params}, variants "
            f"{', '.join(v.name for v in m.views.variants)}, {mesh}")


@dataclass
class DatasetCheck:
    """The outcome of checking a dataset (``mrgrid validate``)."""

    manifest_path: Path
    """The manifest file checked."""
    issues: list[Issue] = field(default_factory=list)
    """Every problem found; empty = valid."""
    manifest: Manifest | None = None
    """The manifest, when it parsed and validated."""
    files_checked: int = 0
    """Distinct files verified."""

    @property
    def ok(self) -> bool:
        return not self.issues

    def to_dict(self) -> dict[str, Any]:
        """JSON form for ``mrgrid validate --json``."""
        return {
            "ok": self.ok,
            "manifest": str(self.manifest_path),
            "summary": manifest_summary(self.manifest) if self.manifest and self.ok else None,
            "files_checked": self.files_checked,
            "issues": [{"file": i.source, "field": i.field, "message": i.message} for i in self.issues],
        }


def check_dataset(path: str | Path, checksums: bool = True, decode: bool = False) -> DatasetCheck:
    """Validate the manifest at ``path`` (file or dataset folder), then its files (decoding every
    point image with ``decode``). Writes nothing."""
    mp = manifest_path(path)
    result = DatasetCheck(mp)
    try:
        obj = load_json(mp)
    except InputError as exc:
        result.issues = [Issue(str(mp), exc.field, exc.message)]
        return result
    result.issues = validate_manifest(obj, str(mp))
    if result.issues:
        return result
    result.manifest = manifest_from_dict(obj)
    result.issues = verify_files(result.manifest, mp.parent, checksums=checksums, decode=decode)
    result.files_checked = len({ref.path for _, _, ref in manifest_file_refs(result.manifest)})
    result.issues += _optional_files(mp.parent, result.manifest)
    return result


def _optional_files(root: Path, manifest) -> list[Issue]:
    """Problems of the dataset's lighting.json and live.json where it has them (docs/live-objects.md)."""
    from .lighting import FILE, read_lighting

    issues = []
    if (root / FILE).is_file():
        try:
            lighting = read_lighting(root / FILE)
            for variant, rows in lighting.probes.items():
                if len(rows) != len(manifest.points):
                    issues.append(Issue(str(root / FILE), f"variants.{variant}",
                                        f"{len(rows)} probes for the manifest's {len(manifest.points)} points"))
        except InputError as exc:
            issues.append(Issue(str(root / FILE), exc.field, exc.message))
    if (root / "live.json").is_file():
        from online_viewer.live.gltf import load_scene_models
        from online_viewer.live.scene import read_scene

        try:
            load_scene_models(read_scene(root / "live.json"))
        except InputError as exc:
            issues.append(Issue(str(exc.path or root / "live.json"), exc.field, exc.message))
    return issues
