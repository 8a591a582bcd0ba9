"""The hand fit's standard deviations under serially correlated noise (issue 26): the fit scales its covariance by
the correlation factor times the marker variance its residuals imply; without the factor the stds come out 2-3 times
too small under AR(1) noise while the white-noise test (tests/hand/test_hand.py) still passes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from support import hand_simulated

import calibrate.hand.fit as fit_module
import calibrate.hand.pipeline as pipeline
from calibrate.hand.pipeline import calibrate_hand

SIGMA, RHO = 0.3e-3, 0.7


def _ar1(rng, shape, sigma, rho):
    out = np.empty(shape)
    out[0] = rng.normal(0.0, sigma, shape[1:])
    for t in range(1, shape[0]):
        out[t] = rho * out[t - 1] + rng.normal(0.0, sigma * np.sqrt(1 - rho ** 2), shape[1:])
    return out


def test_the_hand_covariance_carries_the_correlation_factor_under_ar1_noise(monkeypatch):
    sim, session, keywords = hand_simulated(seed=3, frames=600, noise=1e-6)
    capture = sim.capture
    noisy = capture.positions + _ar1(np.random.default_rng(8), capture.positions.shape, SIGMA, RHO)
    fits, inverses = [], []
    original_fit, original_blocks = pipeline.fit_hand, fit_module.covariance_blocks
    monkeypatch.setattr(pipeline, "fit_hand", lambda *a, **k: fits.append(original_fit(*a, **k)) or fits[-1])
    monkeypatch.setattr(fit_module, "covariance_blocks",
                        lambda *a: inverses.append(original_blocks(*a)) or inverses[-1])
    calibrate_hand(session, capture=replace(capture, positions=noisy))
    joint = fits[-1]
    factor = joint.correlation_factor
    assert factor == pytest.approx((1 + RHO) / (1 - RHO), rel=0.25)           # the residuals keep the AR(1)
    assert joint.variance == pytest.approx(SIGMA ** 2, rel=0.15)               # per coordinate, white part excluded
    inverse = inverses[-1][0]
    assert np.allclose(joint.covariance, factor * joint.variance * inverse, rtol=1e-9, atol=0)


def test_the_per_frame_angle_stds_match_the_angle_errors_against_the_truth():
    """Each frame's four angles carry their own std (the per-frame block of the covariance: 6 dorsum-pose columns,
    then 4 per finger). Against the simulation's true angles, the errors over 400 frames divided by those stds have
    an RMS near 1 for every finger's theta1 and theta2. theta3 and theta4 rest on the glove curves too: their errors
    are smooth over the frames (few independent samples in 400), and since the glove became an errors-in-variables
    term (issue 28) their ratio scatters 0.39-1.99 over seeds 1 and 2 (before, up to about 2). Read from another
    block (a finger's stds taken from the dorsum pose's, whose translations are in m, or from the previous
    finger's), the ratios leave the band."""
    sim, session, keywords = hand_simulated(seed=1, noise=0.3e-3, frames=400, cycles=3)
    calibration = calibrate_hand(session, **keywords)
    assert len(calibration.fingers) == 5
    for fc in calibration.fingers:
        std = fc.angle_std
        ok = np.isfinite(fc.angles) & np.isfinite(std) & (std > 0)
        assert ok[1:].all(), fc.spec.name                      # every frame but the gauge's first one has its stds
        z = (fc.angles - sim.angles[fc.spec.name])[1:] / std[1:]
        ratio = np.sqrt(np.nanmean(z ** 2, axis=0))
        assert np.all((0.6 < ratio[:2]) & (ratio[:2] < 1.5)), (fc.spec.name, ratio)
        assert np.all((0.3 < ratio[2:]) & (ratio[2:] < 3.0)), (fc.spec.name, ratio)
