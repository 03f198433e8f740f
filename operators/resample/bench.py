"""``mrgrid bench resample``: speed of the offline VDTM and its quality against the nearest capture.

Speed: the step itself (``run_resample``, EXR writing included) on a synthetic site made
for it (``synthetic.write_site``: 24 captures of 1024 × 512, a ground mesh of
``--timing-cell-m`` cells plus buildings) at ``--face-size`` (512) with ``--k-best`` (16),
over ``--timing-points`` grid points; ``seconds_per_point`` is their mean, the first point
included (it uploads all k captures and renders their depth maps; later points reuse most),
and ``min_seconds_per_point`` the fastest (less disturbed by other jobs on a shared
machine). The one-off set-up (mesh upload, program compilation) is reported apart. The paper for scale:
63 min for 441 points on a GTX 690 with CUDA ≈ 8.6 s per point.

Quality (``operators.resample.accuracy``): mean FLIP and PSNR over every grid point of the
VDTM view, the nearest-capture reprojection (k = 1) and the nearest panorama, against
the truth: the synthetic site's ray tracer (default; a mesh with ``--mesh-noise-m`` of
vertex noise, like an MVS mesh), or with ``--project`` a demo site's Cycles reference
renders of the true real scene (needs bpy; renders are cached under ``truth/``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

from mrgrid.grid import GridSpec
from mrgrid.progress import Progress
from mrgrid.project import Project


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mrgrid bench resample``."""
    from operators.resample.options import CaptureFilter, ResampleOptions

    defaults = ResampleOptions()
    p.add_argument("--json", action="store_true", help="print the whole result as JSON on stdout")
    p.add_argument("--project", type=Path, help="a demo site (truth/site.blend): quality against Cycles references")
    p.add_argument("--face-size", type=int, default=512, help="face size for the timing (default: 512)")
    p.add_argument("--k-best", type=int, default=16, help="cameras per grid point (default: 16)")
    p.add_argument("--blend-cameras", type=int, default=defaults.blend_cameras,
                   help=f"cameras blended per texel (default: {defaults.blend_cameras}; 0 = all k)")
    p.add_argument("--capture-filter", choices=[f.value for f in CaptureFilter], default=defaults.capture_filter.value,
                   help=f"how captures are read between pixels (default: {defaults.capture_filter.value})")
    p.add_argument("--timing-points", type=int, default=3, help="grid points timed (default: 3)")
    p.add_argument("--timing-cell-m", type=float, default=4.0,
                   help="ground mesh cell of the timing site, metres (default: 4 → 80k triangles)")
    p.add_argument("--eval-face-size", type=int, default=128, help="face size for the quality (default: 128)")
    p.add_argument("--supersample", type=int, default=0,
                   help="samples per texel axis of the quality's views (default: 0 = automatic; 1 = off)")
    p.add_argument("--mesh-noise-m", type=float, default=0.5,
                   help="vertex noise of the synthetic site's mesh, metres (default: 0.5)")
    p.add_argument("--reference-samples", type=int, default=32, help="Cycles samples of the references (default: 32)")
    p.add_argument("--only", choices=["speed", "quality"], help="run one half of the benchmark")
    p.add_argument("--report", type=Path,
                   help="also write the result as JSON here (default with --project: PROJECT/reports/resample-eval.json)")
    p.add_argument("--quick", action="store_true", help="tiny sizes (a smoke test, not a measurement)")


def _options(args: argparse.Namespace, face_size: int, points: tuple[int, ...] = ()):
    from operators.resample.options import ResampleOptions

    return ResampleOptions(face_size=face_size, k_best=args.k_best, blend_cameras=args.blend_cameras,
                           capture_filter=args.capture_filter, depth_size=face_size, points=points)


