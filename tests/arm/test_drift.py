"""A slow common drift of the capture frame during a sweep (issue 27, item 4): named as such.

The drift is added to a simulated sweep after the fact (every marker of the sweep of joint 2 moves
linearly by 0.2 or 0.5 mm in a seeded direction); the truth is the simulator's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from support import simulated, tcp_rms

from calibrate.arm.drift import DRIFT_CHI2, common_trend
from calibrate.arm.pipeline import calibrate_arm


def test_a_common_ramp_is_measured_exactly_and_a_constant_is_no_trend():
    T, sigma = 200, 1e-4
    ramp = np.linspace(0.0, 1.0, T)[:, None] * np.array([3e-4, -4e-4, 0.0])           # 0.5 mm over the sweep
    still = np.repeat(ramp[:, None], 3, axis=1) + np.array([[0.0, 0.0, 0.0], [1e-3, 0, 0], [0, 2e-3, 0]])
    displacement, chi2, markers = common_trend(still, np.ones((T, 3), bool), sigma)
    assert displacement == pytest.approx(5e-4, abs=1e-12) and markers == 3 and chi2 > 1e3
    constant = np.tile(np.array([1e-3, 0.0, -1e-3]), (T, 3, 1))                        # an offset: a nuisance
    assert common_trend(constant, np.ones((T, 3), bool), sigma)[1] == pytest.approx(0.0, abs=1e-9)
    assert common_trend(still[:, :1], np.ones((T, 1), bool), sigma) is None           # one marker: no test


def test_the_chi_square_of_pure_noise_has_six_degrees_of_freedom():
    T, sigma = 300, 2e-4
    values = [common_trend(np.random.default_rng(seed).normal(0.0, sigma, (T, 4, 3)), np.ones((T, 4), bool), sigma)[1]
              for seed in range(400)]
    assert 5.4 < np.mean(values) < 6.6 and max(values) < DRIFT_CHI2


def _drifted(sim, millimetres, sweep=1):
    direction = np.random.default_rng(2801).normal(size=3)
    direction /= np.linalg.norm(direction)
    name = sim.sweep_file(sweep)
    capture = sim.captures[name]
    ramp = np.linspace(0.0, millimetres * 1e-3, capture.n_frames)
    positions = capture.positions + ramp[:, None, None] * direction
    return dict(sim.captures, **{name: replace(capture, positions=positions)})


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    return simulated(tmp_path_factory.mktemp("ur5"), "ur5", seed=2, noise=0.5e-3, frames=300)


def test_a_half_millimetre_drift_is_named_and_a_fifth_is_below_the_limit(ur5):
    """0.5 mm costs 0.3 mm at the tool (5x clean) and was ok; 0.2 mm costs about 0.1 mm (the test's floor)."""
    sim, session = ur5
    clean = calibrate_arm(session, captures=sim.captures)
    assert not any("drifted" in r for r in clean.verdict.reasons)
    drifted = calibrate_arm(session, captures=_drifted(sim, 0.5))
    assert drifted.verdict.status == "suspect"
    (reason,) = [r for r in drifted.verdict.reasons if "drifted together" in r]
    assert reason.startswith("sweep of joint 2 (joint2.c3d): the 2 markers it does not move drifted together by 0.")
    small = calibrate_arm(session, captures=_drifted(sim, 0.2))
    assert not any("drifted" in r for r in small.verdict.reasons)
    assert tcp_rms(sim, small) < 0.2e-3
