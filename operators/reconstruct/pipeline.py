"""The model stage of ``mrgrid reconstruct``: run SfM or read an existing model; write models.

Called from ``operators.reconstruct`` only; pycolmap is imported inside the functions.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.errors import InputError
from mrgrid.images import image_size
from mrgrid.progress import Progress
from mrgrid.project import Project
from operators.reconstruct.align import Sim3
from operators.reconstruct.colmap import largest_model, run_sfm
from operators.reconstruct.frames import cam_from_pano
from operators.reconstruct.models import (
    mean_reprojection_error,
    model_kind,
    poses_from_cube_rig,
    poses_from_equirect,
    read_model,
    to_pycolmap_sim3,
)
from operators.reconstruct.rig import (
    VIEW_PREFIX,
    CubeRig,
    cube_rig,
    default_face_px,
    make_processor,
    vehicle_mask,
)

if TYPE_CHECKING:
    from operators.reconstruct.inputs import Inputs
    from operators.reconstruct.model import Model
    from operators.reconstruct.options import ReconstructOptions

#: Written beside the mapper's model in colmap/sfm: the SfM fingerprint and the SfM statistics.
SFM_META = "mrgrid-sfm.json"


def capture_size(path: Path) -> tuple[int, int]:
    """(width, height) of a capture; InputError naming it when unreadable."""
    return image_size(path)


def from_sfm(project: Project, inputs: Inputs, options: ReconstructOptions, fp_sfm: str,
             progress: Progress, timings: dict[str, float]) -> Model:
    """Render the cube views, extract, match and map, or reuse ``colmap/sfm`` when its fingerprint matches."""
    from operators.reconstruct.model import Model

    rec_dir = project.path("reconstruction")
    work, sfm_dir = rec_dir / "work", rec_dir / "colmap" / "sfm"
    size = capture_size(project.root / inputs.captures[0])
    rig = cube_rig(options.face_px or default_face_px(size[0]))
    processor = make_processor(rig, project.path("captures"), work, vehicle_mask(inputs.mask_path, size,
                                                                                 options.mask_dilate_px))
    by_name = {Path(c).name: c for c in inputs.captures}
    reused = _reuse(sfm_dir, fp_sfm)
    if reused is not None:
        rec, stats = reused
        for c in inputs.captures:  # still refuse unreadable or odd-sized captures
            if capture_size(project.root / c) != size:
                raise InputError(project.root / c, f"size differs from the first capture's {size[0]}×{size[1]}")
        processor.set_pano_size(*size)
        progress.advance(4, note="SfM model reused")
        stats["reused"] = True  # the report says so; the poses do not (they are those of a fresh run)
    else:
        log_to_file(project.path("logs", "reconstruct-colmap."))
        rec, stats = _run(processor, by_name, inputs, options, work, progress, timings)
        _write_model_dir(rec, sfm_dir, meta={"sfm_fingerprint": fp_sfm, "stats": stats})
        # go on from the model as written, as a resumed run does: the two then give identical poses
        # (the in-memory model differed from its read-back in the last bit, and that reached every EXR)
        rec = pycolmap_reconstruction(sfm_dir)
        stats = {**stats, "reused": False}
    equirect = processor.convert_to_equirectangular(rec)
    poses = {by_name[n]: p for n, p in poses_from_equirect(equirect).items() if n in by_name}
    stats["reprojection_error_px"] = mean_reprojection_error(rec)
    return Model(rig=rec, equirect=equirect, poses=poses, source="sfm", cube=rig, stats=stats)


def _reuse(sfm_dir: Path, fp_sfm: str) -> tuple[Any, dict[str, Any]] | None:
    try:
        meta = json.loads((sfm_dir / SFM_META).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(meta, dict) or meta.get("sfm_fingerprint") != fp_sfm:
        return None
    try:
        return pycolmap_reconstruction(sfm_dir), dict(meta.get("stats") or {})
    except Exception:  # noqa: BLE001 - a damaged model is simply recomputed
        return None


def pycolmap_reconstruction(folder: Path) -> Any:
    """The COLMAP model written in ``folder``."""
    import pycolmap

    return pycolmap.Reconstruction(folder)


def _run(processor: Any, by_name: dict[str, str], inputs: Inputs, options: ReconstructOptions, work: Path,
         progress: Progress, timings: dict[str, float]) -> tuple[Any, dict[str, Any]]:
    if work.exists():
        shutil.rmtree(work)  # stale views or a stale database would mix with the new run
    work.mkdir(parents=True)
    gps_by_name = {Path(c).name: v for c, v in inputs.gps_enu.items()}
    res = run_sfm(processor, sorted(by_name), work, options.sfm_settings(), gps_by_name,
                  tick=lambda stage: progress.advance(note=stage))
    timings.update(res.timings_s)
    idx, rec = largest_model(res.models)
    others = {str(k): sorted(_panos_in(m)) for k, m in res.models.items() if k != idx}
    stats = {"match_mode": res.match_mode.value, **res.features, "models": len(res.models),
             "panoramas_in_other_models": others, "timings_s": res.timings_s}
    return rec, stats


def log_to_file(prefix: Path) -> None:
    """Send COLMAP's INFO log to ``prefix<time>.<pid>`` files instead of the terminal (errors still show)."""
    import pycolmap

    prefix.parent.mkdir(parents=True, exist_ok=True)
    pycolmap.logging.set_log_destination(pycolmap.logging.INFO, str(prefix))
    pycolmap.logging.alsologtostderr = False  # pycolmap's default copies everything to stderr


