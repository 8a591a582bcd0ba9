"""model.tool_jacobian, the derivative the TCP's std propagates the covariance through (issue 26, review 3),
against central finite differences of the forward kinematics: the base turned about the capture axes
(model.base_from) and moved, each free DH parameter, and the TCP marker's position in the last link frame (the
frame after the last joint's motion, where the refinement holds the marker: the tool point in the last DH frame is
that position through the last row's constant pose, as calibrate.arm.pipeline converts it)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibrate.arm.model import KEYS, base_from, rows_with, tool_jacobian
from calibrate.kinematics.chain import chain_from_dh, load_model
from calibrate.kinematics.dh import dh_chain_rows

STEP = 1e-6


def _tool(rows, base, tool_point, q):
    chain = chain_from_dh(rows, tool_point=tool_point)
    return (base @ chain.link_poses(q)[:, -1] @ chain.tool)[:, :3, 3]


@pytest.mark.parametrize("turned", [False, True])
def test_the_tool_jacobian_is_the_finite_difference_of_the_tool_point(turned):
    """UR5's table as it is (every theta 0), and with each row's theta turned by a random offset (as a calibrated
    table's are; review 4: at theta = 0 the a and alpha columns cannot show a wrong sin(theta) in their x axis)."""
    nominal = load_model("ur5")
    rows, _ = dh_chain_rows(nominal, nominal.home)
    rng = np.random.default_rng(7)
    if turned:
        rows = [replace(row, theta=row.theta + rng.uniform(-2.0, 2.0)) for row in rows]
    free = [(j, key) for j in range(1, len(rows) - 1) for key in KEYS if not (key == "beta" and rows[j].convention == "DH")]
    base = base_from(np.eye(4), np.r_[rng.normal(0, 0.3, 3), rng.normal(0, 0.5, 3)])
    tool_point = np.array([0.03, -0.02, 0.12])
    q = nominal.random_configurations(5, rng)
    jacobian = tool_jacobian(rows, free, base, tool_point, q)
    assert jacobian.shape == (5, 3, 6 + len(free) + 3)
    columns = []
    for k in range(6):
        delta = np.zeros(6)
        delta[k] = STEP
        columns.append((_tool(rows, base_from(base, delta), tool_point, q)
                        - _tool(rows, base_from(base, -delta), tool_point, q)) / (2 * STEP))
    values = np.array([getattr(rows[j], key) for j, key in free])
    for i in range(len(free)):
        step = np.eye(len(free))[i] * STEP
        columns.append((_tool(rows_with(rows, free, values + step), base, tool_point, q)
                        - _tool(rows_with(rows, free, values - step), base, tool_point, q)) / (2 * STEP))
    last = rows[-1].constant_pose()
    local = (last @ np.append(tool_point, 1.0))[:3]

    def at(marker):                        # the tool point of the marker at ``marker`` in the last link frame
        return np.linalg.solve(last, np.append(marker, 1.0))[:3]

    for k in range(3):
        columns.append((_tool(rows, base, at(local + STEP * np.eye(3)[k]), q)
                        - _tool(rows, base, at(local - STEP * np.eye(3)[k]), q)) / (2 * STEP))
    expected = np.stack(columns, axis=-1)
    assert np.abs(jacobian - expected).max() < 1e-7
