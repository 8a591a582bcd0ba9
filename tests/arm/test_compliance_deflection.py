"""The maximum deflection a kept compliance reports (issue 26, review 3): the largest |c tau| over the session,
whichever side gravity loads the joint from.

The FANUC R-2000iC/165F tracker session (J2's gravity torque runs from about -4100 to +2900 N m over its stops):
the truth is the simulator's own deflection of the session's configurations, the largest in size per joint. A
maximum taken with its sign would report J2's deflection on its positive side only, 30 % short, and a joint loaded
from one side only would never reach the implausible-deflection warning.
"""

from __future__ import annotations

import numpy as np

from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.session import load_arm_session
from calibrate.simulate.tracker import write_tracker_session

COMPLIANCE = (0.0, 0.5e-6, 1e-6, 2e-6, 5e-6, 5e-6)


def test_the_maximum_deflection_is_the_largest_in_size_over_the_session(tmp_path):
    written = write_tracker_session(tmp_path, np.random.default_rng(1), robot="fanuc_r2000ic165f",
                                    compliance=COMPLIANCE, readings="every")
    calibration = calibrate_arm(load_arm_session(tmp_path))
    compliance = calibration.compliance
    assert compliance is not None and {1, 2} <= set(compliance.kept)
    q = calibration.refinement.frames.configurations
    true_deflection = written.sim.deflected(q) - q
    assert true_deflection[:, 1].min() < -0.5 * np.abs(true_deflection[:, 1]).max()    # loaded from both sides
    for j in (1, 2):
        truth = np.abs(true_deflection[:, j]).max()
        assert abs(compliance.max_deflection[j] - truth) < 0.05 * truth, (j, compliance.max_deflection[j], truth)