def _panos_in(model: Any) -> set[str]:
    out = set()
    for image in model.images.values():
        if image.has_pose and "/" in image.name:
            out.add(image.name.split("/", 1)[1])
    return out


def from_existing(project: Project, captures: list[str], path: Path) -> Model:
    """Poses from an existing COLMAP model (EQUIRECTANGULAR, or mrgrid's cube rig)."""
    from operators.reconstruct.model import Model

    rec = read_model(path)
    by_name = {Path(c).name: c for c in captures}
    if model_kind(rec) == "equirect":
        raw, equirect, rig, cube = poses_from_equirect(rec), rec, None, None
    else:
        cube = _cube_of(path, rec)
        raw, rig = poses_from_cube_rig(rec, cube), rec
        processor = make_processor(cube, project.path("captures"), project.path("reconstruction", "work"), None)
        processor.set_pano_size(*capture_size(project.root / captures[0]))
        equirect = processor.convert_to_equirectangular(rec)
    unknown = sorted(n for n in raw if Path(n).name not in by_name)
    if unknown:
        raise InputError(path, f"existing model: {len(unknown)} image(s) are not among the captures: "
                               f"{', '.join(unknown[:5])}{' …' if len(unknown) > 5 else ''}")
    poses = {by_name[Path(n).name]: p for n, p in raw.items()}
    stats = {"model_kind": model_kind(rec), "models": 1,
             "reprojection_error_px": mean_reprojection_error(rig if rig is not None else rec)}
    return Model(rig=rig, equirect=equirect, poses=poses, source=f"existing model {path}", cube=cube, stats=stats)


def _cube_of(path: Path, rec: Any) -> CubeRig:
    sizes = {(c.width, c.height) for c in rec.cameras.values()}
    if len(sizes) != 1 or len({w for w, h in sizes if w == h}) != 1:
        raise InputError(path, "existing model: neither EQUIRECTANGULAR nor square cube views of one size "
                               "(give an equirectangular model, e.g. pycolmap.panorama's sparse_equirectangular)")
    return cube_rig(next(iter(sizes))[0])


# --------------------------------------------------------------------------- writing


def write_models(rec_dir: Path, model: Model, enu_from_sfm: Sim3) -> list[Path]:
    """colmap/equirect, colmap/rig (ENU), points.ply and cameras.json."""
    import pycolmap

    sim = to_pycolmap_sim3(enu_from_sfm.scale, enu_from_sfm.rotation, enu_from_sfm.translation)
    out = []
    equirect = pycolmap.Reconstruction(model.equirect)
    equirect.transform(sim)
    out.append(_write_model_dir(equirect, rec_dir / "colmap" / "equirect"))
    if model.rig is not None:
        rig = pycolmap.Reconstruction(model.rig)
        rig.transform(sim)
        out.append(_write_model_dir(rig, rec_dir / "colmap" / "rig"))
    out.append(_export_points(equirect, rec_dir / "points.ply"))
    out.append(write_json(rec_dir / "cameras.json", cameras_json(model)))
    return out


def _write_model_dir(rec: Any, target: Path, meta: dict[str, Any] | None = None) -> Path:
    """Write a COLMAP model (binary) into ``target`` atomically: a temp folder, then a rename."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.mrgrid-tmp-", dir=target.parent))
    try:
        rec.write_binary(tmp)
        if meta is not None:
            write_json(tmp / SFM_META, meta)
        old = target.with_name(f".{target.name}.mrgrid-old")
        if old.exists():
            shutil.rmtree(old)
        if target.exists():
            os.replace(target, old)
        os.replace(tmp, target)
        if old.exists():
            shutil.rmtree(old)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(tmp)
        raise
    return target


def _export_points(rec: Any, path: Path) -> Path:
    from mrgrid.atomic import atomic_path

    with atomic_path(path) as tmp:
        rec.export_PLY(tmp)
    return path


def cameras_json(model: Model) -> dict[str, Any]:
    """The virtual views (intrinsics, cam_from_pano in our pano frame) and the panorama camera."""
    pano_cam = next(iter(model.equirect.cameras.values()))
    d: dict[str, Any] = {
        "format": "mrgrid-virtual-views", "version": "1.0",
        "panorama_camera": {"model": pano_cam.model_name, "width": pano_cam.width, "height": pano_cam.height},
        "note": ("cam_from_pano maps directions in the panorama frame of mrgrid.poses (world equirect convention) "
                 "into the view's camera frame (x right, y down, z forward; COLMAP's)"),
        "views": [],
    }
    cube: CubeRig | None = model.cube
    if cube is None:
        return d
    d["camera"] = {"model": "SIMPLE_PINHOLE", "width": cube.face_px, "height": cube.face_px,
                   "focal_px": cube.focal_px, "cx": cube.face_px / 2, "cy": cube.face_px / 2,
                   "params": [cube.focal_px, cube.face_px / 2, cube.face_px / 2]}
    for i, (r, look) in enumerate(zip(cube.cams_from_pano, cube.labels(), strict=True)):
        d["views"].append({"index": i, "image_prefix": VIEW_PREFIX.format(i), "look": look,
                           "reference": i == 0, "cam_from_pano": np.round(cam_from_pano(r), 12).tolist()})
    return d

