"""The end check (issue 27): a sweep's arc against its readings, at the estimator's own precision.

A mistyped ``home`` is absorbed by theta exactly (it looks like an encoder offset); the sweep's arc is
the one redundancy. Each reason is tested at both sides of its limit, on the pure functions and end to
end on a simulated arm whose truth the simulator holds.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from support import simulated, tcp_rms

from calibrate.arm.ends import (DWELL_MIN, FAILED_ANGLE, FLOOR_ANGLE, FLOOR_TRAVEL, SUSPECT_SIGMAS,
                                UNKNOWN_SUSPECT_ANGLE, end_notes, final_dwell)
from calibrate.arm.pipeline import calibrate_arm


def _approach(frames=500, end=1.2, rest=0):
    """A sweep's angles: a cosine profile from 0 to ``end`` over ``frames`` frames, then ``rest`` frames at rest."""
    progress = 0.5 * (1.0 - np.cos(np.pi * np.linspace(0.0, 1.0, frames)))
    return np.concatenate([end * progress, np.full(rest, end)])


def test_the_dwell_of_a_noise_free_sweep_gives_its_end_exactly_at_rest_and_within_noise_while_decelerating():
    sigma = 1e-4
    at_rest = final_dwell(_approach(rest=60), np.ones(560, bool), sigma)
    assert at_rest.value == pytest.approx(1.2, abs=1e-9) and at_rest.frames >= DWELL_MIN and at_rest.std < sigma
    coming = final_dwell(_approach(), np.ones(500, bool), sigma)       # the quadratic misses a cosine by 0.16 sigma
    assert abs(coming.value - 1.2) < 0.2 * sigma and coming.frames >= DWELL_MIN and coming.std < sigma
    # a frame missing at the end: the last informed one is the end
    angles = _approach(rest=30)
    informed = np.ones(angles.size, bool)
    informed[-5:] = False
    assert final_dwell(angles, informed, sigma).value == pytest.approx(1.2, abs=1e-9)
    assert final_dwell(angles, np.zeros(angles.size, bool), sigma) is None
    lone = final_dwell(angles, informed, None)          # precision unknown: the last frame, no std
    assert lone.frames == 1 and lone.std is None


def test_the_dwell_estimate_is_unbiased_and_its_std_is_right_over_seeded_trials():
    """A mean over the frames that agree with the last one is pulled towards it and back along the
    deceleration (the first version's bias: 0.8 of its std); the quadratic over a window its lack of fit
    chooses is not, and its std covers the spread seen."""
    sigma = 2e-4
    for rest in (0, 100):
        truth = _approach(rest=rest)
        errors, stds = [], []
        for seed in range(400):
            noisy = truth + np.random.default_rng(seed).normal(0.0, sigma, truth.size)
            estimate = final_dwell(noisy, np.ones(truth.size, bool), sigma)
            errors.append(estimate.value - 1.2)
            stds.append(estimate.std)
        errors = np.array(errors)
        assert abs(errors.mean()) < 0.3 * errors.std()              # measured: 0.02-0.24 of the std, either sign
        assert 0.7 < errors.std() / math.sqrt(np.mean(np.square(stds))) < 1.05   # the std covers the spread
        assert errors.std() < (0.6 if rest else 0.8) * sigma                     # better than one frame


def test_the_end_reasons_at_both_sides_of_their_limits():
    sigma = math.radians(0.01)
    limit = max(FLOOR_ANGLE, SUSPECT_SIGMAS * sigma)
    assert end_notes("sweep", 2, 0.99 * limit, sigma, True) == ([], [])
    failed, suspect = end_notes("sweep", 2, 1.01 * limit, sigma, True, offset=math.radians(0.1))
    assert not failed and len(suspect) == 1
    assert "a 'home' (or 'start') reading off by" in suspect[0] and "shifts theta2 by" in suspect[0]
    failed, suspect = end_notes("sweep", 2, 1.01 * FAILED_ANGLE, sigma, True)
    assert len(failed) == 1 and not suspect and "contradict the motion" in failed[0]
    # a model that leaves structure (an unmodelled compliance): a degree is suspect, with the alternative named
    failed, suspect = end_notes("sweep", 2, 1.01 * FAILED_ANGLE, sigma, True, structured=True)
    assert not failed and "deflects under a changing load" in suspect[0]
    # unknown precision (the thesis method): the wide limit of a round number
    assert end_notes("sweep", 2, 0.99 * UNKNOWN_SUSPECT_ANGLE, None, True) == ([], [])
    assert end_notes("sweep", 2, 1.01 * UNKNOWN_SUSPECT_ANGLE, None, True)[1]
    # a prismatic joint, in mm
    assert end_notes("sweep", 3, 0.99 * FLOOR_TRAVEL, 1e-6, False) == ([], [])
    assert "shifts d3 by -0.051 mm" in end_notes("sweep", 3, 1.02 * FLOOR_TRAVEL, 1e-6, False)[1][0]


