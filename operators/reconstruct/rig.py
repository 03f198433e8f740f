"""The 6-face cube rig: each panorama seen as 6 virtual pinhole views (paper §4.1, docs/conventions.md §5).

pycolmap's panorama presets have no nadir view, but aerial captures look down; here the
rig is a full cube (4 horizontal faces, zenith, nadir), 90° × 90° each, sharing the
panorama's centre. Every panorama pixel feeds features to exactly one face (pycolmap's
closest-face masks), and no face takes features from the vehicle: the vehicle mask
(``inputs/mask.png``, white = vehicle), dilated by a few pixels so that no SIFT
descriptor straddles its edge, is cut out of every face's mask. COLMAP reads a mask
per image and extracts nothing where it is black.

Rendering follows pycolmap's own ``PanoProcessor`` exactly (its rays, its spherical
mapping, OpenCV remap), through a subclass, so that ``convert_to_equirectangular``
turns the rig model back into one EQUIRECTANGULAR image per panorama. pycolmap and cv2
are imported inside the functions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.errors import InputError
from mrgrid.images import read_mask
from operators.reconstruct.frames import COLMAP_PANO_FROM_PANO, look_direction_label

#: Image-name prefix of virtual view i (pycolmap's ``create_pano_rig_config``).
VIEW_PREFIX = "pano_camera{}/"


@dataclass(frozen=True)
class CubeRig:
    """The cube's virtual views."""

    face_px: int
    """Side of each square view, pixels."""
    cams_from_pano: tuple[np.ndarray, ...]
    """Per view, the rotation cam_from_pano in pycolmap's pano frame (view 0 is the rig's reference)."""

    @property
    def focal_px(self) -> float:
        """Focal length of a 90° view: half its side."""
        return self.face_px / 2.0

    def labels(self) -> list[str]:
        """Look direction of each view in OUR pano frame ('+X' = image centre, '+Z' = zenith, '-Z' = nadir)."""
        return [look_direction_label(COLMAP_PANO_FROM_PANO.T @ r[2]) for r in self.cams_from_pano]


def cube_rig(face_px: int) -> CubeRig:
    """4 horizontal faces (pycolmap's non-overlapping preset), then the zenith and the nadir."""
    from pycolmap import panorama as pp

    rots = [*pp.get_virtual_rotations(4, (0.0,)), *pp.get_virtual_rotations(1, (90.0, -90.0))]
    return CubeRig(int(face_px), tuple(np.asarray(r, float) for r in rots))


