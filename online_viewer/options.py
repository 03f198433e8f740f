"""Options of the online viewer: one dataclass shared by the window, headless rendering and the bench.

The CLI derives its flags from the field docstrings (``mrgrid.options``), so
``mrgrid view``, ``mrgrid render`` and ``mrgrid bench viewer`` take the same flags.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

#: ``ViewerOptions.view_filter``'s choices.
VIEW_FILTERS = ("catmull-rom", "bilinear")


@dataclass(frozen=True, kw_only=True)
class ViewerOptions:
    """How the viewer blends, streams and draws (paper §5, §8; docs/viewer.md)."""

    width: int = 1280
    """Output width in pixels (the paper's Table II uses 1280 × 720)."""
    height: int = 720
    """Output height in pixels."""
    fov_y_deg: float = 60.0
    """Vertical field of view of the perspective view, degrees."""
    near_m: float = 0.5
    """Near clipping plane, metres."""
    far_m: float = 20000.0
    """Far clipping plane, metres (geometry beyond it is drawn as sky)."""
    variant: str = ""
    """View variant to show first (e.g. ``mr`` or ``real``); empty = the manifest's default."""
    visibility: bool = True
    """Per-pixel visibility test of each neighbour against its depth (off = plain Eq. 6 blend)."""
    rel_tol: float = 0.04
    """Relative depth tolerance of the visibility test: visible iff |d| ≤ D(d)·(1 + rel_tol) + abs_tol."""
    abs_tol: float = 0.25
    """Absolute depth tolerance of the visibility test, metres."""
    nearest_only: bool = False
    """Show only the nearest grid point's view (no blending)."""
    depth_prepass: bool = True
    """Draw the mesh's depth first so the blend runs once per pixel (pays off when the mesh has much overdraw)."""
    exact_srgb: bool = False
    """Blend in linear light with the exact sRGB curve (default: gamma 2.0, exact at grid points, faster)."""
    view_filter: str = "catmull-rom"
    """How a view's colour is read between its texels: ``catmull-rom`` (bicubic, 9 bilinear taps, sharper:
    the views' texels are about as large as the screen's pixels) or ``bilinear`` (1 tap, softer, cheaper on
    a software renderer); the depth is read bilinearly either way."""
    depth_range_m: tuple[float, ...] = (1.0, 4096.0)
    """Range (near, far) of the 8-bit logarithmic depth the viewer keeps beside each colour texel, metres."""
    gpu_slots: int = 0
    """Views resident on the GPU at once (0 = 16 for a 2D grid, 32 for a 3D grid)."""
    cache_mb: float = 256.0
    """Decoded views kept in memory (LRU), megabytes."""
    decode_threads: int = 0
    """Background threads (while streaming: decode processes) decoding point files ahead of the motion
    (0 = automatic: 1 on a machine with up to 4 cores, where a second one takes the drawing's CPU; else 2)."""
    lookahead_s: float = 1.5
    """How far ahead of the motion the viewer prefetches views, seconds."""
    uploads_per_frame: int = 1
    """Prefetched views uploaded to the GPU per frame (required views are always uploaded)."""
    wait_for_views: bool = True
    """Each frame waits until every neighbour is decoded and on the GPU (deterministic frames: render,
    tests); off: the render thread never waits, a view not yet resident is left out and faded in
    (online_viewer/residency.py). The window always streams (off)."""
    verify_checksums: bool = False
    """Check each point file's SHA-256 against the manifest before decoding it (a mismatch: the view is
    skipped with one warning, the other neighbours blended); its size is always checked. Off by default:
    ``mrgrid validate`` checks a dataset once, this costs one hash per file read."""
    fade_s: float = 0.25
    """Without wait_for_views: seconds over which a view that just became resident fades in."""
    live: bool = True
    """Draw the dataset's live objects (its ``live.json``, docs/live-objects.md) where it has them."""
    live_flat: bool = False
    """Draw live objects flat: their base colour lit by the probe's mean irradiance, no direction,
    sun or shadows (the evaluation's unlit baseline)."""
    live_shadow_px: int = 2048
    """Edge of the live objects' sun shadow maps, texels (the frustum fits round the objects)."""

    def checked(self) -> ViewerOptions:
        """``self`` after checking every field; raises ``ValueError`` naming the field."""
        def bad(field: str, why: str) -> None:
            raise ValueError(f"{field}: {why}, got {getattr(self, field)!r}")

        if self.width < 1 or self.height < 1:
            bad("width", "the output must be at least 1 × 1")
        if not 1.0 <= self.fov_y_deg <= 170.0:
            bad("fov_y_deg", "must lie in [1, 170] degrees")
        if not 0 < self.near_m < self.far_m:
            bad("near_m", "need 0 < near_m < far_m")
        if self.rel_tol < 0 or self.abs_tol < 0:
            bad("rel_tol", "tolerances must be ≥ 0")
        if len(self.depth_range_m) != 2 or not 0 < self.depth_range_m[0] < self.depth_range_m[1]:
            bad("depth_range_m", "expected two numbers 0 < near < far")
        if self.view_filter not in VIEW_FILTERS:
            bad("view_filter", f"expected one of {', '.join(VIEW_FILTERS)}")
        if self.gpu_slots < 0 or self.gpu_slots == 1:
            bad("gpu_slots", "must be 0 (automatic) or ≥ 2")
        if not 64 <= self.live_shadow_px <= 8192:
            bad("live_shadow_px", "must lie in [64, 8192]")
        if self.fade_s < 0:
            bad("fade_s", "must be ≥ 0 seconds")
        if self.cache_mb <= 0 or self.decode_threads < 0 or self.uploads_per_frame < 0:
            bad("cache_mb", "cache_mb > 0, decode_threads ≥ 0 and uploads_per_frame ≥ 0 are needed")
        return self

    @property
    def decode_workers(self) -> int:
        """``decode_threads`` with 0 resolved for this machine."""
        if self.decode_threads:
            return self.decode_threads
        return 1 if (os.cpu_count() or 1) <= 4 else 2
