"""Which joints are tested for a backlash step (issue 26, mutant r6-backlash-one-frame).

A step where the load changes sign is fixed by the frames on the rarer side; with one frame there the step fits
that frame's residual exactly, whatever it is, so at least two frames must take each sign (beyond SIDE_TORQUE).
The torques are written by hand; the chain only says which joints are revolute.
"""

from __future__ import annotations

import numpy as np

from calibrate.arm.compliance import SIDE_TORQUE, backlash_candidates
from calibrate.kinematics.chain import load_model


def _torques(positive: int, negative: int, frames: int = 30) -> np.ndarray:
    tau = np.zeros((frames, 6))
    tau[:, 0] = 0.5 * SIDE_TORQUE                       # joint 1: never loaded beyond the side limit
    column = np.full(frames, 0.5 * SIDE_TORQUE)
    column[:positive] = np.linspace(0.3, 0.8, positive) if positive else column[:0]
    column[frames - negative:] = np.linspace(-1.6, -0.6, negative) if negative else column[:0]
    tau[:, 2] = column
    return tau


def test_a_step_needs_two_frames_loaded_each_way():
    nominal = load_model("ur10")
    pinned, moving = np.ones(30, dtype=bool), np.full(30, -1)
    assert backlash_candidates(nominal, _torques(2, 28), pinned, moving) == [2]     # TIAGo's 2 of 37, in kind
    assert backlash_candidates(nominal, _torques(28, 2), pinned, moving) == [2]
    assert backlash_candidates(nominal, _torques(1, 29), pinned, moving) == []
    assert backlash_candidates(nominal, _torques(29, 1), pinned, moving) == []
    assert backlash_candidates(nominal, _torques(0, 30), pinned, moving) == []
