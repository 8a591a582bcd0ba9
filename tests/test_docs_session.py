"""The README's minimal session.toml for a URDF robot is the session of samples/ur5, declared by file and joint names.

Its captures are those of ``samples/ur5`` and its ``ur5.urdf`` the UR5 description of
example-robot-data (the model ``robot = "ur5"`` loads): calibrated, it must give what the sample's
own session.toml gives, so the block a newcomer copies is a working declaration.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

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


def test_the_readme_check_before_capturing_runs_without_captures(tmp_path, monkeypatch):
    """The README's "Before capturing, calibrate nominal ur5.urdf --root base_link --tip tool0 --session ." on the
    declaration alone (no capture recorded yet): each sweep's range beside its joint's limits, exit 0; a session
    whose capture names a folder, or loaded for calibration, is still refused."""
    import re

    from click.testing import CliRunner

    from calibrate.errors import SessionError
    from cli import main

    shutil.copy(example_robot_data_dir() / EXAMPLE_ROBOTS["ur5"][0], tmp_path / "ur5.urdf")
    (tmp_path / "session.toml").write_text(readme_block("# session.toml of a UR5 from its URDF"))
    command = re.search(r"Before capturing, `(calibrate nominal [^`]+)`", (ROOT / "README.md").read_text().replace("\n", " "))
    assert command, "the README's check before capturing"
    args = command.group(1).split()[1:]
    monkeypatch.chdir(tmp_path)                       # run in the session folder, as written
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert len(re.findall(r"#   joint \d \w+: [-+]\d+ -> [-+]\d+ deg \(sense [-+]\), axis .*, limits", result.output)) == 6
    with pytest.raises(SessionError, match="joint1.c3d' does not exist"):
        load_arm_session(tmp_path)
    (tmp_path / "joint2.c3d").mkdir()
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 1 and "joint2.c3d" in result.output


def test_the_tiago_declaration_before_capturing_plans_with_its_poses_table_missing(tmp_path):
    """docs/sessions.md's TIAGo declaration reads its readings from a poses table: before that table is recorded,
    ``calibrate nominal tiago --session`` still answers (no sweep, nothing to check, exit 0), and calibrating the
    same folder is refused naming the missing table."""
    from click.testing import CliRunner

    from calibrate.errors import SessionError
    from cli import main

    (tmp_path / "session.toml").write_text(readme_block("# session.toml of tiago_qualisys"))
    result = CliRunner().invoke(main, ["nominal", "tiago", "--session", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "no sweep of joint(s) 1, 2, 3, 4, 5, 6, 7, 8" in result.output
    with pytest.raises(SessionError, match="qualisys_2021-11-30_static_postures.csv' does not exist"):
        load_arm_session(tmp_path)