def bench_speed(args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    """Time the step on a synthetic site with realistic sizes."""
    from operators.resample.step import run_resample
    from operators.resample.synthetic import write_site

    width = 128 if args.quick else 1024
    n_caps = max(8, args.k_best) if args.quick else max(24, args.k_best)
    grid = GridSpec.centred((80, 80), 40, 50.0)
    t0 = time.monotonic()
    project, _ = write_site(tmp / "speed", grid, n_captures=n_caps, width=width, completed=True,
                            mesh_cell_m=16.0 if args.quick else args.timing_cell_m, area_m=160.0, seed=3,
                            supersample=1)
    made = time.monotonic() - t0
    n = 1 if args.quick else min(max(args.timing_points, 1), grid.n_points)
    size = 32 if args.quick else args.face_size
    result = run_resample(project, _options(args, size, tuple(range(n))), Progress.silent("resample"))
    rep = result.report
    per_point = [p["seconds"] for p in rep["points"]]
    return {"seconds_per_point": rep["seconds_per_point"], "min_seconds_per_point": min(per_point),
            "points": n, "face_size": size,
            "k_best": args.k_best, "blend_cameras": args.blend_cameras, "capture_filter": args.capture_filter,
            "captures": n_caps,
            "capture_size": rep["run"].get("capture_size"), "mesh_triangles": rep["run"]["mesh_triangles"],
            "setup_s": rep["run"]["setup_s"], "per_point_s": per_point,
            "gl_renderer": rep["run"]["gl_renderer"], "site_generation_s": round(made, 1)}


def bench_quality(args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    """Quality of VDTM and the baselines against the truth (synthetic, or a demo site's Cycles renders)."""
    from operators.resample.accuracy import (
        cycles_truth,
        demo_reference_available,
        evaluate,
        synthetic_truth,
    )
    from operators.resample.options import ResampleOptions

    size = 16 if args.quick else args.eval_face_size
    settings = ResampleOptions(face_size=size, k_best=args.k_best, blend_cameras=args.blend_cameras,
                               capture_filter=args.capture_filter, depth_size=max(size, 128),
                               supersample=args.supersample)
    if args.project is not None:
        project = Project(args.project)
        if not demo_reference_available(project.root):
            from mrgrid.errors import InputError

            raise InputError(project.root / "truth" / "site.blend", "not a demo site (no truth scene to compare with)")
        truth = cycles_truth(project, size, args.reference_samples)
        res = evaluate(project, settings, truth)
        res["truth"] = f"Cycles reference renders of the true real scene, {args.reference_samples} spp"
        return res
    from operators.resample.synthetic import write_site

    grid = GridSpec.centred((80, 80), 40, 40.0)
    project, site = write_site(tmp / "quality", grid, n_captures=8 if args.quick else 16, width=4 * size,
                               completed=True,
                               mesh_noise_m=args.mesh_noise_m, area_m=140.0, seed=5)
    res = evaluate(project, settings, synthetic_truth(site, size))
    res["truth"] = f"synthetic site ray-traced (mesh vertex noise {args.mesh_noise_m} m)"
    return res


def run_bench(args: argparse.Namespace) -> dict[str, Any]:
    """Both halves (or ``--only`` one); the headline numbers first."""
    only = getattr(args, "only", None)
    with tempfile.TemporaryDirectory(prefix="mrgrid-bench-resample-") as tmp:
        speed = bench_speed(args, Path(tmp)) if only != "quality" else None
        quality = bench_quality(args, Path(tmp)) if only != "speed" else None
    out: dict[str, Any] = {"seconds_per_point": speed["seconds_per_point"] if speed else None,
                           "min_seconds_per_point": speed["min_seconds_per_point"] if speed else None}
    if quality:
        m = quality["mean"]
        out.update({
            "vdtm_flip_mean": m["vdtm"]["flip"], "nearest_flip_mean": m["nearest"]["flip"],
            "nearest_pano_flip_mean": m["nearest_pano"]["flip"],
            "vdtm_psnr_mean": m["vdtm"]["psnr"], "nearest_psnr_mean": m["nearest"]["psnr"],
        })
    out.update({"paper_seconds_per_point": round(63 * 60 / 441, 2), "speed": speed, "quality": quality,
                "machine": f"{platform.machine()}, {os.cpu_count()} CPUs (shared; timings are pessimistic)"})
    return out


def main(args: argparse.Namespace) -> int:
    from mrgrid.atomic import write_json

    result = run_bench(args)
    report = args.report or (args.project / "reports" / "resample-eval.json" if args.project else None)
    if report is not None:
        write_json(report, result)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    s, q = result["speed"], result["quality"]
    if s:
        print(f"speed: {s['seconds_per_point']:.2f} s per point (6 × {s['face_size']}², k = {s['k_best']}, "
              f"{s['mesh_triangles']} triangles, {s['gl_renderer']}); paper ≈ {result['paper_seconds_per_point']} s "
              "(GTX 690)")
    if q:
        print(f"quality ({q['truth']}, {q['face_size']}² faces): mean FLIP vdtm {result['vdtm_flip_mean']:.4f}, "
              f"nearest {result['nearest_flip_mean']:.4f}, nearest panorama {result['nearest_pano_flip_mean']:.4f}; "
              f"PSNR {result['vdtm_psnr_mean']:.2f} / {result['nearest_psnr_mean']:.2f} dB; "
              f"VDTM better at {q['vdtm_better_than_nearest_at']}")
    if report is not None:
        print(f"report: {report}")
    return 0
