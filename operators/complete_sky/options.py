"""Options of step ``complete-sky`` (``CompleteSkyOptions``) and its file names."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrgrid.errors import InputError
from operators.complete_sky.sky_grid import ColourMode, FitObjective

STEP = "complete-sky"
#: EXR header attribute holding a pasted capture's fingerprint and statistics.
EXR_ATTR = "mrgrid_complete_sky"
STATE_FILE = "completion.json"
#: The sun estimate, beside the sky images (``operators.complete_sky.sun``).
SUN_FILE = "sun.json"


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
    estimate_sun: bool = True
    """Estimate the sun's irradiance and colour from the captures' shadows on the real mesh (``sky/sun.json``;
    the bake's sun lamp unless the artist overrides it)."""
    sun_samples: int = 20_000
    """Capture pixels cast onto the mesh per capture for the sun estimate."""
    sun_pair_radius_m: float = 3.0
    """A shadowed point is compared with lit points of the same capture within this distance, metres."""
    sun_margin_deg: float = 1.0
    """Points whose sun rays within this angle of the sun disagree (penumbra, mesh error) are left out, degrees."""
    sun_margin_px: float = 1.0
    """Points within this many capture pixels (their width on the surface) of a shadow edge are left out: a
    pixel's colour mixes its neighbours' (footprint, pixel filter, denoiser), so one next to the edge reads as a
    weaker sun (0 = the point's own sun rays alone; docs/complete-sky.md has the measurement)."""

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
            ("sun_samples", self.sun_samples >= 100, "expected at least 100"),
            ("sun_pair_radius_m", 0 < self.sun_pair_radius_m <= 100, "expected 0 < metres ≤ 100"),
            ("sun_margin_deg", 0 <= self.sun_margin_deg <= 10, "expected 0 … 10"),
            ("sun_margin_px", 0 <= self.sun_margin_px <= 10, "expected 0 … 10"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")
