"""What ``complete-sky`` writes besides its state: the sky images and previews, and the completed sky pasted into every capture."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import atomic_path
from mrgrid.conventions import encode_srgb8
from mrgrid.conventions.colour import LUMA
from mrgrid.errors import InputError
from mrgrid.exr import exr_header, read_exr, write_exr
from mrgrid.progress import Progress
from operators.complete_sky.complete import CompletedSky, UnifiedSky
from operators.complete_sky.inputs import SkyInputs, read_capture
from operators.complete_sky.options import EXR_ATTR, CompleteSkyOptions
from operators.complete_sky.paste import extend_beyond_rim, paste_sky, paste_weight
from operators.complete_sky.sky_grid import SkyGrid


def capture_stats(path: Path, fp: str) -> dict[str, Any] | None:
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


def write_sky_images(sky_dir: Path, grid: SkyGrid, unified: UnifiedSky, done: CompletedSky) -> None:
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


def load_completed(path: Path, grid: SkyGrid) -> tuple[np.ndarray, np.ndarray]:
    ch = read_exr(path)
    rgb = np.stack([ch[n] for n in "RGB"], axis=-1)
    if rgb.shape[:2] != (grid.size, grid.size):
        raise InputError(path, f"size {rgb.shape[1]}×{rgb.shape[0]} but sky_size is {grid.size}")
    return extend_beyond_rim(grid, grid.from_image(rgb)), extend_beyond_rim(grid, grid.from_image(ch["model"]))


def paste_all(
    inputs: SkyInputs, options: CompleteSkyOptions, grid: SkyGrid, fp: str,
    sky_rgb: np.ndarray, sky_model: np.ndarray, progress: Progress, timings: dict[str, Any],
) -> list[dict[str, Any]]:
    h = inputs.missing.shape[0]
    weight = paste_weight(inputs.missing, math.radians(options.blend_width_deg) * h / math.pi)
    out, t_paste, n_pasted = [], 0.0, 0
    for cap in inputs.captures:
        stats = capture_stats(cap.output, fp)
        if stats is None:
            t0 = time.monotonic()
            rgb, _ = read_capture(cap.path, options.saturation_code, cap.stops)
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
