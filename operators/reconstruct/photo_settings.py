"""The photometric refinement's settings (``PhotoAlignSettings``; ``ReconstructOptions.photo_*`` map onto it)
and a capture's rays to the GCPs (``Anchor``); the method is ``photo.py``'s docstring."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PhotoAlignSettings:
    """How the photometric refinement samples and solves (``ReconstructOptions.photo_*`` map onto it)."""

    pixel_stride: int | None = None
    """Every how many capture pixels (both axes) a ray is cast to find surface points; None = width / 512,
    at least 2."""
    subpixel_jitter: bool = True
    """Cast each ray through a random point of its pixel (a fixed seed) rather than its centre: a point found at
    a pixel centre reads that pixel exactly in the capture that found it, and anything that moves it off the
    centre averages neighbours and lowers the cost, so the start is a cusp the fit is pushed away from."""
    max_points: int = 40000
    """At most this many surface points (the most textured are kept)."""
    texture_share: float = 0.4
    """The share of the hits with the strongest image gradient kept as points."""
    min_gradient: float = 1 / 255
    """A hit is textured only where the encoded luminance changes by more than this a pixel (one 8-bit step)."""
    max_range_m: float = 400.0
    """Points farther than this from the capture that found them are not used (grazing, coarse)."""
    silhouette_deg: float = 0.53
    """After the fit, the centres are fitted again with the rotations held (``centre_rounds``), each capture
    without the points that lie at a silhouette in its view: where a ray this far beside it meets the mesh at
    another depth (``photo_sampling.near_depth_edge``). Silhouettes carry the rotations but shrink the layout
    of the centres (module docstring, 5); 0 = no second pass."""
    centre_rounds: int = 8
    """Alternations of (point colours, centre fits) in that second pass, at full resolution."""
    fit_rotation: bool = True
    """Fit each capture's rotation (False: only its centre; the second pass sets it)."""
    max_incidence_deg: float = 80.0
    """A capture sees a point only where its ray is within this of the surface normal."""
    blur_px: tuple[float, ...] = (1.5, 0.75, 0.0)
    """The coarse-to-fine levels: Gaussian blur σ of the captures in pixels."""
    rounds: int = 3
    """Alternations of (point colours, pose fits) per level."""
    cycles: int = 3
    """Times the poses are fitted and the centres turned with the rotations' shared part (later ones at full
    resolution only; the third costs 4–5 s on tiny and lowered the ten seeds' worst rotation: docs/reconstruct.md)."""
    max_iterations: int = 6
    """Gauss-Newton iterations of each pose fit."""
    loss_scale: float = 0.02
    """Soft-L1 scale of a colour residual (encoded luminance, 0–1)."""
    prior_rotation_deg: float = 0.5
    """σ of the prior that holds each rotation near its start."""
    fit_height: bool = True
    """Fit each capture's height with its rotation (step 5 of the module docstring)."""
    fit_position: bool = True
    """Fit each capture's whole centre with its rotation (its height included, whatever ``fit_height``), relative to
    the others (step 5 of the module docstring)."""
    highpass_px: float = 1.0
    """The fit compares the captures' texture: each encoded capture less its Gaussian blur of this σ in pixels (0 =
    the colours themselves). What varies smoothly from capture to capture (a glossy ground's sheen towards a low
    sun, exposure) then does not pull the poses; it is what lets the centres be fitted (docs/reconstruct.md)."""
    prior_height_m: float = 1.0
    """σ of the prior that holds each height (and horizontal position) near its start."""
    max_turn_deg: float = 1.0
    """A capture turned further than this means the refinement matched something wrongly (the GCP and mesh fits
    leave tenths of a degree): nothing is kept, and the report names the capture."""
    min_points: int = 200
    """Fewer surface points seen by 2 captures than this: nothing is refined (a capture needs a tenth of it)."""
    gcp_weight: float = 100.0
    """How much each capture's GCP rays (``Anchor``) weigh in its fit, against the colours: 1 = a ray's miss over
    its σ counts as much as one colour residual of the capture's robust σ; 0 = the GCPs are not used. The colour
    residuals are far from independent (blur, the high-pass, neighbouring points), so 100: on `small` the centres
    0.164 → 0.142 m, on ten tiny seeds 0.135 → 0.132 m median; 1000 lets the clicks' noise in (0.27 m)."""

    def parameters(self) -> int:
        """Per capture: a rotation vector, then its height (4) or its centre's move (6) when fitted."""
        return 6 if self.fit_position else 4 if self.fit_height else 3


@dataclass(frozen=True)
class Anchor:
    """One capture's rays to the surveyed GCPs it sees, which hold its pose in the fit (step 5 of the module
    docstring): without them nothing fixes the centres' common scale, and the colours drift it."""

    points: np.ndarray
    """(k, 3) the GCPs' surveyed positions, in the mesh's frame."""
    dirs: np.ndarray
    """(k, 3) the clicked rays, unit vectors in the panorama's frame."""
    sigma_rad: np.ndarray
    """(k,) each ray's angular σ: the clicks' and the survey's at the GCP's range."""
