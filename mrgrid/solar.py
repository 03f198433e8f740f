"""Solar position from the capture time and the site's latitude/longitude (pvlib, NREL SPA).

The sun is returned as a unit vector in the site ENU frame (+X east, +Y north, +Z up)
together with its elevation and azimuth (clockwise from north), using pvlib's
apparent (refraction-corrected) elevation: the sun where the camera saw it.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np


@dataclass(frozen=True)
class SolarPosition:
    """Where the sun was, seen from the site."""

    time_utc: str
    """The instant, ISO 8601 UTC."""
    elevation: float
    """Apparent solar elevation, radians (negative below the horizon)."""
    azimuth: float
    """Solar azimuth, radians clockwise from north."""

    @property
    def direction(self) -> np.ndarray:
        """Unit vector towards the sun in ENU."""
        ce = np.cos(self.elevation)
        return np.array([ce * np.sin(self.azimuth), ce * np.cos(self.azimuth), np.sin(self.elevation)])

    def to_dict(self) -> dict[str, object]:
        return {
            "time_utc": self.time_utc,
            "elevation_deg": float(np.degrees(self.elevation)),
            "azimuth_deg": float(np.degrees(self.azimuth)),
            "direction_enu": [float(x) for x in self.direction],
            "library": _library_version(),
        }


def parse_time(text: str) -> datetime:
    """An ISO 8601 time with a time zone (``Z`` or ``±hh:mm``), as an aware UTC datetime.

    Raises ValueError for text that is not ISO 8601 or has no time zone (an ambiguous instant).
    """
    t = datetime.fromisoformat(str(text).strip().replace("Z", "+00:00"))
    if t.tzinfo is None or t.utcoffset() is None:
        raise ValueError(f"{text!r} has no time zone; write it as UTC, e.g. '2024-06-21T03:00:00Z'")
    return t.astimezone(UTC)


def solar_position(time: datetime, lat_deg: float, lon_deg: float, height_m: float = 0.0) -> SolarPosition:
    """The sun at aware datetime ``time`` seen from (``lat_deg``, ``lon_deg``, ``height_m``)."""
    import pandas as pd
    import pvlib

    if time.tzinfo is None:
        raise ValueError(f"{time=} is naive; a time zone is needed for the solar position")
    index = pd.DatetimeIndex([pd.Timestamp(time).tz_convert("UTC")])
    sp = pvlib.solarposition.get_solarposition(index, lat_deg, lon_deg, altitude=height_m)
    return SolarPosition(
        time_utc=time.astimezone(UTC).isoformat().replace("+00:00", "Z"),
        elevation=float(np.radians(sp["apparent_elevation"].iloc[0])),
        azimuth=float(np.radians(sp["azimuth"].iloc[0])),
    )


def _library_version() -> str:
    import pvlib

    return f"pvlib {pvlib.__version__} (NREL SPA)"
