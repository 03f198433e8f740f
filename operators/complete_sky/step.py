"""Step ``complete-sky`` (paper §4.2, DESIGN.md §3.1–3.2): fill the vehicle-occluded sky of every capture.

Reads ``inputs/captures/*``, ``inputs/mask.png``, ``reconstruction/poses.json`` and the
site and capture time of ``project.json``; writes into ``sky/``::

    sky/unified.exr        Eq. 1 sky image (float32): R, G, B (0 where undefined), A (1 = defined), count
    sky/completed.exr      completed sky image (float32): R, G, B, model (share of the model fill)
    sky/unified.png, sky/completed.png   tone-mapped previews (divided by the 99th percentile luminance)
    sky/captures/<stem>.exr  each capture, linear HDR, with the completed sky pasted into its mask
    sky/completion.json    fit and fingerprint, so that a re-run resumes (the report repeats it)

and ``reports/complete-sky.json`` (via ``mrgrid.steps.run_step``). Sky images follow
``mrgrid.conventions.skyimg``; captured colour is linearised sRGB (relative units, not
cd/m²). A re-run with the same inputs and options redoes nothing; one interrupted while
pasting redoes only the captures not yet written.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import atomic_path, write_json
from mrgrid.conventions import encode_srgb8
from mrgrid.errors import InputError
from mrgrid.exr import exr_header, read_exr, write_exr
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus

from .sky.complete import (
    LUMA,
    ColourMode,
    CompletedSky,
    FitObjective,
    SkyAccumulator,
    SkyGrid,
    UnifiedSky,
    capture_to_sky,
    complete_sky,
)
from .sky.inputs import SkyInputs, load_inputs, read_capture
from .sky.paste import extend_beyond_rim, paste_sky, paste_weight

STEP = "complete-sky"
#: EXR header attribute holding a pasted capture's fingerprint and statistics.
EXR_ATTR = "mrgrid_complete_sky"
STATE_FILE = "completion.json"


@dataclass(kw_only=True)
class CompleteSkyOptions:
    """Options of ``mrgrid complete-sky``."""

    sky_size: int | None = None
    """Side of the equisolid sky image, pixels; None = half the capture width (as sharp as the captures at the zenith)."""
    max_zenith_deg: float = 90.0
    """Largest zenith angle the sky image covers, degrees (90 = the whole upper hemisphere)."""
    sky_index: float | None = None
    """Artist override: use this sky index Si (0 overcast … 2 clear) instead of fitting it."""
    si_step: float = 0.1
    """Step of the brute-force Si search over 0…2 (the paper uses 0.1)."""
    fit_objective: FitObjective = FitObjective.VARIANCE
    """What the Si search minimises: the paper's variance of Lz, or the scale-free relative variance."""
    colour_mode: ColourMode = ColourMode.PER_CHANNEL
    """Colour of the model fill: luminance fit + chromaticity of the ring around the hole, + global chromaticity, or per channel."""
    zenith_ring_deg: float | None = 3.0
    """Take Lz (and the fill's chromaticity) from the valid pixels within this angle of the hole; 0 or None = the paper's mean over all valid pixels."""
    model_gain: float = 1.0
    """Artist override: multiply the model-filled sky by this (the paper notes model skies come out too dark)."""
    blend_width_deg: float = 2.0
    """Width of the alpha-blended boundary, degrees, in the sky image and when pasting into each capture."""
    saturation_code: int = 250
    """A capture pixel with any 8-bit channel at or above this code is saturated and left out of the fit."""
    min_fit_elevation_deg: float = 0.0
    """Sky pixels below this elevation (degrees) are left out of the fit (distant ground, haze)."""
    fit_max_pixels: int = 200_000
    """The fit uses at most this many valid pixels, evenly subsampled (solid angle is uniform)."""
    skip_unregistered: bool = False
    """Leave out captures without a pose (listed in the report) instead of stopping with an error."""
    half_float: bool = True
    """Write the completed captures as 16-bit float EXR (sky images are always 32-bit)."""

    def validate(self) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("sky_size", self.sky_size is None or 16 <= self.sky_size <= 8192, "expected 16 … 8192"),
            ("max_zenith_deg", 0 < self.max_zenith_deg <= 180, "expected 0 < degrees ≤ 180"),
            ("sky_index", self.sky_index is None or 0.0 <= self.sky_index <= 2.0, "expected 0 … 2"),
            ("si_step", 0 < self.si_step <= 2.0, "expected 0 < step ≤ 2"),
            ("model_gain", math.isfinite(self.model_gain) and self.model_gain > 0, "expected a positive number"),
            ("blend_width_deg", 0 <= self.blend_width_deg <= 45, "expected 0 … 45"),
            ("zenith_ring_deg", self.zenith_ring_deg is None or 0 <= self.zenith_ring_deg <= 90, "expected 0 … 90"),
            ("saturation_code", 1 <= self.saturation_code <= 256, "expected 1 … 256 (256: nothing is saturated)"),
            ("min_fit_elevation_deg", -90 <= self.min_fit_elevation_deg < 90, "expected −90 … 90"),
            ("fit_max_pixels", self.fit_max_pixels >= 100, "expected at least 100"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")


# --------------------------------------------------------------------------- fingerprint, state


def fingerprint(inputs: SkyInputs, options: CompleteSkyOptions) -> str:
    """SHA-256 over the options and every input file: outputs with another fingerprint are stale."""
    from mrgrid.atomic import sha256_file

    h = hashlib.sha256(json.dumps(options_to_dict(options), sort_keys=True).encode())
    for f in inputs.files:
        h.update(f.name.encode() + sha256_file(f).encode())
    h.update(json.dumps(inputs.sun.to_dict(), sort_keys=True).encode())
    return h.hexdigest()


def _read_state(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


def _capture_stats(path: Path, fp: str) -> dict[str, Any] | None:
    """The stats stored in a completed capture's header, if it is valid and current."""
    try:
        attr = exr_header(path).get(EXR_ATTR)
    except InputError:
        return None
    try:
        meta = json.loads(attr) if isinstance(attr, str) else None
    except json.JSONDecodeError:
        return None
    return meta.get("stats") if isinstance(meta, dict) and meta.get("fingerprint") == fp else None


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


# --------------------------------------------------------------------------- the step


def complete_sky_status(project: Project, options: CompleteSkyOptions) -> StepStatus:
    """Complete when the sky images and every capture's EXR exist, validate and match the inputs."""
    try:
        inputs = load_inputs(project, options.skip_unregistered)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    fp = fingerprint(inputs, options)
    if _sky_current(project.path("sky"), fp) is None:
        return StepStatus(False, "sky images missing or stale")
    done = sum(_capture_stats(c.output, fp) is not None for c in inputs.captures)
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
    sky_rgb, sky_model = _load_completed(sky_dir / "completed.exr", grid)
    per_capture = _paste_all(inputs, options, grid, fp, sky_rgb, sky_model, progress, timings)
    report = _report(inputs, options, state, per_capture, timings, sky_dir)
    outputs = [sky_dir / "unified.exr", sky_dir / "completed.exr", *(c.output for c in inputs.captures)]
    return StepResult(STEP, outputs=outputs, report=report)


def _build_sky(
    inputs: SkyInputs, options: CompleteSkyOptions, grid: SkyGrid, fp: str, sky_dir: Path,
    progress: Progress, timings: dict[str, Any],
) -> dict[str, Any]:
    acc = SkyAccumulator(grid)
    t0 = time.monotonic()
    for cap in inputs.captures:
        rgb, sat = read_capture(cap.path, options.saturation_code)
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
    _write_sky_images(sky_dir, grid, unified, done)
    state = {"fingerprint": fp, **_fit_summary(unified, done, options)}
    write_json(sky_dir / STATE_FILE, state)
    return state


def _write_sky_images(sky_dir: Path, grid: SkyGrid, unified: UnifiedSky, done: CompletedSky) -> None:
    u = grid.to_image(unified.rgb.astype(np.float32))
    write_exr(sky_dir / "unified.exr", {
        "R": u[..., 0], "G": u[..., 1], "B": u[..., 2],
        "A": grid.to_image(unified.defined.astype(np.float32)),
        "count": grid.to_image(unified.count.astype(np.float32)),
    }, half=False, header={"mrgrid": "complete-sky unified sky image (Eq. 1), equisolid, linear"})
    c = grid.to_image(done.rgb.astype(np.float32))
    write_exr(sky_dir / "completed.exr", {
        "R": c[..., 0], "G": c[..., 1], "B": c[..., 2],
        "model": grid.to_image(done.model_weight.astype(np.float32)),
    }, half=False, header={"mrgrid": "complete-sky completed sky image, equisolid, linear HDR"})
    scale = float(np.percentile(done.rgb @ LUMA, 99)) or 1.0
    write_png(sky_dir / "unified.png", encode_srgb8(u / scale))
    write_png(sky_dir / "completed.png", encode_srgb8(c / scale))


def write_png(path: Path, codes: np.ndarray) -> Path:
    """Write 8-bit codes as a PNG atomically."""
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(codes).save(tmp, format="PNG")
    return path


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


def _load_completed(path: Path, grid: SkyGrid) -> tuple[np.ndarray, np.ndarray]:
    ch = read_exr(path)
    rgb = np.stack([ch[n] for n in "RGB"], axis=-1)
    if rgb.shape[:2] != (grid.size, grid.size):
        raise InputError(path, f"size {rgb.shape[1]}×{rgb.shape[0]} but sky_size is {grid.size}")
    return extend_beyond_rim(grid, grid.from_image(rgb)), extend_beyond_rim(grid, grid.from_image(ch["model"]))


def _paste_all(
    inputs: SkyInputs, options: CompleteSkyOptions, grid: SkyGrid, fp: str,
    sky_rgb: np.ndarray, sky_model: np.ndarray, progress: Progress, timings: dict[str, Any],
) -> list[dict[str, Any]]:
    h = inputs.missing.shape[0]
    weight = paste_weight(inputs.missing, math.radians(options.blend_width_deg) * h / math.pi)
    out, t_paste, n_pasted = [], 0.0, 0
    for cap in inputs.captures:
        stats = _capture_stats(cap.output, fp)
        if stats is None:
            t0 = time.monotonic()
            rgb, _ = read_capture(cap.path, options.saturation_code)
            res = paste_sky(rgb, inputs.missing, weight, cap.world_from_pano, sky_rgb, sky_model, grid.max_zenith)
            stats = res.stats
            meta = json.dumps({"fingerprint": fp, "stats": stats})
            write_exr(cap.output, res.rgb, half=options.half_float, header={EXR_ATTR: meta})
            t_paste += time.monotonic() - t0
            n_pasted += 1
        out.append({"image": cap.image, "output": cap.output.name, **stats})
        progress.advance(note=Path(cap.image).name)
    timings["paste_s_per_capture"] = t_paste / n_pasted if n_pasted else None
    timings["captures_pasted"] = n_pasted
    return out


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
