"""Aligning a bundled HDRI's sun with the solar position at the site (pvlib; no bpy).

1. The HDRI's sun is the luminance-weighted mean direction of its brightest texels
   (luminance ≥ 25 % of the peak), in the world equirect convention of
   ``mrgrid.conventions`` (the HDRI used unrotated as Blender's Environment Texture).
2. On the chosen local date, the capture time is the instant at which pvlib's apparent
   solar elevation (NREL SPA, the same as ``mrgrid.solar``) equals the HDRI sun's
   elevation — in the morning, or in the afternoon on request.
3. The sky is rotated about +Z by a whole number of texel columns so that its sun's
   azimuth matches pvlib's at that time (residual ≤ half a column, 0.18° at 1024 px).
   A column roll is an exact rotation of an equirect image, so ``truth/sky.exr`` is the
   world exactly as Cycles sees it, and no resampling blurs the sun.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta
from pathlib import Path

import numpy as np

from mrgrid.conventions import equirect_dirs, equirect_pixel_solid_angle
from mrgrid.conventions.colour import LUMA
from mrgrid.errors import InputError

#: Horizontal irradiance that the sky is scaled to (a white Lambertian floor then reads E/π).
TARGET_IRRADIANCE = 4.0


def hdri_path(name: str) -> Path:
    """Path of ``<name>.exr`` in the studio-light HDRIs shipped inside the bpy wheel (bpy not imported)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise InputError(None, "the bpy module (Blender 5.0) is needed for its bundled HDRIs", "hdri")
    for root in spec.submodule_search_locations:
        for p in sorted(Path(root).glob("*/datafiles/studiolights/world")):
            if (p / f"{name}.exr").is_file():
                return p / f"{name}.exr"
    raise InputError(None, f"HDRI {name!r} not found in the bpy wheel's studiolights", "hdri")


def read_rgb_exr(path: str | Path) -> np.ndarray:
    """(H, W, 3) float32 linear RGB of an EXR (row 0 = top)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        ch = f.channels()
        if "RGB" in ch:
            a = ch["RGB"].pixels
        elif "RGBA" in ch:
            a = ch["RGBA"].pixels[..., :3]
        else:
            a = np.stack([ch[k].pixels for k in ("R", "G", "B")], -1)
    return np.ascontiguousarray(a, dtype=np.float32)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB."""
    return np.asarray(rgb, float) @ LUMA


def sun_direction(sky: np.ndarray, threshold: float = 0.25) -> np.ndarray:
    """Unit ENU direction of the sun in an equirect sky (H, W, 3): weighted mean of its brightest texels."""
    h, w = sky.shape[:2]
    lum = luminance(sky)
    dirs = equirect_dirs(w, h)
    solid = np.cos(np.pi / 2 - np.pi * (np.arange(h) + 0.5) / h)[:, None]  # ∝ texel solid angle
    sel = lum >= threshold * lum.max()
    wts = (lum * solid)[sel]
    d = (dirs[sel] * wts[:, None]).sum(0)
    return d / np.linalg.norm(d)


def elevation_azimuth(d: np.ndarray) -> tuple[float, float]:
    """(elevation, azimuth clockwise from north) in radians of an ENU direction."""
    d = np.asarray(d, float)
    return float(np.arctan2(d[2], np.hypot(d[0], d[1]))), float(np.mod(np.arctan2(d[0], d[1]), 2 * np.pi))


def sun_irradiance_rgb(sky: np.ndarray, threshold: float = 0.25) -> np.ndarray:
    """Irradiance normal to the sun of an equirect sky (linear RGB, world convention), per
    channel: the solid-angle integral over the sun's disc (texels whose mean RGB is ≥
    ``threshold`` × the brightest). The true sun a bake's sun lamp stands in for (the
    evaluation compares complete-sky's estimate with it; nothing in the pipeline reads it)."""
    rgb = np.asarray(sky, np.float64)[..., :3]
    lum = rgb.mean(-1)
    h, w = lum.shape
    d_omega = equirect_pixel_solid_angle(w, h)
    disc = lum >= threshold * lum.max()
    return (rgb * d_omega[..., None])[disc].sum(0)


def sun_irradiance(sky: np.ndarray, threshold: float = 0.25) -> float:
    """The mean over the channels of ``sun_irradiance_rgb``."""
    return float(sun_irradiance_rgb(sky, threshold).mean())


def horizontal_irradiance(sky: np.ndarray) -> float:
    """∫ L cos θ dω over the upper hemisphere of an equirect sky's luminance."""
    h, w = sky.shape[:2]
    theta = np.pi * (np.arange(h) + 0.5) / h
    d_omega = (2 * np.pi / w) * (np.pi / h) * np.sin(theta)
    cos_t = np.cos(theta)
    up = cos_t > 0
    lum = luminance(sky)
    return float((lum[up] * (cos_t[up] * d_omega[up])[:, None]).sum())


def _apparent_elevation(times: list[datetime], lat: float, lon: float, height: float) -> np.ndarray:
    import pandas as pd
    import pvlib

    idx = pd.DatetimeIndex([pd.Timestamp(t) for t in times])
    sp = pvlib.solarposition.get_solarposition(idx, lat, lon, altitude=height)
    return np.radians(sp["apparent_elevation"].to_numpy())


