"""Step ``simplify`` (paper §5, §6.1): one combined real + virtual mesh for the online viewer.

Reads ``inputs/real_mesh.ply|obj|glb`` and ``inputs/virtual/*.glb|gltf|obj|ply`` (site ENU,
``operators.meshes``), merges them into one mesh, decimates it with quadric error
metrics (Garland & Heckbert 1997, as the paper; fast-simplification = Fast Quadric Mesh
Simplification) to ``target_ratio`` of the triangles (the paper's 1.4 %) or to
``target_triangles``, and writes::

    online/mesh.glb        the simplified mesh, binary glTF with glTF's Y-up axes
    online/simplify.json   triangle counts, geometric error, sanity checks, fingerprint

``reports/simplify.json`` repeats it. The geometric error is measured on surface
samples both ways (original → simplified and back, ``trimesh.proximity``): mean and
Hausdorff (the largest sampled distance) in metres. Sanity: the decimator refuses
collapses that flip a face; we also count simplified faces whose normal opposes the
original surface at the nearest point (``flipped_share``), and the number of open
(border) edges may not grow, so no hole is opened (``preserve_border`` pins them all). A re-run with the same
inputs and options does nothing.
"""

from __future__ import annotations

import enum
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.atomic import sha256_file, write_json
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus

from . import meshes

if TYPE_CHECKING:
    import trimesh

STEP = "simplify"
MESH_FILE = "mesh.glb"
STATE_FILE = "simplify.json"


class BorderMode(enum.StrEnum):
    """Which open borders decimation keeps fixed."""

    REAL = "real"
    """Pin the real mesh's open border (the terrain's outline, which free collapses erode by
    metres), not the virtual model's: CAD models are made of many open parts (the demo
    palace: 16k border edges) whose pinned borders would stop decimation near 18 %. Each
    part gets the share of triangles an unpinned decimation of the merged mesh gives it.
    For a real mesh cropped near the grid; on the demo site the pinned 8 km outline costs
    the terrain near the grid half its triangles (mean error 4.2 m instead of 2.1 m)."""
    NONE = "none"
    """One decimation of the merged mesh, nothing pinned: quadric error metrics share the
    triangles between the parts; open borders may erode (the demo terrain's, 4 km out, by
    tens of metres), which is what the viewer least sees. The default."""
    ALL = "all"
    """One decimation of the merged mesh with every open border pinned."""


