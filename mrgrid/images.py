"""Reading 8-bit input images (captures, the vehicle mask) with errors naming the file.

Every step that reads a capture or the mask goes through these, so a broken or
foreign file gets the same one-line ``InputError`` ("not a readable image") wherever
it is found first; ``check_capture`` refuses what is not an 8-bit colour equirect
(16-bit, greyscale, CMYK, truncated, a decompression bomb) before a step writes anything.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .exr import exr_size

#: What Pillow raises for a missing, truncated or foreign file.
_UNREADABLE = (OSError, SyntaxError, ValueError)
#: PIL modes of an 8-bit colour capture, decoded to RGB codes as they are.
CAPTURE_MODES = ("RGB", "RGBA", "P")


def _unreadable(path: Path, exc: Exception) -> InputError:
    from PIL import Image

    if isinstance(exc, Image.DecompressionBombError):
        return InputError(path, f"refused as a decompression bomb ({exc})")
    return InputError(path, f"not a readable image ({type(exc).__name__}: {exc})")


def _open(path: Path):
    """``Image.open`` with a decompression bomb (a header claiming billions of pixels) refused as bad input."""
    from PIL import Image

    try:
        return Image.open(path)
    except (*_UNREADABLE, Image.DecompressionBombError) as exc:
        raise _unreadable(path, exc) from None


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of a PNG/JPEG/… or EXR file from its header, without reading the pixels."""
    path = Path(path)
    if path.suffix.lower() == ".exr":
        return exr_size(path)
    with _open(path) as im:
        return im.size


def read_rgb8(path: str | Path) -> np.ndarray:
    """The image as uint8 RGB (H, W, 3) codes (sRGB for captures)."""
    path = Path(path)
    try:
        with _open(path) as im:
            return np.asarray(im.convert("RGB"))
    except _UNREADABLE as exc:
        raise _unreadable(path, exc) from None


def read_mask(path: str | Path) -> np.ndarray:
    """(H, W) bool of a white-on-black mask: True where the pixel is white (> 127)."""
    path = Path(path)
    try:
        with _open(path) as im:
            return np.asarray(im.convert("L")) > 127
    except _UNREADABLE as exc:
        raise _unreadable(path, exc) from None


def check_capture(path: str | Path, verify: bool = True) -> tuple[int, int]:
    """(width, height) of a capture, checked from its header: ``InputError`` naming the file unless it is an
    image, not a decompression bomb, 8-bit colour (not 16-bit, greyscale, CMYK, …) and equirectangular
    (width = 2 × height). With ``verify`` the whole file is read too, so a truncated or corrupt one is
    refused before any work (PNG: every chunk and CRC; JPEG: decoded at 1/8 scale; others: decoded)."""
    path = Path(path)
    with _open(path) as im:
        size, mode, fmt = im.size, im.mode, im.format
        problem = _mode_problem(mode, _png_bit_depth(path) if fmt == "PNG" else 8)
        if problem:
            raise InputError(path, f"{problem}; a capture must be 8-bit sRGB colour (RGB)")
        if size[0] != 2 * size[1]:
            raise InputError(path, f"size {size[0]}×{size[1]} is not equirectangular (width = 2 × height)")
        if verify:
            try:
                if fmt == "PNG":
                    im.verify()
                else:
                    if fmt == "JPEG":
                        im.draft("RGB", (max(size[0] // 8, 1), max(size[1] // 8, 1)))
                    im.load()
            except _UNREADABLE as exc:
                raise InputError(path, f"truncated or corrupt image ({type(exc).__name__}: {exc})") from None
    return size


def _png_bit_depth(path: Path) -> int:
    """Bits per sample of a PNG, from its header (Pillow opens 16-bit RGB as 8-bit RGB)."""
    with open(path, "rb") as fh:
        head = fh.read(25)
    return head[24] if len(head) == 25 else 8


def _mode_problem(mode: str, bit_depth: int) -> str:
    """What is wrong with a capture of PIL ``mode`` and ``bit_depth`` bits per sample ("" = nothing)."""
    if bit_depth > 8:
        return f"{bit_depth}-bit samples (PNG bit depth {bit_depth})"
    if mode.startswith("I;16"):
        return f"16-bit samples (mode {mode})"
    if mode in ("I", "F"):
        return f"32-bit samples (mode {mode})"
    if mode in ("L", "LA", "1", "La"):
        return f"greyscale (mode {mode})"
    if mode == "CMYK":
        return "CMYK colour"
    return "" if mode in CAPTURE_MODES else f"mode {mode}"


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
