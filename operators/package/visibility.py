"""Does a depth encoding change what the viewer shows? The visibility test on the CPU.

A reference implementation of the online blend (paper Eq. 6, docs/dataset-format.md
"Reading a dataset" step 5, ``online_viewer/shaders/ibr.glsl``): rays from a viewpoint
hit the proxy mesh at world points q; for each corner k of the grid cell, d = q − c_k is
visible iff |d| ≤ D_k(d)·(1 + rel_tol) + abs_tol (D_k sampled nearest, colour bilinear);
colour = Σ ω_k vis_k C_k(d) / Σ ω_k vis_k, or Σ ω_k C_k where no corner sees q.

``compare_depths`` renders the same viewpoints with the float depths and with each
depth encoding's decoded depths (the colour kept float, so only depth differs) and
counts the visibility decisions and pixels that change. ``log8`` is the 8-bit log depth
the viewer packs in its textures (254 codes from near to far; sky = code ≥ 253.5).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.conventions import encode_srgb8, equirect_dirs, sample_cube
from mrgrid.encodings import DEPTH_CODECS
from mrgrid.grid import GridSpec

if TYPE_CHECKING:
    import trimesh

#: The viewer's defaults (online_viewer/options.py).
VIEWER_REL_TOL, VIEWER_ABS_TOL = 0.04, 0.25
#: The dataset's depth encodings ``bench_visibility`` compares (plus the viewer's ``log8``).
VISIBILITY_ENCODINGS = ("png16-inverse", "webp-log16", "webp-log12", "png16-linear", "png8-linear")


def cast(mesh: trimesh.Trimesh, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hit mask (N,), first hit points (N, 3)) of rays from ``origin`` along ``dirs`` (N, 3)."""
    origins = np.broadcast_to(np.asarray(origin, float), dirs.shape)
    loc, ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    hit = np.zeros(len(dirs), bool)
    pts = np.zeros((len(dirs), 3))
    hit[ray], pts[ray] = True, loc
    return hit, pts


