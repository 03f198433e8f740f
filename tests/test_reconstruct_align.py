"""Robust Sim3 (RANSAC + Umeyama) on synthetic point sets with noise and outliers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from operators.reconstruct.align import Sim3, collinearity, ransac_sim3, umeyama


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _scene(seed: int, n: int = 8, noise: float = 0.0):
    rng = np.random.default_rng(seed)
    truth = Sim3(float(rng.uniform(0.1, 20)), _random_rotation(rng), rng.uniform(-100, 100, 3))
    dst = np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-60, 60, n), rng.uniform(45, 55, n)])
    src = truth.inverse().apply(dst)
    return truth, src, dst + rng.normal(scale=noise, size=dst.shape)


@given(st.integers(0, 10_000))
def test_umeyama_recovers_an_exact_similarity(seed):
    truth, src, dst = _scene(seed)
    est = umeyama(src, dst)
    assert est.scale == pytest.approx(truth.scale, rel=1e-9)
    assert np.allclose(est.rotation, truth.rotation, atol=1e-8)
    assert np.allclose(est.apply(src), dst, atol=1e-7)


def test_sim3_inverse_and_compose():
    truth, src, _ = _scene(1)
    assert np.allclose(truth.inverse().apply(truth.apply(src)), src, atol=1e-9)
    two = truth.compose(truth)
    assert np.allclose(two.apply(src), truth.apply(truth.apply(src)), atol=1e-6)
    assert np.allclose(truth.matrix()[:3, :3], truth.scale * truth.rotation)


@pytest.mark.parametrize("seed", range(5))
def test_ransac_names_a_one_km_outlier(seed):
    truth, src, dst = _scene(seed, n=8, noise=2.0)
    dst[3] += [1000.0, 0, 0]
    fit = ransac_sim3(src, dst, max_error_m=10.0)
    assert fit.inliers.tolist() == [i != 3 for i in range(8)]
    assert fit.residuals_m[3] > 900
    clean = np.delete(np.arange(8), 3)
    ref = umeyama(src[clean], dst[clean])
    assert np.allclose(fit.sim3.apply(src), ref.apply(src), atol=1e-6)  # = least squares on the inliers
    assert fit.rmse_inliers_m < 6


def test_ransac_with_several_outliers_and_many_points():
    truth, src, dst = _scene(7, n=60, noise=0.5)
    bad = [2, 11, 30, 47]
    dst[bad] += np.array([[0, 50, 0], [30, 30, 30], [-80, 0, 5], [0, 0, 200]])
    fit = ransac_sim3(src, dst, max_error_m=3.0, max_trials=500)
    assert sorted(np.flatnonzero(~fit.inliers).tolist()) == bad
    assert np.abs(fit.sim3.apply(src) - truth.apply(src)).max() < 1.0


def test_collinear_fixes_are_refused():
    src = np.column_stack([np.linspace(0, 10, 6), np.zeros(6), np.zeros(6)])
    with pytest.raises(ValueError, match="no consistent set|straight line"):
        ransac_sim3(src, src * 2, max_error_m=1.0)
    assert collinearity(src) < 1e-12


def test_no_consensus_is_an_error():
    rng = np.random.default_rng(3)
    src, dst = rng.normal(size=(6, 3)), rng.normal(size=(6, 3)) * 1000
    with pytest.raises(ValueError, match="no consistent set of 4 GPS fixes within 1 m"):
        ransac_sim3(src, dst, max_error_m=1.0, min_inliers=4)


def test_shapes_are_checked():
    with pytest.raises(ValueError, match=r"expected two equal \(N≥3, 3\)"):
        umeyama(np.zeros((2, 3)), np.zeros((2, 3)))
