"""The README's minimal session.toml for a URDF robot is the session of samples/ur5, declared by file and joint names.

Its captures are those of ``samples/ur5`` and its ``ur5.urdf`` the UR5 description of
example-robot-data (the model ``robot = "ur5"`` loads): calibrated, it must give what the sample's
own session.toml gives, so the block a newcomer copies is a working declaration.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from calibrate import calibrate_arm, load_arm_session
from calibrate.kinematics.chain import EXAMPLE_ROBOTS, example_robot_data_dir
from support import readme_block

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_urdf_session_calibrates_like_the_sample(tmp_path):
    for capture in (ROOT / "samples/ur5").glob("*.c3d"):
        shutil.copy(capture, tmp_path / capture.name)
    shutil.copy(example_robot_data_dir() / EXAMPLE_ROBOTS["ur5"][0], tmp_path / "ur5.urdf")
    (tmp_path / "session.toml").write_text(readme_block("# session.toml of a UR5 from its URDF"))
    declared = load_arm_session(tmp_path)
    sample = load_arm_session(ROOT / "samples/ur5")
    assert [s.joint for s in declared.sweeps] == [s.joint for s in sample.sweeps]
    ours, theirs = calibrate_arm(declared), calibrate_arm(sample)
    assert ours.verdict.status == theirs.verdict.status == "ok"
    rows = lambda c: np.array([[r.a, r.alpha, r.d, r.theta, r.beta] for r in c.rows])  # noqa: E731
    np.testing.assert_allclose(rows(ours), rows(theirs), atol=1e-9)
