"""Benchmark of the sky completion on real HDR skies (``mrgrid bench sky``).

For each of the eight CC0 HDRIs shipped inside the bpy wheel (bpy is not imported),
the sky image is taken from the HDRI, a zenith cap of ``cap_deg`` is hidden (as the
vehicle hides it), and the cap is filled three ways:

* ``model``: this project's completion (All Sky Model fit on the visible sky, Eq. 3–4);
* ``mean_fill``: every hidden pixel gets the mean colour of the visible sky;
* ``telea``: OpenCV's Telea inpainting (``cv2.INPAINT_TELEA``) of the sky image.

E is the mean relative luminance error over the hidden pixels, mean |Ŷ − Y| / Y. There is
no capture time for these skies, so the sun is taken from the visible sky: the direction
of the brightest pixel after a 2-pixel Gaussian blur (the sun is never inside the cap
for the daylight skies at 30°; see docs/complete-sky.md).

With a demo project (``--project``), its completed sky (``sky/completed.exr``) is also
compared with ``truth/sky.exr`` after one global scale fitted where the captures saw the
sky unsaturated (captures are exposed, the truth is in radiance units).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from mrgrid.conventions import decode_srgb8, encode_srgb8, sample_equirect
from mrgrid.conventions.colour import LUMA
from mrgrid.errors import InputError
from operators.complete_sky.complete import UnifiedSky, complete_sky
from operators.complete_sky.paste import extend_beyond_rim
from operators.complete_sky.sky_grid import ColourMode, FitObjective, SkyGrid

#: The HDRIs shipped in bpy 5.0 (datafiles/studiolights/world).
SKY_NAMES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
#: Those whose upper hemisphere is open daylight sky (courtyard's zenith is a roof).
DAYLIGHT = ("city", "forest", "sunrise", "sunset")


def hdri_file(name: str) -> Path:
    """Path of a bpy-bundled HDRI (``operators.demo_site.sun.hdri_path``)."""
    from operators.demo_site.sun import hdri_path

    return hdri_path(name)


def relative_error(y_hat: np.ndarray, y: np.ndarray) -> float:
    """mean |ŷ − y| / y (y floored at 1e-8)."""
    return float(np.mean(np.abs(y_hat - y) / np.maximum(y, 1e-8)))


def chroma_error(rgb_hat: np.ndarray, rgb: np.ndarray) -> float:
    """Mean L1 distance between r, g, b chromaticities (rgb / (r + g + b))."""
    def chroma(x: np.ndarray) -> np.ndarray:
        return x / np.maximum(x.sum(axis=-1, keepdims=True), 1e-12)

    return float(np.mean(np.abs(chroma(rgb_hat) - chroma(rgb)).sum(axis=-1)))


def estimate_sun(grid: SkyGrid, rgb: np.ndarray) -> np.ndarray:
    """Unit ENU direction of the brightest pixel of a true HDR sky image after a 2-pixel Gaussian blur."""
    blurred = grid.from_image(ndimage.gaussian_filter(grid.to_image(rgb @ LUMA), 2.0))
    return grid.dirs[int(np.argmax(blurred))]


@dataclass
class Capture8:
    """What an 8-bit sRGB capture of a true HDR sky records (paper §4.2: linearised 8-bit pixels)."""

    codes: np.ndarray
    """(N, 3) uint8 sRGB codes of exposure × radiance."""
    exposure: float
    """Radiance → linear capture value."""
    saturated: np.ndarray
    """(N,) any channel at or above code 250."""

    @classmethod
    def expose(cls, rgb: np.ndarray, visible: np.ndarray, median_value: float = 0.25) -> Capture8:
        k = median_value / max(float(np.median(rgb[visible] @ LUMA)), 1e-12)
        codes = encode_srgb8(k * rgb)
        return cls(codes, k, codes.max(axis=-1) >= 250)

    def radiance(self) -> np.ndarray:
        """(N, 3) the radiance the capture gives back: linearised codes / exposure."""
        return decode_srgb8(self.codes).astype(float) / self.exposure


def telea_fill(grid: SkyGrid, cap: Capture8, hole: np.ndarray, radius: float = 5.0) -> np.ndarray | None:
    """(N, 3) radiance after OpenCV Telea inpainting of the 8-bit capture (its native use); None without cv2."""
    try:
        import cv2
    except ImportError:
        return None
    img = extend_beyond_rim(grid, cap.codes)
    mask = grid.to_image(hole.astype(np.uint8), fill=0)
    out = cv2.inpaint(np.ascontiguousarray(img), mask, radius, cv2.INPAINT_TELEA)
    return decode_srgb8(grid.from_image(out)).astype(float) / cap.exposure


def bench_one(
    sky_rgb: np.ndarray, grid: SkyGrid, cap_deg: float,
    mode: ColourMode = ColourMode.LUMINANCE_RING, objective: FitObjective = FitObjective.VARIANCE,
    ring_deg: float | None = 3.0,
) -> tuple[dict[str, float | None], dict[str, Any]]:
    """Errors of the three fills on one true sky image (N, 3), and details (Si, sun, colour errors)."""
    hole = grid.dirs[:, 2] >= math.cos(math.radians(cap_deg))
    visible = ~hole
    sun = estimate_sun(grid, sky_rgb)
    cap = Capture8.expose(sky_rgb, visible)
    seen = cap.radiance()
    unified = UnifiedSky(np.where(visible[:, None], seen, 0.0), visible.astype(float), cap.saturated & visible, 1)
    ring_px = None if ring_deg is None else math.radians(ring_deg) * grid.px_per_rad
    done = complete_sky(unified, grid, sun, mode=mode, objective=objective, blend_px=0.0, ring_px=ring_px)
    fills = {
        "model": done.rgb[hole],
        "mean_fill": np.broadcast_to(seen[visible].mean(axis=0), (int(hole.sum()), 3)),
    }
    telea = telea_fill(grid, cap, hole)
    if telea is not None:
        fills["telea"] = telea[hole]
    truth = sky_rgb[hole]
    y = truth @ LUMA
    errors: dict[str, float | None] = {"telea": None} | {k: relative_error(v @ LUMA, y) for k, v in fills.items()}
    details = {
        "si_opt": done.fit.luminance.si,
        "sun_elevation_deg": float(np.degrees(np.arcsin(sun[2]))),
        "saturated_share": float(cap.saturated[visible].mean()),
        "chroma_error": {k: chroma_error(v, truth) for k, v in fills.items()},
        "hidden_pixels": int(hole.sum()),
    }
    return {k: errors[k] for k in ("model", "mean_fill", "telea")}, details


def bench_skies(
    names: tuple[str, ...] = SKY_NAMES, cap_deg: float = 30.0, sky_size: int = 512,
    mode: ColourMode = ColourMode.LUMINANCE_RING, objective: FitObjective = FitObjective.VARIANCE,
    ring_deg: float | None = 3.0,
) -> dict[str, Any]:
    """``{"skies": {name: {"model", "mean_fill", "telea"}}, "details": …, "settings": …}``."""
    from mrgrid.exr import read_exr_rgb

    grid = SkyGrid.make(sky_size)
    skies, details = {}, {}
    for name in names:
        hdri = read_exr_rgb(hdri_file(name))
        sky = sample_equirect(np.maximum(hdri, 0.0), grid.dirs).astype(float)
        skies[name], details[name] = bench_one(sky, grid, cap_deg, mode, objective, ring_deg)
    wins = {n: e["model"] < min(v for k, v in e.items() if k != "model" and v is not None)
            for n, e in skies.items()}
    return {
        "skies": skies,
        "model_beats_baselines": wins,
        "daylight": [n for n in names if n in DAYLIGHT],
        "details": details,
        "settings": {"cap_deg": cap_deg, "sky_size": sky_size, "colour_mode": mode.value,
                     "fit_objective": objective.value, "zenith_ring_deg": ring_deg, "error": "mean |Y_fill - Y_true| / Y_true over the cap"},
    }


def bench_project(root: Path, saturated_level: float = 0.9) -> dict[str, Any]:
    """The demo project's completed sky vs its ``truth/sky.exr`` (see the module docstring).

    The exposure scale is the median truth/completed luminance ratio over the captured,
    unsaturated pixels (every channel below ``saturated_level`` in capture units).
    """
    from mrgrid.exr import read_exr, read_exr_rgb

    completed = root / "sky" / "completed.exr"
    ch = read_exr(completed)
    grid = SkyGrid.make(ch["R"].shape[0])
    rgb = np.stack([grid.from_image(ch[c]) for c in "RGB"], axis=-1).astype(float)
    model = grid.from_image(ch["model"])
    truth_file = root / "truth" / "sky.exr"
    truth = sample_equirect(read_exr_rgb(truth_file), grid.dirs).astype(float)
    captured, filled = (model <= 0) & (rgb.max(axis=1) < saturated_level), model >= 1
    if not captured.any():
        raise InputError(completed, "no captured, unsaturated sky pixel to fit the exposure scale to")
    y, yt = rgb @ LUMA, truth @ LUMA
    scale = float(np.median(yt[captured] / np.maximum(y[captured], 1e-12)))

    def errors(sel: np.ndarray) -> tuple[float | None, float | None]:
        if not sel.any():
            return None, None
        rel = np.abs(scale * y[sel] - yt[sel]) / np.maximum(yt[sel], 1e-8)
        return float(rel.mean()), float(np.median(rel))

    (cap_mean, cap_median), (model_mean, model_median) = errors(captured), errors(filled)
    return {
        "exposure_scale": scale,
        "captured_error": cap_mean, "captured_median_error": cap_median,
        "model_error": model_mean, "model_median_error": model_median,
        "model_bias": float(scale * y[filled].mean() / yt[filled].mean() - 1) if filled.any() else None,
        "captured_pixels": int(captured.sum()), "model_pixels": int(filled.sum()),
        "truth": str(truth_file),
    }


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``mrgrid bench sky``."""
    p.add_argument("--json", action="store_true", help="print the whole result as JSON on stdout")
    p.add_argument("--skies", nargs="+", choices=SKY_NAMES, default=list(SKY_NAMES), help="which skies (default: all eight)")
    p.add_argument("--cap-deg", type=float, default=30.0, help="zenith angle of the hidden cap, degrees (default: 30)")
    p.add_argument("--sky-size", type=int, default=512, help="side of the sky image, pixels (default: 512)")
    p.add_argument("--colour-mode", choices=[m.value for m in ColourMode], help="override the step's default")
    p.add_argument("--fit-objective", choices=[m.value for m in FitObjective], help="override the step's default")
    p.add_argument("--zenith-ring-deg", type=float, help="override the step's default (0 = the paper's mean over all of V)")
    p.add_argument("--project", type=Path, help="also compare a completed demo project with its truth/sky.exr")


