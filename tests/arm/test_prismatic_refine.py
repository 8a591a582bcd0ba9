"""Chains with a prismatic joint get the session-wide refinement and its checks (issue 27, item 3).

Before, the Stanford arm kept its closed-form result: no shared-home or fixed-marker tests, no
consistency score, and a TCP marker knocked 3 mm mid-sweep came out `ok` at 1.65 mm (bench/silent.py).
The prismatic axis's placement parameters stay at their convention values (its motion has a
direction, no line of its own); everything else is refined.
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
        assert all(value != "identified" for value in refined.status[2].values())    # the prismatic row: held
        refined_errors.append(tcp_rms(sim, refined))
        closed_errors.append(tcp_rms(sim, closed))
    assert all(r < c for r, c in zip(refined_errors, closed_errors)), (refined_errors, closed_errors)
    assert np.sqrt(np.mean(np.square(refined_errors))) < 0.6 * np.sqrt(np.mean(np.square(closed_errors)))


def test_a_knocked_tcp_marker_on_the_stanford_arm_is_no_longer_silent(tmp_path):
    sim, session = simulated(tmp_path, "stanford_arm", seed=1, noise=0.5e-3, frames=300)
    knocked = knocked_mid_sweep(sim, "TCP", 3, np.array([3e-3, 0.0, 0.0]))
    calibration = calibrate_arm(session, captures=knocked.captures)
    assert calibration.verdict.status == "suspect"
    assert any("marker 'TCP' moved" in reason for reason in calibration.verdict.reasons)
