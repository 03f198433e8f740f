"""Colour and depth encodings of the per-point cube-map files a dataset manifest names.

A point file holds one cube map as ONE image of height 6·S and width S: the six faces
stacked top to bottom in GL order +X, −X, +Y, −Y, +Z, −Z, each face's row 0 first
(``mrgrid.conventions`` owns the face layout and the direction ↔ texel mapping; this
module only sees the (6S, S[, C]) strip). Each encoding has a numpy ``encode`` (values
→ stored codes), a ``decode`` (codes → values) and the parameters the manifest records.

Colour values in memory are always **linear** RGB float (scene-referred):

- ``png-srgb8``: 8-bit RGB PNG, sRGB transfer curve, clipped to [0, 1] (the online
  default; load it into an sRGB texture so sampling returns linear values).
- ``exr-half-linear``: half-float RGB OpenEXR (channels R, G, B), linear Rec.709 (offline).
- ``webp-srgb8``: 8-bit RGB WebP, the same sRGB codes as png-srgb8; lossless by default
  (then identical to png-srgb8 after decoding), lossy when the writer is given a quality
  (``mrgrid.pointfiles.write_colour``; docs/online-dataset.md gives the measured error).
  WebP images are at most 16383 pixels high, so S ≤ 2730.

Depth values in memory are radial distances in metres, float, sky/background = +inf
(``N`` is the largest code, 65535, 4095 or 255):

- ``exr-float32``: float32 OpenEXR, channel ``Z``, +inf kept. Error ≤ 2⁻²⁴ relative.
- ``png16-inverse`` (``near_m``): code = clip(round(N·near/d), 1, N), 0 = sky;
  d = N·near/code. For near ≤ d ≤ N·near the relative error is ≤ d / (2N·near − d)
  (equivalently |1/d' − 1/d| ≤ 1/(2N·near)); d < near decodes as near.
- ``png16-linear`` / ``png8-linear`` (``near_m``, ``far_m``): code =
  clip(round((N−1)·(d − near)/(far − near)), 0, N−1), N = sky; d = near + code·(far −
  near)/(N−1). For near ≤ d ≤ far the absolute error is ≤ (far − near)/(2(N−1));
  outside, d is clamped to [near, far].
- ``webp-log12`` (``near_m``, ``far_m``; dataset format 1.1): a 12-bit log code, N = 4095,
  code = clip(round(4094·log(d/near)/log(far/near)), 0, 4094), 4095 = sky; d =
  near·(far/near)^(code/4094). Stored in a lossless 8-bit RGB WebP as R = code & 255,
  G = code >> 8, B = 0, which a browser decodes natively (16-bit PNGs it decodes to 8
  bits). For near ≤ d ≤ far the relative error is ≤ (far/near)^(1/8188) − 1; outside, d
  is clamped to [near, far]. S ≤ 2730 (WebP's 16383-pixel limit).
- ``webp-log16`` (``near_m``, ``far_m``; dataset format 1.1): the same with N = 65535
  (code ≤ 65534, 65535 = sky, G = 0 … 255): relative error ≤ (far/near)^(1/131068) − 1.

``mrgrid.pointfiles`` reads and writes the files; ``mrgrid/glsl/depth.glsl`` decodes the
integer depth encodings in a shader.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .conventions.colour import decode_srgb8, encode_srgb8

Params = Mapping[str, float]


# --------------------------------------------------------------------------- colour
def _finite_colour(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.float64)
    if np.isnan(rgb).any():
        raise ValueError("colour contains NaN")
    return rgb


def _encode_srgb8(rgb: np.ndarray) -> np.ndarray:
    return encode_srgb8(_finite_colour(rgb))


def _decode_srgb8(codes: np.ndarray) -> np.ndarray:
    return decode_srgb8(np.asarray(codes, dtype=np.uint8))


def _encode_half(rgb: np.ndarray) -> np.ndarray:
    return np.clip(_finite_colour(rgb), -65504.0, 65504.0).astype(np.float16)


def _decode_half(codes: np.ndarray) -> np.ndarray:
    return np.asarray(codes, dtype=np.float32)


@dataclass(frozen=True)
class ColourCodec:
    """A colour encoding a manifest can name."""

    name: str
    """Name in the manifest's ``colour.encoding``."""
    extension: str
    """Suffix of its files."""
    colour_space: str
    """The manifest's ``colour.colour_space`` that goes with it."""
    encode: Callable[[np.ndarray], np.ndarray]
    """Linear RGB (…, 3) float → stored codes."""
    decode: Callable[[np.ndarray], np.ndarray]
    """Stored codes → linear RGB float32."""
    error: str
    """The documented round-trip error."""


