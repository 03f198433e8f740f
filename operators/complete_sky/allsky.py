"""The All Sky Model (Igawa et al. 2004) and the CIE Standard General Sky: pure, vectorised maths.

Both give the *relative* luminance of a sky element, 1 at the zenith, as the product
of a gradation φ (how luminance varies with the element's elevation γ) and an
indicatrix f (how it varies with the angle ζ between the element and the sun)::

    φ(γ) = 1 + a · exp(b / sin γ)
    f(ζ) = 1 + c · [exp(d ζ) − exp(d π/2)] + e · cos² ζ
    L    = φ(γ) f(ζ) / [φ(π/2) f(π/2 − γs)]

The All Sky Model makes a…e smooth functions of one sky index Si ∈ [0, 2]
(0 overcast … 2 clear; ``allsky_coefficients``). The CIE sky uses the same form with
15 tabulated types (ISO 15469); the types quoted in docs/conventions.md §3.2 are here as a
reference. Directions are unit vectors in the site ENU frame (+Z up); angles are radians.

Below the horizon (sin γ ≤ 0) the gradation takes its limit at the horizon, 1 (b < 0
for every Si and type), so the model stays finite for any direction.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np

#: The sky-index range of the All Sky Model.
SI_MIN, SI_MAX = 0.0, 2.0


@dataclass(frozen=True)
class SkyCoefficients:
    """The five coefficients of a gradation/indicatrix sky."""

    a: float
    """Gradation amplitude (> 0: brighter towards the horizon, < 0: darker)."""
    b: float
    """Gradation decay, < 0."""
    c: float
    """Circumsolar (indicatrix) amplitude."""
    d: float
    """Circumsolar decay with the angle to the sun, per radian."""
    e: float
    """Scattering (cos² ζ) term."""


#: CIE Standard General Sky types quoted in docs/conventions.md §3.2 (ISO 15469 / CIE S 011).
CIE_TYPES: dict[int, SkyCoefficients] = {
    1: SkyCoefficients(4.0, -0.7, 0.0, -1.0, 0.0),
    5: SkyCoefficients(0.0, -1.0, 0.0, -1.0, 0.0),
    8: SkyCoefficients(0.0, -1.0, 10.0, -3.0, 0.45),
    12: SkyCoefficients(-1.0, -0.32, 10.0, -3.0, 0.45),
    15: SkyCoefficients(-1.0, -0.15, 24.0, -2.8, 0.15),
}


def allsky_coefficients(si: float) -> SkyCoefficients:
    """a…e of the All Sky Model at sky index ``si`` (docs/conventions.md §3.2)."""
    si = float(si)
    if not SI_MIN <= si <= SI_MAX:
        raise ValueError(f"{si=} but the All Sky Model's sky index lies in [{SI_MIN}, {SI_MAX}].")
    return SkyCoefficients(
        a=4.5 / (1.0 + 0.15 * np.exp(3.4 * si)) - 1.04,
        b=-1.0 / (1.0 + 0.17 * np.exp(1.3 * si)) - 0.05,
        c=1.77 * (1.22 * si) ** 3.56 * np.exp(0.2 * si) * (2.1 - si) ** 0.8,
        d=-3.05 / (1.0 + 10.6 * np.exp(-3.4 * si)),
        e=0.48 / (1.0 + 245.0 * np.exp(-4.13 * si)),
    )


def sky_index_grid(step: float = 0.1) -> np.ndarray:
    """Si = 0, step, …, 2 (the paper's brute-force search uses step 0.1), rounded to 1e-9."""
    if not 0.0 < step <= SI_MAX:
        raise ValueError(f"{step=} but expected 0 < step ≤ {SI_MAX}.")
    n = int(round((SI_MAX - SI_MIN) / step))
    grid = np.round(SI_MIN + step * np.arange(n + 1), 9)
    return grid[grid <= SI_MAX + 1e-12]


def gradation(sin_elevation: np.ndarray, a: float, b: float) -> np.ndarray:
    """φ(γ) = 1 + a exp(b / sin γ), given sin γ; 1 at and below the horizon."""
    s = np.asarray(sin_elevation, dtype=float)
    above = s > 1e-9
    expo = np.exp(b / np.where(above, s, 1.0))
    return np.where(above, 1.0 + a * expo, 1.0)


def indicatrix(zeta: np.ndarray, c: float, d: float, e: float) -> np.ndarray:
    """f(ζ) = 1 + c [exp(d ζ) − exp(d π/2)] + e cos² ζ, ζ in radians."""
    z = np.asarray(zeta, dtype=float)
    return 1.0 + c * (np.exp(d * z) - np.exp(d * np.pi / 2)) + e * np.cos(z) ** 2


def sky_geometry(dirs: np.ndarray, sun_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(sin γ, ζ, sun zenith angle) of ``dirs`` (..., 3) for the sun at ``sun_dir`` (3,), ENU.

    The parts of L that do not depend on the coefficients, computed once for a fit.
    ``dirs`` need not be normalised.
    """
    dirs = np.asarray(dirs, dtype=float)
    sun = np.asarray(sun_dir, dtype=float)
    if dirs.shape[-1] != 3 or sun.shape != (3,):
        raise ValueError(f"{dirs.shape=}, {sun.shape=} but expected (..., 3) and (3,).")
    dirs = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    sun = sun / np.linalg.norm(sun)
    zeta = np.arccos(np.clip(dirs @ sun, -1.0, 1.0))
    return dirs[..., 2], zeta, float(np.arccos(np.clip(sun[2], -1.0, 1.0)))


def relative_luminance_from_geometry(
    sin_elevation: np.ndarray, zeta: np.ndarray, sun_zenith: float, coeffs: SkyCoefficients
) -> np.ndarray:
    """L = φ(γ) f(ζ) / [φ(π/2) f(π/2 − γs)] from ``sky_geometry``'s output."""
    a, b, c, d, e = astuple(coeffs)
    norm = gradation(np.float64(1.0), a, b) * indicatrix(np.float64(sun_zenith), c, d, e)
    return gradation(sin_elevation, a, b) * indicatrix(zeta, c, d, e) / norm


def relative_luminance(dirs: np.ndarray, sun_dir: np.ndarray, coeffs: SkyCoefficients) -> np.ndarray:
    """L of each direction in ``dirs`` (..., 3) for the sun at unit vector ``sun_dir`` (3,) (ENU).

    Equals 1 at the zenith. ``dirs`` need not be normalised.
    """
    return relative_luminance_from_geometry(*sky_geometry(dirs, sun_dir), coeffs)


def relative_luminance_stack(dirs: np.ndarray, sun_dir: np.ndarray, sky_indices: np.ndarray) -> np.ndarray:
    """All Sky Model L for every Si in ``sky_indices``: shape (len(sky_indices), *dirs.shape[:-1])."""
    geom = sky_geometry(dirs, sun_dir)
    return np.stack([relative_luminance_from_geometry(*geom, allsky_coefficients(s)) for s in sky_indices])


def allsky_relative_luminance(dirs: np.ndarray, sun_dir: np.ndarray, si: float) -> np.ndarray:
    """All Sky Model L at sky index ``si`` (Igawa 2004; paper Eq. 2 with Lz = 1)."""
    return relative_luminance(dirs, sun_dir, allsky_coefficients(si))


def dir_from_zenith_azimuth(zenith: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """ENU unit vectors from zenith angle and azimuth (clockwise from north, radians)."""
    zenith, azimuth = np.broadcast_arrays(np.asarray(zenith, float), np.asarray(azimuth, float))
    s = np.sin(zenith)
    return np.stack([s * np.sin(azimuth), s * np.cos(azimuth), np.cos(zenith)], axis=-1)


def cie_relative_luminance(
    zenith: np.ndarray, azimuth: np.ndarray, sun_zenith: float, sun_azimuth: float, cie_type: int
) -> np.ndarray:
    """CIE Standard General Sky relative luminance L/Lz, element and sun given by zenith angle and azimuth."""
    if cie_type not in CIE_TYPES:
        raise ValueError(f"{cie_type=} but the known CIE types are {sorted(CIE_TYPES)}.")
    dirs = dir_from_zenith_azimuth(zenith, azimuth)
    sun = dir_from_zenith_azimuth(sun_zenith, sun_azimuth)
    return relative_luminance(dirs, sun, CIE_TYPES[cie_type])
