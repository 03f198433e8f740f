"""``mrgrid bench bake``: seconds per grid point at the default quality, and the time-vs-FLIP
table that chose the defaults (samples, adaptive sampling, denoising) against a 1024-spp bake.

Runs on a demo site (``mrgrid demo-site --size tiny``, generated when ``--project`` is not
given). Until the resample step's real views exist there, the real views come from the
demo site's reference renderer (the truth scene without the palace, ``render_reference``
"real"), which is what resample approximates; the bake does not know the difference.

FLIP (NVIDIA ꟻLIP, ``flip-evaluator``, LDR) compares the MR views as the viewer shows
them: 8-bit sRGB equirects of the six faces. Each configuration bakes the same points
into its own scratch project so that nothing is reused between configurations.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.metrics import flip_map
from mrgrid.progress import Progress
from mrgrid.project import Project
from operators.bake.options import BakeOptions

#: (samples, adaptive, denoise) configurations of the table; the reference is REFERENCE_SPP.
CONFIGS: tuple[tuple[int, bool, bool], ...] = (
    (4, False, True), (8, False, True), (16, False, True), (32, False, True), (64, False, True),
    (16, False, False), (64, False, False), (256, False, False), (32, True, True), (64, True, True),
)
REFERENCE_SPP = 1024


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


def _steady_seconds(project: Project) -> tuple[float, float]:
    """(seconds of the first point, mean seconds of the others) from ``mr_views/views.json``."""
    recs = json.loads((project.path("mr_views") / "views.json").read_text())["points"]
    secs = [float(recs[k]["seconds"]) for k in sorted(recs, key=int)]
    return secs[0], float(np.mean(secs[1:])) if len(secs) > 1 else secs[0]


def _bake_copy(src: Project, work: Path, name: str, options: BakeOptions) -> tuple[Project, float, float]:
    """Bake ``options`` in a scratch copy of ``src`` (inputs + real views); (project, first s, steady s/point)."""
    from operators.bake.blender.render import run_bake_headless

    root = work / name
    if root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True)
    for item in ("project.json", "inputs", "real_views", "project.blend"):
        s = src.root / item
        if s.exists():
            (shutil.copytree if s.is_dir() else shutil.copy2)(s, root / item)
    proj = Project(root)
    result = run_bake_headless(proj, options, Progress.silent("bake"))
    write_json(proj.report_path("bake"), {"step": "bake", **result.report})  # as `mrgrid bake` does
    first, steady = _steady_seconds(proj)
    return proj, first, steady


def time_vs_flip(project: Project, points: str, work: Path, configs=CONFIGS,
                 reference_spp: int = REFERENCE_SPP, width: int | None = None) -> list[dict[str, Any]]:
    """Rows {samples, adaptive, denoise, seconds_per_point, flip, flip_virtual} against a ``reference_spp`` bake.

    ``flip`` is the mean over the whole equirect; ``flip_virtual`` the mean over the pixels
    the virtual objects change in the reference (α > 0 or shadow factor ≠ 1), where
    the configurations differ at all (elsewhere every bake passes the real view through).
    """
    from mrgrid.point_ranges import parse_points
    from mrgrid.views import view_filename

    pts = parse_points(points, project.load().grid.n_points)
    base = BakeOptions(points=points)
    ref, _, ref_s = _bake_copy(project, work, "reference",
                               dataclasses.replace(base, samples=reference_spp, denoise=False))
    size = json.loads((ref.path("mr_views") / "views.json").read_text())["face_size"]
    width = width or 4 * size
    refs = {n: view_srgb8(ref.path("mr_views") / view_filename(n), width) for n in pts}
    regions = {n: influence_region(ref.path("mr_views") / view_filename(n), width) for n in pts}
    rows = [{"samples": reference_spp, "adaptive": False, "denoise": False, "seconds_per_point": ref_s,
             "flip": 0.0, "flip_virtual": 0.0, "reference": True}]
    for spp, adaptive, denoise in configs:
        opts = dataclasses.replace(base, samples=spp, adaptive=adaptive, denoise=denoise)
        proj, _, sec = _bake_copy(project, work, f"s{spp}_a{int(adaptive)}_d{int(denoise)}", opts)
        maps = {n: flip_map(refs[n], view_srgb8(proj.path("mr_views") / view_filename(n), width)) for n in pts}
        rows.append({"samples": spp, "adaptive": adaptive, "denoise": denoise, "seconds_per_point": sec,
                     "flip": float(np.mean([m.mean() for m in maps.values()])),
                     "flip_virtual": float(np.mean([m[regions[n]].mean() for n, m in maps.items()]))})
        shutil.rmtree(proj.root, ignore_errors=True)
    return rows


def _report_device(project: Project) -> str | None:
    rep = project.report_path("bake")
    return json.loads(rep.read_text()).get("cycles_device") if rep.is_file() else None


def compare_devices(baked: Project, src: Project, work: Path, other: BakeOptions) -> dict[str, Any]:
    """Bake ``src`` again with ``other`` (another device): its seconds, and FLIP against ``baked``'s views."""
    from mrgrid.point_ranges import parse_points
    from mrgrid.views import view_filename

    proj, first, sec = _bake_copy(src, work, f"device-{other.device}", other)
    pts = parse_points(other.points, src.load().grid.n_points)
    size = json.loads((baked.path("mr_views") / "views.json").read_text())["face_size"]
    flips = [float(flip_map(view_srgb8(baked.path("mr_views") / view_filename(n), 4 * size),
                            view_srgb8(proj.path("mr_views") / view_filename(n), 4 * size)).mean()) for n in pts]
    return {"device": str(other.device), "cycles_device": _report_device(proj), "seconds_per_point": sec,
            "first_point_seconds": first, "flip_mean": float(np.mean(flips)), "flip_per_point": flips}


