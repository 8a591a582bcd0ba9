"""calibration.json names its nominal model twice: ``robot.nominal`` (the model's name) and ``robot.nominal_source``
(the file or example-robot-data name it was loaded from). compensate loads the source (falling back on the name
when the source is gone, as after moving the folder to another machine); a source that loads another model than
the name says was taken in silence (issue 31, review 2). It is now refused naming both keys."""

from __future__ import annotations

import json
import shutil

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
