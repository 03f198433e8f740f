"""GPS fixes: read and validate ``inputs/gps.csv``, convert WGS84 to the site ENU frame.

File format (one row per capture, header first; extra columns are ignored)::

    image,lat_deg,lon_deg,height_m,time_utc
    inputs/captures/c000.png,34.690320797,135.800351813,147.819,2025-04-30T20:50:41.573Z

``image`` is the capture's path relative to the project root (a bare file name is
accepted too); ``height_m`` is the WGS84 *ellipsoidal* height; ``time_utc`` (ISO 8601)
is optional. Two kinds of problem are told apart:

* a broken file (missing, no header, a missing column, text where a number belongs, a
  row for an image that is not among the captures, an image listed twice, a bad time)
  raises ``InputError`` naming the file, the line and the field;
* a fix that is merely unusable (an empty or NaN coordinate, a latitude beyond ±90°) is
  *rejected and named* (``GpsTable.rejected``); the capture keeps its SfM pose but does
  not take part in the alignment.

ENU conversion uses pyproj (geodetic → ECEF → topocentric on WGS84), never hand-written
formulas; ``tests/test_reconstruct_gps.py`` checks it against pycolmap's GPSTransform.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from mrgrid.errors import InputError

REQUIRED_COLUMNS = ("image", "lat_deg", "lon_deg", "height_m")
OPTIONAL_COLUMNS = ("time_utc",)
#: Fewest usable fixes that fix a similarity transform (7 unknowns, 3 per fix).
MIN_FIXES = 3
#: Largest |value| of a WGS84 coordinate (latitude, longitude, ellipsoidal height) that is not a typo.
WGS84_LIMITS = {"lat_deg": 90.0, "lon_deg": 180.0, "height_m": 1e5}


@dataclass(frozen=True)
class GpsFix:
    """One usable GPS fix."""

    image: str
    """Capture path relative to the project root (as in poses.json)."""
    lat_deg: float
    """WGS84 latitude, degrees north."""
    lon_deg: float
    """WGS84 longitude, degrees east."""
    height_m: float
    """WGS84 ellipsoidal height, metres."""
    time_utc: str | None
    """Capture time (ISO 8601 UTC) or None."""
    line: int
    """Line of the CSV file (1 = header)."""


@dataclass
class GpsTable:
    """The usable fixes of a file and the rows that were rejected."""

    path: Path
    """The CSV file."""
    fixes: list[GpsFix]
    """Usable fixes, in file order."""
    rejected: dict[str, str] = field(default_factory=dict)
    """Image → why its fix cannot be used (empty or non-finite value, out of range)."""
    times: dict[str, str] = field(default_factory=dict)
    """Image → capture time, for every row that has one (rejected rows too)."""

    def by_image(self) -> dict[str, GpsFix]:
        return {f.image: f for f in self.fixes}

    def lla(self) -> np.ndarray:
        """(N, 3) latitude, longitude (degrees), height (metres) of the usable fixes."""
        return np.array([[f.lat_deg, f.lon_deg, f.height_m] for f in self.fixes], dtype=float).reshape(-1, 3)


def read_gps_csv(path: str | Path, captures: list[str] | None = None, min_fixes: int = MIN_FIXES) -> GpsTable:
    """Read and validate a GPS file (module docstring); ``captures`` are the project-relative
    capture paths the rows must refer to (None: not checked)."""
    path = Path(path)
    rows = read_csv_rows(path, REQUIRED_COLUMNS, "GPS", OPTIONAL_COLUMNS)
    names = name_index(captures)
    fixes, rejected, times, seen = [], {}, {}, {}
    for line, row in rows:
        image = resolve_image(path, line, row.get("image") or "", names)
        if image in seen:
            raise InputError(path, f"line {line}: {image!r} is listed again (first on line {seen[image]})", "image")
        seen[image] = line
        time_utc = _parse_time(path, line, row.get("time_utc"))
        if time_utc:
            times[image] = time_utc
        values, why = _parse_values(path, line, row)
        if why:
            rejected[image] = why
            continue
        fixes.append(GpsFix(image, *values, time_utc=time_utc, line=line))
    if len(fixes) < min_fixes:
        detail = f"; rejected: {_summary(rejected)}" if rejected else ""
        raise InputError(path, f"{len(fixes)} usable GPS fix(es), at least {min_fixes} are needed to place the "
                               f"reconstruction in the site frame{detail}")
    return GpsTable(path, fixes, rejected, times)


def read_csv_rows(path: Path, columns: tuple[str, ...], what: str,
                  optional: tuple[str, ...] = ()) -> list[tuple[int, dict[str, str]]]:
    """(line number, {column: stripped text}) of every non-blank row of a CSV with a header naming
    ``columns`` (UTF-8, BOM allowed); InputError naming the file for a missing file, column or row."""
    named = ",".join(columns + optional)
    if not path.is_file():
        raise InputError(path, f"{what} file not found (columns: {named})")
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in columns if c not in header]
            if missing:
                raise InputError(path, f"missing column(s) {', '.join(missing)}; the header must name {named}",
                                 "header")
            reader.fieldnames = header
            rows = [(reader.line_num, {k: (v or "").strip() for k, v in r.items() if k is not None})
                    for r in reader if any((v or "").strip() for v in r.values() if isinstance(v, str))]
    except UnicodeDecodeError:
        raise InputError(path, "not UTF-8 text") from None
    except csv.Error as exc:
        raise InputError(path, f"not valid CSV: {exc}") from None
    if not rows:
        raise InputError(path, f"no {what} rows after the header")
    return rows


def name_index(captures: list[str] | None) -> dict[str, str] | None:
    """Project-relative path and bare file name → project-relative path."""
    if captures is None:
        return None
    index = {c: c for c in captures}
    for c in captures:
        index.setdefault(Path(c).name, c)
    return index


def resolve_image(path: Path, line: int, image: str, names: dict[str, str] | None) -> str:
    if not image:
        raise InputError(path, f"line {line}: empty image name", "image")
    image = image.replace("\\", "/")
    if names is None:
        return image
    if image not in names:
        raise InputError(path, f"line {line}: {image!r} is not among the captures (inputs/captures/)", "image")
    return names[image]


def _parse_values(path: Path, line: int, row: dict[str, str]) -> tuple[tuple[float, float, float], str]:
    """((lat, lon, height), "") or ((), why the fix is unusable); text that is not a number raises."""
    out = []
    for key in ("lat_deg", "lon_deg", "height_m"):
        text = row.get(key, "")
        if text == "":
            return (), f"line {line}: {key} is empty"
        try:
            v = float(text)
        except ValueError:
            raise InputError(path, f"line {line}: expected a number, got {text!r}", key) from None
        if not math.isfinite(v):
            return (), f"line {line}: {key} is {text}"
        if abs(v) > WGS84_LIMITS[key]:
            return (), f"line {line}: {key} = {v:g} is beyond ±{WGS84_LIMITS[key]:g}"
        out.append(v)
    return (out[0], out[1], out[2]), ""


def _parse_time(path: Path, line: int, text: str | None) -> str | None:
    if not text:
        return None
    try:
        datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise InputError(path, f"line {line}: expected an ISO 8601 time, got {text!r}", "time_utc") from None
    return text


def _summary(rejected: dict[str, str], n: int = 5) -> str:
    items = [f"{Path(k).name} ({v})" for k, v in list(rejected.items())[:n]]
    return "; ".join(items) + (" …" if len(rejected) > n else "")


def enu_from_wgs84(lla: np.ndarray, lat0_deg: float, lon0_deg: float, h0_m: float) -> np.ndarray:
    """(N, 3) ENU metres of (N, 3) latitude, longitude (degrees), ellipsoidal height (metres)
    about the origin (lat0, lon0, h0), on WGS84, with pyproj."""
    from pyproj import Transformer

    lla = np.asarray(lla, dtype=float).reshape(-1, 3)
    pipeline = (
        "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
        "+step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={lat0_deg!r} +lon_0={lon0_deg!r} +h_0={h0_m!r}"
    )
    east, north, up = Transformer.from_pipeline(pipeline).transform(lla[:, 1], lla[:, 0], lla[:, 2])
    return np.stack([np.asarray(east), np.asarray(north), np.asarray(up)], axis=-1).reshape(-1, 3)
