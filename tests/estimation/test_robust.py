"""The robust noise of 3D residuals and the outlier test after a fit (calibrate.estimation.robust), against Gaussian
truth: the sigma is the per-coordinate standard deviation, and a sample is an outlier beyond THRESHOLD of it."""

from __future__ import annotations

import numpy as np

from calibrate.estimation.robust import THRESHOLD, outliers, robust_sigma


def test_robust_sigma_is_the_per_coordinate_sigma_of_gaussian_residuals():
    """The median of |r|^2 over the chi-square(3) median: within 2 % of the truth over 30000 samples (its relative
    standard error there is about 0.5 %), and a tenth of wild samples moves it by less than 10 %."""
    for seed in range(4):
        rng = np.random.default_rng(seed)
        sigma = 1e-4 * (1 + seed)
        residual = rng.normal(0.0, sigma, (30000, 3))
        assert abs(robust_sigma(residual) / sigma - 1.0) < 0.02, seed
        residual[:3000] += rng.normal(0.0, 100 * sigma, (3000, 3))
        assert abs(robust_sigma(residual) / sigma - 1.0) < 0.10, seed


def test_a_residual_is_an_outlier_just_beyond_the_threshold_and_not_just_inside():
    rng = np.random.default_rng(7)
    sigma = 2e-4
    residual = rng.normal(0.0, sigma, (30000, 3))
    clean = outliers(residual, np.ones(len(residual), bool))
    assert clean.sum() <= 2              # about 0.03 expected at a false-alarm rate of 1e-6 per sample
    direction = np.array([1.0, 2.0, -2.0]) / 3.0
    residual[0] = 0.95 * THRESHOLD * sigma * direction
    residual[1] = 1.05 * THRESHOLD * sigma * direction
    found = outliers(residual, np.ones(len(residual), bool))
    assert not found[0] and found[1]
