"""robot.urdf of a DH-table nominal, rooted at the capture frame (``world``): yourdfpy's forward kinematics of the
file puts the tool point where the calibrated model does, in the capture frame, and the mount joint is the base."""

from __future__ import annotations

import numpy as np
import yourdfpy
from support import simulated

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.arm.urdf import robot_urdf_text


def test_the_dh_urdf_rooted_at_world_moves_the_tool_point_as_the_calibration_does(tmp_path):
    sim, session = simulated(tmp_path / "session", "melfa_rv2a", seed=2, noise=0.0, frames=100)
    calibration = calibrate_arm(session, ArmOptions(refine=False), captures=sim.captures)
    assert np.linalg.norm(calibration.base[:3, 3]) > 0.05          # the capture frame is away from the base
    path = tmp_path / "robot.urdf"
    path.write_text(robot_urdf_text(calibration, root="world"), encoding="utf-8")
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert robot.base_link == "world"
    np.testing.assert_allclose(robot.get_transform("base", "world"), calibration.base, atol=1e-9)
    names = [joint.name for joint in calibration.nominal.joints]
    for q in sim.nominal.random_configurations(3, np.random.default_rng(8)):
        robot.update_cfg(dict(zip(names, q)))
        np.testing.assert_allclose(robot.get_transform("tcp", "world")[:3, 3], calibration.tool_positions(q[None])[0],
                                   atol=1e-9)