COLOUR_CODECS: dict[str, ColourCodec] = {
    c.name: c
    for c in (
        ColourCodec("png-srgb8", ".png", "srgb", _encode_srgb8, _decode_srgb8,
                    "±0.5/255 in sRGB-encoded value (≤ 0.0045 linear) for linear values in [0, 1]"),
        ColourCodec("exr-half-linear", ".exr", "linear-rec709", _encode_half, _decode_half,
                    "half-float rounding: ≤ 2⁻¹¹ relative for |v| in [6.1e-5, 65504]"),
        ColourCodec("webp-srgb8", ".webp", "srgb", _encode_srgb8, _decode_srgb8,
                    "lossless: as png-srgb8; lossy: the writer's quality sets it "
                    "(docs/online-dataset.md: ≥ 40 dB PSNR at quality 90 on the demo site)"),
    )
}


# ---------------------------------------------------------------------------- depth
def _check_depth(depth: np.ndarray) -> np.ndarray:
    d = np.asarray(depth, dtype=np.float64)
    if np.isnan(d).any() or (d <= 0).any():
        raise ValueError("depth must be > 0 metres or +inf (sky); got NaN or a value ≤ 0")
    return d


def _encode_inverse(depth: np.ndarray, p: Params, n: int = 65535) -> np.ndarray:
    d = _check_depth(depth)
    sky = np.isinf(d)
    with np.errstate(divide="ignore"):
        codes = np.clip(np.rint(n * p["near_m"] / np.where(sky, 1.0, d)), 1, n)
    return np.where(sky, 0, codes).astype(np.uint16)


