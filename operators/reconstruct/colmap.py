"""Driving pycolmap: features, matching, mapping, and reading models back (pycolmap inside functions).

The stages follow ``pycolmap.panorama.run_perspective`` (rig-aware verification, no
matching within a frame, intrinsics and rig held fixed in bundle adjustment), with the
cube rig of ``rig.py`` instead of pycolmap's presets and a matcher chosen for flight
paths (``MatchMode``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.errors import InputError, MrgridError


class MatchMode(StrEnum):
    """Which image pairs are matched."""

    AUTO = "auto"
    """Exhaustive up to ``exhaustive_max_panoramas`` panoramas; beyond, spatial (GPS) when there are fixes, else sequential."""
    EXHAUSTIVE = "exhaustive"
    """Every pair of panoramas (small sets; quadratic cost)."""
    SEQUENTIAL = "sequential"
    """Each panorama with the next ``sequential_overlap`` in file-name order (= capture order along the flight)."""
    SPATIAL = "spatial"
    """Each panorama with its GPS neighbours within ``spatial_max_distance_m`` (flight paths that cross or loop)."""


class MapperKind(StrEnum):
    """COLMAP's mapper."""

    INCREMENTAL = "incremental"
    """Incremental SfM (may split a flight into several models; only the largest is kept)."""
    GLOBAL = "global"
    """Global SfM (GLOMAP-style rotation averaging and global positioning; the default)."""


@dataclass(frozen=True)
class SfmSettings:
    """What the SfM stages need (a subset of ``ReconstructOptions``)."""

    match_mode: MatchMode
    sequential_overlap: int
    spatial_max_distance_m: float
    exhaustive_max_panoramas: int
    mapper: MapperKind
    max_features: int
    peak_threshold: float
    domain_size_pooling: bool
    num_threads: int
    seed: int


@dataclass
class SfmResult:
    """The mapper's output."""

    models: dict[int, Any]
    """pycolmap Reconstructions of the virtual views, by index, in the SfM frame."""
    match_mode: MatchMode
    """The matcher actually used."""
    timings_s: dict[str, float] = field(default_factory=dict)
    """render, extract, match, map."""
    features: dict[str, Any] = field(default_factory=dict)
    """Keypoints per face, verified pairs."""


def choose_match_mode(mode: MatchMode, n_panos: int, have_gps: bool, exhaustive_max: int) -> MatchMode:
    """Resolve ``AUTO``."""
    if mode != MatchMode.AUTO:
        return mode
    if n_panos <= exhaustive_max:
        return MatchMode.EXHAUSTIVE
    return MatchMode.SPATIAL if have_gps else MatchMode.SEQUENTIAL


def run_sfm(
    processor: Any, pano_names: list[str], work_dir: Path, settings: SfmSettings,
    gps_enu: dict[str, np.ndarray], tick: Callable[[str], None],
) -> SfmResult:
    """Render the views, extract, match and map; ``tick(stage)`` after each stage."""
    import pycolmap

    timings: dict[str, float] = {}
    t0 = time.monotonic()
    for name in pano_names:
        processor.process(name)
    timings["render_s"] = time.monotonic() - t0
    tick("rendered views")
    db_path = work_dir / "database.db"
    if db_path.exists():
        db_path.unlink()
    t0 = time.monotonic()
    _extract(pycolmap, processor, db_path, settings)
    features = _feature_counts(pycolmap, db_path, processor)
    timings["extract_s"] = time.monotonic() - t0
    tick("features")
    t0 = time.monotonic()
    mode = choose_match_mode(settings.match_mode, len(pano_names), bool(gps_enu), settings.exhaustive_max_panoramas)
    if mode == MatchMode.SPATIAL:
        if not gps_enu:
            raise InputError(None, "spatial matching needs GPS fixes", "reconstruct option match_mode")
        _write_position_priors(pycolmap, db_path, processor, gps_enu)
    _match(pycolmap, db_path, mode, settings)
    features["verified_pairs"] = _verified_pairs(pycolmap, db_path)
    timings["match_s"] = time.monotonic() - t0
    tick("matches")
    t0 = time.monotonic()
    models = _map(pycolmap, db_path, work_dir, settings)
    timings["map_s"] = time.monotonic() - t0
    tick("mapping")
    return SfmResult(models, mode, timings, features)


def _extract(pycolmap: Any, processor: Any, db_path: Path, s: SfmSettings) -> None:
    camera = processor.rig_config.cameras[0].camera
    extraction = pycolmap.FeatureExtractionOptions(num_threads=s.num_threads, use_gpu=False)
    extraction.sift.max_num_features = s.max_features
    extraction.sift.peak_threshold = s.peak_threshold
    extraction.sift.domain_size_pooling = s.domain_size_pooling
    pycolmap.extract_features(
        db_path, processor.output_image_dir,
        reader_options=pycolmap.ImageReaderOptions(
            mask_path=processor.mask_dir, camera_model=camera.model_name, camera_params=camera.params_to_string()),
        camera_mode=pycolmap.CameraMode.PER_FOLDER, extraction_options=extraction,
    )
    with pycolmap.Database.open(db_path) as db:
        pycolmap.apply_rig_config([processor.rig_config], db)


