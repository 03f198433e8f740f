"""Quality of the resampled real views against the truth, and against baselines.

At each grid point the view is rendered three ways and compared with the true view:

* ``vdtm``: this step (k best cameras, Eq. 5 weights, per-pixel visibility);
* ``nearest``: the baseline "reproject the nearest capture only": the same renderer with
  k = 1 (the nearest capture projected onto the mesh; where it does not see a surface
  it is reprojected without the visibility test);
* ``nearest_pano``: no geometry at all: the nearest capture's panorama looked up by
  direction, as if it had been taken at the grid point.

The truth is analytic on the synthetic site (``synthetic.truth_view``) and, on a demo
site, a Cycles render of the true real scene (``operators.demo_site.blender.reference``, cached
under ``truth/reference_real_<S>/``). Metrics on the display-referred images (linear →
sRGB, clipped to 0…1, as the 8-bit captures record them): mean FLIP (NVIDIA's
``flip-evaluator``, LDR, 67 pixels per degree, per face then averaged; lower is better)
and PSNR in dB over all texels (higher is better).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid import metrics as metrics_mod
from mrgrid.conventions import cube_dirs, sample_equirect
from mrgrid.metrics import display_srgb
from mrgrid.project import Project
from mrgrid.views import read_view, write_view
from operators.resample.captures import load_capture
from operators.resample.geometry import select_cameras
from operators.resample.options import ResampleOptions
from operators.resample.session import Resampler

METHODS = ("vdtm", "nearest", "nearest_pano")
Truth = Callable[[int, np.ndarray], np.ndarray]
"""truth(index, position) -> linear RGB (6, S, S, 3)."""


def display(rgb: np.ndarray) -> np.ndarray:
    """sRGB-encoded float32 in 0…1 of linear ``rgb`` (what an 8-bit capture records)."""
    return display_srgb(rgb)


def flip_mean(ref: np.ndarray, test: np.ndarray) -> float:
    """Mean LDR FLIP of two cubes (6, S, S, 3) of linear colour, averaged over the faces."""
    return float(np.mean([metrics_mod.flip_mean(display(ref[f]), display(test[f])) for f in range(ref.shape[0])]))


def psnr(ref: np.ndarray, test: np.ndarray) -> float:
    """PSNR in dB of the display-referred cubes (peak 1); inf when identical."""
    s = ref.shape[-2]
    v = metrics_mod.psnr_db(display(ref).reshape(-1, s, 3), display(test).reshape(-1, s, 3))
    return float("inf") if v is None else v


def metrics(ref: np.ndarray, test: np.ndarray) -> dict[str, float]:
    return {"flip": flip_mean(ref, test), "psnr": psnr(ref, test)}


def nearest_pano_view(rs: Resampler, point: np.ndarray, size: int) -> np.ndarray:
    """The nearest capture's panorama looked up by direction (no geometry): (6, S, S, 3)."""
    ref = rs.captures.captures[int(select_cameras(rs.captures.centres, point, 1)[0])]
    img = load_capture(ref, rs.captures, rs.image_size[0]).astype(np.float32)
    dirs_in_pano = cube_dirs(size) @ ref.world_from_pano  # row vectors: R^T d
    return sample_equirect(img[..., :3], dirs_in_pano)


def evaluate(project: Project, settings: ResampleOptions, truth: Truth, points: list[int] | None = None,
             progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Metrics of every method at each grid point (module docstring), with their means."""
    grid = project.load().grid
    points = list(range(grid.n_points)) if points is None else points
    rows: list[dict[str, Any]] = []
    views: dict[str, dict[int, np.ndarray]] = {m: {} for m in METHODS}
    supersample = 1
    for method, s in (("vdtm", settings), ("nearest", dataclasses.replace(settings, k_best=1))):
        with Resampler(project, s) as rs:
            supersample = rs.supersample
            for n in points:
                v = rs.render(grid.position(n))
                views[method][n] = v.faces.rgb
                if method == "vdtm":
                    rows.append({"index": n, "position": [float(x) for x in v.point], "seconds": v.stats.seconds,
                                 "sky_fraction": v.stats.sky_fraction, "unseen_fraction": v.stats.unseen_fraction})
                    views["nearest_pano"][n] = nearest_pano_view(rs, v.point, settings.face_size)
    for row in rows:
        n = row["index"]
        ref = truth(n, grid.position(n))
        for m in METHODS:
            row[m] = metrics(ref, views[m][n])
        if progress:
            progress(f"p{n:05d}: FLIP vdtm {row['vdtm']['flip']:.4f} nearest {row['nearest']['flip']:.4f}")
    means = {m: {k: float(np.mean([r[m][k] for r in rows])) for k in ("flip", "psnr")} for m in METHODS}
    better = sum(r["vdtm"]["flip"] < r["nearest"]["flip"] for r in rows)
    return {"face_size": settings.face_size, "k_best": settings.k_best, "supersample": supersample,
            "points": rows, "mean": means,
            "vdtm_better_than_nearest_at": f"{better}/{len(rows)} points (FLIP)"}


def cycles_truth(project: Project, size: int, samples: int = 64) -> Truth:
    """Truth from the demo site's reference renderer (bpy), cached as view files under ``truth/``."""
    folder = project.path("truth", f"reference_real_{size}")

    def truth(index: int, position: np.ndarray) -> np.ndarray:
        path = folder / f"p{index:05d}_s{samples}.exr"
        if path.is_file():
            return read_view(path)[0]
        from operators.demo_site.blender.reference import render_reference

        rgb, depth = render_reference(project.root, position, what="real", layout="cube", size=size,
                                      samples=samples)
        write_view(path, rgb, depth, header={"mrgrid": f"Cycles reference, real scene, {samples} spp"})
        return rgb

    return truth


def synthetic_truth(site: Any, size: int) -> Truth:
    """Truth from the synthetic site's ray tracer."""
    from operators.resample.synthetic import truth_view

    return lambda index, position: truth_view(site, position, size)[0]


def demo_reference_available(root: Path) -> bool:
    """True when ``root`` is a demo site with its truth scene."""
    return (root / "truth" / "site.blend").is_file()
