"""calibration.json names its nominal model twice: ``robot.nominal`` (the model's name) and ``robot.nominal_source``
(the file or example-robot-data name it was loaded from). compensate loads the source (falling back on the name
when the source is gone, as after moving the folder to another machine); a source that loads another model than
the name says was taken in silence (issue 31, review 2). It is now refused naming both keys."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from click.testing import CliRunner
from conftest import REPO

from cli import main

PROGRAM = "q1,q2,q3,q4,q5,q6\n0,45,90,0,30,0\n"


def _edited(rv2a_out, tmp_path, **robot):
    folder = tmp_path / "out"
    shutil.copytree(rv2a_out, folder)
    document = json.loads((folder / "calibration.json").read_text())
    document["robot"].update(robot)
    (folder / "calibration.json").write_text(json.dumps(document))
    program = tmp_path / "program.csv"
    program.write_text(PROGRAM)
    return folder, program


def test_a_nominal_source_holding_another_model_than_robot_nominal_is_refused(rv2a_out, tmp_path):
    for name, robot, loaded in (("kuka", {"nominal_source": str(REPO / "robots" / "kuka_kr6_r900.toml")}, "kuka_kr6_r900"),
                                ("named", {"nominal": "ur5"}, "melfa_rv2a")):
        folder, program = _edited(rv2a_out, tmp_path / name, **robot)
        target = tmp_path / name / "compensated.csv"
        result = CliRunner().invoke(main, ["compensate", str(folder), "--program", str(program), "-o", str(target)])
        assert result.exit_code == 1, result.output
        assert "calibration.json: robot.nominal is " in result.output and f"holds the model '{loaded}'" in result.output
        assert "Traceback" not in result.output and not target.exists()


def test_a_nominal_source_that_is_gone_falls_back_on_the_name(rv2a_out, tmp_path):
    folder, program = _edited(rv2a_out, tmp_path, nominal_source=str(tmp_path / "moved" / "melfa_rv2a.toml"))
    result = CliRunner().invoke(main, ["compensate", str(folder), "--program", str(program), "-o",
                                       str(tmp_path / "compensated.csv")])
    assert result.exit_code == 0, result.output


def test_a_robot_file_given_relative_to_the_working_folder_is_stored_absolute(tmp_path, monkeypatch):
    """The re-review: a session whose robot file was named relative to the folder calibrate arm ran in stored that
    relative path, and compensate of its compliance, run from elsewhere, could not load the masses."""
    import shutil

    from click.testing import CliRunner

    from calibrate.kinematics.chain import load_model
    from cli import main

    session = tmp_path / "work" / "s"
    shutil.copytree(REPO / "samples" / "rv2a", session)
    shutil.copy(REPO / "robots" / "melfa_rv2a.toml", session / "robot.toml")
    text = (session / "session.toml").read_text()
    (session / "session.toml").write_text(text.replace('robot = "melfa_rv2a"', 'robot = "robot.toml"'))
    assert 'robot = "robot.toml"' in (session / "session.toml").read_text()
    monkeypatch.chdir(tmp_path / "work")
    result = CliRunner().invoke(main, ["arm", "s", "-o", "out", "--quiet"])
    assert result.exit_code in (0, 3), result.output
    source = json.loads((tmp_path / "work" / "out" / "calibration.json").read_text())["robot"]["nominal_source"]
    assert Path(source).is_absolute() and Path(source) == (session / "robot.toml").resolve()
    monkeypatch.chdir(tmp_path)
    assert load_model(source).n_joints == 6
