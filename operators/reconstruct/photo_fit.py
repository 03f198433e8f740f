"""The photometric refinement's solver (``photo.py``): the values the captures show at the mesh points,
the robust cost, and one capture's rotation and centre (or height) fitted to the points' values (Gauss-Newton)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from mrgrid.conventions import sample_equirect

if TYPE_CHECKING:
    from operators.reconstruct.photo_settings import Anchor, PhotoAlignSettings


# ------------------------------------------------------------------ helpers
def rotvec_matrix(w: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(w).as_matrix()


def rotvec(m: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(m).as_rotvec()


# ------------------------------------------------------------------ solve
def robust(r: np.ndarray, scale: float) -> np.ndarray:
    z = (r / scale) ** 2
    return 2 * scale**2 * (np.sqrt(1 + z) - 1)  # scipy's soft_l1 ρ, in residual units²


def colours(levels: list[np.ndarray], points: np.ndarray, vis: np.ndarray, rotations: list[np.ndarray],
            centres: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(cameras, N) sampled values (NaN where not seen) and (N,) their median per point."""
    vals = np.full(vis.shape, np.nan)
    for i, (img, r, c) in enumerate(zip(levels, rotations, centres, strict=True)):
        k = vis[i]
        vals[i, k] = sample_equirect(img, (points[k] - c) @ r, dtype=np.float64)  # rows · R = Rᵀ · (X − C)
    return vals, np.nanmedian(vals, axis=0)


def cost(levels: list[np.ndarray], points: np.ndarray, vis: np.ndarray, rotations: list[np.ndarray],
         centres: list[np.ndarray], scale: float) -> float:
    vals, med = colours(levels, points, vis, rotations, centres)
    r = (vals - med[None])[vis]
    return float(robust(r, scale).mean()) if len(r) else 0.0


def moved(c0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The centre after a fit's parameters ``x``: a rotation vector, then nothing (3), the height change (4) or
    the centre's whole move (6)."""
    if len(x) == 3:
        return c0
    return c0 + (np.array([0.0, 0.0, x[3]]) if len(x) == 4 else x[3:6])


def fit_one(img: np.ndarray, points: np.ndarray, target: np.ndarray, r0: np.ndarray, c0: np.ndarray,
            x0: np.ndarray, s: PhotoAlignSettings, anchor: Anchor | None = None) -> np.ndarray:
    """The rotation vector (site frame), and with ``s.fit_height`` the height change (``s.fit_position``: the
    centre's move), that best bring one capture's view of ``points`` to ``target``; ``len(x0)`` says which.

    Gauss-Newton on the soft-L1 cost (iteratively reweighted), with forward differences and every sum
    taken by numpy in a fixed order: scipy's ``least_squares`` gave answers that differed in the last
    digits from call to call, which the later rounds grew to 1e-5 and made the poses irreproducible."""
    n = len(x0)
    prior = (s.loss_scale / np.array([math.radians(s.prior_rotation_deg)] * 3 + [s.prior_height_m] * (n - 3))) ** 2
    # (the height's σ holds the horizontal moves too: both are about a metre at most after the GCP fit)
    eps = np.array([1e-5] * 3 + [1e-3] * (n - 3))  # 1e-3 m moves a point at 50 m about as far as 1e-5 rad

    def photometric(x: np.ndarray) -> np.ndarray:
        return sample_equirect(img, (points - moved(c0, x)) @ (rotvec_matrix(x[:3]) @ r0), dtype=np.float64) - target

    x = np.asarray(x0, float).copy()
    n_photo = len(points)
    r = photometric(x)
    residual = photometric
    if anchor is not None and len(anchor.points) and s.gcp_weight > 0:
        # each GCP ray's miss (radians) over its σ, in the colour residuals' units: their robust σ at the start
        noise = max(1.4826 * float(np.median(np.abs(r))), 1e-4)
        scale = math.sqrt(s.gcp_weight) * noise / anchor.sigma_rad

        def misses(x: np.ndarray) -> np.ndarray:
            v = (anchor.points - moved(c0, x)) @ (rotvec_matrix(x[:3]) @ r0)
            return (np.cross(anchor.dirs, v / np.linalg.norm(v, axis=1, keepdims=True)) * scale[:, None]).reshape(-1)

        def residual(x: np.ndarray) -> np.ndarray:
            return np.concatenate([photometric(x), misses(x)])

        r = np.concatenate([r, misses(x)])

    def total(r: np.ndarray, x: np.ndarray) -> float:
        return float(robust(r[:n_photo], s.loss_scale).sum() + (r[n_photo:] ** 2).sum() + (prior * x * x).sum())

    free = np.arange(n) if s.fit_rotation else np.arange(3, n)  # the rotation held: only the centre moves
    best = total(r, x)
    for _ in range(s.max_iterations):
        jac = np.stack([(residual(x + e) - r) / e[j] for j, e in enumerate(np.diag(eps)) if j in free], axis=1)
        wgt = 1.0 / np.sqrt(1.0 + (r / s.loss_scale) ** 2)  # soft-L1's IRLS weight
        wgt[n_photo:] = 1.0  # the GCP rays: least squares (a bad GCP has left the GCP fit already)
        a = (wgt[:, None, None] * jac[:, :, None] * jac[:, None, :]).sum(0) + np.diag(prior[free])
        b = (wgt[:, None] * jac * r[:, None]).sum(0) + (prior * x)[free]
        step = np.zeros(n)
        step[free] = -np.linalg.solve(a, b)
        for _ in range(5):  # halve the step until the cost falls
            r_new = residual(x + step)
            c_new = total(r_new, x + step)
            if c_new < best:
                break
            step = step / 2
        else:
            break
        x, r, best = x + step, r_new, c_new
        if np.abs(step / eps).max() < 1e-2:  # 6e-6°, 1e-5 m
            break
    return x


def relative_moves(x: list[np.ndarray]) -> list[np.ndarray]:
    """The fitted centre moves (heights, or whole moves) less their mean: the common height and position stay
    the GCP and mesh alignments' (``photo`` module docstring, 5)."""
    mean = np.mean([xi[3:] for xi in x], axis=0)
    return [np.concatenate([xi[:3], xi[3:] - mean]) for xi in x]


def common_rotation(corrections: list[np.ndarray]) -> np.ndarray:
    return Rotation.from_matrix(np.array(corrections)).mean().as_matrix()
