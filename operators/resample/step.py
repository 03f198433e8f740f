"""``run_resample`` and ``resample_status``: step ``resample`` as ``mrgrid run``, the CLI and the add-on call it (see the package's docstring)."""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import clean_stale_temps, sha256_file
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.meshes import real_mesh_path
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from mrgrid.views import ViewIndex, write_view
from operators.resample.captures import CaptureSet, resolve_captures
from operators.resample.options import NOT_IN_FINGERPRINT, STEP, ResampleOptions
from operators.resample.session import Resampler

log = logging.getLogger("mrgrid.resample")


@dataclass
class ResampleInputs:
    """What the step reads, validated."""

    grid: GridSpec
    captures: CaptureSet
    mesh_path: Path
    wanted: list[int]
    """Grid point indices this run is responsible for."""
    mesh: Any = None
    """The real mesh read and checked (``load_inputs(verify=True)``), or None (the Resampler reads it)."""


def load_inputs(project: Project, options: ResampleOptions, verify: bool = False) -> ResampleInputs:
    """Read and check everything before any work; every error names the file (or option). ``verify``
    (the run): read raw captures whole and the real mesh, checked against the grid (``check_site_mesh``)."""
    grid = project.load().grid
    options.validate(grid)
    captures = resolve_captures(project, options.source, verify)
    mesh_path = real_mesh_path(project)
    wanted = sorted(set(options.points)) if options.points else list(range(grid.n_points))
    mesh = None
    if verify:
        from mrgrid.meshes import check_site_mesh, load_mesh

        mesh = load_mesh(mesh_path)
        check_site_mesh(mesh, mesh_path, grid)
    return ResampleInputs(grid, captures, mesh_path, wanted, mesh)


def fingerprint(inputs: ResampleInputs, options: ResampleOptions) -> str:
    """SHA-256 over the output-relevant options, the grid and every input file."""
    opts = {k: v for k, v in options_to_dict(options).items() if k not in NOT_IN_FINGERPRINT}
    opts["source_resolved"] = inputs.captures.source.value
    h = hashlib.sha256(json.dumps([opts, inputs.grid.to_dict()], sort_keys=True).encode())
    for f in [*inputs.captures.files, inputs.mesh_path]:
        h.update(f.name.encode() + sha256_file(f).encode())
    return h.hexdigest()


def _open_index(project: Project, inputs: ResampleInputs, options: ResampleOptions) -> ViewIndex:
    return ViewIndex.open(project.path("real_views"), "real", inputs.grid, options.face_size)


def _is_current(idx: ViewIndex, n: int, fp: str) -> bool:
    return idx.points.get(n, {}).get("fingerprint") == fp and idx.is_done(n)


def resample_status(project: Project, options: ResampleOptions) -> StepStatus:
    """Complete when every wanted point's view exists, validates and matches the inputs."""
    try:
        inputs = load_inputs(project, options)
        idx = _open_index(project, inputs, options)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    fp = fingerprint(inputs, options)
    done = sum(_is_current(idx, n, fp) for n in inputs.wanted)
    return StepStatus(done == len(inputs.wanted), f"{done}/{len(inputs.wanted)} grid points resampled")


def run_resample(project: Project, options: ResampleOptions, progress: Progress) -> StepResult:
    """Render every wanted grid point not yet done (module docstring)."""
    inputs = load_inputs(project, options, verify=True)
    for w in inputs.captures.warnings:
        log.warning(w)
    fp = fingerprint(inputs, options)
    idx = _open_index(project, inputs, options)
    clean_stale_temps(idx.folder)
    todo = [n for n in inputs.wanted if not _is_current(idx, n, fp)]
    progress.set_total(len(inputs.wanted))
    if len(todo) < len(inputs.wanted):
        progress.advance(len(inputs.wanted) - len(todo), note="already resampled")
    run: dict[str, Any] = {"rendered": 0, "seconds": [], "gl_renderer": None, "mesh_triangles": None}
    if todo:
        _render_all(project, inputs, options, idx, fp, todo, progress, run)
    report = _report(inputs, options, idx, fp, run)
    return StepResult(STEP, outputs=[idx.folder / "views.json", *(idx.path(n) for n in inputs.wanted)], report=report)


def _render_all(project: Project, inputs: ResampleInputs, options: ResampleOptions, idx: ViewIndex, fp: str,
                todo: list[int], progress: Progress, run: dict[str, Any]) -> None:
    t0 = time.monotonic()
    with Resampler(project, options, inputs.captures, inputs.mesh_path, inputs.mesh) as rs:
        run["gl_renderer"], run["mesh_triangles"] = rs.gl_renderer, rs.n_triangles
        run["capture_size"], run["setup_s"] = list(rs.image_size), round(time.monotonic() - t0, 3)
        run["supersample"] = rs.supersample
        idx.meta.update({"step": STEP, "fingerprint": fp, "options": options_to_dict(options),
                         "source": inputs.captures.source.value, "gl_renderer": rs.gl_renderer})
        for n in todo:
            view = rs.render(inputs.grid.position(n))
            t1 = time.monotonic()
            header = {"mrgrid": f"resample: real view at grid point {n}, VDTM (paper Eq. 5)",
                      "mrgrid_position_enu": json.dumps([float(x) for x in view.point])}
            write_view(idx.path(n), view.faces.rgb, view.faces.depth,
                       extra={"cameras": view.faces.cameras}, header=header)
            view.stats.seconds += time.monotonic() - t1
            for w in view.stats.warnings:
                log.warning("grid point %d: %s", n, w)
            idx.record(n, fingerprint=fp, position=[float(x) for x in view.point], **view.stats.to_dict())
            run["rendered"] += 1
            run["seconds"].append(view.stats.seconds)
            progress.advance(note=f"p{n:05d}")


def _report(inputs: ResampleInputs, options: ResampleOptions, idx: ViewIndex, fp: str,
            run: dict[str, Any]) -> dict[str, Any]:
    points = []
    for n in inputs.wanted:
        rec = idx.points.get(n, {})
        points.append({"index": n, **{k: v for k, v in rec.items() if k not in ("fingerprint", "sha256")}})
    warnings = list(inputs.captures.warnings)
    warnings += [f"grid point {p['index']}: {w}" for p in points for w in p.get("warnings", [])]
    secs = run.pop("seconds")
    return {
        "points_total": len(inputs.wanted),
        "points_rendered_now": run["rendered"],
        "seconds_per_point": float(np.mean(secs)) if secs else None,
        "run": run,
        "source": inputs.captures.source.value,
        "captures": len(inputs.captures.captures),
        "mesh": str(inputs.mesh_path.name),
        "fingerprint": fp,
        "warnings": warnings,
        "points": points,
        "options": options_to_dict(options),
    }


__all__ = ["ResampleOptions", "resample_status", "run_resample"]
