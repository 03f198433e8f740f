"""Cube maps in the OpenGL layout, with the world axes as the GL cube-map axes.

Face order (index: name) 0 +X, 1 -X, 2 +Y, 3 -Y, 4 +Z, 5 -Z.  For a direction d in the
world frame (site ENU, Z up) the face is the axis of largest |d_i| (ties go to the first
axis: x before y before z) and, per the OpenGL 4.5 specification, Table 8.19::

    face   sc     tc     ma
    +X     -d_z   -d_y   d_x
    -X     +d_z   -d_y   d_x
    +Y     +d_x   +d_z   d_y
    -Y     +d_x   -d_z   d_y
    +Z     +d_x   -d_y   d_z
    -Z     -d_x   -d_y   d_z
    s = (sc / |ma| + 1) / 2,   t = (tc / |ma| + 1) / 2

Storage: ``cube[face, row, col, C]`` with ``row`` = t index (row 0 <-> t ~ 0, the first
row in memory, as glTexImage2D takes it) and ``col`` = s index.  Continuous texel
coordinates are ``s_px = s * S`` and ``t_px = t * S``; texel (col, row) has its centre
at (col + 0.5, row + 0.5).  Hence ``ctx.texture_cube((S, S), C, cube.tobytes())``
(faces concatenated in order) makes ``texture(samplerCube, d)`` return the texel baked
for world direction d (``mrgrid_cube_dir`` in ``mrgrid/glsl/cube.glsl`` is the identity).

On disk a cube is ONE image of height 6 S and width S: the six faces stacked top to
bottom in face order, each face's row 0 first, so the file bytes are the GL upload
bytes (``cube_to_strip`` / ``strip_to_cube``).
"""

from __future__ import annotations

import numpy as np

from ._arrays import (
    as_dirs,
    as_float,
    check_cube,
    check_mode,
    check_size,
    normalized,
    sample_dtype,
)

CUBE_FACE_NAMES: tuple[str, ...] = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

# Per face: the world unit vectors along sc, tc and the outward major axis (ma sign).
_SC = np.array([[0, 0, -1], [0, 0, 1], [1, 0, 0], [1, 0, 0], [1, 0, 0], [-1, 0, 0]], float)
_TC = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], float)
_MA = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def cube_face_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (6, 3) world unit vectors along s (sc), t (tc) and out of each face (ma)."""
    return _SC.copy(), _TC.copy(), _MA.copy()


def cube_texel_from_dirs(dirs: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face index and continuous texel coordinates of ``dirs_in_world`` (..., 3).

    Returns ``(face, s_px, t_px)``, each of shape (...): ``face`` int64 in 0..5,
    ``s_px``/``t_px`` in [0, size] (texel col = floor(s_px), row = floor(t_px)).
    Zero directions give face 0 and the face centre.
    """
    dirs = as_dirs(dirs)
    size = check_size("size", size)
    axis = np.argmax(np.abs(dirs), axis=-1)
    major = np.take_along_axis(dirs, axis[..., None], axis=-1)[..., 0]
    face = 2 * axis + (major < 0)
    ma = np.abs(major)
    ma = np.where(ma > 0, ma, 1)
    sc = np.einsum("...i,...i->...", dirs, _SC.astype(dirs.dtype)[face])
    tc = np.einsum("...i,...i->...", dirs, _TC.astype(dirs.dtype)[face])
    s_px = (sc / ma + 1) * (0.5 * size)
    t_px = (tc / ma + 1) * (0.5 * size)
    return face.astype(np.int64), s_px, t_px


def dirs_from_cube_texel(
    face: np.ndarray, s_px: np.ndarray, t_px: np.ndarray, size: int
) -> np.ndarray:
    """Unit ``dirs_in_world`` (..., 3) at continuous texel coordinates on ``face``.

    Coordinates outside [0, size] extend the face plane (used for seamless filtering).
    """
    size = check_size("size", size)
    face = np.asarray(face)
    if not np.issubdtype(face.dtype, np.integer) or np.any((face < 0) | (face > 5)):
        raise ValueError(f"{face=} but expected integer face indices in 0..5")
    s_px, t_px = np.broadcast_arrays(as_float(s_px), as_float(t_px))
    sc = 2 * s_px / size - 1
    tc = 2 * t_px / size - 1
    dirs = _MA[face] + sc[..., None] * _SC[face] + tc[..., None] * _TC[face]
    return normalized(dirs.astype(np.result_type(s_px.dtype, np.float32)))


