"""Options of step ``package`` (``PackageOptions``), its choices and file names."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from mrgrid.errors import InputError

STEP = "package"
STATE_FILE = "package.json"
#: Source folder role of each variant, and its label in the viewer.
VARIANT_SOURCES = {"mr": ("mr_views", "Mixed reality"), "real": ("real_views", "Real only")}


class ColourChoice(enum.StrEnum):
    """Online colour encodings (``mrgrid.encodings``)."""

    WEBP = "webp-srgb8"
    """8-bit sRGB WebP, lossy at ``colour_quality`` or lossless."""
    PNG = "png-srgb8"
    """8-bit sRGB PNG, lossless."""


class DepthChoice(enum.StrEnum):
    """Online depth encodings (``mrgrid.encodings``)."""

    INVERSE16 = "png16-inverse"
    """16-bit PNG of near/d: precision where the visibility test needs it."""
    LINEAR16 = "png16-linear"
    """16-bit PNG linear in d between near and far."""
    LINEAR8 = "png8-linear"
    """8-bit PNG linear in d (the paper's 8-bit depth)."""
    LOG12 = "webp-log12"
    """12-bit log code in a lossless WebP (R, G): decodable by a browser, a third of png16-inverse's bytes."""
    LOG16 = "webp-log16"
    """16-bit log code in a lossless WebP (R, G), the default: decodable by a browser, a quarter smaller
    than png16-inverse and fewer visibility decisions changed (docs/online-dataset.md)."""
    FLOAT32 = "exr-float32"
    """float32 OpenEXR: the views' depth unquantised (large; for measuring what the others lose)."""


@dataclass(kw_only=True)
class PackageOptions:
    """Options of ``mrgrid package``."""

    colour_encoding: ColourChoice = ColourChoice.WEBP
    """Colour files: webp-srgb8 (lossy at colour_quality, or lossless) or png-srgb8 (lossless)."""
    colour_quality: int = 90
    """WebP quality 0 … 100 of lossy colour (with --no-lossless; docs/online-dataset.md has the measured PSNR)."""
    lossless: bool = True
    """Lossless WebP colour (the exact 8-bit sRGB codes); --no-lossless for lossy WebP at colour_quality:
    about 2.3× smaller a point at 512² faces, but the evaluation's error budget measures it as one of the
    largest losses of fidelity (docs/evaluate.md)."""
    colour_psnr_db: float = 0.0
    """With lossy WebP (--no-lossless): per point and variant the lowest quality whose PSNR against the
    exact 8-bit codes reaches this many dB (bisection, 7 encodes; e.g. 40 for a network dataset);
    0 = the fixed colour_quality."""
    depth_encoding: DepthChoice = DepthChoice.LOG16
    """Depth files: webp-log16 (browser-decodable, the default), webp-log12 (smaller, coarser), png16-inverse,
    png16-linear or png8-linear (the paper's 8 bits)."""
    near_m: float | None = None
    """Depth near_m; None = 0.9 × the smallest depth in the views (rounded down to two digits)."""
    far_m: float | None = None
    """Depth far_m of the linear and log encodings; None = 1.1 × the largest finite depth in the views."""
    variants: tuple[str, ...] = ("mr", "real")
    """Variants to package, from mr_views/ (mr) and real_views/ (real); the first is the default view."""
    allow_missing: bool = False
    """Package the points that have every variant's view and list the others in missing_points (viewers
    blend round them); off (default): a point a source lacks (not made, missing, corrupt) stops the step,
    naming every such point and why, and nothing is written."""
    mesh: bool = True
    """Include online/mesh.glb (made by ``mrgrid simplify``); off = a dataset without geometry."""

    def validate(self) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("colour_quality", 0 <= self.colour_quality <= 100, "expected 0 … 100"),
            ("colour_psnr_db", self.colour_psnr_db == 0 or 20 <= self.colour_psnr_db <= 80,
             "expected 0 (off) or 20 … 80 dB"),
            ("near_m", self.near_m is None or self.near_m > 0, "expected > 0 metres"),
            ("far_m", self.far_m is None or self.far_m > (self.near_m or 0), "expected > near_m"),
            ("variants", bool(self.variants) and len(set(self.variants)) == len(self.variants)
             and set(self.variants) <= set(VARIANT_SOURCES), f"expected distinct names from {sorted(VARIANT_SOURCES)}"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")

    @property
    def quality(self) -> int | None:
        """The WebP quality actually used (None for PNG or lossless)."""
        lossy = self.colour_encoding == ColourChoice.WEBP and not self.lossless
        return self.colour_quality if lossy else None
