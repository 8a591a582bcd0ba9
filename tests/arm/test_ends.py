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


def _approach(frames=500, end=1.2, rest=0, start=0):
    """A sweep's angles: ``start`` frames at 0, a cosine profile from 0 to ``end`` over ``frames`` frames, then
    ``rest`` frames at rest."""
    progress = 0.5 * (1.0 - np.cos(np.pi * np.linspace(0.0, 1.0, frames)))
    return np.concatenate([np.zeros(start), end * progress, np.full(rest, end)])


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


def _trials(truth, sigma, rho=0.0, seeds=300, offset=0.0):
    """(errors, stds) of the end estimate over seeded noisy copies of ``truth`` (AR(1) noise of lag-1 ``rho``), the
    first frame exact (pinned, as the refinement's), every other one ``offset`` off it (the model's error)."""
    errors, stds = [], []
    for seed in range(seeds):
        white = np.random.default_rng(seed).normal(size=truth.size)
        for t in range(1, truth.size):
            white[t] = rho * white[t - 1] + math.sqrt(1.0 - rho * rho) * white[t]
        white[0] = 0.0
        noisy = truth + sigma * white
        noisy[1:] += offset
        estimate = final_dwell(noisy, np.ones(truth.size, bool), sigma)
        errors.append(estimate.value - truth[-1])
        stds.append(estimate.std)
    return np.array(errors), np.array(stds)


@pytest.mark.parametrize("frames, rest", [(500, 0), (400, 100), (200, 50), (250, 25)])
def test_the_dwell_estimate_is_unbiased_and_its_std_is_right_over_seeded_trials(frames, rest):
    """A mean over the frames that agree with the last one is pulled towards it and back along the
    deceleration (the first version's bias: 0.8 of its std); a polynomial over a window its lack of fit
    chooses is not, and its std covers the spread seen. Measured (300 seeds): bias 0.00-0.12 of the spread,
    spread 0.70-1.07 of the stated std; a rest of 50 frames at 0.17 of one frame's sigma (a constant over
    48 frames; the quadratic alone gave 0.67)."""
    sigma = 2e-4
    errors, stds = _trials(_approach(frames, rest=rest), sigma)
    assert abs(errors.mean()) < 0.3 * errors.std()
    assert 0.6 < errors.std() / math.sqrt(np.mean(np.square(stds))) < 1.15   # the std covers the spread
    assert errors.std() < (0.3 if rest >= 50 else 0.8) * sigma                # better than one frame, much at rest
    assert np.abs(errors / stds).max() < 4.0


def test_the_rest_after_the_first_frame_takes_the_references_error_off_the_end():
    """The refinement pins a sweep's first frame at its start reading and fits theta over every sweep: its free
    angles sit off the pinned one by theta's error, at the end as at the start. With a dwell that error matched
    the end's std (UR5: theta2 0.0023 deg, end 0.0026 deg) and it was in no std: two clean end-effector-only
    sessions of the bench went suspect at 5.2-5.4 sigma. The start's rest measures it; a wrong start reading
    still shows in full (the free angles follow the pinned one)."""
    sigma = 2e-4
    truth = _approach(200, rest=50, start=50)
    errors, stds = _trials(truth, sigma, offset=sigma / 2)          # theta off by 2.5 of the end's std
    assert abs(errors.mean()) < 0.3 * errors.std() and errors.std() / math.sqrt(np.mean(stds ** 2)) < 1.2
    assert abs(np.median(errors)) < 0.1 * sigma                                  # not 0.5 sigma: the offset is off
    one = final_dwell(truth + np.r_[0.0, np.full(truth.size - 1, 3 * sigma)], np.ones(truth.size, bool), sigma)
    assert one.start_frames == 48 and one.value == pytest.approx(1.2, abs=1e-9)
    # without a rest at the start nothing is taken off (a start accelerating from rest is no rest)
    moving = _approach(250, rest=50)
    plain = final_dwell(moving + np.r_[0.0, np.full(moving.size - 1, 3 * sigma)], np.ones(moving.size, bool), sigma)
    assert plain.start_frames == 0 and plain.value == pytest.approx(1.2 + 3 * sigma, abs=1e-9)
    # a start typed e off: the free angles follow the pinned one, so the end is e off, with or without the rest
    typed = truth + 0.01
    typed[0] = 0.01
    assert final_dwell(typed, np.ones(truth.size, bool), sigma).value == pytest.approx(1.21, abs=1e-9)


