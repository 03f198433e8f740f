"""What a demo site will be (``Plan``), fixed by its options and seed before anything is written."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import date

import numpy as np

from mrgrid.grid import GridSpec

from . import flight, gcp, sun, terrain, transients
from .options import DemoSiteOptions


@dataclass(frozen=True)
class Plan:
    """Every random choice of a site, drawn before anything is built."""

    options: DemoSiteOptions
    layout: terrain.SiteLayout
    sky: np.ndarray
    alignment: sun.SunAlignment
    flight: flight.Flight
    grid: GridSpec
    gcps: gcp.Gcps
    transients: np.ndarray
    """(n_captures, vehicles, 4): x, y, z, heading° of each transient vehicle in each capture (``transients``)."""

    @property
    def images(self) -> list[str]:
        return [f"inputs/captures/c{i:03d}.png" for i in range(self.options.n_captures)]


def make_plan(options: DemoSiteOptions) -> Plan:
    """The site's layout, aligned sky, flight and grid (pure; no files written)."""
    o = options
    reach = o.area_m / 2 + o.flight_margin_m
    layout = terrain.make_layout(o.seed, o.terrain_size_m, o.texture_size_m, reach, o.altitude_m, o.n_trees)
    hdri = sun.read_rgb_exr(sun.hdri_path(o.hdri))
    sky, alignment = sun.align_sky(hdri, o.hdri, date.fromisoformat(o.date), o.lat_deg, o.lon_deg, o.height_m,
                                   o.afternoon)
    fl = flight.make_flight(o, alignment.time_utc)
    grid = GridSpec.centred((o.area_m, o.area_m), o.grid_spacing_m, o.grid_levels)
    gcps = gcp.plan_gcps(o, layout, fl.centres)
    return Plan(o, layout, sky, alignment, fl, grid, gcps, transients.plan_transients(o, layout, gcps.true_enu))
