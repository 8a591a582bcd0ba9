"""Issue 28: the joint hand fit is consistent. On glove sessions written independently of the
project's simulator (bench/glove_sessions.py: its own kinematics, hand, motions and glove), the
noise-free case is exact for every motion pattern, the analytic second derivatives of the bias
correction are the model's, and with a noisy glove a3/a4 are not pushed along their ridge."""

from __future__ import annotations

import numpy as np
import pytest
from support import load_bench

from calibrate.hand.curvature import finger_curvature
from calibrate.hand.finger import marker_model
from calibrate.hand.fit import _rotations
from calibrate.hand.model import load_hand
from calibrate.hand.pipeline import HandOptions, calibrate_hand

sessions = load_bench("glove_sessions")


def _errors(session, calibration):
    return np.array([fc.finger.lengths - session.lengths[fc.spec.name] for fc in calibration.fingers]), \
        np.array([fc.std["lengths"] for fc in calibration.fingers])


@pytest.mark.parametrize("pattern", sessions.PATTERNS)
def test_noise_free_independent_sessions_are_recovered_exactly(pattern):
    session = sessions.glove_session(2, pattern=pattern, frames=900, noise=0.0)
    error, _ = _errors(session, calibrate_hand(session.session, HandOptions(), capture=session.capture))
    assert np.abs(error).max() < 1e-9


def test_curvature_is_the_models_second_derivative():
    """h = sum_ij d2f/dl_i dl_j C_ij (dorsum rotation, translation, four angles) against central
    differences of the marker model along the columns of C's square root."""
    rng = np.random.default_rng(1)
    finger = load_hand().fingers[1]
    n = 6
    angles, rotation, origin = rng.uniform(0, 1, (n, 4)), _rotations(rng.normal(size=(n, 3))), rng.normal(size=(n, 3))

    def model(delta):
        points, _, _ = marker_model(finger.base, finger.lengths, finger.markers, angles + delta[:, 6:], False)
        turned = _rotations(delta[:, :3]) @ rotation
        return np.matmul(points, turned.transpose(0, 2, 1)) + (origin + delta[:, 3:6])[:, None]

    root = rng.normal(size=(n, 10, 10)) * 0.3
    h = finger_curvature(finger.base, finger.lengths, finger.markers, angles, rotation, root @ root.transpose(0, 2, 1))
    step, numeric = 1e-4, np.zeros_like(h)
    for k in range(10):
        g = root[:, :, k]
        numeric += (model(step * g) + model(-step * g) - 2 * model(0 * g)) / step ** 2
    assert np.abs(h - numeric).max() < 1e-5 * np.abs(h).max()


def test_a_noisy_glove_does_not_slide_a3_and_a4_along_their_ridge():
    """Three times the glove's noise (1.2-1.5 deg in angle), 0.3 mm markers: fitting the angle as a
    polynomial of the noisy voltage compressed the angles and moved a3 by -0.28 mm and a4 by
    +0.31 mm on average (1.8 of their stds, 10 sessions); modelling the voltage, not by more
    than 0.6 of their stds here (20 fingers, so the mean's own spread is about 0.25 of them)."""
    errors, stds = [], []
    for seed in range(4):
        session = sessions.glove_session(seed, frames=1200, glove_noise=3.0)
        error, std = _errors(session, calibrate_hand(session.session, HandOptions(), capture=session.capture))
        errors.append(error)
        stds.append(std)
    error, std = np.concatenate(errors), np.concatenate(stds)
    ratio = error.mean(axis=0) / std.mean(axis=0)
    assert np.abs(ratio[1:]).max() < 0.6, ratio


def test_the_simulator_moves_the_joints_together_at_their_own_rates():
    """``motion="together"``/``"partial"``: after the still, extended hold every flexion joint moves at
    once at its own rate (0.35/0.38/0.41 Hz), so their angles drift out of phase, unlike the cycles
    in which the joints of a finger rise and fall together; ``partial`` flexes part of the range."""
    from calibrate.simulate.hand import RATES, HandSimulationOptions, simulate_hand

    hand = load_hand()
    correlation = {}
    for motion in ("cycles", "together", "partial"):
        sim = simulate_hand(hand, np.random.default_rng(3), HandSimulationOptions(frames=1800, cycles=8, motion=motion))
        q = sim.angles["index"]
        hold = int(round(sim.options.hold * sim.options.rate))
        assert np.all(q[:hold + 1] == 0.0)
        flexion = hand.flexion["index"]
        assert np.all(q[:, 1:] >= 0.0) and np.all(q[:, 1:] <= flexion + 1e-12)
        correlation[motion] = np.corrcoef(q[hold:, 2], q[hold:, 3])[0, 1]
        if motion != "cycles":
            t = np.arange(len(q) - hold) / sim.options.rate
            for j, rate in enumerate(RATES):   # each joint's motion is its own rate's cosine
                assert abs(np.corrcoef(q[hold:, j + 1], -np.cos(2 * np.pi * rate * t))[0, 1]) > (0.99 if motion == "together" else 0.6)
        if motion == "partial":
            assert q[:, 1:].max(axis=0).min() < flexion.max()
    assert correlation["cycles"] > 0.9 and abs(correlation["together"]) < 0.5, correlation
    with pytest.raises(ValueError, match="unknown motion 'wave'"):
        simulate_hand(hand, np.random.default_rng(0), HandSimulationOptions(frames=100, motion="wave"))
