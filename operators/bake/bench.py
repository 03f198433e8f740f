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

from mrgrid.metrics import flip_map
from mrgrid.progress import Progress
from mrgrid.project import Project
from operators.bake.bench_common import (
    artist_blend,
    bake_copy,
    fresh_copy,
    influence_region,
    reference_real_views,
    view_srgb8,
)
from operators.bake.bench_paths import (
    COPIED,
    compare_devices,
    compare_paths,
    report_device,
    speedups,
)
from operators.bake.options import BakeOptions

#: (samples, adaptive, denoise) configurations of the table; the reference is REFERENCE_SPP.
CONFIGS: tuple[tuple[int, bool, bool], ...] = (
    (4, False, True), (8, False, True), (16, False, True), (32, False, True), (64, False, True),
    (16, False, False), (64, False, False), (256, False, False), (32, True, True), (64, True, True),
)
REFERENCE_SPP = 1024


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
    ref, _, ref_s = bake_copy(project, work, "reference",
                               dataclasses.replace(base, samples=reference_spp, denoise=False))
    size = json.loads((ref.path("mr_views") / "views.json").read_text())["face_size"]
    width = width or 4 * size
    refs = {n: view_srgb8(ref.path("mr_views") / view_filename(n), width) for n in pts}
    regions = {n: influence_region(ref.path("mr_views") / view_filename(n), width) for n in pts}
    rows = [{"samples": reference_spp, "adaptive": False, "denoise": False, "seconds_per_point": ref_s,
             "flip": 0.0, "flip_virtual": 0.0, "reference": True}]
    for spp, adaptive, denoise in configs:
        opts = dataclasses.replace(base, samples=spp, adaptive=adaptive, denoise=denoise)
        proj, _, sec = bake_copy(project, work, f"s{spp}_a{int(adaptive)}_d{int(denoise)}", opts)
        maps = {n: flip_map(refs[n], view_srgb8(proj.path("mr_views") / view_filename(n), width)) for n in pts}
        rows.append({"samples": spp, "adaptive": adaptive, "denoise": denoise, "seconds_per_point": sec,
                     "flip": float(np.mean([m.mean() for m in maps.values()])),
                     "flip_virtual": float(np.mean([m[regions[n]].mean() for n, m in maps.items()]))})
        shutil.rmtree(proj.root, ignore_errors=True)
    return rows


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
    p.add_argument("--paths", action="store_true", help="the full-frame and the influence-region path side by side "
                   "against a full-frame reference, at each --face-sizes (operators/bake/bench_paths.py)")
    p.add_argument("--face-sizes", type=int, nargs="+", default=[256, 512], help="face sizes of --paths")
    p.add_argument("--reference-samples", type=int, default=REFERENCE_SPP, help="samples of the reference bakes")
    p.add_argument("--real-views", choices=("reference", "resample"), default="reference",
                   help="real views of --paths: rendered from the truth scene, or made by resample (needs the "
                   "project's reconstruction and sky)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--keep", action="store_true", help="keep the scratch folder")


def _demo_project(args: argparse.Namespace, work: Path) -> Project:
    """A scratch copy of the demo project (inputs, truth, reconstruction and sky: ``COPIED``), or a new tiny one."""
    base = work / "base"
    if args.project:
        return fresh_copy(Path(args.project), base, COPIED)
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
    if args.paths:
        defaults = BakeOptions(points=args.points, device=args.device)
        rows = compare_paths(project, args.points, work, args.face_sizes, args.reference_samples, args.real_views,
                             defaults)
        return {"site": str(args.project or "demo-site --size tiny"), "points": args.points,
                "machine": f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}", "real_views": args.real_views,
                "reference_samples": args.reference_samples, "paths": rows, "speedups": speedups(rows)}
    t0 = time.perf_counter()
    reference_real_views(project, args.face_size, points=parse_points(args.points, project.load().grid.n_points))
    real_s = time.perf_counter() - t0
    artist_blend(project)
    defaults = BakeOptions(points=args.points, device=args.device)
    proj, first, sec = bake_copy(project, work, "defaults", defaults)
    out: dict[str, Any] = {
        "site": str(args.project or "demo-site --size tiny"), "face_size": args.face_size,
        "points": args.points, "machine": f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}",
        "defaults": {"samples": defaults.samples, "adaptive": defaults.adaptive, "denoise": defaults.denoise},
        "seconds_per_point": sec, "first_point_seconds": first, "real_views_seconds": real_s,
        "device": args.device, "cycles_device": report_device(proj),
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
    if "paths" in out:
        for r in out["paths"]:
            flips = f"  FLIP {r['flip']:.4f}  FLIP(virtual) {r['flip_virtual']:.4f}" if "flip" in r else ""
            print(f"  {r['face_size']:4d}² {r['path']:56s} {r['seconds_per_point']:8.2f} s/pt  "
                  f"rendered {r['rendered_fraction'] or 0:.3f}{flips}")
        print(f"speed-ups: {out['speedups']}")
        return
    print(f"bake on {out['site']} ({out['face_size']}² faces, points {out['points']}): "
          f"{out['seconds_per_point']:.2f} s per point at the defaults {out['defaults']}")
    for r in out.get("table", []):
        tag = " (reference)" if r.get("reference") else ""
        print(f"  {r['samples']:5d} spp adaptive={r['adaptive']!s:5} denoise={r['denoise']!s:5} "
              f"{r['seconds_per_point']:7.2f} s/pt  FLIP {r['flip']:.4f}  FLIP(virtual) {r['flip_virtual']:.4f}{tag}")
    if "chosen" in out:
        print(f"fastest within FLIP(virtual) {out['flip_budget']}: {out['chosen']}")
