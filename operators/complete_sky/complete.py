"""Sky completion on arrays: unify the captures' sky (Eq. 1), fit the All Sky Model (Eq. 3–4),
fill and blend the hole (paste-back into the captures: ``operators.complete_sky.paste``).

Everything here works on linear float images and rotations; file I/O lives in
``operators.complete_sky``. Sky images follow ``mrgrid.conventions.skyimg`` (equisolid,
zenith at the centre, east right, north up; every pixel the same solid angle, so plain
means over pixels are solid-angle means). Only the pixels inside the sky disk are
stored, as flat arrays in ``SkyGrid.index`` order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mrgrid.conventions import sample_equirect
from mrgrid.conventions.colour import LUMA
from operators.complete_sky.allsky import (
    allsky_coefficients,
    relative_luminance_from_geometry,
    sky_geometry,
    sky_index_grid,
)
from operators.complete_sky.sky_grid import (
    ColourMode,
    FitObjective,
    SkyGrid,
    distance_outside,
    ramp,
)


@dataclass
class SkySamples:
    """One capture seen in the sky image."""

    rgb: np.ndarray
    """(N, 3) linear colour."""
    alpha: np.ndarray
    """(N,) 1 where the capture saw the sky there (outside its missing area), else 0."""
    saturated: np.ndarray
    """(N,) True where a saturated capture pixel contributed."""


def capture_to_sky(
    rgb: np.ndarray, missing: np.ndarray, saturated: np.ndarray, world_from_pano: np.ndarray, grid: SkyGrid
) -> SkySamples:
    """Map one aligned capture into the sky image (paper §4.2.1: rotate by R_iᵀ, then project).

    ``rgb`` (H, W, 3) linear; ``missing`` and ``saturated`` (H, W) bool. A sky pixel whose
    bilinear footprint touches a missing capture pixel gets alpha 0 (no vehicle colour
    bleeds in); one touching a saturated pixel is flagged saturated.
    """
    stack = np.concatenate(
        [np.asarray(rgb, np.float32), missing[..., None].astype(np.float32), saturated[..., None].astype(np.float32)],
        axis=-1,
    )
    dirs_in_pano = grid.dirs @ np.asarray(world_from_pano, float)  # rows: Rᵀ d
    s = sample_equirect(stack, dirs_in_pano)
    return SkySamples(rgb=s[:, :3], alpha=(s[:, 3] <= 1e-6).astype(np.float32), saturated=s[:, 4] > 1e-6)


@dataclass
class UnifiedSky:
    """v_uni of Eq. 1 over the image set."""

    rgb: np.ndarray
    """(N, 3) Σ α_i v_i / Σ α_i, 0 where undefined."""
    count: np.ndarray
    """(N,) Σ α_i, the number of captures that saw each pixel."""
    saturated: np.ndarray
    """(N,) True where any contributing capture pixel was saturated."""
    n_images: int
    """How many captures were unified."""

    @property
    def defined(self) -> np.ndarray:
        return self.count > 0


class SkyAccumulator:
    """Running sums of Eq. 1, one capture at a time (memory independent of the image count)."""

    def __init__(self, grid: SkyGrid):
        self.sum = np.zeros((grid.n, 3))
        self.count = np.zeros(grid.n)
        self.saturated = np.zeros(grid.n, bool)
        self.n_images = 0

    def add(self, s: SkySamples) -> None:
        self.sum += s.alpha[:, None] * s.rgb
        self.count += s.alpha
        self.saturated |= s.saturated & (s.alpha > 0)
        self.n_images += 1

    def result(self) -> UnifiedSky:
        rgb = self.sum / np.maximum(self.count, 1)[:, None]
        return UnifiedSky(rgb, self.count.copy(), self.saturated.copy(), self.n_images)


@dataclass
class ChannelFit:
    """The Si search on one quantity (luminance, or one colour channel)."""

    sky_indices: np.ndarray
    """The Si values tried."""
    objective: np.ndarray
    """The objective at each Si."""
    si: float
    """The chosen Si (argmin, or the fixed override)."""
    lz: float
    """Zenith value: mean of Lz_acq = La / L(Si) over the reference pixels (all of V, or the ring)."""


def search_sky_index(
    la: np.ndarray, geom: tuple[np.ndarray, np.ndarray, float], sky_indices: np.ndarray, objective: FitObjective
) -> np.ndarray:
    """The objective of Lz_acq = La / L(γ, Si) over V for every Si in ``sky_indices`` (Eq. 4)."""
    la = np.asarray(la, float)
    if la.size == 0:
        raise ValueError("no valid, unsaturated sky pixel to fit the sky model to")
    obj = np.empty(len(sky_indices))
    for k, si in enumerate(sky_indices):
        lz = la / relative_luminance_from_geometry(*geom, allsky_coefficients(si))
        var = float(lz.var())
        obj[k] = var if objective is FitObjective.VARIANCE else var / max(float(lz.mean()) ** 2, 1e-300)
    return obj


def zenith_value(la: np.ndarray, geom: tuple[np.ndarray, np.ndarray, float], si: float) -> float:
    """Lz = mean of La / L(γ, Si) (Eq. 3 averaged)."""
    return float(np.mean(np.asarray(la, float) / relative_luminance_from_geometry(*geom, allsky_coefficients(si))))


def fit_channel(
    la: np.ndarray, geom: tuple[np.ndarray, np.ndarray, float], la_ref: np.ndarray,
    geom_ref: tuple[np.ndarray, np.ndarray, float], sky_indices: np.ndarray, objective: FitObjective,
    fixed_si: float | None = None,
) -> ChannelFit:
    """Si_opt = argmin of the objective over V (``la``, ``geom``); Lz over the reference pixels.

    With ``fixed_si`` the search is still run and reported, but Si is the fixed value.
    """
    obj = search_sky_index(la, geom, sky_indices, objective)
    si = float(sky_indices[int(np.argmin(obj))]) if fixed_si is None else float(fixed_si)
    return ChannelFit(np.asarray(sky_indices), obj, si, zenith_value(la_ref, geom_ref, si))


@dataclass
class SkyFit:
    """The fitted sky model: per output channel (R, G, B) a Si and a zenith value."""

    luminance: ChannelFit
    """The fit on luminance (always done; reported as Si_opt in the luminance modes)."""
    channels: list[ChannelFit] | None
    """Per-channel fits (``PER_CHANNEL`` mode), else None."""
    chroma: np.ndarray
    """(3,) colour of the fill per unit luminance (luminance modes); ones in per-channel mode."""
    n_fit: int
    """|V| used for the Si search (after subsampling)."""
    n_ref: int
    """How many pixels gave Lz (and the chromaticity)."""
    zenith_from: str = "all valid pixels"
    """Which pixels gave Lz: ``ring`` (around the hole) or ``all valid pixels`` (the paper's L̄z)."""

    def rgb_zenith(self) -> np.ndarray:
        """(3,) zenith value of R, G, B."""
        if self.channels is not None:
            return np.array([c.lz for c in self.channels])
        return self.luminance.lz * self.chroma

    def model(self, dirs: np.ndarray, sun_dir: np.ndarray) -> np.ndarray:
        """(M, 3) model sky Lz · L(γ, Si) for ``dirs`` (M, 3)."""
        geom = sky_geometry(dirs, sun_dir)
        fits = self.channels or [self.luminance] * 3
        lz = self.rgb_zenith()
        cache: dict[float, np.ndarray] = {}
        out = np.empty((len(dirs), 3))
        for c, f in enumerate(fits):
            if f.si not in cache:
                cache[f.si] = relative_luminance_from_geometry(*geom, allsky_coefficients(f.si))
            out[:, c] = lz[c] * cache[f.si]
        return out


def fit_sky(
    rgb: np.ndarray,
    dirs: np.ndarray,
    sun_dir: np.ndarray,
    mode: ColourMode,
    objective: FitObjective,
    *,
    ref_rgb: np.ndarray | None = None,
    ref_dirs: np.ndarray | None = None,
    fixed_si: float | None = None,
    si_step: float = 0.1,
) -> SkyFit:
    """Fit the All Sky Model to the valid pixels ``rgb`` (M, 3) at ``dirs`` (M, 3).

    Si comes from all of them (Eq. 4). Lz and the fill's chromaticity come from the
    reference pixels ``ref_rgb``/``ref_dirs`` (the ring around the hole), or from all
    fitted pixels when those are None or empty (the paper's L̄z).
    """
    zenith_from = "ring"
    if ref_rgb is None or ref_dirs is None or len(ref_rgb) == 0:
        ref_rgb, ref_dirs, zenith_from = rgb, dirs, "all valid pixels"
    grid = sky_index_grid(si_step)
    geom, geom_ref = sky_geometry(dirs, sun_dir), sky_geometry(ref_dirs, sun_dir)
    y, y_ref = rgb @ LUMA, ref_rgb @ LUMA
    lum = fit_channel(y, geom, y_ref, geom_ref, grid, objective, fixed_si)
    channels = None
    chroma = np.ones(3)
    if mode is ColourMode.PER_CHANNEL:
        channels = [fit_channel(rgb[:, c], geom, ref_rgb[:, c], geom_ref, grid, objective, fixed_si) for c in range(3)]
    elif mode is ColourMode.LUMINANCE_RING:
        chroma = ref_rgb.sum(axis=0) / max(float(y_ref.sum()), 1e-30)
    else:
        chroma = rgb.sum(axis=0) / max(float(y.sum()), 1e-30)
    return SkyFit(lum, channels, chroma, int(len(y)), int(len(y_ref)), zenith_from)


@dataclass
class CompletedSky:
    """The completed sky image and where each part came from."""

    rgb: np.ndarray
    """(N, 3) linear colour, HDR."""
    model_weight: np.ndarray
    """(N,) share of the model in each pixel: 1 in the hole, 0 where only captures, between in the blend."""
    fit: SkyFit
    """The model that filled the hole."""
    stats: dict[str, float] = field(default_factory=dict)
    """Pixel shares (see ``complete_sky``)."""






def complete_sky(
    unified: UnifiedSky,
    grid: SkyGrid,
    sun_dir: np.ndarray,
    *,
    mode: ColourMode = ColourMode.LUMINANCE_RING,
    objective: FitObjective = FitObjective.VARIANCE,
    fixed_si: float | None = None,
    si_step: float = 0.1,
    gain: float = 1.0,
    blend_px: float = 8.0,
    saturation_excluded: bool = True,
    fit_max_pixels: int = 200_000,
    min_fit_elevation: float = 0.0,
    ring_px: float | None = 8.0,
) -> CompletedSky:
    """Fill what Eq. 1 leaves undefined with gain · Lz · L(γ, Si_opt) and alpha-blend the boundary.

    V = defined, unsaturated pixels at elevation ≥ ``min_fit_elevation``; Si is searched on
    V subsampled evenly to at most ``fit_max_pixels`` (equal solid angle per pixel keeps
    the mean). Lz and the chromaticity come from the pixels of V within ``ring_px`` of the
    hole (all of V when ``ring_px`` is None or the ring is empty: the paper's L̄z). The
    blend replaces captured pixels within ``blend_px`` of the hole by a linear ramp from
    the model (at the hole) to the captures.
    """
    hole = ~unified.defined
    valid = unified.defined & (grid.dirs[:, 2] >= math.sin(min_fit_elevation))
    if saturation_excluded:
        valid &= ~unified.saturated
    vidx = np.flatnonzero(valid)
    if vidx.size == 0:
        raise ValueError("no valid, unsaturated sky pixel to fit the sky model to")
    if vidx.size > fit_max_pixels:
        vidx = vidx[np.linspace(0, vidx.size - 1, fit_max_pixels).round().astype(int)]
    dist = distance_outside(grid, hole)
    ring = np.flatnonzero(valid & (dist <= ring_px)) if ring_px is not None else np.zeros(0, int)
    fit = fit_sky(
        unified.rgb[vidx], grid.dirs[vidx], sun_dir, mode, objective,
        ref_rgb=unified.rgb[ring], ref_dirs=grid.dirs[ring], fixed_si=fixed_si, si_step=si_step,
    )
    weight = np.where(hole, 1.0, ramp(dist, blend_px))
    rgb = unified.rgb.copy()
    need = weight > 0
    if need.any():
        model = gain * fit.model(grid.dirs[need], sun_dir)
        w = weight[need, None]
        rgb[need] = (1 - w) * unified.rgb[need] + w * model
    n = grid.n
    stats = {
        "sky_pixels": n,
        "captured_share": float(unified.defined.sum() / n),
        "model_share": float(hole.sum() / n),
        "blend_share": float(((weight > 0) & ~hole).sum() / n),
        "saturated_share": float(unified.saturated.sum() / n),
        "fit_pixels": int(vidx.size),
        "zenith_pixels": fit.n_ref,
    }
    return CompletedSky(rgb, weight, fit, stats)
