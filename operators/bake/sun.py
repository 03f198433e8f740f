"""The sun lamp a bake adds when it sets the scene up from the template (``resolve_sun``): the artist's ``sun_strength`` / ``sun_colour``, else the one complete-sky estimated from the captures (``sky/sun.json``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrgrid.jsonio import read_json
from mrgrid.project import Project
from operators.bake.options import BakeOptions


@dataclass(frozen=True)
class SunLamp:
    """The sun lamp a bake set up from the template adds (``resolve_sun``)."""

    strength: float
    """Blender sun strength (irradiance); 0 = no sun."""
    colour: tuple[float, float, float]
    """Linear RGB."""
    direction: tuple[float, float, float] | None
    """Unit ENU vector towards the sun from the estimate; None = the solar position at the capture time."""
    source: str
    """Where it came from, for the report."""


def resolve_sun(project: Project, options: BakeOptions) -> SunLamp:
    """The sun of ``options``: the artist's strength and colour where set, else ``sky/sun.json``'s estimate."""
    path = project.path("sky", "sun.json")
    est = read_json(path) if path.is_file() else None
    has = bool(est and est.get("irradiance_rgb"))
    colour = tuple(options.sun_colour) if options.sun_colour else tuple(est["colour"]) if has else (1.0, 1.0, 1.0)
    direction = tuple(est["direction"]) if est and est.get("direction") else None
    if options.sun_strength is not None:
        src = "none (sun_strength 0)" if options.sun_strength == 0 else "sun_strength option"
        return SunLamp(float(options.sun_strength), colour, direction, src)
    if not has:
        why = "no sky/sun.json (run complete-sky)" if est is None else est.get("note") or "no estimate"
        return SunLamp(0.0, colour, direction, f"none: {why}")
    return SunLamp(float(est["strength"]), colour, direction, f"estimated from the captures ({path})")


def solar_direction(project: Project) -> np.ndarray | None:
    """Unit ENU vector towards the sun at the capture time, or None (no time, or pvlib missing)."""
    s = project.load().site
    if not s.capture_time_utc:
        return None
    try:
        from mrgrid.solar import parse_time, solar_position

        sp = solar_position(parse_time(s.capture_time_utc), s.lat_deg, s.lon_deg, s.height_m)
    except ImportError:
        return None
    return sp.direction if sp.elevation > 0 else None
