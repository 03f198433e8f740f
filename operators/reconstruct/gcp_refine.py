"""Sub-pixel GCP clicks: each click moved to its target's centre as the capture shows it (``refine_clicks``).

An operator's click is good to about half a pixel; the target itself says where its centre is.
A survey target (a checker, a cross, a disc) is **point-symmetric about its centre**, and so is
its image: a view of a small flat target is an affine map of it, and the pixels' footprint blurs
it symmetrically. The centre of a point-symmetric pattern against a uniform background is the
centroid of its contrast, so each click is refined to the centroid of |I − background| (linear
luminance) inside a disc a little larger than the target's projection, the background being the
median of a ring just outside it, recentred until it settles. It runs on a gnomonic patch about
the click's direction (the equirect's stretch near the poles taken out), sampled bilinearly at a
tenth of the target's half-width, and maps the centre back to equirect pixels.

The target's angular size comes from its width (``gcp_target_m``, the user's) and its distance:
the surveyed position against the camera centre in the GPS frame (a few metres off at most, a few
per cent of the distance). A refinement is refused, and the click kept, where the target shows
no contrast against its background (the disc's mean deviation under ``MIN_CONTRAST`` × the
ring's), where the vehicle mask reaches the disc or ring, or where the centre lies further than
``max_shift_px`` from the click; every refused click is named with why. A ground texture with a
bump of the target's size can pass for a target where none is seen; ``max_shift_px`` bounds what
that costs. Pure numpy + scipy (no bpy).

Measured on the tiny demo site (seed 0, 40 clicks of 2.5 m targets 1–2 px in half-width, against
the true projections; evaluation only): RMS error 0.61 px as clicked, 0.33 px refined
(docs/reconstruct.md, "Sub-pixel clicks", for what that does to the poses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrgrid.conventions import dirs_from_equirect_px, equirect_px_from_dirs, sample_equirect
from mrgrid.conventions.colour import LUMA, decode_srgb8

#: Disc radius in target half-widths.
DISC_HALF_WIDTHS = 1.45
#: The background ring: from the disc's edge + RING_GAP_PX to + RING_WIDTH_PX capture pixels.
RING_GAP_PX, RING_WIDTH_PX = 0.5, 2.0
#: Contrast needed: the disc's mean |I − background| over the ring's.
MIN_CONTRAST = 1.5
#: Recentring passes and the step (in capture pixels) below which it has settled.
MAX_PASSES, SETTLED_PX = 8, 0.01
#: Samples across the target's half-width.
SAMPLES_PER_HALF = 10


@dataclass(frozen=True)
class Refined:
    """One click's refinement."""

    image: str
    gcp: str
    clicked: tuple[float, float]
    """(x, y) as in the observations file."""
    refined: tuple[float, float]
    """(x, y) used: the target's centre, or the click where the refinement was refused."""
    shift_px: float
    """Angle between click and centre, in capture pixels (2π / width each); 0 where refused."""
    half_width_px: float
    """The target's projected half-width, capture pixels."""
    why_kept: str = ""
    """Why the click was kept as it is (empty when refined)."""


@dataclass
class RefineReport:
    """Every click's refinement."""

    target_m: float
    clicks: list[Refined] = field(default_factory=list)

    def to_dict(self) -> dict:
        moved = [c.shift_px for c in self.clicks if not c.why_kept]
        return {
            "target_m": self.target_m,
            "refined": len(moved),
            "kept": [{"image": Path(c.image).name, "gcp": c.gcp, "why": c.why_kept} for c in self.clicks if c.why_kept],
            "shift_px_median": float(np.median(moved)) if moved else None,
            "shift_px_max": float(np.max(moved)) if moved else None,
            "clicks": [{"image": Path(c.image).name, "gcp": c.gcp, "clicked": list(c.clicked),
                        "refined": [round(v, 4) for v in c.refined], "shift_px": round(c.shift_px, 4),
                        "half_width_px": round(c.half_width_px, 3)} for c in self.clicks],
        }


def luminance(rgb8: np.ndarray) -> np.ndarray:
    """(H, W) linear luminance of an 8-bit sRGB image."""
    return decode_srgb8(rgb8)[..., :3] @ LUMA


