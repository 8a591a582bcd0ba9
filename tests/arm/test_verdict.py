"""The verdict's reading of a capture system off in scale (calibrate.arm.verdict.scale_notes).

A scale error of the capture system scales every marker path, so the residuals cannot show it;
only the lengths against the nominal can, and only where assembly errors are small against the
scale's share of the lengths. The truth here is the simulator's perturbed table scaled by hand.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest
from support import simulated

from calibrate.arm.pipeline import calibrate_arm
from calibrate.arm.verdict import scale_notes
from calibrate.kinematics.chain import chain_from_dh, load_model
from calibrate.kinematics.dh import ParallelThresholds, dh_chain_rows, parameter_status
from calibrate.simulate.arm import default_home, true_rows


def _gauge(robot):
    nominal = load_model(robot)
    home = default_home(nominal)
    rows, tool_point = dh_chain_rows(nominal, home)
    _, directions = chain_from_dh(rows, tool_point=tool_point).axis_lines(home)
    return nominal, home, rows, parameter_status(rows, directions, ParallelThresholds())


@pytest.mark.parametrize("robot", ["ur5", "panda", "melfa_rv2a"])
def test_assembly_errors_are_not_read_as_scale_and_a_two_percent_scale_is(robot):
    """400 true robots with 1 mm assembly errors per length: at most 1.5 % flagged unscaled; scaled by 1.02,
    most are flagged (the share the lengths allow: 65-91 % measured, asserted above 60 %)."""
    nominal, home, rows, status = _gauge(robot)
    flagged = {1.0: 0, 1.02: 0}
    for seed in range(400):
        truth, _ = true_rows(nominal, home, np.random.default_rng(seed), 1e-3, np.radians(0.5))
        for scale in flagged:
            flagged[scale] += bool(scale_notes([replace(r, a=r.a * scale, d=r.d * scale) for r in truth], rows, status))
    assert flagged[1.0] <= 6
    assert flagged[1.02] >= 240


def test_a_scaled_capture_makes_the_calibration_suspect_and_names_the_scale(tmp_path):
    """UR5 with 0.5 mm assembly errors, every capture scaled by 1.02 about the capture origin: the residuals are
    as clean as the unscaled session's, the verdict is suspect with the scale reading; unscaled it has none."""
    sim, session = simulated(tmp_path, "ur5", seed=3, noise=0.2e-3, frames=300, placement_translation=0.5e-3)
    clean = calibrate_arm(session, captures=sim.captures)
    assert not any("in scale" in reason for reason in clean.verdict.reasons)
    scaled = {name: replace(c, positions=c.positions * 1.02) for name, c in sim.captures.items()}
    calibration = calibrate_arm(session, captures=scaled)
    notes = [reason for reason in calibration.verdict.reasons if "in scale" in reason]
    assert calibration.verdict.status == "suspect" and len(notes) == 1, calibration.verdict.reasons
    shown = float(re.search(r"are ([0-9.]+) % longer than the nominal's", notes[0]).group(1))
    assert abs(shown - 2.0) < 0.25 and "wand" in notes[0]     # 2 % less the assembly errors' share
