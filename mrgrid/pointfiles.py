"""Reading and writing the per-point cube-strip files in a manifest's encodings.

A point file is ONE image of height 6·S and width S (the six faces stacked top to
bottom, see ``mrgrid.encodings``). Colour comes back as linear RGB float32 (6S, S, 3),
depth as radial metres float32 (6S, S) with sky = +inf. PNG and WebP files are written
with Pillow, EXR files with OpenEXR (ZIP compression), always atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .encodings import COLOUR_CODECS, DEPTH_CODECS, WEBP_MAX_SIDE, Params
from .errors import InputError
from .exr import read_exr, read_exr_rgb, write_exr
from .images import image_size  # noqa: F401  (re-exported: the dataset check reads sizes here)


def _strip_shape(a: np.ndarray, channels: int | None) -> None:
    want = "(6S, S)" if channels is None else f"(6S, S, {channels})"
    ok_rank = a.ndim == 2 if channels is None else (a.ndim == 3 and a.shape[2] == channels)
    if not ok_rank or a.shape[1] < 1 or a.shape[0] != 6 * a.shape[1]:
        raise ValueError(f"{a.shape=} but expected a cube strip {want}")


def _write_png(path: Path, codes: np.ndarray) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(codes).save(tmp, format="PNG")


def _write_webp(path: Path, codes: np.ndarray, quality: int | None) -> None:
    from PIL import Image

    if max(codes.shape[:2]) > WEBP_MAX_SIDE:
        raise ValueError(f"{codes.shape=} but WebP stores at most {WEBP_MAX_SIDE} pixels a side "
                         f"(face size ≤ {WEBP_MAX_SIDE // 6})")
    if quality is not None and not 0 <= quality <= 100:
        raise ValueError(f"{quality=} but expected 0 … 100 (or None for lossless)")
    opts = {"lossless": True, "quality": 100, "method": 6, "exact": True} if quality is None else \
        {"lossless": False, "quality": int(quality), "method": 6}
    with atomic_path(path) as tmp:
        Image.fromarray(codes).save(tmp, format="WEBP", **opts)


def _read_png(path: Path, modes: tuple[str, ...], what: str, fmt: str = "PNG") -> np.ndarray:
    from PIL import Image

    try:
        with Image.open(path) as im:
            if im.format != fmt or im.mode not in modes:
                raise InputError(path, f"expected {what}, got {im.format} mode {im.mode}")
            return np.array(im)
    except (OSError, SyntaxError) as exc:
        raise InputError(path, f"cannot read {fmt}: {exc}") from exc


def write_colour(path: str | Path, encoding: str, linear_rgb: np.ndarray, *,
                 quality: int | None = None) -> Path:
    """Write a (6S, S, 3) linear RGB strip atomically in colour ``encoding``.

    ``quality`` (0 … 100) makes a ``webp-srgb8`` file lossy; None (the default) keeps
    every encoding lossless up to its documented rounding."""
    rgb = np.asarray(linear_rgb)
    _strip_shape(rgb, 3)
    codes = COLOUR_CODECS[encoding].encode(rgb)
    if quality is not None and encoding != "webp-srgb8":
        raise ValueError(f"quality applies to webp-srgb8 only, not {encoding!r}")
    if encoding == "png-srgb8":
        _write_png(Path(path), codes)
    elif encoding == "webp-srgb8":
        _write_webp(Path(path), codes, quality)
    else:
        write_exr(path, codes, half=True)
    return Path(path)


def read_colour(path: str | Path, encoding: str) -> np.ndarray:
    """Read a colour strip as linear RGB float32 (6S, S, 3)."""
    path = Path(path)
    if encoding == "png-srgb8":
        codes = _read_png(path, ("RGB",), "an 8-bit RGB PNG")
    elif encoding == "webp-srgb8":
        codes = _read_png(path, ("RGB",), "an 8-bit RGB WebP", fmt="WEBP")
    else:
        codes = read_exr_rgb(path)
    return COLOUR_CODECS[encoding].decode(codes)


def write_depth(path: str | Path, encoding: str, depth_m: np.ndarray, params: Params) -> Path:
    """Write a (6S, S) radial-depth strip (metres, +inf = sky) atomically in ``encoding``."""
    d = np.asarray(depth_m)
    _strip_shape(d, None)
    codes = DEPTH_CODECS[encoding].encode(d, params)
    if encoding == "exr-float32":
        write_exr(path, {"Z": codes}, half=False)
    else:
        _write_png(Path(path), codes)
    return Path(path)


def read_depth_codes(path: str | Path, encoding: str) -> np.ndarray:
    """The stored codes of a depth file (uint16, uint8 or float32), undecoded."""
    path = Path(path)
    if encoding == "exr-float32":
        chans = read_exr(path)
        if "Z" not in chans:
            raise InputError(path, f"expected an EXR channel 'Z', found {sorted(chans)}")
        return chans["Z"]
    if encoding == "png8-linear":
        return _read_png(path, ("L",), "an 8-bit greyscale PNG")
    codes = _read_png(path, ("I;16", "I;16B", "I"), "a 16-bit greyscale PNG")
    if codes.min(initial=0) < 0 or codes.max(initial=0) > 65535:
        raise InputError(path, "expected 16-bit codes in 0..65535")
    return codes.astype(np.uint16)


def read_depth(path: str | Path, encoding: str, params: Params) -> np.ndarray:
    """Read a depth strip as radial metres float32 (6S, S), sky = +inf."""
    return DEPTH_CODECS[encoding].decode(read_depth_codes(path, encoding), params)

