"""Checking a dataset on disk: the manifest, then every file it names. Reads only.

``verify_files`` reports every missing, resized, corrupt (SHA-256) or wrongly sized
image file, not just the first; ``check_dataset`` is what ``mrgrid validate`` runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .atomic import sha256_file
from .dataset_schema import Issue
from .errors import InputError

if TYPE_CHECKING:
    from .dataset import FileRef, Manifest


class ManifestError(InputError):
    """A manifest failed validation; ``issues`` lists every problem, the message the first."""

    def __init__(self, issues: list[Issue]):
        first = issues[0]
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        super().__init__(first.source, first.message + more, first.field)
        self.issues = list(issues)
        """Every problem found."""


def verify_files(manifest: Manifest, dataset_dir: str | Path, checksums: bool = True,
                 images: bool = True) -> list[Issue]:
    """Every problem with the files ``manifest`` names under ``dataset_dir``; [] when all fine.

    Checks existence, staying inside the folder (symbolic links), size, the SHA-256 when
    ``checksums``, and when ``images`` that point images are S × 6S (S = face_size).
    """
    root = Path(dataset_dir)
    source = str(root / "manifest.json")
    want = (manifest.face_size, 6 * manifest.face_size)
    seen: dict[str, str | None] = {}
    issues = []
    for where, role, ref in manifest.file_refs():
        if ref.path not in seen:
            seen[ref.path] = _file_problem(root, ref, checksums, want if images and role != "mesh" else None)
        if seen[ref.path]:
            issues.append(Issue(source, where, f"{ref.path}: {seen[ref.path]}"))
    return issues


def _file_problem(root: Path, ref: FileRef, checksums: bool, size_px: tuple[int, int] | None) -> str | None:
    from .pointfiles import image_size

    p = root / ref.path
    if not p.exists():
        return "file missing"
    if not p.is_file():
        return "not a regular file"
    if not p.resolve().is_relative_to(root.resolve()):
        return "resolves outside the dataset folder (symbolic link)"
    if (n := p.stat().st_size) != ref.bytes:
        return f"size {n} bytes but the manifest says {ref.bytes} (truncated or replaced)"
    if checksums and sha256_file(p) != ref.sha256:
        return "SHA-256 differs from the manifest's (file corrupt or replaced)"
    if size_px is not None:
        try:
            got = image_size(p)
        except InputError as exc:
            return exc.message
        if got != size_px:
            return f"image is {got[0]}×{got[1]}, expected {size_px[0]}×{size_px[1]} (face_size {size_px[0]})"
    return None


def manifest_summary(m: Manifest) -> str:
    """One line: grid, points, encodings, variants, mesh (``Manifest.summary``)."""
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
            "summary": self.manifest.summary() if self.manifest and self.ok else None,
            "files_checked": self.files_checked,
            "issues": [{"file": i.source, "field": i.field, "message": i.message} for i in self.issues],
        }


def check_dataset(path: str | Path, checksums: bool = True) -> DatasetCheck:
    """Validate the manifest at ``path`` (file or dataset folder), then its files. Writes nothing."""
    from .dataset import manifest_path
    from .dataset_io import load_json, manifest_from_dict
    from .dataset_validation import validate_manifest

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
    result.issues = verify_files(result.manifest, mp.parent, checksums=checksums)
    result.files_checked = len({ref.path for _, _, ref in result.manifest.file_refs()})
    return result
