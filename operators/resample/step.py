"""Step ``resample`` (paper §4.3, Eq. 5; DESIGN.md §3.3): the real world's cube map at every grid point.

Reads ``reconstruction/poses.json``, the captures (``sky/captures/*.exr`` from
complete-sky, or ``inputs/captures/*`` — ``ResampleOptions.source``), ``inputs/mask.png``
and the dense mesh ``inputs/real_mesh.{ply,obj,glb,gltf}``; writes ``real_views/``
through ``mrgrid.views``: ``p<index>.exr`` per grid point (linear RGB, radial depth Z
with +inf for sky, and ``cameras`` = how many captures each texel blends, 0 where no
capture saw the surface) and ``views.json``. The GPU work is ``operators.vdtm``
(view-dependent texture mapping with per-pixel visibility, on llvmpipe or any GPU).

Resumable: a point is done when its file matches ``views.json`` and was made from the
same inputs and options (``fingerprint``); a re-run renders only the others. Each
point's seconds, cameras, sky share and warnings (inside geometry, mesh not covering
the view) go into ``views.json`` and ``reports/resample.json``.
"""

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
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from mrgrid.views import ViewIndex, write_view

from .meshes import real_mesh_path
from .vdtm.captures import CaptureSet, CaptureSource, resolve_captures
from .vdtm.session import Resampler, SessionSettings, WarnLimits

STEP = "resample"
log = logging.getLogger("mrgrid.resample")

#: Options that change no output pixel (left out of the fingerprint).
_NOT_IN_FINGERPRINT = ("points", "cache_cameras")


@dataclass(kw_only=True)
class ResampleOptions:
    """Options of ``mrgrid resample``."""

    face_size: int = 512
    """Cube face size S of every grid point's view, texels (the paper: 512)."""
    k_best: int = 16
    """Cameras blended per grid point: the k nearest to it (Buehler et al. 2001); bounds the work."""
    epsilon: float = 1e-3
    """ε of Eq. 5 in metres: weight = 1 / (penalty + ε); tiny = the nearest ray dominates."""
    blend_cameras: int = 4
    """Per texel, blend only this many visible cameras with the largest Eq. 5 weights, the last fading
    out (weights minus the first excluded one, as Buehler et al.'s k-best); 0 = all k_best (pure Eq. 5)."""
    depth_size: int = 512
    """Face size of each camera's radial depth cube map (per-pixel visibility), texels."""
    visibility_tolerance_m: float = 0.3
    """A point is visible in a camera when its distance ≤ the depth map + this (metres) + the two terms below."""
    visibility_tolerance_rel: float = 0.01
    """Visibility tolerance growing with the distance from the camera (fraction of it)."""
    visibility_slope_texels: float = 1.5
    """Visibility tolerance for surfaces seen at a grazing angle, in depth-map texels of slope."""
    source: CaptureSource = CaptureSource.AUTO
    """Images blended: completed HDR captures of complete-sky if present, else the raw 8-bit captures (warned)."""
    capture_max_width: int | None = None
    """Captures are halved while wider than this, pixels; None = 4 × face_size (equirect pixels ≈ cube texels)."""
    cache_cameras: int | None = None
    """Captures + depth maps kept on the GPU between grid points; None = 2 × k_best (bounds GPU memory)."""
    near_m: float = 0.2
    """Near plane of the face cameras, metres: geometry closer to a grid point or camera is clipped."""
    points: tuple[int, ...] = ()
    """Only these grid point indices (a farm worker's share, or a quick look); empty = every point."""
    inside_back_facing: float = 0.5
    """Warn 'inside geometry' when more than this share of a point's mesh texels are back faces."""
    inside_distance_m: float = 1.0
    """Warn 'inside geometry' when the mesh is closer to a grid point than this, metres."""
    uncovered_warn: float = 0.01
    """Warn when more than this share of a point's view below the horizon misses the mesh (sky fallback)."""
    uncovered_margin_deg: float = 5.0
    """Rays less than this far below the horizon (degrees) are left out of that share (distant terrain)."""

    def validate(self, grid: GridSpec | None = None) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("face_size", 4 <= self.face_size <= 8192, "expected 4 … 8192"),
            ("k_best", 1 <= self.k_best <= 64, "expected 1 … 64 (uniform arrays of k cameras per shader)"),
            ("blend_cameras", 0 <= self.blend_cameras <= 64, "expected 0 … 64"),
            ("epsilon", self.epsilon > 0 and np.isfinite(self.epsilon), "expected a positive number"),
            ("depth_size", 4 <= self.depth_size <= 8192, "expected 4 … 8192"),
            ("visibility_tolerance_m", self.visibility_tolerance_m >= 0, "expected ≥ 0"),
            ("visibility_tolerance_rel", 0 <= self.visibility_tolerance_rel < 1, "expected 0 … 1"),
            ("visibility_slope_texels", self.visibility_slope_texels >= 0, "expected ≥ 0"),
            ("capture_max_width", self.capture_max_width is None or self.capture_max_width >= 16, "expected ≥ 16"),
            ("cache_cameras", self.cache_cameras is None or self.cache_cameras >= 1, "expected ≥ 1"),
            ("near_m", self.near_m > 0, "expected > 0"),
            ("inside_back_facing", 0 < self.inside_back_facing <= 1, "expected 0 … 1"),
            ("inside_distance_m", self.inside_distance_m >= 0, "expected ≥ 0"),
            ("uncovered_warn", 0 <= self.uncovered_warn <= 1, "expected 0 … 1"),
            ("uncovered_margin_deg", 0 <= self.uncovered_margin_deg < 90, "expected 0 … 90"),
        ]
        if grid is not None:
            checks.append(("points", all(0 <= n < grid.n_points for n in self.points),
                           f"expected indices 0 … {grid.n_points - 1}"))
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")

    def session(self) -> SessionSettings:
        return SessionSettings(
            face_size=self.face_size, k_best=self.k_best, blend_cameras=self.blend_cameras,
            depth_size=self.depth_size, epsilon=self.epsilon,
            tolerance_m=self.visibility_tolerance_m, tolerance_rel=self.visibility_tolerance_rel,
            tolerance_slope=self.visibility_slope_texels, near_m=self.near_m, source=self.source,
            capture_max_width=self.capture_max_width, cache_cameras=self.cache_cameras,
        )

    def limits(self) -> WarnLimits:
        return WarnLimits(self.inside_back_facing, self.inside_distance_m, self.uncovered_warn, self.uncovered_margin_deg)