def test_the_hint_names_the_reading_theta_points_to():
    sigma = math.radians(0.01)
    error = math.radians(0.5)
    home = end_notes("s", 2, error, sigma, True, offset=-error + math.radians(0.02))[1][0]
    assert "the evidence points to 'home'" in home
    end = end_notes("s", 2, error, sigma, True, offset=math.radians(0.02))[1][0]
    assert "the evidence points to 'end'" in end
    both = end_notes("s", 2, error, sigma, True, offset=-error / 2)[1][0]
    assert "the data cannot tell which" in both


def _typo(session, joint, delta):
    """The session as if its ``home`` reading of ``joint`` (0-based) was typed ``delta`` off (so is the sweep's start)."""
    home = np.array(session.home, dtype=float)
    home[joint] += delta
    sweeps = tuple(replace(s, start=s.start + delta) if s.joint == joint else s for s in session.sweeps)
    return replace(session, home=home, sweeps=sweeps)


def test_a_home_typed_a_few_tenths_of_a_degree_off_is_no_longer_silent(tmp_path):
    """The review's most common silent wrong answer: 0.3 deg on joint 2 of a UR5 costs 3 mm at the tool, 40x
    clean, and was `ok` under a 1-deg end check. Now suspect naming the joint and 'home'; 3 deg fails."""
    sim, session = simulated(tmp_path, "ur5", seed=1, noise=0.5e-3, frames=300)
    clean = calibrate_arm(session, captures=sim.captures)
    assert clean.verdict.status == "ok", clean.verdict.reasons
    typo = calibrate_arm(_typo(session, 1, math.radians(0.3)), captures=sim.captures)
    assert tcp_rms(sim, typo) > 10 * tcp_rms(sim, clean)                 # the fault is real ...
    assert typo.verdict.status == "suspect"                              # ... and said
    (reason,) = [r for r in typo.verdict.reasons if "'end' reading" in r]
    assert reason.startswith("sweep of joint 2 ") and "shifts theta2 by -0.3" in reason
    residual = typo.residuals[1]
    assert abs(residual.end_error - math.radians(0.3)) < 4 * residual.end_std
    wrong = calibrate_arm(_typo(session, 1, math.radians(3.0)), captures=sim.captures)
    assert wrong.verdict.status == "failed"
    assert any("sweep of joint 2 " in r and "contradict the motion" in r for r in wrong.verdict.reasons)


def test_a_home_the_readings_contradict_is_a_warning_where_the_readings_rule(tmp_path):
    """Every capture carries every joint's reading: the calibration follows them and a mistyped home changes
    nothing, but it is said (it would matter in a capture without readings)."""
    sim, session = simulated(tmp_path, "ur5", seed=1, noise=0.5e-3, frames=200, readings=True)
    clean = calibrate_arm(session, captures=sim.captures)
    assert not any("differ from the declared 'home'" in w for w in clean.warnings)
    typo = calibrate_arm(_typo(session, 1, math.radians(0.3)), captures=sim.captures)
    (warning,) = [w for w in typo.warnings if "differ from the declared 'home'" in w]
    assert warning.startswith("joint 2: its readings at the start of the sweeps of joint(s) 1 (-0.300 deg)")
    assert tcp_rms(sim, typo) < 1.2 * tcp_rms(sim, clean)


def test_a_home_the_readings_contradict_is_a_reason_for_the_thesis_method(tmp_path):
    """The thesis method builds its table on the declared home: there the typo changes the result (bench)."""
    from calibrate.arm.pipeline import ArmOptions

    sim, session = simulated(tmp_path, "ur5", seed=1, noise=0.5e-3, frames=200, readings=True)
    typo = calibrate_arm(_typo(session, 2, math.radians(0.3)), ArmOptions(method="thesis"), captures=sim.captures)
    assert typo.verdict.status == "suspect"
    assert any(r.startswith("joint 3: its readings at the start") and "this method builds the table on the declared "
               "home" in r for r in typo.verdict.reasons)
