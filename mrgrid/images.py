"""Reading 8-bit input images (captures, the vehicle mask) with errors naming the file.

Every step that reads a capture or the mask goes through these, so a broken or
foreign file gets the same one-line ``InputError`` ("not a readable image") wherever
it is found first.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .exr import exr_size

#: What Pillow raises for a missing, truncated or foreign file.
_UNREADABLE = (OSError, SyntaxError, ValueError)


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of a PNG/JPEG/… or EXR file from its header, without reading the pixels."""
    path = Path(path)
    if path.suffix.lower() == ".exr":
        return exr_size(path)
    from PIL import Image

    try:
        with Image.open(path) as im:
            return im.size
    except _UNREADABLE as exc:
        raise InputError(path, f"not a readable image ({type(exc).__name__}: {exc})") from None


def read_rgb8(path: str | Path) -> np.ndarray:
    """The image as uint8 RGB (H, W, 3) codes (sRGB for captures)."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except _UNREADABLE as exc:
        raise InputError(path, f"not a readable image ({type(exc).__name__}: {exc})") from None


def read_mask(path: str | Path) -> np.ndarray:
    """(H, W) bool of a white-on-black mask: True where the pixel is white (> 127)."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("L")) > 127
    except _UNREADABLE as exc:
        raise InputError(path, f"not a readable image ({type(exc).__name__}: {exc})") from None


#: Per-capture exposure, beside the captures: ``inputs/exposure.csv`` with columns
#: ``image,exposure_stops`` (image = project-relative path as in gps.csv).
EXPOSURE_FILE = "exposure.csv"


def read_exposures(path: str | Path) -> dict[str, float]:
    """Each capture's exposure in stops (``pixel = radiance × 2^stops``, linear; 0 = as captured):
    ``{image: stops}``, empty when the file does not exist. Errors name the file, line and column."""
    import csv
    import math

    path = Path(path)
    if not path.is_file():
        return {}
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(path, f"not a readable CSV file ({exc})") from None
    if rows and not {"image", "exposure_stops"} <= set(rows[0]):
        raise InputError(path, f"expected the columns image,exposure_stops, got {','.join(rows[0])}")
    out: dict[str, float] = {}
    for line, row in enumerate(rows, start=2):
        try:
            stops = float(row["exposure_stops"])
        except (TypeError, ValueError):
            stops = math.nan
        if not math.isfinite(stops) or abs(stops) > 24:
            raise InputError(path, f"line {line}: expected a number of stops in −24 … 24, got {row['exposure_stops']!r}",
                             "exposure_stops")
        out[row["image"]] = stops
    return out