def refine_click(lum: np.ndarray, mask: np.ndarray | None, click: tuple[float, float], half_width_rad: float,
                 max_shift_px: float) -> tuple[tuple[float, float], float, str]:
    """(centre (x, y), shift in capture pixels, why the click was kept or ""), for one target.

    ``lum`` the capture's linear luminance (H, W), ``mask`` True where the vehicle hides the
    view (or None), ``half_width_rad`` the target's projected half-width in radians."""
    h, w = lum.shape
    native = 2 * math.pi / w
    d0 = dirs_from_equirect_px(np.asarray(click, float), w, h)
    side = np.cross(d0, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:  # looking straight up or down
        side = np.cross(d0, [1.0, 0.0, 0.0])
    u = side / np.linalg.norm(side)
    v = np.cross(d0, u)
    r_disc = DISC_HALF_WIDTHS * half_width_rad
    r_ring0, r_ring1 = r_disc + RING_GAP_PX * native, r_disc + (RING_GAP_PX + RING_WIDTH_PX) * native
    step = half_width_rad / SAMPLES_PER_HALF
    n = int(math.ceil((r_ring1 + max_shift_px * native) / step))
    g = np.arange(-n, n + 1) * step
    a, b = np.meshgrid(g, g, indexing="xy")

    dirs = d0 + a[..., None] * u + b[..., None] * v
    values = sample_equirect(lum, dirs)
    if mask is not None:
        hidden = sample_equirect(mask.astype(float), dirs) > 0
    limit = max_shift_px * native
    c = np.zeros(2)
    for _ in range(MAX_PASSES):
        r = np.hypot(a - c[0], b - c[1])
        disc, ring = r <= r_disc, (r >= r_ring0) & (r <= r_ring1)
        if mask is not None and hidden[disc | ring].any():
            return tuple(click), 0.0, "the vehicle mask reaches the target"
        bg = float(np.median(values[ring]))
        spread = float(np.mean(np.abs(values[ring] - bg))) + 1e-9
        weight = np.abs(values - bg) * disc
        if weight.sum() / disc.sum() < MIN_CONTRAST * spread:
            return tuple(click), 0.0, "no contrast against the background"
        new = np.array([(weight * a).sum(), (weight * b).sum()]) / weight.sum()
        moved = float(np.hypot(*(new - c)))
        c = new
        if float(np.hypot(*c)) > limit:
            return tuple(click), 0.0, f"the centre found is more than {limit / native:.2f} px from the click"
        if moved < SETTLED_PX * native:
            break
    centre = equirect_px_from_dirs(d0 + c[0] * u + c[1] * v, w, h)
    return (float(centre[0]), float(centre[1])), float(np.hypot(*c) / native), ""


def refine_clicks(root: Path, observations: list, ranges_m: dict[tuple[str, str], float], target_m: float,
                  mask: np.ndarray | None, max_shift_px: float) -> RefineReport:
    """Each observation (``gcp.GcpObservation``) refined in its capture under ``root``;
    ``ranges_m[(image, gcp)]`` the distance camera → target in metres (missing: the click is kept)."""
    from mrgrid.images import read_rgb8

    report = RefineReport(target_m)
    image, lum = None, None
    for o in sorted(observations, key=lambda o: o.image):  # one capture in memory at a time
        key = (o.image, o.gcp)
        rng = ranges_m.get(key)
        if rng is None or not rng > 0:
            report.clicks.append(Refined(o.image, o.gcp, (o.x_px, o.y_px), (o.x_px, o.y_px), 0.0, 0.0,
                                         "no distance to the target (its panorama did not register)"))
            continue
        if o.image != image:
            image, lum = o.image, luminance(read_rgb8(root / o.image))
        half = math.atan2(target_m / 2, rng)
        centre, shift, why = refine_click(lum, mask, (o.x_px, o.y_px), half, max_shift_px)
        report.clicks.append(Refined(o.image, o.gcp, (o.x_px, o.y_px), centre, shift,
                                     half / (2 * math.pi / lum.shape[1]), why))
    return report
