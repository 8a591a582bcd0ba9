"""No residual below robust.FLOOR is an outlier, whatever the data's own noise (issue 26, mutant r6-outliers-floor).

A capture whose residuals are mostly exact zeros (a quantized log, points written by a rigid-body solver, a
noise-free simulation) has a robust sigma of 0: without the floor every residual that is not exactly 0 would be
an outlier, and the verdict would report them as samples left out. The residuals here are written by hand.
"""

from __future__ import annotations

import numpy as np

from calibrate.estimation.robust import FLOOR, outliers, robust_sigma


def _mostly_zero(rng, samples: int = 400, share: float = 0.6, size: float = 1e-9):
    residual = np.zeros((samples, 3))
    moving = rng.permutation(samples)[:int((1.0 - share) * samples)]
    residual[moving] = size * rng.standard_normal((moving.size, 3))
    return residual


def test_residuals_below_the_floor_are_never_outliers():
    rng = np.random.default_rng(7)
    residual = _mostly_zero(rng)
    mask = np.ones(len(residual), dtype=bool)
    assert robust_sigma(residual, mask) == 0.0
    assert np.linalg.norm(residual, axis=1).max() < FLOOR
    assert not outliers(residual, mask).any()


def test_a_real_outlier_beside_exact_zeros_is_still_found():
    rng = np.random.default_rng(8)
    residual = _mostly_zero(rng)
    residual[17] = [1e-3, 0.0, 0.0]            # a 1 mm glitch: far above the floor
    found = outliers(residual, np.ones(len(residual), dtype=bool))
    assert found[17] and found.sum() == 1
