"""``mrgrid bench bake --paths``: the full-frame path and the influence-region path side by side.

Per face size, on the same points of the same demo project and in one run: a reference bake
(full frame, ``--reference-samples`` spp, no denoising), then the defaults with
``full_frame`` on (every texel of the six faces) and off (only each face's influence
rectangle, ``operators.bake.influence``), and the previous defaults (full frame, the
accurate denoise prefilter). Each row gives seconds per point (the mean over
the points; the first point also builds Cycles' scene, for both paths alike), the fraction
of texels rendered and FLIP against the reference over the whole view and over the texels
the virtual objects change in it (``operators.bake.bench``). One more bake times a point that
sees no virtual influence: the same point with the Virtual collection hidden from render.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.metrics import flip_map
from mrgrid.point_ranges import parse_points
from mrgrid.project import Project
from mrgrid.views import view_filename
from operators.bake.options import BakeOptions, Prefilter

COPIED = ("project.json", "inputs", "truth", "reconstruction", "sky")


def _records(project: Project) -> dict[str, dict[str, Any]]:
    return json.loads((project.path("mr_views") / "views.json").read_text())["points"]


def sized_copy(src: Project, work: Path, size: int, points: list[int], real_views: str) -> Project:
    """A copy of ``src`` (inputs, truth, reconstruction, sky) with real views of ``points`` at ``size``²:
    rendered from the truth scene (``reference``) or made by the resample step (``resample``)."""
    from mrgrid.progress import Progress
    from operators.bake.bench_common import artist_blend, fresh_copy, reference_real_views

    project = fresh_copy(src.root, work / f"base{size}", COPIED)
    if real_views == "resample":
        from operators.resample import ResampleOptions, run_resample

        run_resample(project, ResampleOptions(face_size=size, points=tuple(points)), Progress.silent("resample"))
    else:
        reference_real_views(project, size, points=points)
    artist_blend(project)
    return project


def _row(name: str, proj: Project, pts: list[int], refs: dict, regions: dict, width: int) -> dict[str, Any]:
    from operators.bake.bench_common import view_srgb8

    recs = _records(proj)
    maps = {n: flip_map(refs[n], view_srgb8(proj.path("mr_views") / view_filename(n), width)) for n in pts}
    return {"path": name, "seconds_per_point": float(np.mean([recs[str(n)]["seconds"] for n in pts])),
            "seconds": [recs[str(n)]["seconds"] for n in pts],
            "rendered_fraction": float(np.mean([recs[str(n)].get("rendered_fraction", 1.0) for n in pts])),
            "flip": float(np.mean([m.mean() for m in maps.values()])),
            "flip_virtual": float(np.mean([m[regions[n]].mean() if regions[n].any() else 0.0
                                           for n, m in maps.items()]))}


def hidden_virtual_blend(project: Project) -> Path:
    """``project.blend`` again with every object of the Virtual collection hidden from render."""
    import bpy

    from operators.bake.blender import scene as bake_scene

    bake_scene.open_blend(project.root / "project.blend")
    col = bake_scene.collection(bpy.context.scene, bake_scene.VIRTUAL)
    for ob in list(col.all_objects) if col is not None else []:  # a list: the flag changes all_objects
        ob.hide_render = True
    return bake_scene.save_blend(project.root / "project.blend")


def compare_paths(src: Project, points: str, work: Path, face_sizes: list[int], reference_spp: int,
                  real_views: str, defaults: BakeOptions) -> list[dict[str, Any]]:
    """Rows {face_size, path, seconds_per_point, rendered_fraction, flip, flip_virtual} (see the module docstring)."""
    from operators.bake.bench_common import bake_copy, influence_region, view_srgb8

    pts = parse_points(points, src.load().grid.n_points)
    rows: list[dict[str, Any]] = []
    for size in face_sizes:
        base = sized_copy(src, work, size, pts, real_views)
        ref, _, _ = bake_copy(base, work, f"ref{size}", dataclasses.replace(
            defaults, full_frame=True, samples=reference_spp, denoise=False))
        width = 4 * size
        refs = {n: view_srgb8(ref.path("mr_views") / view_filename(n), width) for n in pts}
        regions = {n: influence_region(ref.path("mr_views") / view_filename(n), width) for n in pts}
        rows.append({"face_size": size, **_row("reference", ref, pts, refs, regions, width),
                     "samples": reference_spp})
        for key, name, opts in (
                ("before", "full_frame, accurate prefilter (the previous defaults)",
                 dataclasses.replace(defaults, full_frame=True, denoise_prefilter=Prefilter.ACCURATE)),
                ("full", "full_frame", dataclasses.replace(defaults, full_frame=True)),
                ("region", "region", dataclasses.replace(defaults, full_frame=False))):
            proj, _, _ = bake_copy(base, work, f"{key}{size}", opts)
            rows.append({"face_size": size, **_row(name, proj, pts, refs, regions, width)})
            shutil.rmtree(proj.root, ignore_errors=True)
        hidden_virtual_blend(base)
        proj, first, _ = bake_copy(base, work, f"none{size}", dataclasses.replace(defaults, points=str(pts[0])))
        rows.append({"face_size": size, "path": "region, no virtual influence", "seconds_per_point": first,
                     "rendered_fraction": _records(proj)[str(pts[0])].get("rendered_fraction")})
    return rows


def speedups(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per face size: full-frame seconds / region seconds, and the two FLIPs."""
    out: dict[str, Any] = {}
    for size in sorted({r["face_size"] for r in rows}):
        by = {r["path"]: r for r in rows if r["face_size"] == size}
        full, region = by.get("full_frame"), by.get("region")
        before = next((r for name, r in by.items() if name.startswith("full_frame, accurate")), full)
        if full and region:
            out[str(size)] = {"speedup": full["seconds_per_point"] / region["seconds_per_point"],
                              "speedup_vs_previous_defaults": before["seconds_per_point"] / region["seconds_per_point"],
                              "flip_previous_defaults": before["flip"],
                              "flip_full_frame": full["flip"], "flip_region": region["flip"],
                              "flip_virtual_full_frame": full["flip_virtual"],
                              "flip_virtual_region": region["flip_virtual"]}
    return out


def report_device(project: Project) -> str | None:
    rep = project.report_path("bake")
    return json.loads(rep.read_text()).get("cycles_device") if rep.is_file() else None


def compare_devices(baked: Project, src: Project, work: Path, other: BakeOptions) -> dict[str, Any]:
    """Bake ``src`` again with ``other`` (another device): its seconds, and FLIP against ``baked``'s views."""
    from operators.bake.bench_common import bake_copy, view_srgb8

    proj, first, sec = bake_copy(src, work, f"device-{other.device}", other)
    pts = parse_points(other.points, src.load().grid.n_points)
    size = json.loads((baked.path("mr_views") / "views.json").read_text())["face_size"]
    flips = [float(flip_map(view_srgb8(baked.path("mr_views") / view_filename(n), 4 * size),
                            view_srgb8(proj.path("mr_views") / view_filename(n), 4 * size)).mean()) for n in pts]
    return {"device": str(other.device), "cycles_device": report_device(proj), "seconds_per_point": sec,
            "first_point_seconds": first, "flip_mean": float(np.mean(flips)), "flip_per_point": flips}
