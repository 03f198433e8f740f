"""Decoding a point's files into the viewer's upload format: sRGB colour and depth as an 8-bit log code in one RGBA texel."""

from __future__ import annotations

import functools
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


def decode_view(colour: Path, depth: Path, manifest, depth_range: tuple[float, float]) -> np.ndarray:
    """The (6, S, S, 4) uint8 view of one point's colour and depth files; raises InputError.

    Integer depth codes go through a table (``depth_code_lut``), not through metres.
    """
    from mrgrid.pointfiles import read_colour, read_depth, read_depth_codes

    s = int(manifest.face_size)
    if manifest.colour.encoding == "png-srgb8":
        rgb = _read_srgb8(colour, s)
    else:
        from mrgrid.conventions import encode_srgb8

        rgb = encode_srgb8(read_colour(colour, manifest.colour.encoding))
    enc = manifest.depth.encoding
    if enc == "exr-float32":
        codes = encode_log_depth(read_depth(depth, enc, manifest.depth.params), *depth_range)
    else:
        lut = depth_code_lut(enc, tuple(sorted(manifest.depth.params.items())), tuple(depth_range))
        codes = lut[read_depth_codes(depth, enc)]
    for what, img, path in (("colour", rgb, colour), ("depth", codes, depth)):
        if img.shape[:2] != (6 * s, s):
            raise InputError(path, f"{what} image is {img.shape[1]}×{img.shape[0]}, expected {s}×{6 * s}")
    out = np.empty((6 * s, s, 4), dtype=np.uint8)
    out[..., :3] = rgb
    out[..., 3] = codes
    return out.reshape(6, s, s, 4)


def _read_srgb8(path: Path, s: int) -> np.ndarray:
    from PIL import Image

    try:
        with Image.open(path) as im:
            if im.format != "PNG" or im.mode != "RGB":
                raise InputError(path, f"expected an 8-bit RGB PNG, got {im.format} mode {im.mode}")
            if im.size != (s, 6 * s):
                raise InputError(path, f"colour image is {im.size[0]}×{im.size[1]}, expected {s}×{6 * s}")
            return np.asarray(im)
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(path, f"cannot read PNG: {exc}") from exc
