"""Reading and writing the per-point cube-strip files in a manifest's encodings.

A point file is ONE image of height 6·S and width S (the six faces stacked top to
bottom, see ``mrgrid.encodings``). Colour comes back as linear RGB float32 (6S, S, 3),
depth as radial metres float32 (6S, S) with sky = +inf. PNG and WebP files are written
with Pillow, EXR files with OpenEXR (ZIP compression), always atomically.

``webp-log12`` / ``webp-log16`` depth is a lossless WebP whose R and G hold a 12- or
16-bit code (R = low byte, G = high bits, B = 0), written at libwebp ``method`` 5 / 4:
the bytes of method 6 (the slowest) in a quarter of its time (webp-log16: method 4 is
0.7 % smaller than 5 and 1.5× faster) on the demo site's 512² views (docs/online-dataset.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_path, write_bytes
from .encodings import COLOUR_CODECS, DEPTH_CODECS, WEBP_LOG_DEPTHS, WEBP_MAX_SIDE, Params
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


#: libwebp effort of the lossless log depth files: webp-log12 5 (method 6's bytes 3.7× faster),
#: webp-log16 4 (0.7 % smaller than 5 and 6 on the 512² views, 1.5× faster than 5).
WEBP_LOG_METHOD = {"webp-log12": 5, "webp-log16": 4}
#: libwebp effort of lossless colour: 4. Method 6 makes files 1.6–3.5 % smaller in 4.5–35× the time
#: (a 64² tiny view 3.6 s against 0.1 s, a 512² view 18.7 s against 2.1 s); lossy colour keeps 6.
WEBP_LOSSLESS_COLOUR_METHOD = 4


def _webp_bytes(codes: np.ndarray, quality: int | None, method: int | None = None) -> bytes:
    """The WebP file of ``codes``: lossy at ``quality`` (0 … 100), lossless (exact) for None; ``method``
    None = ``WEBP_LOSSLESS_COLOUR_METHOD`` lossless, 6 lossy."""
    import io

    from PIL import Image

    if max(codes.shape[:2]) > WEBP_MAX_SIDE:
        raise ValueError(f"{codes.shape=} but WebP stores at most {WEBP_MAX_SIDE} pixels a side "
                         f"(face size ≤ {WEBP_MAX_SIDE // 6})")
    if quality is not None and not 0 <= quality <= 100:
        raise ValueError(f"{quality=} but expected 0 … 100 (or None for lossless)")
    if method is None:
        method = WEBP_LOSSLESS_COLOUR_METHOD if quality is None else 6
    opts = {"lossless": True, "quality": 100, "method": method, "exact": True} if quality is None else \
        {"lossless": False, "quality": int(quality), "method": method}
    buf = io.BytesIO()
    Image.fromarray(codes).save(buf, format="WEBP", **opts)
    return buf.getvalue()


def _write_webp(path: Path, codes: np.ndarray, quality: int | None, method: int | None = None) -> None:
    write_bytes(path, _webp_bytes(codes, quality, method))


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


def write_colour_for_psnr(path: str | Path, linear_rgb: np.ndarray, target_db: float) -> tuple[int | None, float]:
    """Write a (6S, S, 3) strip as the lossiest ``webp-srgb8`` whose PSNR against its exact
    8-bit codes is ≥ ``target_db``: bisection over the WebP quality (7 encodes); lossless
    when even quality 100 falls short. Returns (quality or None, PSNR in dB)."""
    from PIL import Image

    from .metrics import psnr_db

    rgb = np.asarray(linear_rgb)
    _strip_shape(rgb, 3)
    codes = COLOUR_CODECS["webp-srgb8"].encode(rgb)

    def trial(q: int) -> tuple[bytes, float]:
        import io

        data = _webp_bytes(codes, q)
        with Image.open(io.BytesIO(data)) as im:
            db = psnr_db(codes, np.asarray(im.convert("RGB")))
        return data, float("inf") if db is None else db

    best = trial(100)
    if best[1] < target_db:
        _write_webp(Path(path), codes, None)
        return None, float("inf")
    lo, hi, best_q = 0, 100, 100
    while lo < hi:
        mid = (lo + hi) // 2
        got = trial(mid)
        if got[1] >= target_db:
            hi, best_q, best = mid, mid, got
        else:
            lo = mid + 1
    write_bytes(Path(path), best[0])
    return best_q, best[1]


#: Colour encodings whose stored codes are the sRGB8 codes themselves (``read_srgb8_codes``).
SRGB8_COLOUR_ENCODINGS = ("png-srgb8", "webp-srgb8")


def read_srgb8_codes(path: str | Path, encoding: str) -> np.ndarray:
    """The (6S, S, 3) uint8 sRGB codes of a ``png-srgb8`` or ``webp-srgb8`` strip, as stored.

    No trip through linear float: the viewer uploads these codes as they are."""
    path = Path(path)
    if encoding == "png-srgb8":
        return _read_png(path, ("RGB",), "an 8-bit RGB PNG")
    if encoding == "webp-srgb8":
        return _read_png(path, ("RGB",), "an 8-bit RGB WebP", fmt="WEBP")
    raise ValueError(f"{encoding!r} does not store sRGB8 codes; one of {SRGB8_COLOUR_ENCODINGS} does")


def read_colour(path: str | Path, encoding: str) -> np.ndarray:
    """Read a colour strip as linear RGB float32 (6S, S, 3)."""
    if encoding in SRGB8_COLOUR_ENCODINGS:
        codes = read_srgb8_codes(path, encoding)
    else:
        codes = read_exr_rgb(Path(path))
    return COLOUR_CODECS[encoding].decode(codes)


def write_depth(path: str | Path, encoding: str, depth_m: np.ndarray, params: Params) -> Path:
    """Write a (6S, S) radial-depth strip (metres, +inf = sky) atomically in ``encoding``."""
    d = np.asarray(depth_m)
    _strip_shape(d, None)
    codes = DEPTH_CODECS[encoding].encode(d, params)
    if encoding == "exr-float32":
        write_exr(path, {"Z": codes}, half=False)
    elif encoding in WEBP_LOG_DEPTHS:
        rgb = np.stack([codes & 255, codes >> 8, np.zeros_like(codes)], axis=-1).astype(np.uint8)
        _write_webp(Path(path), rgb, None, method=WEBP_LOG_METHOD[encoding])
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
    if encoding in WEBP_LOG_DEPTHS:
        return read_webp_log_codes(path, encoding)
    codes = _read_png(path, ("I;16", "I;16B", "I"), "a 16-bit greyscale PNG")
    if codes.min(initial=0) < 0 or codes.max(initial=0) > 65535:
        raise InputError(path, "expected 16-bit codes in 0..65535")
    return codes.astype(np.uint16)


def read_webp_log_codes(path: str | Path, encoding: str) -> np.ndarray:
    """The uint16 codes (0 … N) of a ``webp-log12`` (N = 4095) or ``webp-log16`` (N = 65535)
    file: R + 256·G of a lossless RGB WebP.

    InputError naming the file when it is not a lossless WebP, not a cube strip (S × 6S),
    or a texel has G > N >> 8 (15 for webp-log12) or B ≠ 0 (another encoding, or a lossy file)."""
    path, g_max = Path(path), DEPTH_CODECS[encoding].max_code >> 8
    if (kind := _webp_bitstream(path)) != "VP8L":
        raise InputError(path, f"expected a lossless WebP (VP8L) for {encoding}, got {kind}")
    rgb = _read_png(path, ("RGB",), "an 8-bit RGB lossless WebP", fmt="WEBP")
    if rgb.shape[0] != 6 * rgb.shape[1]:
        raise InputError(path, f"image is {rgb.shape[1]}×{rgb.shape[0]}, expected a cube strip S × 6S")
    if (bad := (rgb[..., 1] > g_max) | (rgb[..., 2] != 0)).any():
        y, x = np.argwhere(bad)[0]
        what = "B ≠ 0" if g_max == 255 else f"G > {g_max} or B ≠ 0"
        raise InputError(path, f"{int(bad.sum())} texel(s) with {what} (first at x={x}, y={y}: "
                               f"RGB {rgb[y, x].tolist()}): not {encoding} codes (a lossy or foreign file)")
    return rgb[..., 0].astype(np.uint16) | (rgb[..., 1].astype(np.uint16) << 8)


def read_log12_codes(path: str | Path) -> np.ndarray:
    """``read_webp_log_codes(path, "webp-log12")``."""
    return read_webp_log_codes(path, "webp-log12")


def _webp_bitstream(path: Path) -> str:
    """'VP8L' for a lossless WebP, else what the file is instead (a lossy WebP, not a WebP, …)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot read WebP: {exc}") from exc
    if len(data) < 16 or data[:4] != b"RIFF" or data[8:12] != b"WEBP":
        return "a file that is not WebP"
    at = 12
    while at + 8 <= len(data):
        tag, size = data[at:at + 4], int.from_bytes(data[at + 4:at + 8], "little")
        if tag in (b"VP8L", b"VP8 "):
            return "VP8L" if tag == b"VP8L" else "a lossy WebP (VP8)"
        at += 8 + size + (size & 1)
    return "a WebP without an image chunk"


def read_depth(path: str | Path, encoding: str, params: Params) -> np.ndarray:
    """Read a depth strip as radial metres float32 (6S, S), sky = +inf."""
    return DEPTH_CODECS[encoding].decode(read_depth_codes(path, encoding), params)