def blend(q: np.ndarray, corners: list[tuple[np.ndarray, float, np.ndarray, np.ndarray]],
          rel_tol: float, abs_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(colour (N, 3), visibility (N, K) bool) of world points ``q`` from the corners
    [(centre (3,), weight, rgb cube (6, S, S, 3), depth cube (6, S, S))]."""
    seen_c, seen_w, all_c, vis_all = np.zeros((len(q), 3)), np.zeros(len(q)), np.zeros((len(q), 3)), []
    for centre, w, rgb, depth in corners:
        d = q - centre
        r = np.linalg.norm(d, axis=1)
        dirs = d / np.maximum(r, 1e-12)[:, None]
        vis = r <= sample_cube(depth, dirs, "nearest").astype(np.float64) * (1 + rel_tol) + abs_tol
        c = w * sample_cube(rgb, dirs, "bilinear")
        all_c += c
        seen_c += np.where(vis[:, None], c, 0.0)
        seen_w += np.where(vis, w, 0.0)
        vis_all.append(vis)
    colour = np.where(seen_w[:, None] > 0, seen_c / np.maximum(seen_w, 1e-12)[:, None], all_c)
    return colour, np.stack(vis_all, axis=1)


def log8_round_trip(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """The viewer's 8-bit log depth: code = round(log2(d/near)/scale), scale = log2(far/near)/253."""
    scale = np.log2(far / near) / 253.0
    with np.errstate(divide="ignore", invalid="ignore"):
        code = np.clip(np.rint(np.log2(np.maximum(depth, near) / near) / scale), 0, 253)
    return np.where(np.isfinite(depth) & (depth <= far), near * np.exp2(code * scale), np.inf).astype(np.float32)


def decoded_depths(depth: np.ndarray, encoding: str, params: dict[str, float]) -> np.ndarray:
    """``depth`` after an encode/decode round trip of ``encoding`` (or ``log8``)."""
    if encoding == "log8":
        return log8_round_trip(depth, params["near_m"], params["far_m"])
    codec = DEPTH_CODECS[encoding]
    return codec.decode(codec.encode(depth, params), params)


def display_codes(linear: np.ndarray) -> np.ndarray:
    """The 8-bit sRGB codes a viewer would display for linear colour (clip to [0, 1])."""
    return encode_srgb8(np.clip(linear, 0.0, 1.0)).astype(np.int16)


def compare_depths(mesh: trimesh.Trimesh, grid: GridSpec, views: dict[int, tuple[np.ndarray, np.ndarray]],
                   viewpoints: np.ndarray, encodings: dict[str, dict[str, float]], size: int = 128,
                   rel_tol: float = VIEWER_REL_TOL, abs_tol: float = VIEWER_ABS_TOL) -> dict[str, Any]:
    """Per encoding, against the float-depth output over ``viewpoints`` (V, 3) ENU: visibility
    decisions changed, displayed pixels changed (any 8-bit sRGB code), the largest code change
    and the PSNR of the displayed images (peak 255)."""
    dirs = equirect_dirs(2 * size, size).reshape(-1, 3)
    acc = {e: {"decisions": 0, "flipped": 0, "pixels": 0, "changed": 0, "max_diff": 0.0, "sq": 0.0} for e in encodings}
    decoded = {e: {n: decoded_depths(d, e, p) for n, (_, d) in views.items()} for e, p in encodings.items()}
    for p in np.asarray(viewpoints, float):
        cell = grid.cell(p)
        if any(k not in views for k, w in zip(cell.indices, cell.weights, strict=True) if w > 0):
            raise ValueError(f"viewpoint {p.tolist()} needs views {cell.indices}, have {sorted(views)}")
        hit, q = cast(mesh, p, dirs)
        q = q[hit]
        used = [(k, w) for k, w in zip(cell.indices, cell.weights, strict=True) if w > 0]
        ref_c, ref_v = blend(q, [(grid.position(k), w, *views[k]) for k, w in used], rel_tol, abs_tol)
        for e in encodings:
            c, v = blend(q, [(grid.position(k), w, views[k][0], decoded[e][k]) for k, w in used], rel_tol, abs_tol)
            diff = np.abs(display_codes(c) - display_codes(ref_c)).max(axis=1)
            a = acc[e]
            a["decisions"] += v.size
            a["flipped"] += int((v != ref_v).sum())
            a["pixels"] += len(q)
            a["changed"] += int((diff > 0).sum())
            a["max_diff"] = max(a["max_diff"], float(diff.max(initial=0)))
            a["sq"] += float(((display_codes(c) - display_codes(ref_c)).astype(np.float64) ** 2).sum())
    return {e: {"visibility_decisions": a["decisions"], "decisions_changed": a["flipped"],
                "decisions_changed_share": a["flipped"] / max(a["decisions"], 1),
                "pixels": a["pixels"], "pixels_changed": a["changed"],
                "pixels_changed_share": a["changed"] / max(a["pixels"], 1),
                "max_code_change": int(a["max_diff"]), "identical_output": a["changed"] == 0,
                "psnr_db_vs_float": None if a["sq"] == 0 else  # None: identical (JSON has no inf)
                float(10 * np.log10(255.0**2 / (a["sq"] / max(3 * a["pixels"], 1))))}
            for e, a in acc.items()}


def bench_visibility(folder: Path | None, mesh_path: Path | None, viewpoints: int = 5, seed: int = 0,
                     size: int = 128) -> dict[str, Any]:
    """``compare_depths`` on a views folder's first complete cell, viewpoints drawn in the cell,
    at the viewer's tolerances and at a 10× tighter relative one."""
    from mrgrid import meshes
    from mrgrid.jsonio import read_json
    from mrgrid.views import INDEX_FILE, ViewIndex, read_view
    from operators.package.options import PackageOptions
    from operators.package.sources import depth_params

    if folder is None or mesh_path is None:
        raise SystemExit("--visibility needs --views/--project with 4 neighbouring views and --mesh")
    d = read_json(folder / INDEX_FILE)
    grid = GridSpec.from_dict(d["grid"])
    idx = ViewIndex.open(folder, d["kind"], grid, d["face_size"])
    done = {n for n in idx.points if idx.is_done(n)}
    base = _complete_cell(grid, done)
    views = {}
    for k in grid.cell(grid.position(base) + [grid.spacing[0] / 2, grid.spacing[1] / 2, 0]).indices:
        rgb, depth, _ = read_view(idx.path(k))
        views[k] = (rgb, depth)
    fin = np.concatenate([v[1][np.isfinite(v[1])] for v in views.values()])
    lo, hi = float(fin.min()), float(fin.max())
    enc = {e: depth_params(PackageOptions(depth_encoding=e), lo, hi) for e in VISIBILITY_ENCODINGS}
    enc["log8"] = depth_params(PackageOptions(depth_encoding="png16-linear"), lo, hi)
    rng = np.random.default_rng(seed)
    c0 = grid.position(base)
    pts = c0 + rng.uniform(0, 1, (viewpoints, 3)) * [grid.spacing[0], grid.spacing[1], 0]
    mesh = meshes.load_mesh(mesh_path)
    out: dict[str, Any] = {"viewpoints": pts.tolist(), "mesh": str(mesh_path), "mesh_triangles": len(mesh.faces),
                           "rays_per_viewpoint": 2 * size * size, "depth_params": enc,
                           "depth_range_m": [lo, hi], "tolerances": {}}
    for rel in (VIEWER_REL_TOL, VIEWER_REL_TOL / 10):
        out["tolerances"][f"rel_tol={rel:g},abs_tol={VIEWER_ABS_TOL:g}"] = compare_depths(
            mesh, grid, views, pts, enc, size, rel, VIEWER_ABS_TOL)
    return out


def _complete_cell(grid: GridSpec, done: set[int]) -> int:
    nx, ny, _ = grid.shape
    for j in range(max(ny - 1, 1)):
        for i in range(max(nx - 1, 1)):
            corners = {grid.index(min(i + a, nx - 1), min(j + b, ny - 1)) for a in (0, 1) for b in (0, 1)}
            if corners <= done:
                return grid.index(i, j)
    raise SystemExit(f"no grid cell has all its corner views done (done: {sorted(done)})")
