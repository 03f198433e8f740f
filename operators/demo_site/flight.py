"""The capture flight: true poses, GPS fixes with noise, timestamps, and the vehicle mask (no bpy).

Path: a closed loop for up to 12 captures, else a lawn-mower pattern of parallel east–west
lines over the grid area plus ``flight_margin_m``; captures are spread evenly along the
path with a little along- and cross-track jitter; the altitude varies smoothly around
``altitude_m`` by ± ``altitude_variation_m`` (for a 3D grid, ``levels_m``, round the levels'
middle, reaching ``altitude_variation_m`` beyond the lowest and highest). Each panorama's frame (``mrgrid.poses``)
has its image centre (pano +X) along the direction of travel, tilted by the vehicle's
small roll and pitch: ``world_from_pano = Rz(heading) · Ry(pitch) · Rx(roll)``.

GPS: true centre + N(0, σ_h) east/north + N(0, σ_v) up, converted from site ENU to
WGS84 latitude/longitude/ellipsoidal height by a PROJ pipeline (``cart`` +
``topocentric``), never by hand. Timestamps: the flight's middle is the capture time;
each fix is stamped with its distance along the path divided by the ground speed.

Vehicle: it hides everything above ``mask_elevation_deg`` in the panorama's own frame
plus four struts; the mask is the same pixels in every image (white = missing) and the
vehicle is painted into each capture after rendering (see ``paint_vehicle``).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta

import numpy as np

from mrgrid.conventions import equirect_dirs

from .options import DemoSiteOptions

#: Azimuths (pano frame, degrees from pano +X towards +Y) of the vehicle's four struts.
STRUT_AZIMUTHS_DEG = (45.0, 135.0, 225.0, 315.0)
#: Angular half-width of a strut, degrees, and the lowest elevation it reaches.
STRUT_HALF_WIDTH_DEG = 2.5
STRUT_LOW_DEG = 25.0


@dataclass(frozen=True)
class Flight:
    """The true and measured flight."""

    centres: np.ndarray
    """(n, 3) true camera centres, site ENU metres."""
    world_from_pano: np.ndarray
    """(n, 3, 3) true rotations (see ``mrgrid.poses``)."""
    times: tuple[datetime, ...]
    """UTC time of each capture."""
    gps_enu: np.ndarray
    """(n, 3) GPS fixes in site ENU (true centre + noise)."""
    gps_wgs84: np.ndarray
    """(n, 3) the same fixes as latitude°, longitude°, ellipsoidal height m."""


def _enu_pipeline(lat0: float, lon0: float, h0: float):
    from pyproj import Transformer

    return Transformer.from_pipeline(
        "+proj=pipeline +step +proj=axisswap +order=2,1 +step +proj=unitconvert +xy_in=deg +xy_out=rad "
        f"+step +proj=cart +ellps=WGS84 +step +proj=topocentric +ellps=WGS84 +lat_0={lat0!r} "
        f"+lon_0={lon0!r} +h_0={h0!r}"
    )


def wgs84_from_enu(enu: np.ndarray, lat0: float, lon0: float, h0: float) -> np.ndarray:
    """(n, 3) lat°, lon°, h (WGS84 ellipsoidal) of site-ENU points (n, 3) (PROJ)."""
    enu = np.atleast_2d(np.asarray(enu, float))
    lat, lon, h = _enu_pipeline(lat0, lon0, h0).transform(enu[:, 0], enu[:, 1], enu[:, 2], direction="INVERSE")
    return np.stack([lat, lon, h], -1)


def enu_from_wgs84(llh: np.ndarray, lat0: float, lon0: float, h0: float) -> np.ndarray:
    """(n, 3) site-ENU metres of WGS84 (lat°, lon°, h) points (PROJ)."""
    llh = np.atleast_2d(np.asarray(llh, float))
    e, n, u = _enu_pipeline(lat0, lon0, h0).transform(llh[:, 0], llh[:, 1], llh[:, 2])
    return np.stack([e, n, u], -1)


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def path_polyline(n: int, reach: float, rng: np.random.Generator) -> np.ndarray:
    """(k, 2) vertices of the flight path over the square ±``reach``."""
    if n <= 12:
        a = np.linspace(0, 2 * np.pi, 97) + rng.uniform(0, 2 * np.pi)
        r = reach * (0.85 + 0.1 * np.sin(2 * a + rng.uniform(0, 2 * np.pi)))
        return np.stack([r * np.cos(a), r * np.sin(a)], -1)
    rows = max(2, int(round(np.sqrt(n / 3.0))))
    ys = np.linspace(-reach, reach, rows)
    pts = []
    for k, y in enumerate(ys):
        xs = (-reach, reach) if k % 2 == 0 else (reach, -reach)
        pts += [(xs[0], y), (xs[1], y)]
    return np.array(pts, float)


def _resample(poly: np.ndarray, n: int, closed: bool, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    total = s[-1]
    step = total / (n if closed else n - 1)
    si = np.arange(n) * step + rng.uniform(-0.15, 0.15, n) * step
    si = np.clip(si, 0, total)
    if not closed:
        si[0], si[-1] = 0.0, total
    x = np.interp(si, s, poly[:, 0])
    y = np.interp(si, s, poly[:, 1])
    k = np.clip(np.searchsorted(s, si, side="right") - 1, 0, len(seg) - 1)
    tangent = (poly[k + 1] - poly[k]) / seg[k][:, None]
    return np.stack([x, y], -1), tangent, si


def make_flight(opts: DemoSiteOptions, capture_time: datetime) -> Flight:
    """The flight for ``opts`` (seeded by ``opts.seed``); ``capture_time`` is its middle."""
    rng = np.random.default_rng([opts.seed, 31])
    n = opts.n_captures
    reach = opts.area_m / 2 + opts.flight_margin_m
    closed = n <= 12
    poly = path_polyline(n, reach, rng)
    xy, tangent, s = _resample(poly, n, closed, rng)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], -1)
    xy = xy + normal * rng.normal(0, 3.0, (n, 1))
    total = s[-1] if s[-1] > 0 else 1.0
    phase = rng.uniform(0, 2 * np.pi)
    mid, amp = opts.flight_altitude
    z = mid + amp * (0.8 * np.sin(2 * np.pi * 1.5 * s / total + phase) + 0.2 * rng.uniform(-1, 1, n))
    centres = np.concatenate([xy, z[:, None]], -1)
    heading = np.arctan2(tangent[:, 1], tangent[:, 0]) + np.radians(rng.normal(0, 3.0, n))
    att = np.radians(opts.attitude_sigma_deg) * rng.normal(0, 1, (n, 2))
    rots = np.stack([rot_z(h) @ rot_y(p) @ rot_x(r) for h, (r, p) in zip(heading, att, strict=True)])
    t_mid = capture_time
    times = tuple(t_mid + timedelta(seconds=float((si - s[-1] / 2) / opts.speed_m_s)) for si in s)
    times = tuple(t.replace(microsecond=(t.microsecond // 1000) * 1000) for t in times)
    noise = np.concatenate([rng.normal(0, opts.gps_sigma_h_m, (n, 2)), rng.normal(0, opts.gps_sigma_v_m, (n, 1))], -1)
    gps_enu = centres + noise
    gps = wgs84_from_enu(gps_enu, opts.lat_deg, opts.lon_deg, opts.height_m)
    return Flight(centres, rots, times, gps_enu, gps)


# --------------------------------------------------------------------- vehicle
def _pano_angles(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    d = equirect_dirs(width, height)
    el = np.degrees(np.arcsin(np.clip(d[..., 2], -1, 1)))
    az = np.degrees(np.arctan2(d[..., 1], d[..., 0])) % 360.0
    return el, az


def vehicle_mask(width: int, height: int, mask_elevation_deg: float) -> np.ndarray:
    """(H, W) bool: True where the vehicle hides the view (pano frame, same for every capture)."""
    el, az = _pano_angles(width, height)
    mask = el > mask_elevation_deg
    for a in STRUT_AZIMUTHS_DEG:
        dist = np.abs((az - a + 180.0) % 360.0 - 180.0)
        mask |= (dist < STRUT_HALF_WIDTH_DEG) & (el > STRUT_LOW_DEG)
    return mask


def paint_vehicle(linear: np.ndarray, mask: np.ndarray, mask_elevation_deg: float) -> np.ndarray:
    """The capture (H, W, 3) linear with the vehicle painted over ``mask`` (deterministic)."""
    h, w = mask.shape
    el, az = _pano_angles(w, h)
    body = np.array([0.20, 0.20, 0.22]) * (0.55 + 0.45 * np.sin(np.radians(el)))[..., None]
    seams = (np.abs((az % 30.0) - 15.0) > 14.0) | (np.abs(el - (mask_elevation_deg + 8)) < 0.6)
    body = np.where(seams[..., None], body * 0.5, body)
    strut = el <= mask_elevation_deg
    body = np.where(strut[..., None], np.array([0.03, 0.03, 0.035]), body)
    out = np.array(linear, dtype=np.float32, copy=True)
    out[mask] = body[mask]
    return out
