"""calibration.json's ``compliance`` entry is checked by one function for report, validate and compensate (issue 31).

The independent review found ``calibrate report`` taking entries validate and compensate refused: a string
compliance (a traceback), a negative or a 1e300 one, a joint 9 or 0 of 6, ``joints`` missing, a 2-value gravity,
a list, ``{"values": [1e-6]}``; and validate's own line repeating the path and showing ``KeyError('joints')``.
Each mutation of a good entry goes through the three commands: exit 1, one line naming the file and the key,
what was expected and what was found, the same line from all three, and the report's files untouched.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli import main

REPO = Path(__file__).resolve().parents[2]
#: a compliance entry as calibrate arm writes it (the simulator's FANUC with c2, c3)
GOOD = {"model": "joint deflection = c * gravity torque of the nominal model's masses (rad/(N m))",
        "masses": "robot.toml", "gravity_m_s2": [0.0, 0.0, -9.80665], "payload": {"mass_kg": 20.0, "centre_m": [0, 0, -0.1]},
        "candidates": [2, 3], "rms_rigid_m": 8.7e-4, "rms_m": 8.5e-4,
        "joints": [{"joint": 2, "c_rad_per_Nm": 1.4e-6, "std": 6e-8, "max_deflection_rad": 7.7e-3, "rms_without_m": 8.6e-4},
                   {"joint": 3, "c_rad_per_Nm": 2.9e-6, "std": 2e-7, "max_deflection_rad": 3.3e-3, "rms_without_m": 8.5e-4}],
        "backlash": [], "dropped": []}


def _set(path, value):
    def edit(entry):
        target = entry
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        return entry
    return edit


def _drop(key):
    def edit(entry):
        del entry[key]
        return entry
    return edit


#: mutation -> (edit of a copy of GOOD, the key path and the words the one line must hold)
MUTATIONS = {
    "c a string": (_set(["joints", 0, "c_rad_per_Nm"], "x"), "compliance.joints[0].c_rad_per_Nm", "the string 'x'"),
    "c negative": (_set(["joints", 0, "c_rad_per_Nm"], -1e-6), "compliance.joints[0].c_rad_per_Nm", "a compliance > 0"),
    "c 1e300": (_set(["joints", 0, "c_rad_per_Nm"], 1e300), "compliance.joints[0].c_rad_per_Nm", "within +-1"),
    "joint 9": (_set(["joints", 0, "joint"], 9), "compliance.joints[0].joint", "expected a joint 1..6"),
    "joint 0": (_set(["joints", 0, "joint"], 0), "compliance.joints[0].joint", "expected a joint 1..6"),
    "joints missing": (_drop("joints"), "compliance.joints is missing", "expected an array"),
    "payload mass NaN": (_set(["payload", "mass_kg"], float("nan")), "compliance.payload.mass_kg", "finite"),
    "gravity 2 values": (_set(["gravity_m_s2"], [0, -9.8]), "compliance.gravity_m_s2", "an array of 3"),
    "a list": (lambda entry: [1e-6], "compliance: expected an object", "an array of 1"),
    "values only": (lambda entry: {"values": [1e-6]}, "compliance.joints is missing", "expected an array"),
    # the re-review (review31b): a joint listed twice changed the program's joints, a candidate 9 of 6 passed
    "joint twice": (_set(["joints", 1, "joint"], 2), "compliance.joints lists joint 2 2 times", "each joint once"),
    "candidate 9": (_set(["candidates"], [2, 3, 9]), "compliance.candidates holds joint 9", "expected joints 1..6"),
    "nothing in it": (_set(["joints"], []), "compliance.joints and compliance.backlash are empty", "at least one"),
}


def _digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def out(rv2a_out):
    return rv2a_out


def _with_compliance(out: Path, folder: Path, entry) -> Path:
    shutil.copytree(out, folder)
    document = json.loads((folder / "calibration.json").read_text())
    document["compliance"] = entry
    (folder / "calibration.json").write_text(json.dumps(document))
    return folder


def _commands(folder: Path, tmp_path: Path):
    program = tmp_path / "program.csv"
    program.write_text("q1,q2,q3,q4,q5,q6\n0,45,90,0,30,0\n")
    return {"report": ["report", str(folder), "--quiet"],
            "validate": ["validate", str(folder), "--poses", str(REPO / "samples" / "rv2a"), "--quiet"],
            "compensate": ["compensate", str(folder), "--program", str(program), "-o", str(tmp_path / "c.csv")]}


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
def test_a_bad_compliance_entry_is_refused_alike_by_report_validate_and_compensate(out, tmp_path, mutation):
    edit, key, words = MUTATIONS[mutation]
    folder = _with_compliance(out, tmp_path / "o", edit(json.loads(json.dumps(GOOD))))
    before = _digests(folder)
    lines = set()
    for command, argv in _commands(folder, tmp_path).items():
        result = CliRunner().invoke(main, argv)
        assert result.exit_code == 1, (command, result.output)
        assert "Traceback" not in result.output and result.exception is None or isinstance(result.exception, SystemExit)
        errors = [line for line in result.output.splitlines() if line.startswith("Error:")]
        assert len(errors) == 1, (command, result.output)
        line = errors[0]
        assert line.count("calibration.json") == 1 and key in line and words in line, (command, line)
        assert "KeyError" not in line
        lines.add(line)
    assert len(lines) == 1, lines                                  # the same line from the three commands
    assert _digests(folder) == before and not (tmp_path / "c.csv").exists()


def test_the_good_entry_of_the_mutants_is_read_by_report(out, tmp_path):
    """The mutants start from an entry the report takes (a mutant of a refused entry tests nothing)."""
    folder = _with_compliance(out, tmp_path / "o", GOOD)
    result = CliRunner().invoke(main, ["report", str(folder), "--quiet"])
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def ur5_out(tmp_path_factory):
    """samples/ur5 calibrated: its nominal (the UR5 URDF) has the masses a compliance's torques need."""
    out = tmp_path_factory.mktemp("ur5") / "out"
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples" / "ur5"), "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    return out


@pytest.mark.parametrize("c, settles", [(GOOD["joints"][0]["c_rad_per_Nm"], True), (1e-2, False)])
def test_a_compensation_whose_deflection_does_not_settle_is_refused(ur5_out, tmp_path, c, settles):
    """A compliance of 1e-2 rad/(N m) is within the document's bounds (TIAGo's wrist has 0.042) but on a UR5's
    shoulder it deflects the arm past any fixed point: compensate wrote commands leaving the tool metres off, exit 0
    (the re-review). A row whose commands leave the deflecting arm's tool more than a micrometre off is refused."""
    entry = json.loads(json.dumps(GOOD))
    entry["joints"][0]["c_rad_per_Nm"] = c
    entry["masses"], entry["payload"] = None, None
    del entry["masses"]
    folder = _with_compliance(ur5_out, tmp_path / "o", entry)
    result = CliRunner().invoke(main, _commands(folder, tmp_path)["compensate"])
    if settles:
        assert result.exit_code == 0 and (tmp_path / "c.csv").exists(), result.output
        return
    assert result.exit_code == 1, result.output
    assert ("row 1 (line 2): the commands under which the calibrated arm deflects to the solution leave its tool "
            in result.output and "the gravity deflection's fixed point did not settle" in result.output), result.output
    assert not (tmp_path / "c.csv").exists()