def cube_dirs(size: int) -> np.ndarray:
    """Unit ``dirs_in_world`` (6, S, S, 3) at the texel centres, indexed [face, row, col]."""
    size = check_size("size", size)
    centres = np.arange(size) + 0.5
    t_px, s_px = np.meshgrid(centres, centres, indexing="ij")
    face = np.broadcast_to(np.arange(6)[:, None, None], (6, size, size))
    return dirs_from_cube_texel(face, s_px[None], t_px[None], size)


def _nearest_texel(cube: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    size = cube.shape[1]
    face, s_px, t_px = cube_texel_from_dirs(dirs, size)
    col = np.clip(np.floor(s_px).astype(np.int64), 0, size - 1)
    row = np.clip(np.floor(t_px).astype(np.int64), 0, size - 1)
    return face, row, col


#: ``sample_cube``'s modes.
CUBE_SAMPLE_MODES = ("bilinear", "nearest", "catmull-rom")


def filter_taps(mode: str, f: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """(offset, weight) of the 1D taps at texel offset ``f`` in [0, 1) from the texel below.

    ``bilinear``: the 2 texels around; ``catmull-rom``: the 4 around (the cubic through the
    texel values with central-difference tangents, a = -0.5; weights sum to 1, negative lobes:
    the result can overshoot the texels' range). The viewer's ``CUBIC_VIEWS`` lookup in
    ``online_viewer/shaders/blend.glsl`` folds the two inner Catmull-Rom taps into one
    bilinear fetch: the same weights.
    """
    if mode == "bilinear":
        return [(0, 1 - f), (1, f)]
    return [(-1, f * (-0.5 + f * (1 - 0.5 * f))), (0, 1 + f * f * (-2.5 + 1.5 * f)),
            (1, f * (0.5 + f * (2 - 1.5 * f))), (2, f * f * (-0.5 + 0.5 * f))]


def sample_cube(cube: np.ndarray, dirs: np.ndarray, mode: str = "bilinear") -> np.ndarray:
    """Sample a cube map (6, S, S[, C]) along ``dirs_in_world`` (..., 3) -> (...[, C]).

    ``nearest`` returns the texel ``cube_texel_from_dirs`` floors to (image dtype).
    ``bilinear`` and ``catmull-rom`` (``filter_taps``; not clamped) are seamless: a tap beyond
    a face edge is the texel of the adjacent face nearest to that tap's direction (like
    GL_TEXTURE_CUBE_MAP_SEAMLESS); they return float.
    """
    cube = check_cube(cube)
    mode = check_mode(mode, CUBE_SAMPLE_MODES)
    size = cube.shape[1]
    if mode == "nearest":
        return cube[_nearest_texel(cube, dirs)]
    face, s_px, t_px = cube_texel_from_dirs(dirs, size)
    x, y = s_px - 0.5, t_px - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    if cube.ndim == 4:
        fx, fy = fx[..., None], fy[..., None]
    dtype = sample_dtype(cube, mode)
    out = 0
    for dy, wy in filter_taps(mode, fy):
        for dx, wx in filter_taps(mode, fx):
            tap_dirs = dirs_from_cube_texel(face, x0 + dx + 0.5, y0 + dy + 0.5, size)
            out = out + cube[_nearest_texel(cube, tap_dirs)].astype(dtype) * (wx * wy)
    return np.asarray(out, dtype=dtype)


def cube_to_strip(cube: np.ndarray) -> np.ndarray:
    """The on-disk image (6 S, S[, C]) of a cube (6, S, S[, C]): faces top to bottom."""
    cube = check_cube(cube)
    return cube.reshape((6 * cube.shape[1],) + cube.shape[2:])


def strip_to_cube(img: np.ndarray) -> np.ndarray:
    """The cube (6, S, S[, C]) stored in an on-disk image (6 S, S[, C])."""
    img = np.asarray(img)
    if img.ndim not in (2, 3) or img.shape[0] != 6 * img.shape[1]:
        raise ValueError(f"{img.shape=} but expected (6*S,S) or (6*S,S,C)")
    return img.reshape((6, img.shape[1]) + img.shape[1:])
