"""What the bake benchmarks share (``bench``, ``bench_paths``): real views of a demo project, the
artist's scene with the true sun, MR views as the viewer shows them, and one bake in a scratch copy."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.progress import Progress
from mrgrid.project import Project
from operators.bake.options import BakeOptions


def reference_real_views(project: Project, face_size: int, samples: int = 64,
                         points: list[int] | None = None) -> list[Path]:
    """``real_views/`` of a demo project rendered by its truth scene (real world only)."""
    from mrgrid.views import ViewIndex, write_view
    from operators.demo_site.blender.reference import render_reference

    grid = project.load().grid
    idx = ViewIndex.open(project.path("real_views"), "real", grid, face_size,
                         meta={"source": "demo-site reference renderer (truth scene, real world only)",
                               "samples": samples})
    out = []
    for n in range(grid.n_points) if points is None else points:
        if not idx.is_done(n):
            rgb, depth = render_reference(project.root, grid.position(n), what="real", layout="cube",
                                          size=face_size, samples=samples)
            write_view(idx.path(n), rgb, depth)
            idx.record(n, source="reference")
        out.append(idx.path(n))
    return out


def true_sun_irradiance(root: Path) -> float:
    """Irradiance normal to the sun of a demo site's true sky (``truth/sky.exr``, shown at strength 1).

    A cube view cannot carry the sun (0.5° wide and ~2·10⁵ × the sky: lost at small faces,
    beyond half-float range at large ones), so, as the paper's artists did (§4.4), the
    bench lights the bake with the artist's sun lamp at this strength.
    """
    from mrgrid.exr import read_exr_rgb
    from operators.demo_site.sun import sun_irradiance

    return sun_irradiance(read_exr_rgb(Path(root) / "truth" / "sky.exr"))


def artist_blend(project: Project) -> Path:
    """``project.blend`` set up from the template with the true sun as the artist's light."""
    import bpy

    from operators.bake.blender import markers
    from operators.bake.blender import scene as bake_scene

    bake_scene.open_template()
    markers.setup_project(bpy.context.scene, project, sun_strength=true_sun_irradiance(project.root))
    return bake_scene.save_blend(project.root / "project.blend")


def view_srgb8(path: Path, width: int) -> np.ndarray:
    """The colour of a view file as the 8-bit sRGB equirect (width × width/2) the viewer would show."""
    from mrgrid.conventions import encode_srgb8, equirect_from_cube
    from mrgrid.views import read_view

    rgb, _, _ = read_view(path)
    return encode_srgb8(np.clip(equirect_from_cube(rgb, width, width // 2, "nearest"), 0, 1))


def influence_region(mr_view: Path, width: int) -> np.ndarray:
    """Equirect pixels (H, W) the virtual objects change in a (reference) MR view: α > 0 or factor ≠ 1."""
    from mrgrid.conventions import equirect_from_cube
    from mrgrid.views import read_view
    from operators.bake.composite import dilate

    _, _, ex = read_view(mr_view)
    touched = (ex["A"] > 0) | (np.abs(ex["shadow"] - 1) > 2e-3)
    touched = dilate(touched, 1).astype(np.float32)
    return equirect_from_cube(touched, width, width // 2, "nearest") > 0


def steady_seconds(project: Project) -> tuple[float, float]:
    """(seconds of the first point, mean seconds of the others) from ``mr_views/views.json``."""
    recs = json.loads((project.path("mr_views") / "views.json").read_text())["points"]
    secs = [float(recs[k]["seconds"]) for k in sorted(recs, key=int)]
    return secs[0], float(np.mean(secs[1:])) if len(secs) > 1 else secs[0]


def fresh_copy(src: Path, dst: Path, items: tuple[str, ...]) -> Project:
    """``dst`` emptied (or made), with the ``items`` of ``src`` that exist copied in (folders whole)."""
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    for item in items:
        s = src / item
        if s.exists():
            (shutil.copytree if s.is_dir() else shutil.copy2)(s, dst / item)
    return Project(dst)


def bake_copy(src: Project, work: Path, name: str, options: BakeOptions) -> tuple[Project, float, float]:
    """Bake ``options`` in a scratch copy of ``src`` (inputs + real views); (project, first s, steady s/point)."""
    from operators.bake.blender.render import run_bake_headless

    proj = fresh_copy(src.root, work / name, ("project.json", "inputs", "real_views", "project.blend"))
    result = run_bake_headless(proj, options, Progress.silent("bake"))
    write_json(proj.report_path("bake"), {"step": "bake", **result.report})  # as `mrgrid bake` does
    first, steady = steady_seconds(proj)
    return proj, first, steady


__all__ = ["artist_blend", "bake_copy", "fresh_copy", "influence_region", "reference_real_views", "steady_seconds",
           "true_sun_irradiance", "view_srgb8"]