def default_face_px(pano_width: int) -> int:
    """Native face size (a quarter of the panorama's width), but at least 256 px: SIFT finds
    too few features on smaller views (measured on the tiny demo site: 128 px views register nothing)."""
    return max(256, int(pano_width) // 4)


def vehicle_mask(path: Path, size: tuple[int, int], dilate_px: int) -> np.ndarray:
    """(H, W) bool, True = vehicle (no features), read from a white-on-black mask and dilated."""
    if not path.is_file():
        raise InputError(path, "vehicle mask not found (white = occluded by the vehicle, same size as the captures)")
    missing = read_mask(path)
    if missing.shape != (size[1], size[0]):
        raise InputError(path, f"size {missing.shape[1]}×{missing.shape[0]} differs from the captures' {size[0]}×{size[1]}")
    if missing.all():
        raise InputError(path, "the mask covers every pixel: no feature could be extracted")
    if dilate_px > 0:
        import cv2

        r = int(dilate_px)
        wrapped = np.pad(missing.astype(np.uint8), ((0, 0), (r, r)), mode="wrap")  # the seam is not an edge
        missing = cv2.dilate(wrapped, np.ones((2 * r + 1, 2 * r + 1), np.uint8))[:, r:-r] > 0
    return missing


def make_processor(rig: CubeRig, pano_dir: Path, work_dir: Path, missing: np.ndarray | None) -> Any:
    """A pycolmap ``PanoProcessor`` for the cube rig that renders into ``work_dir/images``
    and ``work_dir/masks`` with the vehicle cut out of every face's mask."""
    return _processor_class()(rig, pano_dir, work_dir, missing)


def _processor_class() -> type:
    """The subclass is made on first use so that this module imports without pycolmap."""
    global _PROCESSOR
    if _PROCESSOR is None:
        _PROCESSOR = _define_processor()
    return _PROCESSOR


_PROCESSOR: type | None = None


# size: the class is defined inside this function so that pycolmap (its base class) is imported only when SfM runs
def _define_processor() -> type:
    import pycolmap
    from pycolmap import panorama as pp

    class CubePanoProcessor(pp.PanoProcessor):
        """pycolmap's processor with the cube rotations, a chosen face size and the vehicle mask."""

        def __init__(self, rig: CubeRig, pano_dir: Path, work_dir: Path, missing: np.ndarray | None):
            render = pp.PanoRenderOptions(num_steps_yaw=4, pitches_deg=(0.0,), hfov_deg=90.0, vfov_deg=90.0)
            super().__init__(pano_dir, work_dir / "images", work_dir / "masks", render)
            self.cams_from_pano_rotation = list(rig.cams_from_pano)
            self.rig_config = pp.create_pano_rig_config(self.cams_from_pano_rotation)
            self.cam_centers_in_pano = np.einsum("nij,i->nj", self.cams_from_pano_rotation, [0, 0, 1])
            camera = pycolmap.Camera.create_from_model_id(
                camera_id=0, model=pycolmap.CameraModelId.SIMPLE_PINHOLE,
                focal_length=rig.focal_px, width=rig.face_px, height=rig.face_px)
            camera.has_prior_focal_length = True
            for rig_camera in self.rig_config.cameras:
                rig_camera.camera = camera
            self._camera = camera
            self._rays_in_cam = pp.get_virtual_camera_rays(camera)
            self.missing = missing

        def set_pano_size(self, width: int, height: int) -> None:
            """Declare the panorama size without rendering (a resumed run converts a saved model)."""
            self._pano_size = (int(width), int(height))

        def process(self, pano_name: str) -> None:
            pano = read_capture(self.pano_image_dir / pano_name)
            h, w = pano.shape[:2]
            with self._lock:
                if self._pano_size is None:
                    self._pano_size = (w, h)
                elif self._pano_size != (w, h):
                    raise InputError(self.pano_image_dir / pano_name,
                                     f"size {w}×{h} differs from the other captures' {self._pano_size[0]}×{self._pano_size[1]}")
            if self.missing is not None and self.missing.shape != (h, w):
                raise InputError(self.pano_image_dir / pano_name, f"size {w}×{h} differs from inputs/mask.png")
            for idx in range(len(self.cams_from_pano_rotation)):
                self._render_view(pano, pano_name, idx)

        def _render_view(self, pano: np.ndarray, pano_name: str, idx: int) -> None:
            import cv2
            from PIL import Image

            cam = self._camera
            rays_in_pano = self._rays_in_cam @ self.cams_from_pano_rotation[idx]
            xy = pp.spherical_img_from_cam(self._pano_size, rays_in_pano)
            xy = xy.reshape(cam.width, cam.height, 2).astype(np.float32) - 0.5  # COLMAP → OpenCV origin
            xs, ys = np.moveaxis(xy, [0, 1, 2], [2, 1, 0])
            view = cv2.remap(pano, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
            closest = np.argmax(rays_in_pano @ self.cam_centers_in_pano.T, -1) == idx
            keep = closest.reshape(cam.width, cam.height).T
            if self.missing is not None:
                veh = cv2.remap(self.missing.astype(np.uint8), xs, ys, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP)
                keep = keep & (veh == 0)
            view = normalise_contrast(view, keep)
            name = self.rig_config.cameras[idx].image_prefix + pano_name
            image_path = self.output_image_dir / name
            image_path.parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(view).save(image_path, quality=95)
            mask_path = self.mask_dir / f"{name}.png"
            mask_path.parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(keep.astype(np.uint8) * 255).save(mask_path)

    return CubePanoProcessor


#: ``normalise_contrast`` brings this percentile of a view's kept pixels to ``CONTRAST_WHITE``.
CONTRAST_PERCENTILE, CONTRAST_WHITE, CONTRAST_MAX_GAIN = 99.0, 235.0, 16.0


def normalise_contrast(view: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """A rendered view brightened so that its kept pixels span the 8-bit range (gain ≥ 1, at most
    ``CONTRAST_MAX_GAIN``): captures exposed for the sky are dark on the ground, and SIFT's
    contrast threshold then drops most of its features there. Darkening is never needed."""
    if not keep.any():
        return view
    top = float(np.percentile(view[keep].max(axis=-1), CONTRAST_PERCENTILE))
    gain = min(CONTRAST_MAX_GAIN, CONTRAST_WHITE / max(top, 1.0))
    if gain <= 1.0:
        return view
    return np.clip(view.astype(np.float32) * gain + 0.5, 0, 255).astype(np.uint8)


def read_capture(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB of an equirect capture; InputError naming the file when unreadable."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            rgb = np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise InputError(path, f"not a readable image ({type(exc).__name__}: {exc})") from None
    h, w = rgb.shape[:2]
    if w != 2 * h:
        raise InputError(path, f"size {w}×{h} is not equirectangular (width = 2 × height)")
    return rgb
