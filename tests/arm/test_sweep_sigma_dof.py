"""A sweep's model sigma counts the angles its model fitted (issue 26, mutant r6-verdict-model-sigma-dof).

Without per-frame readings the calibrated model fits one angle per frame; each takes a degree of freedom of the
frame's 3 M coordinates, so the implied per-coordinate noise is sqrt(sum r^2 / (3 S - F)). With one marker on
the link that is a third of the coordinates: a sigma taken over 3 S would be 18 % small and hide a consistency
ratio of 1.2 under the suspect limit. The truth here is built apart from the pipeline: one marker turning about
z, each frame's angle fitted from its own noisy sample in closed form.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.arm.verdict import CONSISTENCY_SUSPECT, sweep_residuals


def _one_marker_sweep(rng, frames: int, sigma: float, radius: float = 0.3, height: float = 0.12):
    """Residuals (F, 1, 3) of one marker whose angle the model fits per frame (the least-squares angle of a
    point about z is its own azimuth): the tangential noise is absorbed, the radial and axial noise is left."""
    theta = np.linspace(0.0, 2.0, frames)
    true = np.stack([radius * np.cos(theta), radius * np.sin(theta), np.full(frames, height)], axis=1)
    observed = true + sigma * rng.standard_normal(true.shape)
    fitted = np.arctan2(observed[:, 1], observed[:, 0])
    model = np.stack([radius * np.cos(fitted), radius * np.sin(fitted), np.full(frames, height)], axis=1)
    return (observed - model)[:, None, :]


def _figures(residual, sigma, free):
    frames = residual.shape[0]
    return sweep_residuals(1, "joint1.c3d", residual, np.ones((frames, 1), dtype=bool), ["m1"], rejected=0,
                           noise=sigma, sweep_fit_rms=float(np.sqrt((residual ** 2).sum(axis=2).mean())),
                           sweep_fit_sigma=sigma, free_angles=np.full(frames, free), readings="ends", end_error=None)


def test_the_model_sigma_of_fitted_angles_estimates_the_noise():
    rng = np.random.default_rng(26)
    sigma, frames = 0.5e-3, 20000
    residual = _one_marker_sweep(rng, frames, sigma)
    figures = _figures(residual, sigma, True)
    # chi-square over 2 F = 40000 degrees of freedom: the variance ratio within 1.5 % at 2 sigma
    assert abs(figures.model_sigma ** 2 / sigma ** 2 - 1.0) < 0.02
    assert abs(figures.consistency - 1.0) < 0.01
    # the same residuals judged as readings (no fitted angle) use 3 S: sqrt(2/3) of it
    read = _figures(residual, sigma, False)
    assert abs(read.model_sigma / math.sqrt(float((residual ** 2).sum()) / (3 * frames)) - 1.0) < 1e-12


def test_a_consistency_of_1_2_is_not_hidden_under_the_suspect_limit():
    rng = np.random.default_rng(261)
    sigma, frames = 0.5e-3, 20000
    residual = 1.3 * _one_marker_sweep(rng, frames, sigma)      # the model leaves 1.3 times the sweep fit's noise
    figures = _figures(residual, sigma, True)
    assert figures.consistency > CONSISTENCY_SUSPECT
    assert abs(figures.consistency - 1.3) < 0.02
