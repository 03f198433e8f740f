"""Options of the demo-site generator: one dataclass, one preset per size, and their checks."""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from datetime import date
from enum import StrEnum
from pathlib import Path

from mrgrid.errors import InputError

#: HDRIs shipped inside bpy (``bpy/5.0/datafiles/studiolights/world``) with an outdoor sun.
OUTDOOR_HDRIS = ("city", "courtyard", "forest", "sunrise", "sunset")


class Size(StrEnum):
    """Named size of a demo site."""

    TINY = "tiny"
    """Tests and CI: ≤ 10 small captures, a 3 × 3 grid, generated in about a minute."""
    SMALL = "small"
    """The demo and the evaluation: 24 captures, a 5 × 5 grid."""
    PAPER = "paper"
    """The paper's experiment (§6): 174 captures, 400 m × 400 m at 20 m → 21 × 21 points."""


@dataclass(kw_only=True, frozen=True)
class DemoSiteOptions:
    """How to generate a synthetic heritage site (see ``docs/demo-site.md``)."""

    seed: int = 0
    """Seed of every random choice (terrain, layout, flight, noise, Cycles). Same seed → same site."""
    n_captures: int = 8
    """Number of aerial spherical captures (≥ 3)."""
    width: int = 512
    """Width of each equirectangular capture in pixels (height = width / 2)."""
    height: int = 256
    """Height of each equirectangular capture in pixels (must be width / 2)."""
    samples: int = 8
    """Cycles samples per pixel of the captures (denoised with OpenImageDenoise). The denoiser smooths away what
    too few samples leave of the ground's bump-mapped detail under the low sun, which a camera would record:
    on ``small``, a capture's ground at 8 spp differs from a 128-spp render by FLIP 0.070, at 32 spp by 0.044
    (docs/demo-site.md); ``small`` renders 32."""
    area_m: float = 80.0
    """Side of the square grid area in metres, centred on the site origin."""
    grid_spacing_m: float = 40.0
    """Grid spacing in metres: ``area_m / grid_spacing_m + 1`` points along each axis."""
    altitude_m: float = 50.0
    """Mean flight altitude above the site origin in metres (also the grid altitude)."""
    altitude_variation_m: float = 4.0
    """Amplitude of the flight's altitude variation in metres."""
    levels_m: tuple[float, ...] = ()
    """Heights of a 3D grid's levels above the site origin, metres, increasing (e.g. 40 60: the viewer
    blends the 8 views of a cell trilinearly, paper §8); the flight then climbs and descends through
    them (± altitude_variation_m beyond); empty = a 2D grid at altitude_m."""
    flight_margin_m: float = 20.0
    """How far the flight path reaches beyond the grid area on each side, metres."""
    speed_m_s: float = 4.0
    """Ground speed of the vehicle, for the capture timestamps (metres per second)."""
    attitude_sigma_deg: float = 2.0
    """Standard deviation of the vehicle's roll and pitch, degrees."""
    gps_sigma_h_m: float = 2.0
    """Standard deviation of the GPS error in east and north, metres."""
    gps_sigma_v_m: float = 3.0
    """Standard deviation of the GPS error in height, metres."""
    n_gcps: int = 5
    """Ground control points: flat survey targets on the ground (centre and corners of the flight footprint, then a ring), surveyed to ``gcp_sigma_m`` and clicked in the captures (inputs/gcp.csv, inputs/gcp_observations.csv); 0 = none."""
    gcp_marker_m: float = 2.5
    """Side of each square ground-control target (a 2 x 2 black-and-white checker) in metres."""
    gcp_sigma_m: float = 0.02
    """Standard deviation of the GCP survey (RTK GNSS) per axis, metres."""
    gcp_click_sigma_px: float = 0.5
    """Standard deviation of the operator's click on a target's centre, capture pixels per axis."""
    transient_vehicles: int = 0
    """Cars standing on the open ground of the flight's area, each at another place in every capture (the
    captures see them; the meshes, GCP clicks and truth/ do not): transient objects for resample's robust
    blending (paper §7.5); 0 = none."""
    live_objects: bool = True
    """Animated glTF live objects for the viewers (docs/live-objects.md): skinned walkers in the palace's
    courtyard and outside it and a hand cart, as ``inputs/live/*.glb`` and ``inputs/live/scene.json`` (package
    copies them into the dataset); the captures, the meshes and truth/ never see them."""
    mask_elevation_deg: float = 60.0
    """The vehicle hides everything above this elevation in the capture's frame (plus 4 struts)."""
    terrain_size_m: float = 700.0
    """Side of the square real-world terrain in metres (hills rise towards its edge)."""
    terrain_cell_m: float = 4.0
    """Spacing of the terrain heightfield's vertices in metres."""
    texture_size_m: float = 340.0
    """Side of the square covered by the detailed ground texture image, metres."""
    texture_px: int = 1024
    """Pixels along each side of the ground texture image."""
    n_trees: int = 220
    """Number of present-day trees."""
    palace_detail: float = 0.35
    """Tessellation of the virtual palace (1.0 = full size, several hundred thousand triangles)."""
    survey_keep: float = 0.3
    """Fraction of the true real-world triangles kept in the survey (MVS-like) mesh."""
    survey_noise_m: float = 0.05
    """Standard deviation of the survey mesh's vertex noise, metres."""
    lat_deg: float = 34.69
    """WGS84 latitude of the site origin (default Heijo Palace, Nara), degrees."""
    lon_deg: float = 135.80
    """WGS84 longitude of the site origin, degrees."""
    height_m: float = 100.0
    """WGS84 ellipsoidal height of the site origin (ground level), metres."""
    date: str = "2025-05-01"
    """Local calendar date (site's solar day) of the capture flight, YYYY-MM-DD."""
    afternoon: bool = False
    """Fly in the afternoon instead of the morning (the sun elevation is met twice a day)."""
    hdri: str = "sunrise"
    """Which HDRI bundled with bpy lights the site (its sun sets the capture time)."""
    auto_exposure: bool = True
    """Expose each capture, in whole stops, so that its sky does not clip (as a camera's auto exposure
    would), and record the stops in ``inputs/exposure.csv``; off = every capture at 0 stops (a bright
    sky clips at 1.0 and the pipeline sees less light than there was)."""
    exposure_percentile: float = 99.9
    """Auto exposure keeps this percentile of the sky's brightest channel below white (higher: darker captures,
    less of the bright sky around the sun clipped, coarser 8-bit codes on the ground; docs/evaluate.md has
    the measured trade-off)."""
    threads: int = 2
    """Cycles render threads (fixed, for reproducible renders)."""
    view_face_size: int = 64
    """Cube face size (texels) the project asks of resample and bake (project.json steps)."""
    bake_samples: int = 32
    """Cycles samples per pixel the project asks of the bake (project.json steps)."""

    # ----------------------------------------------------------------- derived
    @property
    def grid_levels(self) -> tuple[float, ...]:
        """The grid's levels: ``levels_m``, or ``altitude_m`` alone."""
        return tuple(float(v) for v in self.levels_m) or (float(self.altitude_m),)

    @property
    def flight_altitude(self) -> tuple[float, float]:
        """(middle, swing) of the flight's altitude, metres (``flight.make_flight``): ``altitude_m`` ±
        ``altitude_variation_m``; for a 3D grid round the levels' middle, the smooth part (0.8 of the
        swing) alone reaching ``altitude_variation_m`` beyond the lowest and highest level."""
        if not self.levels_m:
            return float(self.altitude_m), float(self.altitude_variation_m)
        lo, hi = min(self.grid_levels), max(self.grid_levels)
        return (lo + hi) / 2, ((hi - lo) / 2 + self.altitude_variation_m) / 0.8

    @property
    def grid_counts(self) -> int:
        """Grid points along each axis."""
        return int(math.floor(self.area_m / self.grid_spacing_m + 1e-9)) + 1

    def check(self, out_dir: str | Path | None = None) -> None:
        """Raise ``InputError`` naming the field for the first option that cannot work."""
        for problems in (self._capture_problems, self._site_problems):
            for field, message in problems():
                raise InputError(None if out_dir is None else str(out_dir), message, field)

    def _capture_problems(self):
        """(field, message) of bad capture and numeric options, lazily."""
        if self.n_captures < 3:
            yield "n_captures", f"at least 3 captures are needed for SfM, got {self.n_captures}"
        if self.width < 16 or self.height < 8 or self.width != 2 * self.height:
            yield "width", f"equirectangular captures are 2:1 (width = 2 × height), got {self.width}×{self.height}"
        if not 50.0 <= self.exposure_percentile <= 100.0:
            yield "exposure_percentile", f"expected 50 … 100, got {self.exposure_percentile!r}"
        for name in _POSITIVE:
            if not getattr(self, name) > 0:
                yield name, f"must be > 0, got {getattr(self, name)!r}"
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0:
                yield name, f"must be ≥ 0, got {getattr(self, name)!r}"

    def _site_problems(self):
        """(field, message) of bad site, flight and survey options, lazily."""
        if self.grid_spacing_m > self.area_m:
            yield "grid_spacing_m", f"spacing {self.grid_spacing_m} m exceeds the area {self.area_m} m"
        if not 0 < self.survey_keep <= 1:
            yield "survey_keep", f"must be in (0, 1], got {self.survey_keep}"
        if not 10 <= self.mask_elevation_deg < 90:
            yield "mask_elevation_deg", f"must be in [10, 90), got {self.mask_elevation_deg}"
        mid, swing = self.flight_altitude
        if mid - swing < 15:  # flight.make_flight's lowest
            yield "altitude_variation_m", "the vehicle would fly lower than 15 m above the origin"
        if self.levels_m and (len(self.levels_m) < 2 or any(b <= a for a, b in itertools.pairwise(self.levels_m))):
            yield "levels_m", f"a 3D grid needs at least two increasing levels, got {list(self.levels_m)}"
        reach = self.area_m / 2 + self.flight_margin_m
        if self.terrain_size_m / 2 < reach + 150 or self.texture_size_m / 2 < reach:
            yield "terrain_size_m", (f"terrain ({self.terrain_size_m} m) and texture ({self.texture_size_m} m) "
                                     f"must extend ≥150 m and ≥0 m beyond the flight (±{reach:g} m)")
        if self.terrain_size_m / self.terrain_cell_m > 2000:
            yield "terrain_cell_m", "more than 2000 × 2000 terrain cells"
        if self.hdri not in OUTDOOR_HDRIS:
            yield "hdri", f"unknown HDRI {self.hdri!r}; choose one of {', '.join(OUTDOOR_HDRIS)}"
        if abs(self.lat_deg) > 66 or abs(self.lon_deg) > 180:
            yield "lat_deg", f"the site must lie within ±66° latitude and ±180° longitude, got {self.lat_deg}, {self.lon_deg}"
        try:
            date.fromisoformat(self.date)
        except ValueError:
            yield "date", f"expected YYYY-MM-DD, got {self.date!r}"


