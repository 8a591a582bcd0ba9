"""Chains with a prismatic joint get the session-wide refinement and its checks (issue 27, item 3).

Before, the Stanford arm kept its closed-form result: no shared-home or fixed-marker tests, no
consistency score, and a TCP marker knocked 3 mm mid-sweep came out `ok` at 1.65 mm (bench/silent.py).
A prismatic axis's motion has a direction but no line of its own: of the parameters its placement
touches (eight on the Stanford arm), the refinement fits those the session determines
(:mod:`calibrate.arm.placement`) and holds the rest at the closed form's convention values; their
status stays `convention` (their values depend on where the convention put the line, so they are
not compared with the nominal's).
"""

from __future__ import annotations

import numpy as np
from support import knocked_mid_sweep, simulated, tcp_rms

from calibrate.arm.pipeline import ArmOptions, calibrate_arm


def test_the_stanford_arm_is_refined_and_more_accurate_than_its_closed_form(tmp_path):
    """Measured over seeds 1-8: refined 0.055-0.117 mm, closed form 0.116-0.315 mm, every seed better."""
    refined_errors, closed_errors = [], []
    for seed in (1, 2, 3, 4):
        sim, session = simulated(tmp_path / str(seed), "stanford_arm", seed=seed, noise=0.5e-3, frames=300)
        refined = calibrate_arm(session, captures=sim.captures)
        closed = calibrate_arm(session, ArmOptions(refine=False), captures=sim.captures)
        assert refined.refinement is not None and refined.verdict.status == "ok", refined.verdict.reasons
        assert all(value != "identified" for value in refined.status[2].values())    # the prismatic row: convention
        refined_errors.append(tcp_rms(sim, refined))
        closed_errors.append(tcp_rms(sim, closed))
    assert all(r < c for r, c in zip(refined_errors, closed_errors)), (refined_errors, closed_errors)
    assert np.sqrt(np.mean(np.square(refined_errors))) < 0.6 * np.sqrt(np.mean(np.square(closed_errors)))


def test_the_determined_placement_parameters_are_refined_not_held(tmp_path):
    """The prismatic row's tilt (beta, alpha) and turn (theta) and three neighbours are fitted; two stay held."""
    sim, session = simulated(tmp_path, "stanford_arm", seed=1, noise=0.5e-3, frames=300)
    refinement = calibrate_arm(session, captures=sim.captures).refinement
    free = set(refinement.free)
    assert {(2, "alpha"), (2, "beta"), (2, "theta"), (1, "a"), (1, "d"), (3, "d")} <= free
    assert not {(2, "a"), (2, "d"), (3, "theta")} & free


def test_a_joint_off_home_during_a_sweep_of_the_stanford_arm_is_corrected(tmp_path):
    """Joint 2 sat 0.5 deg off home during the sweep of joint 4. The closed form's axis 4 is tilted by it, and
    with the prismatic row's beta held at that tilt the refinement explained the rest with three offsets no sweep
    had: 6.1 mm at the tool (59x clean, `failed`). With the determined placement parameters fitted, the one true
    offset is found and the tool is within 1.5x clean (seeds 1-3: 1.00-1.07x; 2 deg: 1.00-1.33x)."""
    clean_sim, clean_session = simulated(tmp_path / "clean", "stanford_arm", seed=1, noise=0.5e-3, frames=300)
    sim, session = simulated(tmp_path / "off", "stanford_arm", seed=1, noise=0.5e-3, frames=300,
                             off_home=((3, 1, np.radians(0.5)),))
    clean = tcp_rms(clean_sim, calibrate_arm(clean_session, captures=clean_sim.captures))
    calibration = calibrate_arm(session, captures=sim.captures)
    offsets = calibration.refinement.offsets
    assert set(offsets) == {(3, 1)}, offsets
    value, std = offsets[(3, 1)]
    assert abs(value - np.radians(0.5)) < 4 * std + 1e-4, (np.degrees(value), np.degrees(std))
    assert tcp_rms(sim, calibration) < 1.5 * clean, (tcp_rms(sim, calibration), clean)


def test_a_knocked_tcp_marker_on_the_stanford_arm_is_no_longer_silent(tmp_path):
    sim, session = simulated(tmp_path, "stanford_arm", seed=1, noise=0.5e-3, frames=300)
    knocked = knocked_mid_sweep(sim, "TCP", 3, np.array([3e-3, 0.0, 0.0]))
    calibration = calibrate_arm(session, captures=knocked.captures)
    assert calibration.verdict.status == "suspect"
    assert any("marker 'TCP' moved" in reason for reason in calibration.verdict.reasons)
