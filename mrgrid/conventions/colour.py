"""Colour convention: linear scene-referred float offline, 8-bit sRGB at the edges.

Transfer functions are IEC 61966-2-1 (sRGB), piecewise::

    linear = c / 12.92                      if c <= 0.04045
             ((c + 0.055) / 1.055) ** 2.4   otherwise
    c      = 12.92 * linear                 if linear <= 0.0031308
             1.055 * linear ** (1/2.4) - 0.055  otherwise

Capture images (8-bit sRGB) are linearised on load with ``decode_srgb8``; the online
dataset stores ``encode_srgb8`` of the linear colour.  Negative values follow the
linear segment.
"""

from __future__ import annotations

import numpy as np

from ._arrays import as_float

#: Rec. 709 / sRGB luminance weights of linear R, G, B.
LUMA = np.array([0.2126, 0.7152, 0.0722])


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Linear values from sRGB-encoded values ``c`` (float, nominally 0..1)."""
    c = as_float(c)
    curve = ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4
    return np.where(c <= 0.04045, c / 12.92, curve).astype(c.dtype)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """sRGB-encoded values from ``linear`` values (float; above 1 stays above 1)."""
    linear = as_float(linear)
    curve = 1.055 * np.maximum(linear, 0.0031308) ** (1 / 2.4) - 0.055
    return np.where(linear <= 0.0031308, 12.92 * linear, curve).astype(linear.dtype)


def decode_srgb8(img: np.ndarray) -> np.ndarray:
    """float32 linear values from 8-bit sRGB codes ``img`` (uint8, any shape)."""
    img = np.asarray(img)
    if img.dtype != np.uint8:
        raise ValueError(f"{img.dtype=} but expected uint8")
    return _DECODE_LUT[img]


def encode_srgb8(linear: np.ndarray) -> np.ndarray:
    """8-bit sRGB codes (uint8) of ``linear`` values: encode, clip to 0..1, round.

    NaN encodes as 0, +inf as 255.
    """
    c = linear_to_srgb(np.nan_to_num(as_float(linear), nan=0.0, posinf=1.0, neginf=0.0))
    return np.round(np.clip(c, 0, 1) * 255).astype(np.uint8)


_DECODE_LUT = srgb_to_linear(np.arange(256, dtype=np.float64) / 255).astype(np.float32)