def time_for_elevation(target: float, day: date, lat: float, lon: float, height: float = 0.0,
                       afternoon: bool = False) -> datetime:
    """The UTC instant (whole seconds) on local solar ``day`` when the apparent solar elevation is ``target`` rad."""
    start = datetime(day.year, day.month, day.day, tzinfo=UTC) - timedelta(hours=lon / 15.0)
    times = [start + timedelta(minutes=2 * k) for k in range(721)]
    el = _apparent_elevation(times, lat, lon, height)
    noon = int(np.argmax(el))
    if el[noon] < target:
        raise InputError(None, f"the sun never reaches {np.degrees(target):.1f}° on {day} at "
                         f"{lat:.2f}, {lon:.2f} (max {np.degrees(el[noon]):.1f}°); choose another date", "date")
    seg = np.arange(noon, len(el)) if afternoon else np.arange(0, noon + 1)
    above = el[seg] >= target
    k = int(np.argmax(~above)) if afternoon else int(np.argmax(above))
    i1 = seg[k]
    i0 = i1 - 1
    lo, hi = times[i0], times[i1]
    for _ in range(20):  # bisection on whole seconds
        if (hi - lo) <= timedelta(seconds=1):
            break
        mid = lo + (hi - lo) / 2
        mid = mid.replace(microsecond=0)
        e = _apparent_elevation([mid], lat, lon, height)[0]
        rising = not afternoon
        if (e < target) == rising:
            lo = mid
        else:
            hi = mid
    e_lo, e_hi = _apparent_elevation([lo, hi], lat, lon, height)
    return lo if abs(e_lo - target) <= abs(e_hi - target) else hi


@dataclass(frozen=True)
class SunAlignment:
    """How the HDRI was matched to the sun at the site."""

    hdri: str
    roll_px: int
    """Columns the HDRI is rolled by (``np.roll(hdri, roll_px, axis=1)``)."""
    rotation_z: float
    """Equivalent rotation of the world about +Z, radians (counter-clockwise from above)."""
    strength: float
    """Factor the HDRI is multiplied by (horizontal irradiance → ``TARGET_IRRADIANCE``)."""
    time_utc: datetime
    hdri_sun: tuple[float, float]
    """(elevation, azimuth) of the unrotated HDRI's sun, radians."""
    sky_sun: tuple[float, float]
    """(elevation, azimuth) of the rotated sky's sun, radians."""
    solar: tuple[float, float]
    """(apparent elevation, azimuth) from pvlib at ``time_utc``, radians."""

    def to_dict(self) -> dict:
        deg = np.degrees
        return {
            "hdri": self.hdri,
            "roll_px": self.roll_px,
            "world_rotation_z_deg": float(deg(self.rotation_z)),
            "strength": self.strength,
            "target_horizontal_irradiance": TARGET_IRRADIANCE,
            "capture_time_utc": iso_utc(self.time_utc),
            "hdri_sun_elevation_deg": float(deg(self.hdri_sun[0])),
            "hdri_sun_azimuth_deg": float(deg(self.hdri_sun[1])),
            "sky_sun_elevation_deg": float(deg(self.sky_sun[0])),
            "sky_sun_azimuth_deg": float(deg(self.sky_sun[1])),
            "solar_apparent_elevation_deg": float(deg(self.solar[0])),
            "solar_azimuth_deg": float(deg(self.solar[1])),
            "elevation_error_deg": float(deg(self.sky_sun[0] - self.solar[0])),
            "azimuth_error_deg": float(deg(_wrap(self.sky_sun[1] - self.solar[1]))),
            "method": "HDRI sun = luminance-weighted mean of texels ≥ 25 % of the peak; time = pvlib "
                      "apparent elevation match (bisection to 1 s); azimuth by a whole-column roll",
        }


def iso_utc(t: datetime) -> str:
    return t.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S") + (f".{t.microsecond // 1000:03d}Z" if t.microsecond else "Z")


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def align_sky(hdri: np.ndarray, name: str, day: date, lat: float, lon: float, height: float,
              afternoon: bool = False) -> tuple[np.ndarray, SunAlignment]:
    """The rotated, scaled sky (H, W, 3) float32 and how it was aligned."""
    from mrgrid.solar import solar_position

    h, w = hdri.shape[:2]
    el_h, az_h = elevation_azimuth(sun_direction(hdri))
    t = time_for_elevation(el_h, day, lat, lon, height, afternoon)
    sp = solar_position(t, lat, lon, height)
    roll = int(np.round(_wrap(sp.azimuth - az_h) / (2 * np.pi) * w)) % w
    strength = TARGET_IRRADIANCE / horizontal_irradiance(hdri)
    sky = (np.roll(hdri, roll, axis=1) * np.float32(strength)).astype(np.float32)
    el_s, az_s = elevation_azimuth(sun_direction(sky))
    return sky, SunAlignment(
        hdri=name, roll_px=roll, rotation_z=_wrap(-2 * np.pi * roll / w), strength=float(strength),
        time_utc=t, hdri_sun=(el_h, az_h), sky_sun=(el_s, az_s), solar=(sp.elevation, sp.azimuth),
    )