def _decode_inverse(codes: np.ndarray, p: Params, n: int = 65535) -> np.ndarray:
    c = np.asarray(codes, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.where(c == 0, np.inf, n * p["near_m"] / np.maximum(c, 1)).astype(np.float32)


def _bound_inverse(depth: np.ndarray, p: Params, n: int = 65535) -> np.ndarray:
    d = np.asarray(depth, dtype=np.float64)
    return d * d / (2 * n * p["near_m"] - d)


def _linear_codec(n: int, dtype: type) -> tuple[Callable, Callable, Callable]:
    m = n - 1

    def encode(depth: np.ndarray, p: Params) -> np.ndarray:
        d = _check_depth(depth)
        sky = np.isinf(d)
        span = p["far_m"] - p["near_m"]
        codes = np.clip(np.rint(m * (np.where(sky, p["near_m"], d) - p["near_m"]) / span), 0, m)
        return np.where(sky, n, codes).astype(dtype)

    def decode(codes: np.ndarray, p: Params) -> np.ndarray:
        c = np.asarray(codes, dtype=np.float64)
        d = p["near_m"] + np.minimum(c, m) * (p["far_m"] - p["near_m"]) / m
        return np.where(c >= n, np.inf, d).astype(np.float32)

    def bound(depth: np.ndarray, p: Params) -> np.ndarray:
        return np.full(np.shape(depth), (p["far_m"] - p["near_m"]) / (2 * m))

    return encode, decode, bound


LOG12_MAX = 4095
"""Largest code of webp-log12: the sky; finite depths take 0 … 4094."""
LOG16_MAX = 65535
"""Largest code of webp-log16: the sky; finite depths take 0 … 65534."""


def _log_codec(n: int) -> tuple[Callable, Callable, Callable]:
    """(encode, decode, bound) of the log code with sky = ``n`` (webp-log12, webp-log16)."""
    m = n - 1

    def encode(depth: np.ndarray, p: Params) -> np.ndarray:
        d = _check_depth(depth)
        sky = np.isinf(d)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = m * np.log(np.where(sky, p["near_m"], d) / p["near_m"]) / np.log(p["far_m"] / p["near_m"])
        return np.where(sky, n, np.clip(np.rint(u), 0, m)).astype(np.uint16)

    def decode(codes: np.ndarray, p: Params) -> np.ndarray:
        c = np.asarray(codes, dtype=np.float64)
        d = p["near_m"] * (p["far_m"] / p["near_m"]) ** (np.minimum(c, m) / m)
        return np.where(c >= n, np.inf, d).astype(np.float32)

    def bound(depth: np.ndarray, p: Params) -> np.ndarray:
        step = (p["far_m"] / p["near_m"]) ** (1.0 / (2 * m)) - 1.0
        return np.asarray(depth, dtype=np.float64) * step

    return encode, decode, bound


def _encode_f32(depth: np.ndarray, p: Params) -> np.ndarray:
    return _check_depth(depth).astype(np.float32)


def _decode_f32(codes: np.ndarray, p: Params) -> np.ndarray:
    return np.asarray(codes, dtype=np.float32)


def _bound_f32(depth: np.ndarray, p: Params) -> np.ndarray:
    return np.asarray(depth, dtype=np.float64) * 2.0**-24


@dataclass(frozen=True)
class DepthCodec:
    """A depth encoding a manifest can name (radial metres, sky = +inf in memory)."""

    name: str
    """Name in the manifest's ``depth.encoding``."""
    extension: str
    """Suffix of its files."""
    params: tuple[str, ...]
    """Parameters the manifest's ``depth.params`` must give (metres)."""
    max_code: int
    """Largest stored code (65535, 4095, 255), 0 for float files."""
    glsl_id: int
    """Value of ``u_depth_encoding`` selecting it in ``glsl/depth.glsl`` (0: not in GLSL)."""
    encode: Callable[[np.ndarray, Params], np.ndarray]
    """Depth (metres, +inf = sky) → stored codes."""
    decode: Callable[[np.ndarray, Params], np.ndarray]
    """Stored codes → depth float32 (metres, +inf = sky)."""
    error_bound: Callable[[np.ndarray, Params], np.ndarray]
    """Largest absolute error (metres) of a round trip at each depth inside ``valid_range``."""
    error: str
    """The documented bound in words."""
    since: str = "1.0"
    """First dataset format version (1.x) that has the encoding; an older manifest may not name it."""

    def valid_range(self, p: Params) -> tuple[float, float]:
        """Depths (metres) for which ``error_bound`` holds; outside they are clamped."""
        if self.name == "png16-inverse":
            return p["near_m"], self.max_code * p["near_m"]
        if self.max_code:
            return p["near_m"], p["far_m"]
        return 1.2e-38, 3.4e38


_LIN16 = _linear_codec(65535, np.uint16)
_LIN8 = _linear_codec(255, np.uint8)
DEPTH_CODECS: dict[str, DepthCodec] = {
    c.name: c
    for c in (
        DepthCodec("exr-float32", ".exr", (), 0, 0, _encode_f32, _decode_f32, _bound_f32,
                   "float32 rounding: ≤ 2⁻²⁴ relative; +inf kept"),
        DepthCodec("png16-inverse", ".png", ("near_m",), 65535, 1, _encode_inverse,
                   _decode_inverse, _bound_inverse,
                   "relative ≤ d/(2·65535·near − d) for near ≤ d ≤ 65535·near"),
        DepthCodec("png16-linear", ".png", ("near_m", "far_m"), 65535, 2, *_LIN16,
                   "absolute ≤ (far − near)/131068 for near ≤ d ≤ far"),
        DepthCodec("png8-linear", ".png", ("near_m", "far_m"), 255, 3, *_LIN8,
                   "absolute ≤ (far − near)/508 for near ≤ d ≤ far"),
        DepthCodec("webp-log12", ".webp", ("near_m", "far_m"), LOG12_MAX, 4, *_log_codec(LOG12_MAX),
                   "relative ≤ (far/near)^(1/8188) − 1 for near ≤ d ≤ far", since="1.1"),
        DepthCodec("webp-log16", ".webp", ("near_m", "far_m"), LOG16_MAX, 5, *_log_codec(LOG16_MAX),
                   "relative ≤ (far/near)^(1/131068) − 1 for near ≤ d ≤ far", since="1.1"),
    )
}

#: The depth encodings stored as a log code in the R, G bytes of a lossless WebP.
WEBP_LOG_DEPTHS = ("webp-log12", "webp-log16")

#: Largest image side WebP can store (the format's 14-bit dimensions).
WEBP_MAX_SIDE = 16383

#: Parameters a producer may start from (the manifest always records the ones used).
DEFAULT_DEPTH_PARAMS: dict[str, dict[str, float]] = {
    "exr-float32": {},
    "png16-inverse": {"near_m": 1.0},
    "png16-linear": {"near_m": 1.0, "far_m": 2000.0},
    "png8-linear": {"near_m": 1.0, "far_m": 2000.0},
    "webp-log12": {"near_m": 1.0, "far_m": 2000.0},
    "webp-log16": {"near_m": 1.0, "far_m": 2000.0},
}


def depth_param_problems(name: str, params: Mapping[str, object]) -> list[tuple[str, str]]:
    """(parameter, problem) pairs for ``params`` of depth encoding ``name``; [] when fine."""
    codec = DEPTH_CODECS[name]
    out = []
    for key in codec.params:
        v = params.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            out.append((key, f"expected a finite number > 0, got {v!r}"))
    if not out and "far_m" in codec.params and params["far_m"] <= params["near_m"]:
        out.append(("far_m", f"must be > near_m ({params['near_m']!r}), got {params['far_m']!r}"))
    return out
