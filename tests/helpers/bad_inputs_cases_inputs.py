"""Bad-input cases of the captured inputs: captures, the vehicle mask, GPS and GCP CSV files."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from tests.helpers.bad_inputs_base import (
    Case,
    drop_column,
    garbage,
    png_bomb,
    save_image,
    set_column,
    text_file,
    truncate,
)

CAP = "inputs/captures"
RAW = ("--source", "raw")


def _rgb48(path: Path) -> None:
    """Rewrite a capture as a 16-bit-per-channel RGB PNG (Pillow itself writes only 8-bit RGB)."""
    from PIL import Image

    with Image.open(path) as im:
        rgb = np.asarray(im.convert("RGB"), np.uint16) * 257
    h, w, _ = rgb.shape

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    rows = b"".join(b"\x00" + r.astype(">u2").tobytes() for r in rgb)
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def _all_white(path: Path) -> None:
    from PIL import Image

    with Image.open(path) as im:
        Image.new("L", im.size, 255).save(path)


def _capture_cases() -> list[Case]:
    c = "captures"
    return [
        Case("capture-truncated", "reconstruct", c, f"{CAP}/c003.png", "cut to half its bytes",
             lambda p: truncate(p / CAP / "c003.png"), r"truncated or corrupt image", "c003.png"),
        Case("capture-not-an-image", "complete-sky", c, f"{CAP}/c002.png", "a text file named .png",
             lambda p: text_file(p / CAP / "c002.png"), r"not a readable image", "c002.png"),
        Case("capture-wrong-aspect", "resample", c, f"{CAP}/c001.png", "64 × 64, not 2:1 equirect",
             lambda p: save_image(p / CAP / "c001.png", "RGB", (64, 64)), r"is not equirectangular", "c001.png",
             RAW),
        Case("capture-16-bit-grey", "reconstruct", c, f"{CAP}/c004.png", "16-bit greyscale PNG",
             lambda p: save_image(p / CAP / "c004.png", "I;16"), r"16-bit samples .*must be 8-bit", "c004.png"),
        Case("capture-16-bit-rgb", "complete-sky", c, f"{CAP}/c001.png", "16 bits per channel RGB PNG",
             lambda p: _rgb48(p / CAP / "c001.png"), r"16-bit samples \(PNG bit depth 16\); a capture must be 8-bit", "c001.png"),
        Case("capture-greyscale", "complete-sky", c, f"{CAP}/c005.png", "8-bit greyscale (mode L)",
             lambda p: save_image(p / CAP / "c005.png", "L"), r"greyscale \(mode L\); a capture must be", "c005.png"),
        Case("capture-cmyk", "reconstruct", c, f"{CAP}/c001.png", "a CMYK JPEG (named .png)",
             lambda p: save_image(p / CAP / "c001.png", "CMYK", fmt="JPEG"), r"CMYK colour", "c001.png"),
        Case("capture-decompression-bomb", "resample", c, f"{CAP}/c003.png",
             "PNG header claiming 200 000 × 100 000 pixels", lambda p: png_bomb(p / CAP / "c003.png"),
             r"refused as a decompression bomb", "c003.png", RAW),
        Case("capture-truncated-demo", "reconstruct", c, f"{CAP}/c005.png", "a demo capture cut to half",
             lambda p: truncate(p / CAP / "c005.png"), r"truncated or corrupt image", "c005.png", base="tiny"),
    ]


def _mask_cases() -> list[Case]:
    c, m = "masks", "inputs/mask.png"
    return [
        Case("mask-wrong-size", "reconstruct", c, m, "half the captures' size",
             lambda p: save_image(p / m, "L", (32, 16)), r"size 32×16 differs from the captures' 64×32", "mask.png"),
        Case("mask-all-masked", "complete-sky", c, m, "every pixel white (masked)",
             lambda p: _all_white(p / m), r"the mask covers every pixel", "mask.png"),
        Case("mask-not-an-image", "resample", c, m, "random bytes", lambda p: garbage(p / m),
             r"not a readable image", "mask.png"),
        Case("mask-all-masked-demo", "reconstruct", c, m, "the demo mask, every pixel white",
             lambda p: _all_white(p / m), r"the mask covers every pixel", "mask.png", base="tiny"),
    ]


def _gps_cases() -> list[Case]:
    c, g = "GPS CSV", "inputs/gps.csv"
    return [
        Case("gps-missing-column", "reconstruct", c, g, "no lon_deg column", lambda p: drop_column(p / g, "lon_deg"),
             r"missing column\(s\) lon_deg", "gps.csv"),
        Case("gps-nan", "reconstruct", c, g, "every latitude NaN", lambda p: set_column(p / g, "lat_deg", "NaN"),
             r"0 usable GPS fix\(es\).*lat_deg is NaN", "gps.csv"),
        Case("gps-lat-out-of-range", "reconstruct", c, g, "every latitude 91.5°",
             lambda p: set_column(p / g, "lat_deg", "91.5"), r"lat_deg = 91\.5 is beyond ±90", "gps.csv"),
        Case("gps-lon-out-of-range", "reconstruct", c, g, "every longitude 200°",
             lambda p: set_column(p / g, "lon_deg", "200"), r"lon_deg = 200 is beyond ±180", "gps.csv"),
        Case("gps-unknown-image", "reconstruct", c, g, "a row naming a capture that does not exist",
             lambda p: set_column(p / g, "image", "inputs/captures/c999.png", slice(2, 3)),
             r"line 3: 'inputs/captures/c999.png' is not among the captures", "gps.csv"),
        Case("gps-text-number", "reconstruct", c, g, "a latitude written as text",
             lambda p: set_column(p / g, "lat_deg", "north", slice(1, 2)), r"line 2: .*expected a number, got 'north'",
             "gps.csv"),
        Case("gps-binary", "reconstruct", c, g, "random bytes", lambda p: garbage(p / g), r"not UTF-8 text", "gps.csv"),
        Case("gps-missing-column-demo", "reconstruct", c, g, "the demo GPS without height_m",
             lambda p: drop_column(p / g, "height_m"), r"missing column\(s\) height_m", "gps.csv", base="tiny"),
    ]


def _gcp_cases() -> list[Case]:
    c, g, o = "GCP CSV", "inputs/gcp.csv", "inputs/gcp_observations.csv"
    return [
        Case("gcp-missing-column", "reconstruct", c, g, "no height_m column", lambda p: drop_column(p / g, "height_m"),
             r"missing column\(s\) height_m", "gcp.csv"),
        Case("gcp-nan", "reconstruct", c, g, "a latitude NaN", lambda p: set_column(p / g, "lat_deg", "nan", slice(2, 3)),
             r"line 3: lat_deg is nan; a control point needs finite values", "gcp.csv"),
        Case("gcp-lat-out-of-range", "reconstruct", c, g, "a latitude of -95°",
             lambda p: set_column(p / g, "lat_deg", "-95", slice(1, 2)), r"line 2: lat_deg = -95 is beyond ±90", "gcp.csv"),
        Case("gcp-obs-unknown-image", "reconstruct", c, o, "an observation in a capture that does not exist",
             lambda p: set_column(p / o, "image", "c042.png", slice(4, 5)), r"line 5: 'c042.png' is not among the captures",
             "gcp_observations.csv"),
        Case("gcp-obs-unknown-gcp", "reconstruct", c, o, "an observation of a GCP the GCP file lacks",
             lambda p: set_column(p / o, "gcp", "GCP9", slice(1, 2)), r"line 2: GCP 'GCP9' is not in the GCP file",
             "gcp_observations.csv"),
        Case("gcp-obs-outside-image", "reconstruct", c, o, "x_px beyond the capture's width",
             lambda p: set_column(p / o, "x_px", "640", slice(3, 4)), r"line 4: x_px = 640 is outside the image",
             "gcp_observations.csv"),
        Case("gcp-obs-binary", "reconstruct", c, o, "random bytes", lambda p: garbage(p / o), r"not UTF-8 text",
             "gcp_observations.csv"),
        Case("gcp-obs-missing", "reconstruct", c, o, "gcp.csv without its observations file",
             lambda p: (p / o).unlink(), r"GCP observations not found .* but gcp\.csv is there", "gcp_observations.csv"),
        Case("gcp-obs-unknown-image-demo", "reconstruct", c, o, "a demo observation naming no capture",
             lambda p: set_column(p / o, "image", "inputs/captures/x.png", slice(1, 2)),
             r"line 2: 'inputs/captures/x\.png' is not among the captures", "gcp_observations.csv", base="tiny"),
    ]


def cases() -> list[Case]:
    return [*_capture_cases(), *_mask_cases(), *_gps_cases(), *_gcp_cases()]
