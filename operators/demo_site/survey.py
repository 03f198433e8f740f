"""The "survey" real-world mesh (what MVS would give) and its measured error vs the truth (no bpy).

Survey = the true real-world mesh decimated by quadric edge collapse
(fast-simplification, Garland–Heckbert as in the paper's §5) to ``keep`` of its
triangles, then every vertex displaced along its normal by N(0, σ).

Error: point-to-surface distances, both ways, on area-uniform surface samples:
*accuracy* (survey → truth) and *completeness* (truth → survey). Each distance is the
exact point-to-triangle distance to the nearest of the 24 triangles whose centroids
are nearest (SciPy KD-tree), after the reference mesh's triangles are split until no
edge is longer than ``max_edge`` — so a distance can only be over-estimated when the
true nearest triangle is not among those 24, which the splitting makes rare.
"""

from __future__ import annotations

import numpy as np


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals."""
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], n)
    length = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.divide(vn, length, out=np.zeros_like(vn), where=length > 0)


def make_survey(v: np.ndarray, f: np.ndarray, keep: float, noise_m: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Decimated, noisy copy (vertices float64, faces int64) of the true mesh."""
    import fast_simplification

    if keep < 1.0:
        sv, sf = fast_simplification.simplify(np.asarray(v, np.float32), np.asarray(f, np.int32),
                                              target_reduction=1.0 - keep)
    else:
        sv, sf = v, f
    sv, sf = np.asarray(sv, float), np.asarray(sf, np.int64)
    rng = np.random.default_rng([seed, 41])
    sv = sv + vertex_normals(sv, sf) * rng.normal(0.0, noise_m, (len(sv), 1))
    return sv, sf


def sample_surface(v: np.ndarray, f: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` area-uniform random points (n, 3) on the mesh."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tri = rng.choice(len(f), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    return (1 - s)[:, None] * a[tri] + (s * (1 - r2))[:, None] * b[tri] + (s * r2)[:, None] * c[tri]


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact distance from points ``p`` to triangles (a, b, c), all (..., 3) (Ericson, RTCD §5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        q = a + ab * v[..., None] + ac * w[..., None]  # interior
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
    conds = [
        ((d1 <= 0) & (d2 <= 0), a),
        ((d3 >= 0) & (d4 <= d3), b),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * np.nan_to_num(t_ab)[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * np.nan_to_num(t_ac)[..., None]),
        ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + (c - b) * np.nan_to_num(t_bc)[..., None]),
    ]
    for cond, pt in reversed(conds):
        q = np.where(cond[..., None], pt, q)
    return np.linalg.norm(p - q, axis=-1)


def split_long_edges(v: np.ndarray, f: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray]:
    """The same surface with no edge longer than ``max_edge`` (midpoint splits)."""
    import trimesh.remesh

    v2, f2 = trimesh.remesh.subdivide_to_size(v, f, max_edge=max_edge, max_iter=20)
    return np.asarray(v2, float), np.asarray(f2, np.int64)


def distances_to_mesh(points: np.ndarray, v: np.ndarray, f: np.ndarray, k: int = 24, chunk: int = 4096) -> np.ndarray:
    """Distance (n,) from each point to the mesh (see the module docstring for the bound)."""
    from scipy.spatial import cKDTree

    centroids = v[f].mean(axis=1)
    tree = cKDTree(centroids)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        _, idx = tree.query(p, k=min(k, len(f)))
        idx = np.atleast_2d(idx)
        tri = v[f[idx]]
        d = point_triangle_distance(p[:, None, :], tri[..., 0, :], tri[..., 1, :], tri[..., 2, :])
        out[s:s + chunk] = d.min(axis=1)
    return out


def crop(v: np.ndarray, f: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    """The faces whose centroid lies within |x|, |y| ≤ ``half`` (vertices kept as they are)."""
    c = v[f].mean(axis=1)
    return v, f[(np.abs(c[:, 0]) <= half) & (np.abs(c[:, 1]) <= half)]


def _stats(d: np.ndarray) -> dict[str, float]:
    return {"mean_m": float(d.mean()), "rms_m": float(np.sqrt((d ** 2).mean())),
            "p50_m": float(np.percentile(d, 50)), "p95_m": float(np.percentile(d, 95)),
            "p99_m": float(np.percentile(d, 99)), "max_m": float(d.max())}


def mesh_error(test: tuple[np.ndarray, np.ndarray], truth: tuple[np.ndarray, np.ndarray], max_edge: float,
               n_samples: int = 20000, seed: int = 0, region: float | None = None) -> dict:
    """Accuracy (test → truth) and completeness (truth → test) statistics in metres.

    ``region``: only samples with |x|, |y| ≤ region count (the flight's neighbourhood).
    """
    rng = np.random.default_rng([seed, 43])
    if region:
        test, truth = crop(*test, region + 2 * max_edge + 10), crop(*truth, region + 2 * max_edge + 10)
    tv, tf = split_long_edges(*truth, max_edge)
    sv, sf = split_long_edges(*test, max_edge)

    def pick(v, f):
        p = sample_surface(v, f, n_samples * (4 if region else 1), rng)
        if region:
            p = p[(np.abs(p[:, 0]) <= region) & (np.abs(p[:, 1]) <= region)][:n_samples]
        return p

    acc = distances_to_mesh(pick(*test), tv, tf)
    comp = distances_to_mesh(pick(*truth), sv, sf)
    return {"accuracy_survey_to_truth": _stats(acc), "completeness_truth_to_survey": _stats(comp),
            "samples": int(len(acc)), "region_half_m": region, "max_edge_m": max_edge}
