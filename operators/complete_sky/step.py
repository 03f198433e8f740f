"""``run_complete_sky`` and ``complete_sky_status``: step ``complete-sky`` as ``mrgrid run``, the CLI and the add-on call it (see the package's docstring)."""

from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path
from typing import Any

from mrgrid.atomic import write_json
from mrgrid.errors import InputError
from mrgrid.exr import exr_header
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from operators.complete_sky.complete import (
    CompletedSky,
    SkyAccumulator,
    UnifiedSky,
    capture_to_sky,
    complete_sky,
)
from operators.complete_sky.inputs import SkyInputs, load_inputs, read_capture
from operators.complete_sky.options import STATE_FILE, STEP, SUN_FILE, CompleteSkyOptions
from operators.complete_sky.outputs import (
    capture_stats,
    load_completed,
    paste_all,
    write_sky_images,
)
from operators.complete_sky.sky_grid import SkyGrid


def fingerprint(inputs: SkyInputs, options: CompleteSkyOptions) -> str:
    """SHA-256 over the options and every input file: outputs with another fingerprint are stale."""
    from mrgrid.atomic import sha256_file

    opts = {k: v for k, v in options_to_dict(options).items() if k not in SUN_OPTIONS}
    h = hashlib.sha256(json.dumps(opts, sort_keys=True).encode())
    for f in inputs.files:
        h.update(f.name.encode() + sha256_file(f).encode())
    h.update(json.dumps(inputs.sun.to_dict(), sort_keys=True).encode())
    return h.hexdigest()


#: Options of the sun estimate only: they change no sky pixel (left out of the sky's fingerprint).
SUN_OPTIONS = ("estimate_sun", "sun_samples", "sun_pair_radius_m", "sun_margin_deg", "sun_margin_px")


def sun_key(project: Project, fp: str, options: CompleteSkyOptions) -> str:
    """What the sun estimate depends on: the sky's fingerprint, the real mesh and the sun options."""
    from mrgrid.atomic import sha256_file
    from mrgrid.meshes import real_mesh_path
    from operators.complete_sky.sun import METHOD_VERSION

    opts = {k: getattr(options, k) for k in SUN_OPTIONS}
    try:
        mesh = sha256_file(real_mesh_path(project))
    except InputError:
        mesh = "no mesh"
    blob = [fp, mesh, opts, METHOD_VERSION]
    return hashlib.sha256(json.dumps(blob).encode()).hexdigest()


def sun_current(project: Project, key: str) -> dict[str, Any] | None:
    """``sky/sun.json`` when it was made from ``key``'s inputs, else None."""
    state = _read_state(project.path("sky", SUN_FILE))
    return state if state is not None and state.get("key") == key else None


def _sun(project: Project, inputs: SkyInputs, options: CompleteSkyOptions, grid: SkyGrid, fp: str,
         sky_rgb: Any) -> dict[str, Any] | None:
    """The sun estimate (``operators.complete_sky.sun``), made or reused, written to ``sky/sun.json``."""
    if not options.estimate_sun:
        return None
    key = sun_key(project, fp, options)
    if (state := sun_current(project, key)) is not None:
        return state
    from operators.complete_sky.sun import estimate_sun

    t0 = time.monotonic()
    est = estimate_sun(project, inputs, grid, sky_rgb, samples_per_capture=options.sun_samples,
                       pair_radius_m=options.sun_pair_radius_m, jitter_deg=options.sun_margin_deg,
                       margin_px=options.sun_margin_px,
                       saturation_code=options.saturation_code)
    state = {"key": key, **est.to_dict(), "strength": est.strength, "colour": est.colour,
             "seconds": round(time.monotonic() - t0, 2)}
    write_json(project.path("sky", SUN_FILE), state)
    return state


