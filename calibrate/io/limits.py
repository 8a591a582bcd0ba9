"""Static-pose readings against the robot's joint limits: a warning naming the pose, never a refusal.

A held-out or calibration pose whose reading lies outside its joint's limits is most often a typing
error (``-280`` for ``-28.0``): the pose is then compared with a configuration the robot never took,
and one such pose made a held-out error of 250 mm while the verdict stayed ``ok``. It is not refused,
since a robot file's limits may be narrower than the arm's (``melfa_rv2a``'s are the ranges of the
thesis' experiment, Table 5.4): the session loads with a warning that the summary prints.

The limits are those of the joint's value (docs/robots.md): with a coupling the physical value
``matrix @ readings + offset`` is checked, not the controller's reading. A joint declared
``continuous`` in the session is not checked (its readings wrap by whole turns), and a value within 1 % of
the joint's range beyond a limit is taken as on it (:data:`LIMIT_SLACK`). Values and limits
are shown in the session's units (``joint_units`` for revolute joints, ``length_unit`` for prismatic).
"""

from __future__ import annotations

import numpy as np

from ..kinematics.chain import REVOLUTE, SerialChain
from ..kinematics.coupling import Coupling
from .table import ANGLE_UNITS, LENGTH_UNITS

#: a value beyond a limit by at most this share of the joint's range is taken as on it: controllers read a little
#: past their limits (the real TIAGo postures: torso 0.35014 and 0.350181 m against a limit of 0.35 m, 0.05 %)
LIMIT_SLACK = 0.01


def limit_warnings(key: str, poses: np.ndarray, model: SerialChain, *, coupling: Coupling | None = None,
                   continuous=frozenset(), units: tuple[str, str] = ("deg", "m")) -> list[str]:
    """One warning per joint whose value leaves its limits in some pose of ``poses``.

    Parameters
    ----------
    key : str
        Where the poses are declared (``"validation"``, ``"poses 2"``; ``"home"``: the session's home readings, one
        pose, not numbered), the start of each warning.
    poses : ndarray, shape (m, n)
        The controller's readings per pose, SI (rad, m).
    model : SerialChain
        The session's robot: its joints' limits (SI, of the physical values).
    coupling : Coupling, optional
        Readings -> physical values; the limits apply to the physical values.
    continuous : set of int
        0-based joints whose readings wrap: not checked.
    units : (str, str)
        The session's ``joint_units`` and ``length_unit``, in which values are shown.
    """
    poses = np.asarray(poses, dtype=float)
    if poses.size == 0:
        return []
    values = coupling.physical(poses) if coupling is not None else poses
    lower, upper = model.limits.T
    out = []
    for joint in range(model.n_joints):
        if joint in continuous:
            continue
        column = values[:, joint]
        slack = LIMIT_SLACK * (upper[joint] - lower[joint])
        outside = np.flatnonzero((column < lower[joint] - slack) | (column > upper[joint] + slack))
        if not outside.size:
            continue
        revolute = model.joints[joint].kind == REVOLUTE
        unit = units[0] if revolute else units[1]
        scale = ANGLE_UNITS[unit] if revolute else LENGTH_UNITS[unit]
        first = int(outside[0])
        others = f" (and {outside.size - 1} other pose{'s' if outside.size > 2 else ''})" if outside.size > 1 else ""
        at = f"pose {first + 1}{others}: " if len(poses) > 1 or key != "home" else ""
        consequence = ("the sweeps start from a configuration" if key == "home" else
                       "the pose is compared with a configuration")
        what = "physical value (through the coupling)" if coupling is not None else "reading"
        wrap = "; a joint whose readings wrap belongs in 'continuous'" if revolute else ""
        out.append(f"{key}: {at}joint {joint + 1} ({model.joint_names[joint]})'s {what} is "
                   f"{column[first] / scale:.6g} {unit}, outside its limits [{lower[joint] / scale:.6g}, "
                   f"{upper[joint] / scale:.6g}] {unit} (robot {model.name}): a typing error? {consequence} "
                   f"beyond the robot file's range{wrap}")
    return out
