"""Inverse kinematics: geometric Jacobians, closed-loop IK (CLIK) and its provable gains (seed, sections 4.3 and 4.6).

- :func:`geometric_jacobian`: the analytic Jacobian of a :class:`~calibrate.kinematics.SerialChain`.
- :class:`Task` (:func:`pose_task`, :func:`position_task`): the rows of the tool frame asked for.
- :func:`solve_ik` with :class:`CLIKOptions` -> :class:`IKResult`: pseudo-inverse, weighted
  pseudo-inverse or transpose CLIK, a null-space secondary task, joint limits reported, not clipped;
  :func:`solve_ik_within_limits`: a redundant task's rows beyond a limit solved again with those joints held.
- :func:`gain_bounds` -> :class:`GainBounds`: delta, beta, nu_k of Lemma 1 over a joint domain,
  the gain bounds and regions of attraction of Theorems 1 and 2.

A peer of ``estimation``: it knows chains (``kinematics``), nothing of arms, hands or files.
"""

from __future__ import annotations

from ..lazy import namespace

__getattr__, __dir__, __all__ = namespace(__name__, {
    ".bounds": ["GainBounds", "gain_bounds", "hessians"],
    ".clik": ["CONVERGED", "LIMIT", "UNREACHABLE", "CLIKOptions", "IKResult", "solve_ik"],
    ".jacobian": ["geometric_jacobian", "joint_axes"],
    ".limits": ["solve_ik_within_limits"],
    ".task": ["POSE_ROWS", "POSITION_ROWS", "Task", "as_targets", "pose_task", "position_task", "rotation_vectors"],
})