def _read_state(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None




def _sky_current(sky_dir: Path, fp: str) -> dict[str, Any] | None:
    state = _read_state(sky_dir / STATE_FILE)
    if not state or state.get("fingerprint") != fp:
        return None
    try:
        for name in ("unified.exr", "completed.exr"):
            exr_header(sky_dir / name)
    except InputError:
        return None
    return state


def complete_sky_status(project: Project, options: CompleteSkyOptions) -> StepStatus:
    """Complete when the sky images and every capture's EXR exist, validate and match the inputs."""
    try:
        inputs = load_inputs(project, options.skip_unregistered, verify=False)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    fp = fingerprint(inputs, options)
    if _sky_current(project.path("sky"), fp) is None:
        return StepStatus(False, "sky images missing or stale")
    if options.estimate_sun and sun_current(project, sun_key(project, fp, options)) is None:
        return StepStatus(False, "sun estimate missing or stale")
    done = sum(capture_stats(c.output, fp) is not None for c in inputs.captures)
    n = len(inputs.captures)
    return StepStatus(done == n, f"{done}/{n} captures completed")


def run_complete_sky(project: Project, options: CompleteSkyOptions, progress: Progress) -> StepResult:
    """Unify, fit, fill and paste back (module docstring); resumes from what is already written."""
    options.validate()
    inputs = load_inputs(project, options.skip_unregistered)
    fp = fingerprint(inputs, options)
    sky_dir = project.path("sky")
    size = options.sky_size or max(64, inputs.missing.shape[1] // 2)
    grid = SkyGrid.make(size, math.radians(options.max_zenith_deg))
    progress.set_total(2 * len(inputs.captures))
    timings: dict[str, Any] = {}
    state = _sky_current(sky_dir, fp)
    if state is None:
        state = _build_sky(inputs, options, grid, fp, sky_dir, progress, timings)
    else:
        progress.advance(len(inputs.captures), note="sky images up to date")
    sky_rgb, sky_model = load_completed(sky_dir / "completed.exr", grid)
    per_capture = paste_all(inputs, options, grid, fp, sky_rgb, sky_model, progress, timings)
    sun = _sun(project, inputs, options, grid, fp, sky_rgb)
    report = {**_report(inputs, options, state, per_capture, timings, sky_dir), "sun": sun}
    outputs = [sky_dir / "unified.exr", sky_dir / "completed.exr", *(c.output for c in inputs.captures)]
    return StepResult(STEP, outputs=outputs, report=report)


def _build_sky(
    inputs: SkyInputs, options: CompleteSkyOptions, grid: SkyGrid, fp: str, sky_dir: Path,
    progress: Progress, timings: dict[str, Any],
) -> dict[str, Any]:
    acc = SkyAccumulator(grid)
    t0 = time.monotonic()
    for cap in inputs.captures:
        rgb, sat = read_capture(cap.path, options.saturation_code, cap.stops)
        acc.add(capture_to_sky(rgb, inputs.missing, sat, cap.world_from_pano, grid))
        progress.advance(note=Path(cap.image).name)
    unified = acc.result()
    timings["unify_s_per_capture"] = (time.monotonic() - t0) / len(inputs.captures)
    if not unified.defined.any():
        raise InputError(inputs.mask_path, "no capture sees any sky pixel outside the mask")
    t0 = time.monotonic()
    done = complete_sky(
        unified, grid, inputs.sun.direction,
        mode=options.colour_mode, objective=options.fit_objective, fixed_si=options.sky_index,
        si_step=options.si_step, gain=options.model_gain,
        blend_px=math.radians(options.blend_width_deg) * grid.px_per_rad,
        fit_max_pixels=options.fit_max_pixels, min_fit_elevation=math.radians(options.min_fit_elevation_deg),
        ring_px=math.radians(options.zenith_ring_deg) * grid.px_per_rad if options.zenith_ring_deg else None,
    )
    timings["fit_fill_s"] = time.monotonic() - t0
    write_sky_images(sky_dir, grid, unified, done)
    state = {"fingerprint": fp, **_fit_summary(unified, done, options)}
    write_json(sky_dir / STATE_FILE, state)
    return state


def _fit_summary(unified: UnifiedSky, done: CompletedSky, options: CompleteSkyOptions) -> dict[str, Any]:
    fit = done.fit
    missing_any = unified.count < unified.n_images
    n_missing = int(missing_any.sum())
    by_model = int((missing_any & ~unified.defined).sum())
    search = [{"si": float(s), "objective": float(o)} for s, o in zip(fit.luminance.sky_indices, fit.luminance.objective, strict=True)]
    return {
        "sky_index": {
            "si_opt": fit.luminance.si,
            "source": "fixed" if options.sky_index is not None else "fit",
            "per_channel": [c.si for c in fit.channels] if fit.channels else None,
            "objective": options.fit_objective.value,
            "search": search,
        },
        "zenith_luminance": {
            "luminance": fit.luminance.lz, "rgb": [float(x) for x in fit.rgb_zenith()],
            "from": fit.zenith_from,
            "pixels": fit.n_ref,
        },
        "colour": {"mode": options.colour_mode.value, "chroma_rgb_per_luminance": [float(x) for x in fit.chroma]},
        "model_gain": options.model_gain,
        "sky_image": {**done.stats, "images_unified": unified.n_images},
        "missing_area": {
            "share_of_sky": n_missing / max(unified.count.size, 1),
            "filled_by_eq1_share": (n_missing - by_model) / n_missing if n_missing else 0.0,
            "filled_by_model_share": by_model / n_missing if n_missing else 0.0,
        },
    }


def _report(
    inputs: SkyInputs, options: CompleteSkyOptions, state: dict[str, Any],
    per_capture: list[dict[str, Any]], timings: dict[str, Any], sky_dir: Path,
) -> dict[str, Any]:
    state = {k: v for k, v in state.items() if k != "fingerprint"}
    if inputs.sun.elevation < 0:
        state["warning"] = "the sun was below the horizon at the capture time; the All Sky Model is a daylight model"
    return {
        "solar_position": inputs.sun.to_dict(),
        **state,
        "captures": per_capture,
        "unregistered": inputs.unregistered,
        "timings": timings,
        "outputs": {"sky_dir": str(sky_dir), "unified": "unified.exr", "completed": "completed.exr",
                    "captures": "captures/<stem>.exr"},
        "options": options_to_dict(options),
    }
