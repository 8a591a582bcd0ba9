"""A redundant task's rows that end beyond a joint limit are solved again with that joint held at its limit."""

from __future__ import annotations

import math

import numpy as np

from calibrate.ik import CLIKOptions, Task, solve_ik, solve_ik_within_limits
from calibrate.kinematics.chain import DHRow, chain_from_dh


def _planar(limits):
    rows = [DHRow(f"j{k + 1}", "revolute", a=1.0, alpha=0.0, d=0.0, theta=0.0, limits=lim) for k, lim in enumerate(limits)]
    return Task(chain_from_dh(rows, name=f"planar{len(limits)}"), rows=(0, 1))


def _end(q):
    c = np.cumsum(q, axis=-1)
    return np.stack([np.cos(c).sum(axis=-1), np.sin(c).sum(axis=-1)], axis=-1)


FREE = (-math.pi, math.pi)


def test_a_joint_that_ends_beyond_its_limit_is_held_there_and_the_others_reach_the_target():
    """Planar 3R, the tool point (2 rows, one joint to spare), joint 1 limited to [-0.5, 0.5]: the plain
    pseudo-inverse from (0.45, 1, 1) to the point of (0.7, 1, 1) turns joint 1 past 0.5; held at 0.5, joints 2 and 3
    reach the point (1.955 from joint 2, within their reach of 2), which the 2R law of cosines confirms."""
    task = _planar([(-0.5, 0.5), FREE, FREE])
    start, goal = np.array([0.45, 1.0, 1.0]), np.array([0.7, 1.0, 1.0])
    target = np.r_[_end(goal), 0.0]
    options = CLIKOptions(tolerance=1e-12, max_iterations=200)
    plain = solve_ik(task, target, start, options)
    assert plain.status == ("limit",) and plain.q[0, 0] > 0.5
    kept = solve_ik_within_limits(task, target, start, options)
    assert kept.status == ("converged",) and kept.within_limits.all() and kept.violations == ((),)
    q = kept.q[0]
    assert abs(q[0] - 0.5) < 1e-12 and np.abs(_end(q) - target[:2]).max() < 1e-10
    rest = target[:2] - [math.cos(0.5), math.sin(0.5)]               # what joints 2 and 3 must reach from joint 2
    assert abs(math.cos(q[2]) - (rest @ rest - 2.0) / 2.0) < 1e-10     # |p|^2 = 2 + 2 cos(theta3)
    assert any("holding the joints" in w for w in kept.warnings)
    assert not any(w.endswith("need a joint beyond its limit") for w in kept.warnings)


def test_a_task_without_redundancy_keeps_its_limit_report():
    """Planar 2R, the tool point: no joint to spare, the row stays 'limit' with its violation, as solve_ik gives it;
    and a redundant row whose target the held joint puts out of reach (2.09 from joint 2) keeps its first report."""
    task = _planar([(-0.5, 0.5), FREE])
    target = np.r_[_end(np.array([0.9, 0.2])), 0.0]
    plain = solve_ik(task, target, np.array([0.4, 0.2]))
    kept = solve_ik_within_limits(task, target, np.array([0.4, 0.2]))
    assert plain.status == kept.status == ("limit",)
    assert np.array_equal(plain.q, kept.q) and kept.violations == plain.violations
    task3 = _planar([(-0.5, 0.5), FREE, FREE])
    far = np.r_[_end(np.array([0.8, 1.2, 0.9])), 0.0]
    first = solve_ik(task3, far, np.array([0.45, 1.0, 1.0]))
    again = solve_ik_within_limits(task3, far, np.array([0.45, 1.0, 1.0]))
    assert first.status == again.status == ("limit",) and np.array_equal(first.q, again.q)
