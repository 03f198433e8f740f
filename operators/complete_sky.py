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
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import atomic_path, write_json
from mrgrid.conventions import decode_srgb8, encode_srgb8
from mrgrid.errors import InputError
from mrgrid.exr import exr_header, read_exr, write_exr
from mrgrid.options import options_to_dict
from mrgrid.poses import PoseSet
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
    extend_beyond_rim,
    paste_sky,
    paste_weight,
)
from .sky.solar import SolarPosition, parse_time, solar_position

STEP = "complete-sky"
CAPTURE_SUFFIXES = (".png", ".jpg", ".jpeg")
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


# --------------------------------------------------------------------------- inputs


@dataclass
class Capture:
    """One capture to complete."""

    image: str
    """Path relative to the project root (as in poses.json)."""
    path: Path
    """Absolute path of the 8-bit sRGB file."""
    world_from_pano: np.ndarray
    """(3, 3) rotation."""
    output: Path
    """Its completed EXR."""


@dataclass
class SkyInputs:
    """Everything the step reads, validated."""

    captures: list[Capture]
    """The captures with a pose, in pose order."""
    unregistered: list[str]
    """Captures left out for want of a pose (only with ``skip_unregistered``)."""
    mask_path: Path
    """inputs/mask.png."""
    missing: np.ndarray
    """(H, W) bool, True = occluded by the vehicle, the same in every capture."""
    sun: SolarPosition
    """The sun at the capture time."""
    files: list[Path] = field(default_factory=list)
    """Every input file (for the fingerprint)."""


def load_inputs(project: Project, options: CompleteSkyOptions) -> SkyInputs:
    """Read and validate the step's inputs; every error names the file (and field)."""
    settings = project.load()
    poses_path = project.path("reconstruction", "poses.json")
    poses = PoseSet.read(poses_path)
    captures, unregistered = _match_captures(project, poses, poses_path, options)
    mask_path = project.path("inputs", "mask.png")
    missing = _read_mask(mask_path)
    for cap in captures:
        _check_size(cap.path, missing.shape)
    sun = solar_position(
        _capture_time(project, settings.site.capture_time_utc, poses),
        settings.site.lat_deg, settings.site.lon_deg, settings.site.height_m,
    )
    files = [project.settings_file, poses_path, mask_path, *(c.path for c in captures)]
    return SkyInputs(captures, unregistered, mask_path, missing, sun, files)


def _capture_files(project: Project) -> dict[str, Path]:
    folder = project.path("captures")
    files = sorted(p for p in folder.glob("*") if p.suffix.lower() in CAPTURE_SUFFIXES) if folder.is_dir() else []
    if not files:
        raise InputError(folder, f"no captures ({', '.join(CAPTURE_SUFFIXES)}) found")
    return {p.relative_to(project.root).as_posix(): p for p in files}


def _match_captures(
    project: Project, poses: PoseSet, poses_path: Path, options: CompleteSkyOptions
) -> tuple[list[Capture], list[str]]:
    files = _capture_files(project)
    by_image = poses.by_image()
    for n, pano in enumerate(poses.panoramas):
        if pano.image not in files:
            raise InputError(poses_path, f"{pano.image!r} is not in {project.path('captures')}", f"panoramas[{n}].image")
    unposed = [img for img in files if img not in by_image or not by_image[img].registered]
    if unposed and not options.skip_unregistered:
        raise InputError(
            poses_path,
            f"{len(unposed)} capture(s) have no pose: {', '.join(unposed[:5])}{' …' if len(unposed) > 5 else ''} "
            "(re-run `mrgrid reconstruct`, or pass --skip-unregistered to leave them out)",
        )
    captures, stems = [], set()
    for pano in poses.registered():
        stem = Path(pano.image).stem
        if stem in stems:
            raise InputError(files[pano.image], f"two captures share the name {stem!r}; outputs would collide")
        stems.add(stem)
        out = project.path("sky", "captures", f"{stem}.exr")
        captures.append(Capture(pano.image, files[pano.image], np.asarray(pano.rotation, float), out))
    if not captures:
        raise InputError(poses_path, "no registered panorama: nothing to complete")
    return captures, unposed


def _read_mask(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise InputError(path, "mask not found (white = occluded by the vehicle, same size as the captures)")
    try:
        with Image.open(path) as im:
            missing = np.asarray(im.convert("L")) > 127
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(path, f"not a readable image ({exc})") from None
    if missing.all():
        raise InputError(path, "the mask covers every pixel: no capture would show any sky")
    return missing


def _check_size(path: Path, shape: tuple[int, ...]) -> None:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            size = im.size
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(path, f"not a readable image ({exc})") from None
    if size != (shape[1], shape[0]):
        raise InputError(path, f"size {size[0]}×{size[1]} differs from inputs/mask.png {shape[1]}×{shape[0]}")
    if size[0] != 2 * size[1]:
        raise InputError(path, f"size {size[0]}×{size[1]} is not equirectangular (width = 2 × height)")


def _capture_time(project: Project, site_time: str | None, poses: PoseSet) -> datetime:
    if site_time is not None:
        try:
            return parse_time(site_time)
        except ValueError as exc:
            raise InputError(project.settings_file, str(exc), "site.capture_time_utc") from None
    times = [p.time_utc for p in poses.registered() if p.time_utc]
    if not times:
        raise InputError(
            project.settings_file,
            "no capture time (needed for the solar position); set it as ISO 8601 UTC, e.g. '2024-06-21T03:00:00Z'",
            "site.capture_time_utc",
        )
    try:
        parsed = sorted(parse_time(t) for t in times)
    except ValueError as exc:
        raise InputError(project.path("reconstruction", "poses.json"), str(exc), "panoramas[].time_utc") from None
    return parsed[len(parsed) // 2]


def read_capture(path: Path, saturation_code: int) -> tuple[np.ndarray, np.ndarray]:
    """(linear float32 RGB (H, W, 3), saturated (H, W) bool) of an 8-bit sRGB capture."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            if im.mode not in ("RGB", "RGBA", "L", "P"):
                raise InputError(path, f"expected 8-bit sRGB, got mode {im.mode}")
            codes = np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(path, f"not a readable image ({exc})") from None
    return decode_srgb8(codes), codes.max(axis=-1) >= saturation_code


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
        inputs = load_inputs(project, options)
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
    inputs = load_inputs(project, options)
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
