"""An omitted ``joint_units`` judged against the session's revolute readings (a plausibility check at load).

``joint_units`` may be left out of session.toml; the readings are then degrees. A session written in radians
without saying so was read as degrees: every revolute reading within 2 pi, so every joint within 6.3 degrees of
zero, which no calibration moves through (a sweep that short determines no axis) and a mislabelled unit always
does. Such a session is refused, asking for the unit to be declared, rather than warned of: a warning would let
a model built on readings 57 times too small reach the outputs, and declaring the unit is one line.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics.chain import REVOLUTE
from .declaration import fail

#: the largest |reading| (in the file, read as degrees) that radians would also give: one turn
ONE_TURN = 2 * math.pi


def check_omitted_joint_units(path, doc: dict, model, home, home_declared: bool, sweeps, pose_sets) -> None:
    """Refuse a session without ``joint_units`` whose revolute readings (SI, from degrees) all lie within
    :data:`ONE_TURN` degrees of zero, some not zero: they are radians. ``sweeps``: its Sweep entries;
    ``pose_sets``: its PoseSet entries (validation and [[poses]])."""
    if "joint_units" in doc:
        return
    revolute = [k for k, joint in enumerate(model.joints) if joint.kind == REVOLUTE]
    values = [np.asarray(home)[revolute]] if home_declared else []
    values += [np.array([s.start, s.end]) for s in sweeps if s.joint in revolute]
    values += [np.asarray(p.poses)[:, revolute].ravel() for p in pose_sets if len(p.poses)]
    written = np.degrees(np.abs(np.concatenate(values))) if values else np.empty(0)
    written = written[np.isfinite(written)]
    if written.size and 0 < written.max() <= ONE_TURN:
        raise fail(path, "joint_units", f"missing, so the readings are degrees (the default), but every revolute "
                                        f"reading lies within {ONE_TURN:.4g} of zero (the largest {written.max():.4g}), "
                                        "as radians do and no calibration's degrees do; expected joint_units = "
                                        "\"rad\" (or \"deg\", if these joints barely move)")