def test_a_rest_is_averaged_by_a_constant_and_a_deceleration_by_a_quadratic():
    sigma = 2e-4
    at_rest = final_dwell(_approach(200, rest=50) + np.random.default_rng(3).normal(0, sigma, 250), np.ones(250, bool),
                          sigma)
    assert at_rest.frames == 48 and at_rest.std < 0.25 * sigma     # about 1.4 sigma / sqrt(48): a constant's
    # a deceleration to the last frame: no constant over 12 frames or more explains it, whatever the noise
    coming = [final_dwell(_approach(500) + np.random.default_rng(s).normal(0, sigma, 500), np.ones(500, bool), sigma)
              for s in range(20)]
    assert min(c.std for c in coming) > 0.4 * sigma


def test_serial_correlation_recovers_the_noise_lag_one_coefficient_through_the_fit():
    """The residuals of a quadratic over 48 frames understate an AR(1) noise's correlation; the moment match
    through the fit's projection recovers it (mean over seeds), and white noise gives about 0."""
    from calibrate.arm.ends import _design, serial_correlation

    design = _design(np.arange(-47.0, 1.0), 2)
    projection = np.eye(48) - design @ np.linalg.pinv(design)
    for rho in (0.0, 0.6, 0.9):
        found, naive = [], []
        for seed in range(200):
            noise = np.random.default_rng(seed).normal(size=48)
            for t in range(1, 48):
                noise[t] = rho * noise[t - 1] + math.sqrt(1.0 - rho * rho) * noise[t]
            residual = projection @ noise
            found.append(serial_correlation(residual, design))
            naive.append(residual[1:] @ residual[:-1] / (residual @ residual))
        assert abs(np.mean(found) - rho) < (0.07 if rho else 0.1), (rho, np.mean(found))
        if rho >= 0.6:
            assert np.mean(naive) < rho - 0.15          # what the correction is for
    assert serial_correlation(np.zeros(3), design[:3]) == 0.0       # too few frames to tell: white


def test_the_end_std_stays_honest_under_strongly_correlated_noise(monkeypatch):
    """AR(1) noise of lag-1 0.97 (a capture system's smoothing filter): the end check's |error| / std reached 5.6
    in a review. With the std widened for the correlation its residuals show, the spread stays within 1.25 of
    the stated std (measured 1.09-1.13) and no |error| / std reaches 6; without the factor, 1.75-2.07."""
    import calibrate.arm.ends as ends

    sigma = 2e-4
    for truth in (_approach(200, rest=50), _approach(500)):
        errors, stds = _trials(truth, sigma, rho=0.97)
        assert errors.std() / math.sqrt(np.mean(np.square(stds))) < 1.25
        assert np.abs(errors / stds).max() < 6.0 and np.mean(np.abs(errors / stds) > 4.0) < 0.02
    monkeypatch.setattr(ends, "serial_correlation", lambda residual, design: 0.0)   # the check can fail
    errors, stds = _trials(_approach(200, rest=50), sigma, rho=0.97)
    assert errors.std() / math.sqrt(np.mean(np.square(stds))) > 1.4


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


def test_one_frames_angle_std_is_the_spread_of_the_fused_fits_angles():
    """end_sigma, the std of one frame's angle the end check starts from, is sigma / sqrt(sum r^2) over the
    markers' radii: against the scatter of the fused fit's per-frame angles about the simulated truth (three
    markers 0.1 to 0.3 m from the axis, 2000 frames, within 6 %)."""
    from calibrate.arm.ends import end_sigma
    from calibrate.estimation.axis import REVOLUTE, fit_axis_fused
    from calibrate.kinematics.geometry import rotation_about

    rng = np.random.default_rng(5)
    axis = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    truth = np.linspace(0.0, 2.0, 2000)
    markers = np.array([[0.1, 0.0, 0.05], [0.0, 0.2, 0.1], [-0.3, 0.0, 0.0]])
    sigma = 3e-4
    paths = np.einsum("tij,mj->tmi", rotation_about(axis, truth), markers) + rng.normal(0.0, sigma, (2000, 3, 3))
    fit = fit_axis_fused(0, REVOLUTE, paths, ("a", "b", "c"), 0.0, 2.0)
    error = fit.angles - truth
    spread = float(np.std(error - error.mean()))
    assert end_sigma(fit) == pytest.approx(spread, rel=0.06)
