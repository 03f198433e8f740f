"""The captured panoramas as the VDTM samples them: which file, what resolution, what validity.

Two sources (``CaptureSource``): the HDR captures of ``mrgrid complete-sky``
(``sky/captures/<stem>.exr``, linear, the vehicle-occluded sky filled) or the raw 8-bit
sRGB captures (``inputs/captures/*``, linearised with ``decode_srgb8``). Either way the
image is the capture's equirect in its own pano frame, as it lies in the file.

Each loaded image is RGBA float16 (H, W, 4): RGB linear and A a validity code built
from ``inputs/mask.png`` (white = the vehicle): 1 where the pixel is a real view (any ray
may use it), 0.5 where only sky rays may (the vehicle's mask above the world horizon in
a completed capture, which complete-sky filled with sky), 0 where nothing may (the
vehicle itself). Images are halved (2 × 2 box filter) while wider than the width the
cube faces need, so memory is bounded by the output resolution, not the captures'.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from mrgrid.conventions import decode_srgb8, equirect_dirs
from mrgrid.errors import InputError
from mrgrid.exr import read_exr_rgb
from mrgrid.images import (
    EXPOSURE_FILE,
    check_capture,
    image_size,
    read_exposures,
    read_mask,
    read_rgb8,
)
from mrgrid.poses import PoseSet
from mrgrid.project import Project
from operators.complete_sky.inputs import completed_capture_path


class CaptureSource(StrEnum):
    """Which images the resampling blends."""

    AUTO = "auto"
    """Completed HDR captures when complete-sky has written them all, else the raw captures (warned)."""
    COMPLETED = "completed"
    """``sky/captures/<stem>.exr`` from complete-sky (an error if one is missing)."""
    RAW = "raw"
    """``inputs/captures/*`` linearised 8-bit sRGB; the vehicle's mask is never used."""


@dataclass(frozen=True)
class CaptureRef:
    """One registered capture: its pose and the file the resampling reads."""

    name: str
    """Image path relative to the project root, as in poses.json."""
    path: Path
    """The file read (completed EXR or raw image)."""
    world_from_pano: np.ndarray
    """(3, 3) rotation."""
    centre: np.ndarray
    """(3,) ENU metres."""
    stops: float = 0.0
    """Exposure of a raw capture (``inputs/exposure.csv``): linear pixel = radiance × 2^stops (0 for completed EXRs)."""


@dataclass
class CaptureSet:
    """The registered captures of a project, resolved against one source."""

    captures: list[CaptureRef]
    """In poses.json order."""
    source: CaptureSource
    """COMPLETED or RAW (AUTO resolved)."""
    size: tuple[int, int]
    """Native (width, height), the same for every capture."""
    mask: np.ndarray | None
    """(H, W) bool, True = the vehicle (``inputs/mask.png``), or None when there is none."""
    warnings: list[str]
    """What the user should know (raw source used, unregistered captures left out)."""
    files: list[Path]
    """Every file read (for the fingerprint)."""

    @property
    def centres(self) -> np.ndarray:
        return np.stack([c.centre for c in self.captures])


def resolve_captures(project: Project, source: CaptureSource, verify: bool = False) -> CaptureSet:
    """Match poses to files, check that every file exists and has one size; errors name the file.
    ``verify``: read every raw capture whole (``check_capture``), so a truncated one fails before work."""
    poses_path = project.path("reconstruction", "poses.json")
    poses = PoseSet.read(poses_path)
    regs = poses.registered()
    if not regs:
        raise InputError(poses_path, "no registered panorama: nothing to resample from")
    source = CaptureSource(source)
    warnings = []
    if len(regs) < len(poses.panoramas):
        left = [p.image for p in poses.panoramas if not p.registered]
        warnings.append(f"{len(left)} unregistered capture(s) left out: {', '.join(left[:5])}")
    source = _resolve_source(project, [p.image for p in regs], source, warnings)
    exposure_file = project.path("inputs", EXPOSURE_FILE)
    exposures = read_exposures(exposure_file) if source == CaptureSource.RAW else {}
    refs = []
    for n, p in enumerate(regs):
        path = completed_capture_path(project, p.image) if source == CaptureSource.COMPLETED else project.root / p.image
        if not path.is_file():
            hint = "re-run `mrgrid complete-sky`, or pass --source raw" if source == CaptureSource.COMPLETED \
                else f"listed in {poses_path} (panoramas[{n}].image) but missing"
            raise InputError(path, f"capture image not found ({hint})")
        refs.append(CaptureRef(p.image, path, np.asarray(p.rotation, float), np.asarray(p.centre, float),
                               exposures.get(p.image, 0.0)))
    size = _common_size(refs, verify)
    mask_path = project.path("inputs", "mask.png")
    mask = _read_mask(mask_path, size) if mask_path.is_file() else None
    if mask is None:
        warnings.append("no inputs/mask.png: every capture pixel is taken as a real view")
    files = [poses_path, *(r.path for r in refs), *([mask_path] if mask is not None else [])]
    if exposures:
        files.append(exposure_file)
    return CaptureSet(refs, source, size, mask, warnings, files)


def _resolve_source(project: Project, images: list[str], source: CaptureSource, warnings: list[str]) -> CaptureSource:
    if source != CaptureSource.AUTO:
        if source == CaptureSource.RAW:
            warnings.append("raw 8-bit captures used (source raw): the occluded sky is not completed")
        return source
    have = [completed_capture_path(project, im).is_file() for im in images]
    if all(have):
        return CaptureSource.COMPLETED
    if any(have):
        lost = completed_capture_path(project, images[have.index(False)])
        raise InputError(lost, f"complete-sky wrote {sum(have)}/{len(have)} captures; re-run "
                               "`mrgrid complete-sky`, or pass --source raw")
    warnings.append("no completed captures (sky/captures/*.exr): raw 8-bit captures used; "
                    "run `mrgrid complete-sky` first for HDR views with the occluded sky filled")
    return CaptureSource.RAW


def _common_size(refs: list[CaptureRef], verify: bool = False) -> tuple[int, int]:
    size = None
    for r in refs:
        s = image_size(r.path) if r.path.suffix.lower() == ".exr" else check_capture(r.path, verify)
        if s[0] != 2 * s[1]:
            raise InputError(r.path, f"size {s[0]}×{s[1]} is not equirectangular (width = 2 × height)")
        if size is not None and s != size:
            raise InputError(r.path, f"size {s[0]}×{s[1]} differs from the other captures' {size[0]}×{size[1]}")
        size = s
    assert size is not None
    return size


def _read_mask(path: Path, size: tuple[int, int]) -> np.ndarray:
    mask = read_mask(path)
    if mask.shape != (size[1], size[0]):
        raise InputError(path, f"size {mask.shape[1]}×{mask.shape[0]} differs from the captures' {size[0]}×{size[1]}")
    return mask


def load_width(native_width: int, max_width: int) -> int:
    """The width an image is loaded at: halved while wider than ``max_width`` (and even)."""
    w = int(native_width)
    while w > max_width and w % 4 == 0:
        w //= 2
    return w


def load_capture(ref: CaptureRef, captures: CaptureSet, width: int) -> np.ndarray:
    """RGBA float16 (H', W', 4) of one capture at ``width`` (module docstring for A)."""
    if ref.path.suffix.lower() == ".exr":
        rgb = read_exr_rgb(ref.path)
    else:
        rgb = _read_srgb8(ref.path) * np.float32(2.0 ** -ref.stops)
    if not np.all(np.isfinite(rgb)):
        rgb = np.nan_to_num(rgb, nan=0.0, posinf=65504.0, neginf=0.0)
    alpha = np.ones(rgb.shape[:2], np.float32)
    if captures.mask is not None:
        sky_ok = 0.0
        if captures.source == CaptureSource.COMPLETED:
            up = (equirect_dirs(rgb.shape[1], rgb.shape[0]) @ ref.world_from_pano.T)[..., 2] >= 0.0
            sky_ok = np.where(up, 0.5, 0.0)
        alpha = np.where(captures.mask, sky_ok, 1.0).astype(np.float32)
    img = np.concatenate([np.maximum(rgb, 0.0), alpha[..., None]], axis=-1)
    while img.shape[1] > width:
        img = 0.25 * (img[0::2, 0::2] + img[1::2, 0::2] + img[0::2, 1::2] + img[1::2, 1::2])
    return np.clip(img, 0.0, 65504.0).astype(np.float16)


def _read_srgb8(path: Path) -> np.ndarray:
    return decode_srgb8(read_rgb8(path))
