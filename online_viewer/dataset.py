"""Opening an online dataset for viewing: the manifest, the blend of neighbours, the mesh.

Opening reads ``manifest.json`` once and touches no point file, so a 1681-point grid
opens as fast as a 9-point one apart from parsing its JSON. The full format
validation (``mrgrid.dataset.validate_manifest``: JSON Schema plus the format's rules)
costs about 1.5 ms per point in pure Python; for a large grid it runs on a background
thread once the first frame is shown (``opened``) and reports problems as one warning, while a manifest that cannot even be read
is validated at once so the error names what is wrong.

Blending (paper Eq. 6, §8): ``ViewerDataset.blend`` takes the 4 (2D) or 8 (3D) corners
of the cell holding the viewpoint with ``GridSpec.cell``'s bilinear/trilinear weights,
drops the corners that are missing or unreadable and renormalises the rest; when no
corner is left it falls back to the nearest grid point that has views.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrgrid.dataset import FileRef, Manifest, ManifestError, file_problem, manifest_path
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.meshes import GLTF_FROM_ENU

log = logging.getLogger("mrgrid.viewer")

#: Manifests with at most this many points are validated before the viewer opens them.
SYNC_VALIDATION_POINTS = 200

#: glTF (x, y, z) = ENU (east, up, −north): ENU = GLTF_TO_ENU @ gltf (``mrgrid.meshes`` owns the convention).
GLTF_TO_ENU = GLTF_FROM_ENU.T


@dataclass(frozen=True)
class MeshData:
    """A triangle mesh in site ENU metres, ready for upload."""

    positions: np.ndarray
    """(N, 3) float32 vertex positions, ENU metres."""
    faces: np.ndarray
    """(F, 3) uint32 vertex indices."""
    source: str = ""
    """Where it came from (a file path)."""

    @property
    def triangles(self) -> int:
        return int(len(self.faces))

    def vertex_normals(self) -> np.ndarray:
        """(N, 3) float32 area-weighted unit vertex normals (for smooth shading)."""
        v = self.positions.astype(np.float64)
        f = self.faces.astype(np.int64)
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        n = np.zeros_like(v)
        for k in range(3):
            np.add.at(n, f[:, k], fn)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 0, n / np.where(length > 0, length, 1), [0.0, 0.0, 1.0])
        return n.astype(np.float32)


def load_mesh(path: str | Path, axes: str | None = None) -> MeshData:
    """Load a mesh file with trimesh; ``axes`` ``gltf-y-up`` (default for .glb/.gltf) or ``enu``."""
    import trimesh

    path = Path(path)
    if axes is None:
        axes = "gltf-y-up" if path.suffix.lower() in (".glb", ".gltf") else "enu"
    if axes not in ("gltf-y-up", "enu"):
        raise InputError(path, f"unknown mesh axes {axes!r}; expected gltf-y-up or enu")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds; one line for the user
        raise InputError(path, f"cannot read mesh: {type(exc).__name__}: {exc}") from exc
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1:] != (3,) or f.ndim != 2 or f.shape[1:] != (3,) or len(f) == 0:
        raise InputError(path, f"expected a triangle mesh, got vertices {v.shape} and faces {f.shape}")
    if not np.isfinite(v).all():
        raise InputError(path, f"{int((~np.isfinite(v)).any(axis=1).sum())} vertex positions are not finite (NaN or infinity)")
    if f.max() >= len(v):
        raise InputError(path, f"a face refers to vertex {int(f.max())} of {len(v)}")
    if axes == "gltf-y-up":
        v = v @ GLTF_TO_ENU.T
    return MeshData(v.astype(np.float32), f.astype(np.uint32), str(path))


@dataclass
class ViewerDataset:
    """An online dataset opened for viewing (see the module docstring)."""

    root: Path
    """The folder holding manifest.json; every path in the manifest is relative to it."""
    manifest: Manifest
    """The parsed manifest."""
    validation: threading.Thread | None = None
    """The background validation, while it runs (None when it ran before opening)."""
    opened: threading.Event = field(default_factory=threading.Event)
    """Set by the viewer once its first frame is shown; the background validation waits for it."""

    @classmethod
    def open(cls, path: str | Path, validate: str = "auto") -> ViewerDataset:
        """Open a dataset folder or manifest file.

        ``validate``: ``sync`` (validate before returning), ``background`` (return at once,
        validate on a thread, warn once on problems), ``auto`` (sync for small manifests),
        or ``none``.
        """
        from mrgrid.dataset.io import load_json, manifest_from_dict
        from mrgrid.dataset.validation import validate_manifest

        mpath = manifest_path(path)
        obj = load_json(mpath)
        n_points = len(obj.get("points", ())) if isinstance(obj, dict) else 0
        mode = validate if validate != "auto" else (
            "sync" if n_points <= SYNC_VALIDATION_POINTS else "background")
        if mode == "sync":
            if issues := validate_manifest(obj, str(mpath)):
                raise ManifestError(issues)
        try:
            manifest = manifest_from_dict(obj)
        except Exception as exc:  # noqa: BLE001 - malformed: let the validator say what is wrong
            if issues := validate_manifest(obj, str(mpath)):
                raise ManifestError(issues) from None
            raise InputError(mpath, f"cannot read manifest: {type(exc).__name__}: {exc}") from exc
        ds = cls(mpath.parent, manifest)
        if mode == "background":
            ds.validation = threading.Thread(target=_validate_quietly, args=(obj, str(mpath), ds.opened),
                                             name="mrgrid-validate", daemon=True)
            ds.validation.start()
        return ds

    # ------------------------------------------------------------------ facts
    @property
    def grid(self) -> GridSpec:
        return self.manifest.grid

    @property
    def face_size(self) -> int:
        return int(self.manifest.face_size)

    @property
    def variants(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.manifest.views.variants)

    def variant_or_default(self, name: str = "") -> str:
        """``name`` if the dataset declares it, the manifest's default for ``""``; else ValueError."""
        if not name:
            return self.manifest.views.default
        if name not in self.variants:
            raise ValueError(f"variant {name!r} not in this dataset (it has {', '.join(self.variants)})")
        return name

    def point_files(self, index: int, variant: str) -> tuple[Path, Path] | None:
        """(colour, depth) files of grid point ``index`` in ``variant``; None when the point is missing."""
        refs = self.point_refs(index, variant)
        return None if refs is None else (self.root / refs[0].path, self.root / refs[1].path)

    def point_refs(self, index: int, variant: str) -> tuple[FileRef, FileRef] | None:
        """The manifest's (colour, depth) references (path, size, SHA-256) of grid point ``index``."""
        entry = self.manifest.point(index)
        if entry is None or variant not in entry.variants:
            return None
        return entry.variants[variant].colour, entry.depth_for(variant)

    def check_point_files(self, index: int, variant: str, checksums: bool) -> None:
        """Raise InputError naming the first of the point's files that is missing, escapes the folder, or
        differs from the manifest in size (and, with ``checksums``, in SHA-256)."""
        refs = self.point_refs(index, variant)
        if refs is None:
            raise InputError(None, f"grid point {index} has no views in variant {variant!r}")
        for ref in refs:
            if problem := file_problem(self.root, ref, checksums):
                raise InputError(self.root / ref.path, problem)

    def has_point(self, index: int) -> bool:
        return self.manifest.point(index) is not None

    def load_mesh(self, checksums: bool = False) -> MeshData | None:
        """The dataset's proxy mesh in ENU metres, or None when the manifest has none; InputError naming
        the file when it differs from the manifest (size, with ``checksums`` SHA-256) or is no mesh."""
        mesh = self.manifest.mesh
        if mesh is None:
            return None
        if problem := file_problem(self.root, mesh.file, checksums):
            raise InputError(self.root / mesh.file.path, problem)
        return load_mesh(self.root / mesh.file.path, mesh.axes)

    # --------------------------------------------------------------- blending
    def blend(self, position: np.ndarray, usable: Callable[[int], bool] | None = None) -> list[tuple[int, float]]:
        """(point index, weight) of the neighbours to blend at ``position``, weights summing to 1.

        Corners that are missing from the manifest or for which ``usable(index)`` is False
        are dropped and the others renormalised; sorted by decreasing weight, zero weights
        left out. When no corner is usable: the nearest usable point with weight 1
        (an empty list only when the dataset has no usable point at all).
        """
        def ok(i: int) -> bool:
            return self.has_point(i) and (usable is None or usable(i))

        cell = self.grid.cell(position)
        acc: dict[int, float] = {}
        for i, w in zip(cell.indices, cell.weights, strict=True):
            if w > 0.0 and ok(i):
                acc[i] = acc.get(i, 0.0) + w
        total = sum(acc.values())
        if total <= 0.0:
            nearest = self.nearest_point(position, ok)
            return [] if nearest is None else [(nearest, 1.0)]
        return sorted(((i, w / total) for i, w in acc.items()), key=lambda iw: (-iw[1], iw[0]))

    def nearest_point(self, position: np.ndarray, ok: Callable[[int], bool]) -> int | None:
        """The grid point nearest to ``position`` (clamped onto the grid) for which ``ok`` holds."""
        indices = np.array([p.index for p in self.manifest.points if ok(p.index)], dtype=np.int64)
        if len(indices) == 0:
            return None
        pos = np.stack([self.grid.position(int(i)) for i in indices])
        q = self.grid.clamp(position)
        return int(indices[int(np.argmin(np.linalg.norm(pos - q, axis=1)))])


def _validate_quietly(obj: object, source: str, opened: threading.Event, wait_s: float = 10.0) -> None:
    """Validate after the viewer's first frame (pure Python: it would hold the GIL meanwhile)."""
    from mrgrid.dataset.validation import validate_manifest

    opened.wait(wait_s)
    try:
        issues = validate_manifest(obj, source)
    except Exception as exc:  # noqa: BLE001 - a background check must never kill the viewer
        log.warning("%s: validation failed: %s", source, exc)
        return
    if issues:
        shown = "; ".join(str(i) for i in issues[:3])
        more = f" (and {len(issues) - 3} more; run mrgrid validate)" if len(issues) > 3 else ""
        log.warning("%s: the manifest does not follow the format: %s%s", source, shown, more)
