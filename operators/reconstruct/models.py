"""Reading COLMAP models and the panoramas' poses in them (``PanoPoseSfm``), whatever rig made them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.errors import InputError
from operators.reconstruct.frames import centre_from_pose
from operators.reconstruct.rig import VIEW_PREFIX, CubeRig


@dataclass(frozen=True)
class PanoPoseSfm:
    """A panorama's pose in some model's world frame, in pycolmap's pano convention."""

    rotation: np.ndarray
    """(3, 3) pano_from_world rotation (pycolmap's pano frame)."""
    centre: np.ndarray
    """(3,) camera centre in that world frame."""


def poses_from_equirect(model: Any) -> dict[str, PanoPoseSfm]:
    """Image name → pose, from a model of EQUIRECTANGULAR images (one per panorama)."""
    out = {}
    for image in model.images.values():
        if not image.has_pose:
            continue
        pfw = image.cam_from_world()
        r = np.asarray(pfw.rotation.matrix(), float)
        out[image.name] = PanoPoseSfm(r, centre_from_pose(r, np.asarray(pfw.translation, float)))
    return out


def poses_from_cube_rig(model: Any, rig: CubeRig) -> dict[str, PanoPoseSfm]:
    """Pano name → pose, from a model of this cube rig's virtual views (names ``pano_camera<i>/<pano>``):
    pano_from_world = (cam_i_from_pano)ᵀ cam_i_from_world, checked to agree across the frame's views."""
    per_pano: dict[str, list[np.ndarray]] = {}
    centres: dict[str, np.ndarray] = {}
    for image in model.images.values():
        if not image.has_pose:
            continue
        idx, pano = _split_view_name(image.name, len(rig.cams_from_pano))
        cfw = image.cam_from_world()
        r_cam = np.asarray(cfw.rotation.matrix(), float)
        per_pano.setdefault(pano, []).append(rig.cams_from_pano[idx].T @ r_cam)
        centres[pano] = centre_from_pose(r_cam, np.asarray(cfw.translation, float))
    out = {}
    for pano, rots in per_pano.items():
        spread = max(np.degrees(np.arccos(np.clip((np.trace(rots[0].T @ r) - 1) / 2, -1, 1))) for r in rots)
        if spread > 0.5:
            raise InputError(None, f"the views of {pano!r} disagree by {spread:.1f}° about the panorama's "
                                   "orientation: the model is not of mrgrid's cube rig (give its equirectangular model)")
        out[pano] = PanoPoseSfm(rots[0], centres[pano])
    return out


def _split_view_name(name: str, n_views: int) -> tuple[int, str]:
    for idx in range(n_views):
        prefix = VIEW_PREFIX.format(idx)
        if name.startswith(prefix):
            return idx, name[len(prefix):]
    raise InputError(None, f"image {name!r} is neither a panorama of an EQUIRECTANGULAR model nor a view "
                           f"'{VIEW_PREFIX.format('<i>')}<capture>' of mrgrid's cube rig")


def read_model(path: Path) -> Any:
    """A COLMAP sparse model folder (cameras/images/points3D, .bin or .txt)."""
    import pycolmap

    path = Path(path)
    if not path.is_dir():
        raise InputError(path, "existing model: not a folder (expected a COLMAP sparse model: cameras, images, points3D)")
    if not any((path / f"images{ext}").is_file() for ext in (".bin", ".txt")):
        raise InputError(path, "existing model: no images.bin / images.txt in this folder")
    try:
        return pycolmap.Reconstruction(path)
    except Exception as exc:  # pycolmap raises plain RuntimeError/ValueError for broken files
        raise InputError(path, f"existing model: not readable by pycolmap ({exc})") from None


def model_kind(model: Any) -> str:
    """'equirect' when every camera is EQUIRECTANGULAR, else 'rig'."""
    names = {cam.model_name for cam in model.cameras.values()}
    return "equirect" if names == {"EQUIRECTANGULAR"} else "rig"


def mean_reprojection_error(model: Any) -> float:
    """Mean reprojection error of the model's observations, pixels (NaN without points)."""
    if model.num_points3D() == 0:
        return float("nan")
    return float(model.compute_mean_reprojection_error())


def to_pycolmap_sim3(scale: float, rotation: np.ndarray, translation: np.ndarray) -> Any:
    import pycolmap

    return pycolmap.Sim3d(float(scale), pycolmap.Rotation3d(np.asarray(rotation, float)),
                          np.asarray(translation, float).reshape(3, 1))
