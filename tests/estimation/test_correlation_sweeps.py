"""correlation_factor pools the lag-1 pairs within each sweep only (issue 26, review 3).

Truth built here: every sweep is its own AR(1) noise process (rho = 0.5, so the variance inflation is
(1 + rho) / (1 - rho) = 3), independent of the sweep before it. With sweeps of four frames, a quarter of the
frame-to-frame pairs would straddle two sweeps; pooled with the others they pull the estimate towards 0
(rho 0.375, a factor of 2.2): the stds of a session of short sweeps or sweep sets would come out 15 % too small.
"""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.estimation.noise import correlation_factor

RHO = 0.5


def _sweeps(rng, sweeps, frames, markers):
    out = np.empty((sweeps * frames, markers, 3))
    for s in range(sweeps):
        block = np.empty((frames, markers, 3))
        block[0] = rng.normal(size=(markers, 3))
        for t in range(1, frames):
            block[t] = RHO * block[t - 1] + np.sqrt(1 - RHO ** 2) * rng.normal(size=(markers, 3))
        out[s * frames:(s + 1) * frames] = block
    return out


def test_pairs_across_sweep_boundaries_are_not_counted():
    frames = 4
    residual = _sweeps(np.random.default_rng(3), 600, frames, 5)
    mask = np.ones(residual.shape[:2], dtype=bool)
    starts = np.arange(0, len(residual), frames)
    assert correlation_factor(residual, mask, starts) == pytest.approx((1 + RHO) / (1 - RHO), rel=0.08)


def test_one_long_sweep_gives_the_ar1_inflation():
    residual = _sweeps(np.random.default_rng(4), 1, 3000, 3)
    assert correlation_factor(residual, np.ones(residual.shape[:2], dtype=bool), [0]) == pytest.approx(3.0, rel=0.1)
