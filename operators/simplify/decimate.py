"""The mesh work of ``simplify``: quadric decimation per part, the geometric error both ways, sanity checks."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid import meshes
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.progress import Progress

if TYPE_CHECKING:
    import trimesh
from operators.simplify.options import STEP, BorderMode, SimplifyOptions


# --------------------------------------------------------------------------- the work
def target_count(n_faces: int, options: SimplifyOptions) -> int:
    """Triangles to keep: ``target_triangles``, or round(ratio × n) but at least ``min_triangles``; at least 1,
    at most n."""
    if options.target_triangles is not None:
        want = options.target_triangles
    else:
        want = max(round(options.target_ratio * n_faces), options.min_triangles)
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

    centres = simplified.triangles_center
    dist = np.stack([meshes.closest_points(m, centres)[0] for m in parts.values()], axis=1)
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
    d_os, _ = meshes.closest_points(simplified, pts_o)
    d_so, tri = meshes.closest_points(original, pts_s)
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
    d, _ = meshes.closest_points(simplified, pts)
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