def choose_defaults(rows: list[dict[str, Any]], flip_budget: float) -> dict[str, Any]:
    """The fastest configuration whose ``flip_virtual`` is within ``flip_budget`` (else the most accurate)."""
    cands = [r for r in rows if not r.get("reference")]
    ok = [r for r in cands if r["flip_virtual"] <= flip_budget]
    return min(ok, key=lambda r: r["seconds_per_point"]) if ok else min(cands, key=lambda r: r["flip_virtual"])


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--project", help="a demo project (default: generate `demo-site --size tiny` in a temp folder)")
    p.add_argument("--face-size", type=int, default=64,
                   help="cube face size of the real views made for the bench (64: about 20 min on 2 cores)")
    p.add_argument("--points", default="1,4", help="grid points to bake (range list); seconds per point are "
                   "those after the first (the first also builds the scene)")
    p.add_argument("--no-table", action="store_true", help="only seconds per point at the default quality")
    p.add_argument("--flip-budget", type=float, default=0.05,
                   help="mean FLIP over the virtual objects' pixels allowed when choosing defaults")
    p.add_argument("--device", default="cpu", help="Cycles device of the bake (cpu, cuda, optix, hip, oneapi, metal, auto)")
    p.add_argument("--compare-device", metavar="DEVICE",
                   help="bake the same points on this device too: seconds per point of both and FLIP between them")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--keep", action="store_true", help="keep the scratch folder")


def _demo_project(args: argparse.Namespace, work: Path) -> Project:
    """A scratch copy of the demo project (inputs and truth only) with reference real views."""
    base = work / "base"
    if args.project:
        src = Path(args.project)
        base.mkdir(parents=True)
        for item in ("project.json", "inputs", "truth"):
            s = src / item
            (shutil.copytree if s.is_dir() else shutil.copy2)(s, base / item)
    else:
        from operators.demo_site import preset, run_demo_site

        run_demo_site(base, preset("tiny"), Progress.silent("demo-site"))
    return Project(base)


@contextlib.contextmanager
def _stdout_to_stderr():
    """Blender prints its render log on the C-level stdout; keep stdout for the result."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def main(args: argparse.Namespace) -> int:
    work = Path(tempfile.mkdtemp(prefix="mrgrid-bench-bake-"))
    try:
        with _stdout_to_stderr():
            out = _measure(args, work)
        _print(out, args.json)
        return 0
    finally:
        if args.keep:
            print(f"scratch kept in {work}", file=sys.stderr)
        else:
            shutil.rmtree(work, ignore_errors=True)


def _measure(args: argparse.Namespace, work: Path) -> dict[str, Any]:
    from mrgrid.point_ranges import parse_points

    project = _demo_project(args, work)
    t0 = time.perf_counter()
    reference_real_views(project, args.face_size, points=parse_points(args.points, project.load().grid.n_points))
    real_s = time.perf_counter() - t0
    artist_blend(project)
    defaults = BakeOptions(points=args.points, device=args.device)
    proj, first, sec = _bake_copy(project, work, "defaults", defaults)
    out: dict[str, Any] = {
        "site": str(args.project or "demo-site --size tiny"), "face_size": args.face_size,
        "points": args.points, "machine": f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}",
        "defaults": {"samples": defaults.samples, "adaptive": defaults.adaptive, "denoise": defaults.denoise},
        "seconds_per_point": sec, "first_point_seconds": first, "real_views_seconds": real_s,
        "device": args.device, "cycles_device": _report_device(proj),
    }
    if args.compare_device:
        out["compare"] = compare_devices(proj, project, work, dataclasses.replace(defaults, device=args.compare_device))
    if not args.no_table:
        rows = time_vs_flip(project, args.points, work)
        out["reference_spp"] = REFERENCE_SPP
        out["table"] = rows
        out["flip_budget"] = args.flip_budget
        out["chosen"] = choose_defaults(rows, args.flip_budget)
    return out


def _print(out: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(out, indent=2))
        return
    print(f"bake on {out['site']} ({out['face_size']}² faces, points {out['points']}): "
          f"{out['seconds_per_point']:.2f} s per point at the defaults {out['defaults']}")
    for r in out.get("table", []):
        tag = " (reference)" if r.get("reference") else ""
        print(f"  {r['samples']:5d} spp adaptive={r['adaptive']!s:5} denoise={r['denoise']!s:5} "
              f"{r['seconds_per_point']:7.2f} s/pt  FLIP {r['flip']:.4f}  FLIP(virtual) {r['flip_virtual']:.4f}{tag}")
    if "chosen" in out:
        print(f"fastest within FLIP(virtual) {out['flip_budget']}: {out['chosen']}")
