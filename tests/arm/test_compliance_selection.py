"""Which joints the compliance and backlash terms are tried on (issue 26): a compliance where the gravity torque
spans more than ``MIN_TORQUE_SPAN``; a backlash only where the torque changes side over the frames that show the
joint (elsewhere the play is a constant offset of the joint, which theta already holds: the term cannot be told
from it and would be listed as dropped for nothing)."""

from __future__ import annotations

import numpy as np

from calibrate.arm.compliance import MIN_TORQUE_SPAN, backlash_candidates, candidates
from calibrate.kinematics.chain import load_model


def _torques(frames: int, joints: int) -> np.ndarray:
    t = np.linspace(-1.0, 1.0, frames)
    torques = np.zeros((frames, joints))
    torques[:, 1] = 40.0 * t                                # crosses zero: both terms
    torques[:, 2] = 20.0 + 30.0 * t ** 2                    # spans 30 N m on one side: a compliance, no backlash
    torques[:, 3] = 0.4 * MIN_TORQUE_SPAN * t               # within the span limit: neither
    return torques


def test_backlash_is_tried_only_where_the_load_changes_side_and_compliance_where_it_spans():
    chain = load_model("ur5")
    torques = _torques(200, chain.n_joints)
    pinned = np.ones(200, dtype=bool)
    moving = np.full(200, -1)
    assert candidates(chain, torques, pinned, moving) == [1, 2]
    assert backlash_candidates(chain, torques, pinned, moving) == [1]
    # the frames whose free angle is the joint's own cannot show its deflection
    free = ~pinned
    assert candidates(chain, torques, free, np.full(200, 1)) == [2]
    assert backlash_candidates(chain, torques, free, np.full(200, 1)) == []
