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
