"""Options of step ``resample`` (``ResampleOptions``): the one object the CLI and ``mrgrid run`` set, passed unchanged to the GL session and renderer."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from operators.resample.captures import CaptureSource

STEP = "resample"


#: The most samples per texel axis that ``supersample`` = 0 chooses.
MAX_AUTO_SUPERSAMPLE = 4


class CaptureFilter(StrEnum):
    """How a capture's colour is read between its pixels (``ResampleOptions.capture_filter``)."""

    CATMULL_ROM = "catmull-rom"
    """Bicubic from the 4 × 4 pixels around (``mrgrid.conventions.filter_taps``), each channel clamped to
    the inner 2 × 2's range: sharper than bilinear, and no ringing beside the sun's disc."""
    BILINEAR = "bilinear"
    """The GL sampler's bilinear mix of the 2 × 2 pixels around."""


#: Options that change no output pixel (left out of the fingerprint).
NOT_IN_FINGERPRINT = ("points", "cache_cameras", "depth_prepass")


@dataclass(kw_only=True)
class ResampleOptions:
    """Options of ``mrgrid resample``."""

    face_size: int = 512
    """Cube face size S of every grid point's view, texels (the paper: 512)."""
    k_best: int = 16
    """Cameras blended per grid point: the k nearest to it (Buehler et al. 2001); bounds the work."""
    epsilon: float = 1e-3
    """ε of Eq. 5 in metres: weight = 1 / (penalty + ε); tiny = the nearest ray dominates."""
    blend_cameras: int = 6
    """Per texel, blend only this many visible cameras with the largest Eq. 5 weights, the last fading
    out (weights minus the first excluded one, as Buehler et al.'s k-best); 0 = all k_best (pure Eq. 5).
    More cameras average the captures' noise and 8-bit steps away, fewer keep far, coarse ones out:
    6 measured best on the demo sites (docs/resample.md)."""
    robust_tolerance: float = 0.35
    """Robust blending against transient objects (cars, people that moved between captures): per texel the
    listed cameras vote, and one whose colour differs from the majority's by more than this share of the
    brighter (any channel) is left out; 0 = off (every visible camera blended, as the paper's Eq. 5)."""
    robust_voters: int = 2
    """Cameras beyond ``blend_cameras`` (+ the one the fade uses) that take part in the robust vote, so that a
    camera left out is replaced; only with ``robust_tolerance`` > 0."""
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
    supersample: int = 0
    """Samples per face texel along each axis, their colours averaged (anti-aliasing: each sample has its own
    visibility, so no colour crosses an occlusion edge); depth and flags stay those of the texel's centre.
    0 = automatic: the captures' angular density over the faces' (width / (4 × face_size)), rounded down,
    1 … 4, so captures denser than the faces are read at their own resolution; 1 = off."""
    capture_filter: CaptureFilter = CaptureFilter.CATMULL_ROM
    """How a capture's colour is read between its pixels: ``catmull-rom`` (bicubic from the 4 × 4 pixels
    around, clamped to the inner 2 × 2's range: sharper, no ringing) or ``bilinear``."""
    capture_max_width: int | None = None
    """Captures are halved while wider than this, pixels; None = 4 × face_size × supersample (equirect
    pixels ≈ the samples' spacing)."""
    cache_cameras: int | None = None
    """Captures + depth maps kept on the GPU between grid points; None = 2 × k_best (bounds GPU memory)."""
    near_m: float = 0.2
    """Near plane of the face cameras, metres: geometry closer to a grid point or camera is clipped."""
    smooth_blend: bool = True
    """Fade out the last of the ``blend_cameras`` cameras (weights minus the first excluded one); off = a hard cut."""
    depth_prepass: bool = True
    """Shade each texel once (depth pre-pass) rather than every overlapping triangle; changes no pixel, only speed."""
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

    def supersample_for(self, capture_width: int) -> int:
        """The samples per texel axis used with captures ``capture_width`` pixels wide (``supersample``)."""
        if self.supersample > 0:
            return self.supersample
        auto = int(capture_width) // (4 * self.face_size)
        return max(1, min(MAX_AUTO_SUPERSAMPLE, auto, 8192 // self.face_size))

    def validate(self, grid: GridSpec | None = None) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("face_size", 4 <= self.face_size <= 8192, "expected 4 … 8192"),
            ("k_best", 1 <= self.k_best <= 64, "expected 1 … 64 (uniform arrays of k cameras per shader)"),
            ("blend_cameras", 0 <= self.blend_cameras <= 64, "expected 0 … 64"),
            ("robust_tolerance", 0 <= self.robust_tolerance < 10, "expected 0 (off) … 10"),
            ("robust_voters", 0 <= self.robust_voters <= 16, "expected 0 … 16"),
            ("epsilon", self.epsilon > 0 and np.isfinite(self.epsilon), "expected a positive number"),
            ("depth_size", 4 <= self.depth_size <= 8192, "expected 4 … 8192"),
            ("visibility_tolerance_m", self.visibility_tolerance_m >= 0, "expected ≥ 0"),
            ("visibility_tolerance_rel", 0 <= self.visibility_tolerance_rel < 1, "expected 0 … 1"),
            ("visibility_slope_texels", self.visibility_slope_texels >= 0, "expected ≥ 0"),
            ("supersample", 0 <= self.supersample <= 8 and self.face_size * max(self.supersample, 1) <= 8192,
             "expected 0 (automatic) … 8, and face_size × supersample ≤ 8192"),
            ("capture_filter", self.capture_filter in {f.value for f in CaptureFilter},
             f"expected one of {', '.join(f.value for f in CaptureFilter)}"),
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
