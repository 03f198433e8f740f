"""Small array helpers shared by the conventions modules (validation, dtype)."""

from __future__ import annotations

import numpy as np


def as_float(a: np.ndarray) -> np.ndarray:
    """Return ``a`` as a floating array, keeping float32/float64 and promoting the rest."""
    a = np.asarray(a)
    return a if np.issubdtype(a.dtype, np.floating) else a.astype(np.float64)


def as_dirs(dirs: np.ndarray) -> np.ndarray:
    """Validate a (..., 3) array of directions (any length > 0) and return it as float."""
    dirs = as_float(dirs)
    if dirs.ndim < 1 or dirs.shape[-1] != 3:
        raise ValueError(f"{dirs.shape=} but expected (...,3)")
    return dirs


def as_px(px: np.ndarray) -> np.ndarray:
    """Validate a (..., 2) array of continuous pixel coordinates (x right, y down)."""
    px = as_float(px)
    if px.ndim < 1 or px.shape[-1] != 2:
        raise ValueError(f"{px.shape=} but expected (...,2)")
    return px


def normalized(dirs: np.ndarray) -> np.ndarray:
    """Unit vectors along ``dirs`` (..., 3); zero vectors stay zero."""
    norm = np.linalg.norm(dirs, axis=-1, keepdims=True)
    return dirs / np.where(norm > 0, norm, 1)


def check_size(name: str, value: int) -> int:
    """Validate a positive integer image size."""
    if int(value) != value or value < 1:
        raise ValueError(f"{name}={value!r} but expected a positive integer")
    return int(value)


def check_image(img: np.ndarray, name: str = "img") -> np.ndarray:
    """Validate an (H, W) or (H, W, C) image array."""
    img = np.asarray(img)
    if img.ndim not in (2, 3):
        raise ValueError(f"{name}.shape={img.shape} but expected (H,W) or (H,W,C)")
    return img


def check_cube(cube: np.ndarray) -> np.ndarray:
    """Validate a cube map array (6, S, S) or (6, S, S, C)."""
    cube = np.asarray(cube)
    if cube.ndim not in (3, 4) or cube.shape[0] != 6 or cube.shape[1] != cube.shape[2]:
        raise ValueError(f"{cube.shape=} but expected (6,S,S) or (6,S,S,C)")
    return cube


def check_mode(mode: str, modes: tuple[str, ...] = ("bilinear", "nearest")) -> str:
    """Validate a sampling mode name against ``modes``."""
    if mode not in modes:
        raise ValueError(f"{mode=} but expected one of {', '.join(map(repr, modes))}")
    return mode


def sample_dtype(img: np.ndarray, mode: str) -> np.dtype:
    """Result dtype of sampling: the image's own for nearest, float for the filters."""
    if mode == "nearest":
        return img.dtype
    return np.result_type(img.dtype, np.float32)
