"""Robust similarity from the SfM frame to the site ENU frame (paper §4.1).

The paper minimises the distance between the GPS fixes and the SfM camera centres.
Here: RANSAC over minimal sets of 3 centre↔fix pairs with a *metric* inlier threshold
(``max_error_m``, metres in ENU), then a least-squares Umeyama fit on the inliers,
iterated until the inlier set is stable. Fixes whose residual exceeds the threshold are
outliers: they are named in the report and take no part in the fit.

Pure numpy; ``tests/test_reconstruct_align.py`` checks it on synthetic sets with outliers.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

#: A minimal sample (or an inlier set) is degenerate when its points are this close to a line,
#: relative to their spread (ratio of the 2nd to the 1st singular value of the centred points).
COLLINEAR_RATIO = 0.02


@dataclass(frozen=True)
class Sim3:
    """x_new = scale · rotation @ x_old + translation."""

    scale: float
    """Metres per SfM unit."""
    rotation: np.ndarray
    """(3, 3) rotation, det +1."""
    translation: np.ndarray
    """(3,) metres."""

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform (..., 3) points."""
        return self.scale * np.asarray(points, float) @ self.rotation.T + self.translation

    def inverse(self) -> Sim3:
        rt = self.rotation.T
        return Sim3(1.0 / self.scale, rt, -(rt @ self.translation) / self.scale)

    def compose(self, other: Sim3) -> Sim3:
        """``self ∘ other`` (apply ``other`` first)."""
        return Sim3(self.scale * other.scale, self.rotation @ other.rotation,
                    self.scale * self.rotation @ other.translation + self.translation)

    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.translation
        return m

    def to_dict(self) -> dict:
        return {"scale": float(self.scale), "rotation": self.rotation.tolist(),
                "translation": self.translation.tolist()}

    @classmethod
    def identity(cls) -> Sim3:
        return cls(1.0, np.eye(3), np.zeros(3))


def umeyama(src: np.ndarray, dst: np.ndarray) -> Sim3:
    """Least-squares similarity with dst ≈ s R src + t (Umeyama 1991); (N ≥ 3, 3) each."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        raise ValueError(f"{src.shape=} {dst.shape=} but expected two equal (N≥3, 3) arrays.")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    var_s = (xs**2).sum() / len(src)
    if var_s <= 0:
        raise ValueError("all source points coincide.")
    u, sig, vt = np.linalg.svd(xd.T @ xs / len(src))
    d = np.ones(3)
    d[2] = np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0
    rot = u @ np.diag(d) @ vt
    scale = float((sig * d).sum() / var_s)
    return Sim3(scale, rot, mu_d - scale * rot @ mu_s)


def collinearity(points: np.ndarray) -> float:
    """2nd / 1st singular value of the centred points: 0 on a line, up to 1 when spread evenly."""
    pts = np.asarray(points, float)
    s = np.linalg.svd(pts - pts.mean(0), compute_uv=False)
    return float(s[1] / s[0]) if s[0] > 0 else 0.0


@dataclass
class Alignment:
    """A robust Sim3 fit and how every pair fared."""

    sim3: Sim3
    """ENU from SfM."""
    inliers: np.ndarray
    """(N,) bool."""
    residuals_m: np.ndarray
    """(N,) distance between each transformed SfM centre and its GPS fix, metres."""
    trials: int
    """Minimal samples tried."""

    @property
    def rmse_inliers_m(self) -> float:
        r = self.residuals_m[self.inliers]
        return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")


def ransac_sim3(
    src: np.ndarray, dst: np.ndarray, max_error_m: float, max_trials: int = 2000, seed: int = 0,
    min_inliers: int = 3,
) -> Alignment:
    """Robust dst ≈ s R src + t: RANSAC on triples (all of them when there are at most
    ``max_trials``), then least squares on the inliers until the set is stable.

    Raises ValueError when no sample reaches ``min_inliers`` inliers or when the inliers
    lie (nearly) on a line (the rotation about that line would be arbitrary).
    """
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    n = len(src)
    if n < 3 or src.shape != dst.shape:
        raise ValueError(f"{src.shape=} {dst.shape=} but expected two equal (N≥3, 3) arrays.")
    best, best_key, trials = None, (-1, 0.0), 0
    for idx in _samples(n, max_trials, seed):
        if collinearity(dst[list(idx)]) < COLLINEAR_RATIO or collinearity(src[list(idx)]) < COLLINEAR_RATIO:
            continue
        trials += 1
        inl, cost = _score(umeyama(src[list(idx)], dst[list(idx)]), src, dst, max_error_m)
        key = (int(inl.sum()), -cost)
        if key > best_key:
            best, best_key = inl, key
    if best is None or best.sum() < min_inliers:
        raise ValueError(f"no consistent set of {min_inliers} GPS fixes within {max_error_m:g} m "
                         f"({trials} samples tried)")
    sim3, inliers = _refine(src, dst, best, max_error_m)
    if collinearity(dst[inliers]) < COLLINEAR_RATIO:
        raise ValueError("the GPS fixes used lie (nearly) on a straight line; the rotation about it is undetermined")
    residuals = np.linalg.norm(sim3.apply(src) - dst, axis=1)
    return Alignment(sim3, inliers, residuals, trials)


def _samples(n: int, max_trials: int, seed: int):
    combos = n * (n - 1) * (n - 2) // 6
    if combos <= max_trials:
        yield from itertools.combinations(range(n), 3)
        return
    rng = np.random.default_rng(seed)
    for _ in range(max_trials):
        yield tuple(rng.choice(n, size=3, replace=False))


def _score(sim3: Sim3, src: np.ndarray, dst: np.ndarray, max_error_m: float) -> tuple[np.ndarray, float]:
    """Inliers and the MSAC cost (truncated squared residuals)."""
    r2 = ((sim3.apply(src) - dst) ** 2).sum(1)
    return r2 <= max_error_m**2, float(np.minimum(r2, max_error_m**2).sum())


def _refine(src: np.ndarray, dst: np.ndarray, inliers: np.ndarray, max_error_m: float,
            max_rounds: int = 20) -> tuple[Sim3, np.ndarray]:
    sim3 = umeyama(src[inliers], dst[inliers])
    for _ in range(max_rounds):
        new, _ = _score(sim3, src, dst, max_error_m)
        if new.sum() < 3 or np.array_equal(new, inliers):
            break
        inliers = new
        sim3 = umeyama(src[inliers], dst[inliers])
    return sim3, inliers