@dataclass(kw_only=True)
class SimplifyOptions:
    """Options of ``mrgrid simplify``."""

    target_ratio: float = 0.014
    """Keep this share of the merged triangles (the paper: 1.4 %)."""
    target_triangles: int | None = None
    """Keep this many triangles instead of ``target_ratio``."""
    include_real: bool = True
    """Merge the real mesh (inputs/real_mesh.*)."""
    include_virtual: bool = True
    """Merge the virtual model(s) (inputs/virtual/*)."""
    aggressiveness: float = 7.0
    """fast-simplification's ``agg``: higher collapses faster and less carefully (its default 7)."""
    border: BorderMode = BorderMode.NONE
    """Open borders to pin: none (the paper's plain quadric decimation of the combined model), the real mesh's outline, or all."""
    near_grid_m: float = 100.0
    """Also measure the error on the faces within this horizontal distance of the grid's box
    (what the viewer sees up close; the real mesh often extends kilometres further)."""
    error_samples: int = 20000
    """Surface samples per direction for the geometric error (more: slower, tighter Hausdorff)."""
    seed: int = 0
    """Seed of the surface sampling (the error is reproducible)."""

    def validate(self) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("target_ratio", 0 < self.target_ratio <= 1, "expected 0 < ratio ≤ 1"),
            ("target_triangles", self.target_triangles is None or self.target_triangles >= 1, "expected ≥ 1"),
            ("include_virtual", self.include_real or self.include_virtual, "include_real or include_virtual must be on"),
            ("aggressiveness", math.isfinite(self.aggressiveness) and self.aggressiveness > 0, "expected > 0"),
            ("error_samples", self.error_samples >= 100, "expected at least 100"),
            ("near_grid_m", self.near_grid_m >= 0, "expected ≥ 0 metres"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")


# --------------------------------------------------------------------------- inputs
def find_inputs(project: Project, options: SimplifyOptions) -> dict[str, list[Path]]:
    """{"real": [file], "virtual": [files]} the step would read; InputError when a part is absent."""
    out: dict[str, list[Path]] = {"real": [], "virtual": []}
    if options.include_real:
        try:
            out["real"] = [meshes.real_mesh_path(project)]
        except InputError as exc:
            raise InputError(exc.path, f"{exc.message}; pass --no-include-real to simplify the "
                             "virtual model alone") from None
    if options.include_virtual:
        out["virtual"] = _virtual_files(project.path("virtual"))
    return out


def _virtual_files(folder: Path) -> list[Path]:
    files = sorted(p for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []
    readable = [p for p in files if p.suffix.lower() in meshes.MESH_SUFFIXES]
    stems = {p.stem for p in readable}
    for p in files:
        if p.suffix.lower() in meshes.NEEDS_EXPORT and p.stem not in stems:
            meshes.load_mesh(p)  # raises the "export it as glTF" error naming the file
    if not readable:
        raise InputError(folder, "no virtual model (.glb, .gltf, .obj, .ply); "
                                 "pass --no-include-virtual to simplify the real mesh alone")
    return readable


def fingerprint(files: list[Path], options: SimplifyOptions) -> str:
    """SHA-256 over the options and the input files' contents."""
    h = hashlib.sha256(json.dumps(options_to_dict(options), sort_keys=True).encode())
    for f in files:
        h.update(f.name.encode() + sha256_file(f).encode())
    return h.hexdigest()


# --------------------------------------------------------------------------- the work
def target_count(n_faces: int, options: SimplifyOptions) -> int:
    """Triangles to keep: ``target_triangles`` or round(ratio × n), at least 1, at most n."""
    want = options.target_triangles if options.target_triangles is not None else round(options.target_ratio * n_faces)
    return int(min(max(want, 1), n_faces))


def decimate(mesh: trimesh.Trimesh, count: int, options: SimplifyOptions, pin_border: bool) -> trimesh.Trimesh:
    """Quadric decimation of ``mesh`` to about ``count`` triangles, then cleaned."""
    import fast_simplification
    import trimesh

    if count >= len(mesh.faces):
        return mesh.copy()
    v, f = fast_simplification.simplify(
        np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64),
        target_count=max(count, 1), agg=options.aggressiveness, preserve_border=pin_border,
    )
    out, _ = meshes.clean(trimesh.Trimesh(v, f, process=False))
    return out


def decimate_parts(parts: dict[str, trimesh.Trimesh], merged: trimesh.Trimesh, count: int,
                   options: SimplifyOptions) -> trimesh.Trimesh:
    """The merged mesh decimated to ``count`` as ``options.border`` says (``BorderMode``).

    ``REAL``: a first, unpinned decimation of the merged mesh tells how quadric error
    metrics share ``count`` between the parts (each face goes to the nearer original
    part); then each part is decimated to its share, the real one with its border pinned.
    """
    free = decimate(merged, count, options, pin_border=options.border == BorderMode.ALL)
    if options.border != BorderMode.REAL or len(parts) < 2 or "real" not in parts:
        return free
    shares = part_shares(parts, free)
    return meshes.merge([decimate(m, shares[k], options, pin_border=k == "real") for k, m in parts.items()])


def part_shares(parts: dict[str, trimesh.Trimesh], simplified: trimesh.Trimesh) -> dict[str, int]:
    """Faces of ``simplified`` nearest to each original part (by face centre), at least 1 each."""
    import trimesh

    centres = simplified.triangles_center
    dist = np.stack([trimesh.proximity.closest_point(m, centres)[1] for m in parts.values()], axis=1)
    counts = np.bincount(dist.argmin(axis=1), minlength=len(parts))
    return {k: max(int(c), 1) for k, c in zip(parts, counts, strict=True)}


def surface_error(original: trimesh.Trimesh, simplified: trimesh.Trimesh, samples: int,
                  seed: int = 0) -> dict[str, float]:
    """Two-sided distance between the surfaces on ``samples`` area-uniform points each way (metres),
    and the area share of simplified faces whose normal opposes the original surface."""
    import trimesh

    rng = np.random.default_rng(seed)
    pts_o, _ = trimesh.sample.sample_surface(original, samples, seed=int(rng.integers(2**31)))
    pts_s, face_s = trimesh.sample.sample_surface(simplified, samples, seed=int(rng.integers(2**31)))
    _, d_os, _ = trimesh.proximity.closest_point(simplified, pts_o)
    _, d_so, tri = trimesh.proximity.closest_point(original, pts_s)
    dots = np.einsum("ij,ij->i", simplified.face_normals[face_s], original.face_normals[tri])
    scale = float(np.linalg.norm(original.extents))
    both = np.concatenate([d_os, d_so])
    return {
        "mean_m": float(both.mean()),
        "rms_m": float(np.sqrt((both**2).mean())),
        "p99_m": float(np.percentile(both, 99)),
        "hausdorff_m": float(both.max()),
        "original_to_simplified_mean_m": float(d_os.mean()),
        "simplified_to_original_mean_m": float(d_so.mean()),
        "hausdorff_share_of_diagonal": float(both.max() / scale) if scale > 0 else 0.0,
        "flipped_share": float((dots < 0).mean()),
        "samples_per_direction": int(samples),
    }


def part_error(part: list[trimesh.Trimesh], simplified: trimesh.Trimesh, samples: int,
               seed: int = 0, box_xy: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """Distance from ``samples`` points on the original ``part`` to the simplified mesh (metres):
    how well the merged, simplified mesh still follows the real or the virtual model. With
    ``box_xy`` ((x0, y0), (x1, y1)) only faces whose centre lies inside count."""
    import trimesh

    whole = meshes.merge(part)
    if box_xy is not None:
        c = whole.triangles_center[:, :2]
        keep = np.all((c >= box_xy[0]) & (c <= box_xy[1]), axis=1)
        if not keep.any():
            return {"mean_m": 0.0, "p99_m": 0.0, "max_m": 0.0, "area_m2": 0.0}
        whole = whole.submesh([np.flatnonzero(keep)], append=True)
    pts, _ = trimesh.sample.sample_surface(whole, samples, seed=seed + 1)
    _, d, _ = trimesh.proximity.closest_point(simplified, pts)
    return {"mean_m": float(d.mean()), "p99_m": float(np.percentile(d, 99)), "max_m": float(d.max()),
            "area_m2": float(whole.area)}


def simplify_meshes(parts: dict[str, list[trimesh.Trimesh]], options: SimplifyOptions,
                    progress: Progress | None = None, grid: GridSpec | None = None,
                    ) -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """Merge ``parts`` ({"real": [...], "virtual": [...]}, ENU), decimate, measure; (mesh, report).

    With ``grid`` the error is also measured near the grid (``near_grid_m``)."""
    progress = progress or Progress.silent(STEP)
    counts = {k: int(sum(len(m.faces) for m in v)) for k, v in parts.items()}
    cleaned = {k: meshes.clean(meshes.merge(v)) for k, v in parts.items() if v}
    dropped = sum(d for _, d in cleaned.values())
    merged = meshes.merge([m for m, _ in cleaned.values()])
    before = meshes.mesh_stats(merged)
    progress.advance(note="merged")
    count = target_count(len(merged.faces), options)
    out = decimate_parts({k: m for k, (m, _) in cleaned.items()}, merged, count, options)
    if len(out.faces) == 0:
        raise InputError(None, f"decimation to {count} triangles left none; raise target_ratio or target_triangles")
    after = meshes.mesh_stats(out)
    progress.advance(note="decimated")
    error = surface_error(merged, out, options.error_samples, options.seed)
    error["by_part"] = {k: part_error(v, out, options.error_samples, options.seed)
                        for k, v in parts.items() if v}
    if grid is not None:
        lo, hi = grid.bounds()
        box = (lo[:2] - options.near_grid_m, hi[:2] + options.near_grid_m)
        error["near_grid"] = {k: part_error(v, out, options.error_samples, options.seed, box)
                              for k, v in parts.items() if v}
    progress.advance(note="measured")
    report = {
        "triangles": {"real": counts.get("real", 0), "virtual": counts.get("virtual", 0),
                      "merged": len(merged.faces), "dropped_degenerate_or_duplicate": dropped,
                      "target": count, "simplified": len(out.faces),
                      "ratio": len(out.faces) / max(len(merged.faces), 1)},
        "geometric_error": error,
        "before": before.to_dict(),
        "after": after.to_dict(),
        "sane": _sanity(before, after, error),
    }
    return out, report


def _sanity(before: meshes.MeshStats, after: meshes.MeshStats, error: dict[str, float]) -> dict[str, Any]:
    problems = []
    if error["flipped_share"] > 0.01:
        problems.append(f"{error['flipped_share']:.1%} of the simplified surface faces against the original")
    if after.boundary_edges > before.boundary_edges:
        problems.append(f"open edges grew from {before.boundary_edges} to {after.boundary_edges}")
    if after.degenerate_faces:
        problems.append(f"{after.degenerate_faces} degenerate faces")
    return {"ok": not problems, "problems": problems}


# --------------------------------------------------------------------------- the step
def _current_state(project: Project, fp: str) -> dict[str, Any] | None:
    state_path, mesh_path = project.path("online", STATE_FILE), project.path("online", MESH_FILE)
    try:
        state = json.loads(state_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if state.get("fingerprint") != fp or not mesh_path.is_file() or sha256_file(mesh_path) != state.get("mesh_sha256"):
        return None
    return state


def simplify_status(project: Project, options: SimplifyOptions) -> StepStatus:
    """Complete when online/mesh.glb exists and was made from the current inputs and options."""
    try:
        files = [p for v in find_inputs(project, options).values() for p in v]
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    state = _current_state(project, fingerprint(files, options))
    if state is None:
        return StepStatus(False, "online/mesh.glb missing or stale")
    t = state["triangles"]
    return StepStatus(True, f"{t['simplified']} triangles ({t['ratio']:.2%} of {t['merged']})")


def run_simplify(project: Project, options: SimplifyOptions, progress: Progress) -> StepResult:
    """Merge, decimate, measure and write online/mesh.glb (module docstring)."""
    options.validate()
    inputs = find_inputs(project, options)
    files = [p for v in inputs.values() for p in v]
    fp = fingerprint(files, options)
    mesh_path = project.path("online", MESH_FILE)
    progress.set_total(len(files) + 3)
    state = _current_state(project, fp)
    if state is None:
        parts = {}
        for kind, paths in inputs.items():
            parts[kind] = []
            for p in paths:
                parts[kind].append(meshes.load_mesh(p))
                progress.advance(note=p.name)
        mesh, report = simplify_meshes(parts, options, progress, project.load().grid)
        meshes.write_glb(mesh_path, mesh)
        rel = {k: [p.relative_to(project.root).as_posix() for p in v] for k, v in inputs.items()}
        state = {"fingerprint": fp, "mesh_sha256": sha256_file(mesh_path), "inputs": rel, **report,
                 "source": _source(rel, report), "options": options_to_dict(options)}
        write_json(project.path("online", STATE_FILE), state)
    else:
        progress.advance(len(files) + 3, note="up to date")
    report = {k: v for k, v in state.items() if k != "fingerprint"}
    return StepResult(STEP, outputs=[mesh_path, project.path("online", STATE_FILE)], report=report)


def _source(rel: dict[str, list[str]], report: dict[str, Any]) -> str:
    parts = " + ".join(k for k, v in rel.items() if v)
    t = report["triangles"]
    return (f"simplify: {parts} ({t['merged']} triangles), quadric decimation to "
            f"{t['ratio']:.2%} ({t['simplified']} triangles)")


def read_state(project: Project) -> dict[str, Any] | None:
    """online/simplify.json as written by the step (the package step copies its source line)."""
    try:
        return json.loads(project.path("online", STATE_FILE).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
