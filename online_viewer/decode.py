"""Decoding a point's files into the viewer's upload format: sRGB colour and depth as an 8-bit log code in one RGBA texel."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrgrid.errors import InputError

#: Alpha codes of the log depth: 0…SKY_CODE−2 cover [near, far]; SKY_CODE−1 = beyond far; SKY_CODE = sky.
SKY_CODE = 255
FAR_CODE = 254
LOG_CODES = 253


def encode_log_depth(depth_m: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """uint8 codes of radial depths: ``round(253·log(d/near)/log(far/near))`` in [near, far].

    Depths below ``near`` clamp to code 0, depths beyond ``far`` get 254 and sky (+inf)
    gets 255; the viewer treats both as "nothing in front". The relative step is
    (far/near)^(1/253) − 1 (3.3 % for the default 1–4096 m), so a round trip is within
    half of that.
    """
    d = np.asarray(depth_m, dtype=np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.log2(np.maximum(d, near_m) / near_m) * np.float32(LOG_CODES / np.log2(far_m / near_m))
    codes = np.clip(np.rint(u), 0, LOG_CODES).astype(np.uint8)
    codes[d > far_m] = FAR_CODE
    codes[~np.isfinite(d)] = SKY_CODE
    return codes


def decode_log_depth(codes: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Depth (metres, +inf for codes ≥ 254) of ``encode_log_depth`` codes (the shader's decode)."""
    c = np.asarray(codes, dtype=np.float64)
    d = near_m * np.exp2(c / LOG_CODES * np.log2(far_m / near_m))
    return np.where(c >= FAR_CODE - 0.5, np.inf, d)


@functools.lru_cache(maxsize=8)
def depth_code_lut(encoding: str, params: tuple[tuple[str, float], ...], depth_range: tuple[float, float]) -> np.ndarray:
    """Log-depth code of every stored code of an integer depth encoding (a 65536- or 256-entry table)."""
    from mrgrid.encodings import DEPTH_CODECS

    codec = DEPTH_CODECS[encoding]
    dtype = np.uint8 if codec.max_code == 255 else np.uint16
    codes = np.arange(codec.max_code + 1, dtype=dtype)
    return encode_log_depth(codec.decode(codes, dict(params)), *depth_range)


@dataclass(frozen=True)
class ViewFormat:
    """What decoding a point's files needs from the manifest.

    A few fields instead of the whole manifest: the streaming viewer sends it to a decode
    process with every view, and a 41 × 41 grid's manifest pickles to about 1 MB (tens of
    ms under the GIL, per view)."""

    face_size: int
    colour_encoding: str
    depth_encoding: str
    depth_params: tuple[tuple[str, float], ...]

    @classmethod
    def of(cls, manifest) -> ViewFormat:
        return cls(int(manifest.face_size), manifest.colour.encoding, manifest.depth.encoding,
                   tuple(sorted(manifest.depth.params.items())))


def decode_view(colour: Path, depth: Path, fmt, depth_range: tuple[float, float]) -> np.ndarray:
    """The (6, S, S, 4) uint8 view of one point's colour and depth files; raises InputError.

    ``fmt``: a ``ViewFormat`` or the dataset's manifest. Integer depth codes go through a
    table (``depth_code_lut``), not through metres.
    """
    from mrgrid.pointfiles import (
        SRGB8_COLOUR_ENCODINGS,
        read_colour,
        read_depth,
        read_depth_codes,
        read_srgb8_codes,
    )

    fmt = fmt if isinstance(fmt, ViewFormat) else ViewFormat.of(fmt)
    s = fmt.face_size
    if fmt.colour_encoding in SRGB8_COLOUR_ENCODINGS:
        rgb = read_srgb8_codes(colour, fmt.colour_encoding)  # the codes as stored: no float round trip
    else:
        from mrgrid.conventions import encode_srgb8

        rgb = encode_srgb8(read_colour(colour, fmt.colour_encoding))
    enc = fmt.depth_encoding
    if enc == "exr-float32":
        codes = encode_log_depth(read_depth(depth, enc, dict(fmt.depth_params)), *depth_range)
    else:
        lut = depth_code_lut(enc, fmt.depth_params, tuple(depth_range))
        codes = lut[read_depth_codes(depth, enc)]
    for what, img, path in (("colour", rgb, colour), ("depth", codes, depth)):
        if img.shape[:2] != (6 * s, s):
            raise InputError(path, f"{what} image is {img.shape[1]}×{img.shape[0]}, expected {s}×{6 * s}")
    out = np.empty((6 * s, s, 4), dtype=np.uint8)
    out[..., :3] = rgb
    out[..., 3] = codes
    return out.reshape(6, s, s, 4)

