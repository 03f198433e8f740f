"""The inputs of complete-sky, read and validated: captures with poses, the mask, the sun.

Every error is an InputError naming the file (and the field): a missing or unreadable
mask, one of another size than the captures or covering every pixel, a capture without
a pose, a pose naming a missing file, no capture time or one without a time zone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from mrgrid.conventions import decode_srgb8
from mrgrid.errors import InputError
from mrgrid.images import EXPOSURE_FILE, check_capture, image_size, read_exposures, read_mask
from mrgrid.poses import PoseSet
from mrgrid.project import Project
from mrgrid.solar import SolarPosition, parse_time, solar_position

CAPTURE_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass
class Capture:
    """One capture to complete."""

    image: str
    """Path relative to the project root (as in poses.json)."""
    path: Path
    """Absolute path of the 8-bit sRGB file."""
    world_from_pano: np.ndarray
    """(3, 3) rotation."""
    output: Path
    """Its completed EXR."""
    stops: float = 0.0
    """Its exposure (``inputs/exposure.csv``): linear pixel = radiance × 2^stops."""


@dataclass
class SkyInputs:
    """Everything the step reads, validated."""

    captures: list[Capture]
    """The captures with a pose, in pose order."""
    unregistered: list[str]
    """Captures left out for want of a pose (only with ``skip_unregistered``)."""
    mask_path: Path
    """inputs/mask.png."""
    missing: np.ndarray
    """(H, W) bool, True = occluded by the vehicle, the same in every capture."""
    sun: SolarPosition
    """The sun at the capture time."""
    files: list[Path] = field(default_factory=list)
    """Every input file (for the fingerprint)."""



def completed_capture_path(project: Project, image: str) -> Path:
    """Where complete-sky writes the HDR version of capture ``image`` (``sky/captures/<stem>.exr``).

    The one owner of that naming: the resample step reads the completed captures through it.
    """
    return project.path("sky", "captures", f"{Path(image).stem}.exr")

def load_inputs(project: Project, skip_unregistered: bool = False, verify: bool = True) -> SkyInputs:
    """Read and validate the step's inputs; every error names the file (and field). ``verify``: read
    every capture whole (a truncated one fails before anything is written); status reads headers only."""
    settings = project.load()
    poses_path = project.path("reconstruction", "poses.json")
    poses = PoseSet.read(poses_path)
    captures, unregistered = _match_captures(project, poses, poses_path, skip_unregistered)
    mask_path = project.path("inputs", "mask.png")
    missing = _read_mask(mask_path)
    for cap in captures:
        _check_size(cap.path, missing.shape, verify)
    sun = solar_position(
        _capture_time(project, settings.site.capture_time_utc, poses),
        settings.site.lat_deg, settings.site.lon_deg, settings.site.height_m,
    )
    files = [project.settings_file, poses_path, mask_path, *(c.path for c in captures)]
    if (exposure := project.path("inputs", EXPOSURE_FILE)).is_file():
        files.append(exposure)
    return SkyInputs(captures, unregistered, mask_path, missing, sun, files)


def _capture_files(project: Project) -> dict[str, Path]:
    folder = project.path("captures")
    files = sorted(p for p in folder.glob("*") if p.suffix.lower() in CAPTURE_SUFFIXES) if folder.is_dir() else []
    if not files:
        raise InputError(folder, f"no captures ({', '.join(CAPTURE_SUFFIXES)}) found")
    return {p.relative_to(project.root).as_posix(): p for p in files}


def _match_captures(
    project: Project, poses: PoseSet, poses_path: Path, skip_unregistered: bool
) -> tuple[list[Capture], list[str]]:
    files = _capture_files(project)
    by_image = poses.by_image()
    for n, pano in enumerate(poses.panoramas):
        if pano.image not in files:
            raise InputError(poses_path, f"{pano.image!r} is not in {project.path('captures')}", f"panoramas[{n}].image")
    unposed = [img for img in files if img not in by_image or not by_image[img].registered]
    if unposed and not skip_unregistered:
        raise InputError(
            poses_path,
            f"{len(unposed)} capture(s) have no pose: {', '.join(unposed[:5])}{' …' if len(unposed) > 5 else ''} "
            "(re-run `mrgrid reconstruct`, or pass --skip-unregistered to leave them out)",
        )
    exposure_file = project.path("inputs", EXPOSURE_FILE)
    exposures = read_exposures(exposure_file)
    if unknown := sorted(set(exposures) - set(files)):
        raise InputError(exposure_file, f"{unknown[0]!r} is not a capture in {project.path('captures')}", "image")
    captures, stems = [], set()
    for pano in poses.registered():
        stem = Path(pano.image).stem
        if stem in stems:
            raise InputError(files[pano.image], f"two captures share the name {stem!r}; outputs would collide")
        stems.add(stem)
        out = completed_capture_path(project, pano.image)
        captures.append(Capture(pano.image, files[pano.image], np.asarray(pano.rotation, float), out,
                                exposures.get(pano.image, 0.0)))
    if not captures:
        raise InputError(poses_path, "no registered panorama: nothing to complete")
    return captures, unposed


def _read_mask(path: Path) -> np.ndarray:
    if not path.is_file():
        raise InputError(path, "mask not found (white = occluded by the vehicle, same size as the captures)")
    missing = read_mask(path)
    if missing.all():
        raise InputError(path, "the mask covers every pixel: no capture would show any sky")
    return missing


def _check_size(path: Path, shape: tuple[int, ...], verify: bool) -> None:
    """An 8-bit colour equirect (``check_capture``; with ``verify`` read whole) of the mask's size."""
    size = image_size(path)  # first: a mask of another size is named before the capture's own problems
    if size != (shape[1], shape[0]):
        raise InputError(path, f"size {size[0]}×{size[1]} differs from inputs/mask.png {shape[1]}×{shape[0]}")
    check_capture(path, verify)


def _capture_time(project: Project, site_time: str | None, poses: PoseSet) -> datetime:
    if site_time is not None:
        try:
            return parse_time(site_time)
        except ValueError as exc:
            raise InputError(project.settings_file, str(exc), "site.capture_time_utc") from None
    times = [p.time_utc for p in poses.registered() if p.time_utc]
    if not times:
        raise InputError(
            project.settings_file,
            "no capture time (needed for the solar position); set it as ISO 8601 UTC, e.g. '2024-06-21T03:00:00Z'",
            "site.capture_time_utc",
        )
    try:
        parsed = sorted(parse_time(t) for t in times)
    except ValueError as exc:
        raise InputError(project.path("reconstruction", "poses.json"), str(exc), "panoramas[].time_utc") from None
    return parsed[len(parsed) // 2]


def read_capture(path: Path, saturation_code: int, stops: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(radiance: linear float32 RGB (H, W, 3) over 2^``stops``, saturated (H, W) bool) of an 8-bit sRGB capture."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            if im.mode not in ("RGB", "RGBA", "L", "P"):
                raise InputError(path, f"expected 8-bit sRGB, got mode {im.mode}")
            codes = np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(path, f"not a readable image ({exc})") from None
    return decode_srgb8(codes) * np.float32(2.0 ** -stops), codes.max(axis=-1) >= saturation_code