def _feature_counts(pycolmap: Any, db_path: Path, processor: Any) -> dict[str, Any]:
    per_face = [0] * len(processor.rig_config.cameras)
    with pycolmap.Database.open(db_path) as db:
        images = db.read_all_images()
        for im in images:
            idx, _ = processor.split_image_name(im.name)
            per_face[idx] += db.num_keypoints_for_image(im.image_id)
    n_panos = max(1, len(images) // max(1, len(per_face)))
    return {"keypoints_per_face_mean": [k / n_panos for k in per_face], "images": len(images)}


def _verified_pairs(pycolmap: Any, db_path: Path) -> int:
    with pycolmap.Database.open(db_path) as db:
        return int(db.num_verified_image_pairs())


def _write_position_priors(pycolmap: Any, db_path: Path, processor: Any, gps_enu: dict[str, np.ndarray]) -> None:
    """One position prior (ENU metres) per virtual image, for the spatial pair generator."""
    with pycolmap.Database.open(db_path) as db:
        for im in db.read_all_images():
            pano = processor.split_image_name(im.name)[1]
            if pano not in gps_enu:
                continue
            prior = pycolmap.PosePrior(
                position=np.asarray(gps_enu[pano], float).reshape(3, 1),
                coordinate_system=pycolmap.PosePriorCoordinateSystem.CARTESIAN,
                corr_data_id=pycolmap.data_t(pycolmap.sensor_t(pycolmap.SensorType.CAMERA, im.camera_id), im.image_id),
            )
            db.write_pose_prior(prior)


def _match(pycolmap: Any, db_path: Path, mode: MatchMode, s: SfmSettings) -> None:
    matching = pycolmap.FeatureMatchingOptions(num_threads=s.num_threads, use_gpu=False)
    matching.rig_verification = True  # exact sensor_from_rig: verify with the rig constraint
    matching.skip_image_pairs_in_same_frame = True  # the faces of one panorama do not overlap
    if mode == MatchMode.EXHAUSTIVE:
        pycolmap.match_exhaustive(db_path, matching_options=matching)
    elif mode == MatchMode.SEQUENTIAL:
        pairing = pycolmap.SequentialPairingOptions(overlap=s.sequential_overlap, expand_rig_images=True)
        pycolmap.match_sequential(db_path, matching_options=matching, pairing_options=pairing)
    elif mode == MatchMode.SPATIAL:
        pairing = pycolmap.SpatialPairingOptions(ignore_z=False, max_distance=s.spatial_max_distance_m)
        pycolmap.match_spatial(db_path, matching_options=matching, pairing_options=pairing)
    else:
        raise ValueError(f"{mode=} but expected a resolved MatchMode.")


def _map(pycolmap: Any, db_path: Path, work_dir: Path, s: SfmSettings) -> dict[int, Any]:
    out = work_dir / "sparse"
    if out.exists():
        import shutil

        shutil.rmtree(out)
    out.mkdir(parents=True)
    image_dir = work_dir / "images"
    if s.mapper == MapperKind.INCREMENTAL:
        opts = pycolmap.IncrementalPipelineOptions(
            num_threads=s.num_threads, random_seed=s.seed, ba_refine_sensor_from_rig=False,
            ba_refine_focal_length=False, ba_refine_principal_point=False, ba_refine_extra_params=False)
        return dict(pycolmap.incremental_mapping(db_path, image_dir, out, opts))
    opts = pycolmap.GlobalPipelineOptions(
        num_threads=s.num_threads, random_seed=s.seed,
        mapper=pycolmap.GlobalMapperOptions(num_threads=s.num_threads, random_seed=s.seed,
                                            refine_sensor_from_rig=False))
    opts.mapper.bundle_adjustment.refine_focal_length = False
    opts.mapper.bundle_adjustment.refine_principal_point = False
    opts.mapper.bundle_adjustment.refine_extra_params = False
    return dict(pycolmap.global_mapping(db_path, image_dir, out, opts))


def largest_model(models: dict[int, Any]) -> tuple[int, Any]:
    """(index, model) with the most registered frames; MrgridError when there is none."""
    if not models:
        raise MrgridError("SfM built no model: too few features or matches between the panoramas "
                          "(see the report's features; larger captures or a lower peak_threshold help)")
    idx = max(models, key=lambda k: (models[k].num_reg_frames(), -k))
    return idx, models[idx]