_POSITIVE = ("samples", "area_m", "grid_spacing_m", "altitude_m", "speed_m_s", "terrain_size_m", "terrain_cell_m",
             "texture_size_m", "texture_px", "palace_detail", "threads", "view_face_size", "bake_samples",
             "gcp_marker_m")
_NON_NEGATIVE = ("altitude_variation_m", "flight_margin_m", "attitude_sigma_deg", "gps_sigma_h_m", "gps_sigma_v_m",
                 "survey_noise_m", "n_trees", "n_gcps", "gcp_sigma_m", "gcp_click_sigma_px", "transient_vehicles")


#: The three named sizes (override any field with ``dataclasses.replace``).
PRESETS: dict[Size, DemoSiteOptions] = {
    Size.TINY: DemoSiteOptions(),
    Size.SMALL: DemoSiteOptions(
        n_captures=24, width=1024, height=512, samples=32, area_m=160.0, grid_spacing_m=40.0,
        flight_margin_m=30.0, terrain_size_m=1000.0, terrain_cell_m=2.0, texture_size_m=440.0,
        texture_px=2048, n_trees=450, palace_detail=1.0, view_face_size=256, bake_samples=32,
    ),
    Size.PAPER: DemoSiteOptions(
        n_captures=174, width=2048, height=1024, samples=16, area_m=400.0, grid_spacing_m=20.0,
        flight_margin_m=40.0, altitude_variation_m=8.0, terrain_size_m=1400.0, terrain_cell_m=1.0,
        texture_size_m=800.0, texture_px=4096, n_trees=1200, palace_detail=1.0,
        view_face_size=512, bake_samples=64,
    ),
}


def preset(size: str | Size, **overrides) -> DemoSiteOptions:
    """The preset of ``size`` with ``overrides``; an unknown size is an ``InputError``."""
    try:
        key = Size(size)
    except ValueError:
        raise InputError(None, f"unknown size {size!r}; choose one of {', '.join(s.value for s in Size)}",
                         "size") from None
    return dataclasses.replace(PRESETS[key], **overrides)
