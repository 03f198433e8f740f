"""Diffuse irradiance from a view's cube map: 9 spherical-harmonic coefficients (no bpy).

Ramamoorthi & Hanrahan, "An Efficient Representation for Irradiance Environment Maps"
(SIGGRAPH 2001): the radiance L(ω) of a cube map is projected onto the real spherical
harmonics of bands 0–2,

    L_lm = Σ_texels L(ω) Y_lm(ω) dω,

and the irradiance for a unit normal n, E(n) = ∫ L(ω) max(0, n·ω) dω, is

    E(n) = Σ_lm Â_l L_lm Y_lm(n),   Â_0 = π, Â_1 = 2π/3, Â_2 = π/4

(about 1 % from the exact integral for smooth skies, up to 9 % at the sun's disc: a clipped
8-bit sun is not in the views' cubes anyway, it is the dataset's separate sun). Coefficient
order (``SH_ORDER``): Y00, Y1−1, Y10, Y11, Y2−2, Y2−1, Y20, Y21, Y22 with the usual
(x, y, z) = ENU; the GLSL twin is ``sh_irradiance`` in ``online_viewer/shaders/live_light.glsl``, the
web viewer's ``lighting.js``. A texel's solid angle on a cube face of size S at face coordinates
(u, v) ∈ [−1, 1]² is (2/S)² / (1 + u² + v²)^(3/2).
"""

from __future__ import annotations

import numpy as np

from mrgrid.conventions.cube import cube_dirs

SH_ORDER = ("Y00", "Y1-1", "Y10", "Y11", "Y2-2", "Y2-1", "Y20", "Y21", "Y22")

#: The cosine lobe's band factors Â_l, one per coefficient.
COSINE_LOBE = np.array([np.pi] + [2.0 * np.pi / 3.0] * 3 + [np.pi / 4.0] * 5)


def sh9_basis(dirs: np.ndarray) -> np.ndarray:
    """(..., 9) real SH basis values at unit directions (..., 3), in ``SH_ORDER``."""
    d = np.asarray(dirs, np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([
        np.full_like(x, 0.282095),
        0.488603 * y, 0.488603 * z, 0.488603 * x,
        1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3.0 * z * z - 1.0),
        1.092548 * x * z, 0.546274 * (x * x - y * y),
    ], axis=-1)


def cube_solid_angles(size: int) -> np.ndarray:
    """(S, S) solid angle of each texel of one cube face (the same on all six)."""
    c = (np.arange(size) + 0.5) * 2.0 / size - 1.0
    u, v = np.meshgrid(c, c, indexing="ij")
    return (2.0 / size) ** 2 / (1.0 + u * u + v * v) ** 1.5


def _downsample(cube: np.ndarray, size: int) -> np.ndarray:
    s = cube.shape[1]
    if s <= size or s % size:
        return cube
    k = s // size
    return cube.reshape(6, size, k, size, k, cube.shape[-1]).mean(axis=(2, 4))


def project_cube(cube: np.ndarray, max_size: int = 32) -> np.ndarray:
    """(9, 3) SH coefficients of the linear radiance ``cube`` (6, S, S, 3).

    Faces larger than ``max_size`` are box-filtered down first (band 2 needs no detail).
    Non-finite texels count as black.
    """
    cube = np.asarray(cube, np.float64)
    if cube.ndim != 4 or cube.shape[0] != 6 or cube.shape[1] != cube.shape[2] or cube.shape[3] < 3:
        raise ValueError(f"cube of shape {cube.shape} but expected (6, S, S, 3)")
    cube = _downsample(np.nan_to_num(cube[..., :3], nan=0.0, posinf=0.0, neginf=0.0), max_size)
    size = cube.shape[1]
    weights = np.broadcast_to(cube_solid_angles(size), (6, size, size))
    basis = sh9_basis(cube_dirs(size))  # (6, S, S, 9)
    return np.einsum("fijk,fijc,fij->kc", basis, cube, weights)


def irradiance(sh: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(..., 3) irradiance E(n) for unit ``normals`` (..., 3) from coefficients ``sh`` (9, 3)."""
    sh = np.asarray(sh, np.float64).reshape(9, 3)
    return np.einsum("...k,kc->...c", sh9_basis(normals), sh * COSINE_LOBE[:, None])


def blend(coefficients: list[np.ndarray], weights: list[float]) -> np.ndarray:
    """The weighted sum of (9, 3) coefficient sets (the viewer's blend weights sum to 1)."""
    if not coefficients:
        return np.zeros((9, 3))
    return sum(w * np.asarray(c, np.float64).reshape(9, 3) for c, w in zip(coefficients, weights, strict=True))


def shadow_factor(e_sky: np.ndarray, sun_rgb: np.ndarray, cos_sun: float) -> np.ndarray:
    """What a sun-blocked point keeps of its light: E_sky / (E_sky + E_sun max(0, n·s)), per channel.

    The same ratio a Cycles shadow catcher gives a point whose sun is blocked and whose sky
    is not (a live object is small next to the sky).
    """
    e_sky = np.maximum(np.asarray(e_sky, np.float64), 1e-9)
    return e_sky / (e_sky + np.asarray(sun_rgb, np.float64) * max(0.0, float(cos_sun)))