# --------------------------------------------------------------------------- inputs


@dataclass
class ResampleInputs:
    """What the step reads, validated."""

    grid: GridSpec
    captures: CaptureSet
    mesh_path: Path
    wanted: list[int]
    """Grid point indices this run is responsible for."""


def load_inputs(project: Project, options: ResampleOptions) -> ResampleInputs:
    """Read and check everything before any work; every error names the file (or option)."""
    grid = project.load().grid
    options.validate(grid)
    captures = resolve_captures(project, options.source)
    mesh_path = real_mesh_path(project)
    wanted = sorted(set(options.points)) if options.points else list(range(grid.n_points))
    return ResampleInputs(grid, captures, mesh_path, wanted)


def fingerprint(inputs: ResampleInputs, options: ResampleOptions) -> str:
    """SHA-256 over the output-relevant options, the grid and every input file."""
    opts = {k: v for k, v in options_to_dict(options).items() if k not in _NOT_IN_FINGERPRINT}
    opts["source_resolved"] = inputs.captures.source.value
    h = hashlib.sha256(json.dumps([opts, inputs.grid.to_dict()], sort_keys=True).encode())
    for f in [*inputs.captures.files, inputs.mesh_path]:
        h.update(f.name.encode() + sha256_file(f).encode())
    return h.hexdigest()


def _open_index(project: Project, inputs: ResampleInputs, options: ResampleOptions) -> ViewIndex:
    return ViewIndex.open(project.path("real_views"), "real", inputs.grid, options.face_size)


def _is_current(idx: ViewIndex, n: int, fp: str) -> bool:
    return idx.points.get(n, {}).get("fingerprint") == fp and idx.is_done(n)


# --------------------------------------------------------------------------- the step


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
    inputs = load_inputs(project, options)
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
    with Resampler(project, options.session(), inputs.captures, inputs.mesh_path, options.limits()) as rs:
        run["gl_renderer"], run["mesh_triangles"] = rs.gl_renderer, rs.n_triangles
        run["capture_size"], run["setup_s"] = list(rs.image_size), round(time.monotonic() - t0, 3)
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
