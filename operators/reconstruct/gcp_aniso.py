"""GCP triangulation uncertainty and the similarity fit that honours it (``refine_anisotropic``).

A GCP seen from panoramas j at distance r_j along unit rays d_j, each ray's direction uncertain
by σ_θ (the click noise), is known in the SfM frame with the information matrix

    J = Σ_j (I − d_j d_jᵀ) / (r_j σ_θ)²

(the rays' angular errors move the point only across them): from a drone the rays are steep,
so the point is known well horizontally and poorly along the vertical — an isotropic weight
lets that vertical noise tilt the fit. The refined similarity minimises

    Σ_i eᵢᵀ (s² R J_i⁻¹ Rᵀ + σ_gcp² I)⁻¹ eᵢ + Σ_k |e_k|² / σ_gps²,   e = s R x + t − y,

by Gauss-Newton on (log s, rotation vector, t) with ``scipy.optimize.least_squares``, starting
from the isotropic (Umeyama) fit; the covariances are re-mapped with the current s, R (three
rounds).
"""

from __future__ import annotations

import math

import numpy as np

from operators.reconstruct.align import Sim3


def point_information(centres: np.ndarray, dirs: np.ndarray, point: np.ndarray, sigma_rad: float) -> np.ndarray:
    """(3, 3) information matrix (SfM units⁻²) of a point triangulated from rays (module docstring)."""
    d = np.asarray(dirs, float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    r = np.linalg.norm(np.asarray(point, float)[None] - np.asarray(centres, float), axis=1)
    proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
    return (proj / ((r * sigma_rad) ** 2)[:, None, None]).sum(0)


def _whitening(cov: np.ndarray) -> np.ndarray:
    """L with Lᵀ L = cov⁻¹ (so |L e|² = eᵀ cov⁻¹ e)."""
    return np.linalg.cholesky(np.linalg.inv(cov)).T


def sim3_of(p: np.ndarray) -> Sim3:
    """The similarity of parameters (log s, rotation vector, t)."""
    from scipy.spatial.transform import Rotation

    return Sim3(math.exp(p[0]), Rotation.from_rotvec(p[1:4]).as_matrix(), np.asarray(p[4:7], float).copy())


def propagate(params: np.ndarray, cov: np.ndarray, points: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """(n, 3, 3) covariance of ``sim3_of(params).apply(points)`` from the parameters' covariance (numeric Jacobian)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    jac = np.zeros((len(pts), 3, 7))
    for k in range(7):
        d = np.zeros(7)
        d[k] = h
        jac[:, :, k] = (sim3_of(params + d).apply(pts) - sim3_of(params - d).apply(pts)) / (2 * h)
    return np.einsum("nik,kl,njl->nij", jac, cov, jac)


def refine_anisotropic(start: Sim3, src: np.ndarray, dst: np.ndarray, infos: list[np.ndarray],
                       sigma_gcp_m: float, gps_src: np.ndarray, gps_dst: np.ndarray, sigma_gps_m: float,
                       rounds: int = 3) -> tuple[Sim3, np.ndarray, np.ndarray]:
    """The similarity ENU ← SfM refined with each GCP's triangulation covariance (module docstring), its
    parameters (log s, rotation vector, t) and their (7, 7) covariance (the whitened problem's (JᵀJ)⁻¹)."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    src, dst = np.asarray(src, float).reshape(-1, 3), np.asarray(dst, float).reshape(-1, 3)
    gsrc, gdst = np.asarray(gps_src, float).reshape(-1, 3), np.asarray(gps_dst, float).reshape(-1, 3)
    covs_sfm = [np.linalg.inv(j) for j in infos]
    sim = start
    for _ in range(rounds):
        whiten = np.array([_whitening(sim.scale**2 * sim.rotation @ c @ sim.rotation.T + sigma_gcp_m**2 * np.eye(3))
                           for c in covs_sfm]).reshape(-1, 3, 3)

        def residuals(p: np.ndarray, whiten: np.ndarray = whiten) -> np.ndarray:
            s, rot = math.exp(p[0]), Rotation.from_rotvec(p[1:4]).as_matrix()
            e = s * src @ rot.T + p[4:7] - dst
            g = (s * gsrc @ rot.T + p[4:7] - gdst) / sigma_gps_m
            return np.concatenate([np.einsum("nij,nj->ni", whiten, e).ravel(), g.ravel()])

        p0 = np.concatenate([[math.log(sim.scale)], Rotation.from_matrix(sim.rotation).as_rotvec(), sim.translation])
        sol = least_squares(residuals, p0, method="lm", xtol=1e-12, ftol=1e-12)
        sim = sim3_of(sol.x)
    return sim, sol.x, np.linalg.pinv(sol.jac.T @ sol.jac)