def main(args: argparse.Namespace) -> int:
    """Handler of ``mrgrid bench sky``."""
    from operators.complete_sky.options import CompleteSkyOptions

    d = CompleteSkyOptions()
    ring = d.zenith_ring_deg if args.zenith_ring_deg is None else (args.zenith_ring_deg or None)
    result = bench_skies(
        tuple(args.skies), args.cap_deg, args.sky_size,
        ColourMode(args.colour_mode) if args.colour_mode else d.colour_mode,
        FitObjective(args.fit_objective) if args.fit_objective else d.fit_objective,
        ring,
    )
    if args.project is not None:
        result["demo"] = bench_project(args.project)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{'sky':<10} {'model':>8} {'mean_fill':>10} {'telea':>8}   (mean relative luminance error in the cap)")
    for name, e in result["skies"].items():
        telea = "n/a" if e["telea"] is None else f"{e['telea']:.3f}"
        mark = "" if result["model_beats_baselines"][name] else "   model does not win"
        print(f"{name:<10} {e['model']:>8.3f} {e['mean_fill']:>10.3f} {telea:>8}{mark}")
    if "demo" in result:
        demo = result["demo"]
        print(f"demo project vs truth/sky.exr: model-filled E {demo['model_error']:.3f} (median {demo['model_median_error']:.3f}), "
              f"captured E {demo['captured_error']:.3f} (median {demo['captured_median_error']:.3f})")
    return 0
