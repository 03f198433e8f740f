"""``mrgrid bench reconstruct --seeds 0-9``: pose accuracy over demo-site seeds (issue #21's table).

For each seed a demo site of ``--size`` (tiny) is made in ``--work DIR/seedNN`` (reused when it is
already there with the same options; a temporary folder without ``--work``), then ``reconstruct``
runs on it eight times (``RUNS``): GPS only (``use_gcp`` off); with the GCPs (the project's settings);
the same without the photometric refinement (``photo_align`` off); the same without the GCP rays in it and
without its second pass on the centres (``photo_gcp_weight`` 0, ``photo_silhouette_deg`` 0: the previous
default); the same with its rotations and heights alone, compared as colours (also ``photo_fit_position``
off, ``photo_highpass_px`` 0: the default before that); the same with the clicks refined to the targets'
centres (``gcp_target_m``, the demo's marker width);
and both GCP runs again with the GCPs alone deciding the frame (``mesh_align`` off, as on a site
without a site-frame mesh); ``--runs`` makes only some of them. SfM runs once: the later runs reuse its model. From each run's report, which compares the poses with
``truth/poses.json`` (only the report and this bench read it), the bench keeps:

- the centre RMSE and maximum;
- the mean and maximum rotation error;
- the panoramas registered;
- the GCP and check-point residuals;
- the seconds taken.

The summary gives the median and the worst over the seeds, next to the issue's targets. Slow:
about 90 s a seed on 2 cores (the demo site's captures are Cycles renders).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from operators.reconstruct.icp import MeshAlign

#: Issue #21's targets on the tiny site, over 10 seeds.
TARGETS = {"centre_rmse_median_m": 0.15, "centre_rmse_worst_m": 0.3, "rotation_median_deg": 0.1,
           "rotation_worst_deg": 0.2}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", default="0-9", help="demo-site seeds as ranges, e.g. 0-9 or 0,3,5 (default 0-9)")
    p.add_argument("--size", default="tiny", choices=["tiny", "small", "paper"], help="demo-site size (default tiny)")
    p.add_argument("--width", type=int, default=None,
                   help="capture width of the sites, pixels (height = width / 2; default: the preset's)")
    p.add_argument("--work", type=Path, default=None, help="keep the sites here (seedNN/), reused by later runs")
    p.add_argument("--runs", default=None,
                   help=f"comma-separated runs to make, in the bench's order (default all: {','.join(RUNS)})")
    p.add_argument("--json", action="store_true", help="print the JSON result")


def _seeds(spec: str) -> list[int]:
    from mrgrid.point_ranges import parse_points

    return parse_points(spec, 1 << 20)


def _site(root: Path, size: str, seed: int, width: int | None = None) -> tuple[Path, float]:
    """The site's folder and its targets' width (captures ``width`` pixels wide; None = the preset's)."""
    from mrgrid.quiet import quiet
    from operators.demo_site import PRESETS, Size, existing_site, run_demo_site

    options = dataclasses.replace(PRESETS[Size(size)], seed=seed)
    if width:
        options = dataclasses.replace(options, width=int(width), height=int(width) // 2)
    if not existing_site(root, options):
        with quiet():  # Blender's own prints (Cycles' start-up) would land in the --json output
            run_demo_site(root, options, overwrite=True)
    return root, options.gcp_marker_m


#: The runs: name → option overrides (the project's settings otherwise); "TARGET" = the demo's marker width.
RUNS = {"gps_only": {"use_gcp": False}, "gcp": {}, "gcp_no_photo": {"photo_align": False},
        "gcp_photo_unanchored": {"photo_gcp_weight": 0.0, "photo_silhouette_deg": 0.0},
        "gcp_photo_heights": {"photo_fit_position": False, "photo_highpass_px": 0.0, "photo_gcp_weight": 0.0,
                              "photo_silhouette_deg": 0.0},
        "gcp_refined": {"gcp_target_m": "TARGET"},
        "gcp_no_mesh": {"mesh_align": MeshAlign.OFF},
        "gcp_no_mesh_refined": {"mesh_align": MeshAlign.OFF, "gcp_target_m": "TARGET"}}


def _reconstruct(root: Path, **overrides: Any) -> dict[str, Any]:
    from mrgrid.project import Project
    from mrgrid.steps import run_step, step

    project = Project(root)
    info = step("reconstruct")
    options = dataclasses.replace(info.options_for(project), **overrides)
    use_gcp = options.use_gcp
    report = run_step(info, project, options).report
    truth = report.get("truth") or {}
    gcp = report.get("gcp") or {}
    return {"registered": report["registered"], "total": report["total"],
            "centre_rmse_m": truth.get("centre_rmse_m"), "centre_max_m": truth.get("centre_max_m"),
            "rotation_deg": truth.get("rotation_err_deg"), "rotation_max_deg": truth.get("rotation_err_max_deg"),
            "sfm_alone_centre_rmse_m": (truth.get("after_best_fit_to_truth") or {}).get("centre_rmse_m"),
            "gcp_used": gcp.get("used", 0) if use_gcp else 0, "gcp_rmse_m": gcp.get("rmse_m") if use_gcp else None,
            "check_rmse_m": gcp.get("check_rmse_m") if use_gcp else None,
            "clicks_refined": (gcp.get("refinement") or {}).get("refined", 0) if use_gcp else 0,
            "seconds": round(report["seconds"], 1)}


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    c = np.array([r["centre_rmse_m"] for r in rows], float)
    a = np.array([r["rotation_deg"] for r in rows], float)
    out = {"centre_rmse_median_m": float(np.median(c)), "centre_rmse_worst_m": float(c.max()),
           "rotation_median_deg": float(np.median(a)), "rotation_worst_deg": float(a.max()),
           "all_registered": all(r["registered"] == r["total"] for r in rows)}
    out["meets"] = {k: out[k] <= v for k, v in TARGETS.items()}
    return out


def _runs(names: list[str] | str | None) -> list[str]:
    """The runs to make, in ``RUNS``' order: all for None; an unknown name is an ``InputError``."""
    from mrgrid.errors import InputError

    if names is None:
        return list(RUNS)
    want = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    unknown = [n for n in want if n not in RUNS]
    if unknown or not want:
        raise InputError(None, f"unknown bench run(s) {unknown or want}; the runs are {', '.join(RUNS)}", "--runs")
    return [n for n in RUNS if n in want]


def run_bench(seeds: list[int], size: str = "tiny", work: Path | None = None,
              width: int | None = None, runs: list[str] | str | None = None) -> dict[str, Any]:
    """The bench (module docstring); a JSON-ready dict. ``runs`` names the runs to make (default all)."""
    names = _runs(runs)
    with tempfile.TemporaryDirectory(prefix="mrgrid-bench-reconstruct-") as tmp:
        base = work or Path(tmp)
        rows: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
        for seed in seeds:
            root, target_m = _site(base / f"seed{seed:02d}", size, seed, width)
            for name in names:
                kw = {k: (target_m if v == "TARGET" else v) for k, v in RUNS[name].items()}
                rows[name].append({"seed": seed, **_reconstruct(root, **kw)})
    return {"size": size, "width": width, "seeds": seeds, "targets": TARGETS,
            "runs": {name: {"summary": _summary(r), "per_seed": r} for name, r in rows.items()}}


def main(args: argparse.Namespace) -> int:
    result = run_bench(_seeds(args.seeds), args.size, args.work, args.width, args.runs)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    for name, run in result["runs"].items():
        print(f"{name}:")
        for r in run["per_seed"]:
            print(f"  seed {r['seed']:2d}: centre RMSE {r['centre_rmse_m']:.3f} m (max {r['centre_max_m']:.3f}), "
                  f"rotation {r['rotation_deg']:.3f}° (max {r['rotation_max_deg']:.3f}°), "
                  f"{r['registered']}/{r['total']} registered")
        s = run["summary"]
        print(f"  median {s['centre_rmse_median_m']:.3f} m / {s['rotation_median_deg']:.3f}°, worst "
              f"{s['centre_rmse_worst_m']:.3f} m / {s['rotation_worst_deg']:.3f}°; targets met: {s['meets']}")
    return 0
