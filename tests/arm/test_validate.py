"""calibrate validate: exit 0 within tolerance, 1 not (naming the joint), 2 on bad input; and the Python API."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from support import UR5_HOME
from test_schemas import assert_valid

import calibrate
from calibrate.io.c3d import write_c3d
from calibrate.io.capture import Capture
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session
from cli import main


def _calibrated(tmp_path, name, **options):
    sim = simulate_arm(load_model("ur5"), np.random.default_rng(4), robot="ur5", home=UR5_HOME,
                       options=ArmSimulationOptions(frames=300, validation_poses=6, **options))
    write_arm_session(sim, tmp_path / f"{name}_session")
    result = CliRunner().invoke(main, ["arm", str(tmp_path / f"{name}_session"), "-o", str(tmp_path / name), "--quiet"])
    assert result.exit_code == 0, result.output
    return tmp_path / name, sim


@pytest.fixture(scope="module")
def outs(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("validate")
    good, _ = _calibrated(tmp_path, "good", noise=0.1e-3, placement_translation=0.05e-3,
                          placement_rotation=math.radians(0.005))
    typical, sim = _calibrated(tmp_path, "typical", noise=0.3e-3)
    _calibrated.sims = {"typical": sim}
    return good, typical


def test_a_robot_close_to_its_nominal_passes(outs):
    good, _ = outs
    result = CliRunner().invoke(main, ["validate", str(good), "--against", "ur5"])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("PASS: nominal check (tolerance 1 mm, 0.1 deg)")
    assert "PASS: nominal check against ur5" in result.stdout


def test_a_robot_passes_against_its_own_calibrated_urdf_exactly(outs):
    _, typical = outs
    result = calibrate.validate(typical, against=str(typical / "robot.urdf"))
    assert result.passed and result.poses is None
    assert result.nominal.tcp["max_m"] < 1e-9
    assert max(j.direction_rad for j in result.nominal.joints) < 1e-9


def test_a_typical_robot_fails_against_its_nominal_and_the_joint_is_named(outs):
    _, typical = outs
    result = CliRunner().invoke(main, ["validate", str(typical), "--against", "ur5"])
    assert result.exit_code == 3   # outside tolerance: not acceptable
    assert result.stdout.startswith("FAIL")
    assert "fails: joint 2 (shoulder_lift_joint)" in result.stdout
    document = assert_valid(CliRunner().invoke(main, ["validate", str(typical), "--against", "ur5", "--json"]).stdout,
                            "validation")
    assert document["passed"] is False and document["nominal"]["tcp"]["max_mm"] > 1.0
    assert any(not j["passed"] for j in document["nominal"]["joints"])


def test_poses_check_passes_and_fails_with_the_pose_named(outs):
    _, typical = outs
    session = typical.parent / "typical_session"
    ok = CliRunner().invoke(main, ["validate", str(typical), "--poses", str(session), "--tol-mm", "2"])
    assert ok.exit_code == 0, ok.output
    strict = CliRunner().invoke(main, ["validate", str(typical), "--poses", str(session), "--tol-mm", "0.05"])
    assert strict.exit_code == 3 and "fails: pose 1: TCP off by" in strict.stdout


def test_poses_from_a_capture_with_reading_channels(outs, tmp_path):
    """The true robot of the simulation at poses given as q channels in degrees: errors at the calibration's level."""
    _, typical = outs
    sim = _calibrated.sims["typical"]
    poses = np.radians([[10, -60, 70, -90, -80, 20], [30, -80, 90, -110, -100, 40], [-20, -90, 60, -60, -120, 0]])
    measured = (sim.base @ sim.true_chain.tool_pose(poses))[:, :3, 3]
    from calibrate.io.capture import AnalogChannel

    def write(values, unit, name):
        channels = tuple(AnalogChannel(f"q{k + 1}", unit, 100.0, values[:, k]) for k in range(6))
        write_c3d(Capture(labels=("TCP",), positions=measured[:, None, :], rate=100.0, analogs=channels), tmp_path / name)
        return calibrate.validate(typical, poses=tmp_path / name, tol_mm=1.0)

    result = write(np.degrees(poses), "deg", "p.c3d")
    # the C3D stores float32: 0.01 mm of rounding; a 0.3 mm noise calibration predicts the TCP to about 0.2 mm
    assert result.passed and 0.0 < result.poses.tcp["max_m"] < 0.5e-3
    same = write(poses, "rad", "r.c3d")
    assert same.poses.tcp["max_m"] == pytest.approx(result.poses.tcp["max_m"], abs=0.02e-3)
    wrong = write(poses, "deg", "w.c3d")   # radians labelled degrees: the poses are wrong by far
    assert not wrong.passed and wrong.poses.tcp["max_m"] > 50e-3


@pytest.mark.parametrize("arguments, message, code", [
    (["--against", "nosuchbot"], "unknown robot 'nosuchbot'", 1),   # a model that cannot be used: refused input
    (["--against", "panda"], "wrong robot: panda has 7 joints (RRRRRRR), the calibrated robot (ur5) 6 (RRRRRR)", 2),
    ([], "give --against (a nominal model), --poses (a session or C3D file), or both", 2),
])
def test_bad_input_is_refused_and_a_wrong_command_line_is_a_usage_error(outs, arguments, message, code):
    _, typical = outs
    result = CliRunner().invoke(main, ["validate", str(typical), *arguments])
    assert result.exit_code == code and message in result.stderr


def test_missing_output_folder_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(main, ["validate", str(tmp_path / "none"), "--against", "ur5"])
    assert result.exit_code == 2 and "none' does not exist" in result.stderr
    (tmp_path / "empty").mkdir()   # a folder that is not an output of calibrate arm: refused input
    result = CliRunner().invoke(main, ["validate", str(tmp_path / "empty"), "--against", "ur5"])
    assert result.exit_code == 1 and "no such file; expected the output folder of calibrate arm" in result.stderr


def test_poses_capture_without_readings_is_refused(outs, tmp_path):
    _, typical = outs
    write_c3d(Capture(labels=("TCP",), positions=np.ones((3, 1, 3)), rate=100.0), tmp_path / "bare.c3d")
    result = CliRunner().invoke(main, ["validate", str(typical), "--poses", str(tmp_path / "bare.c3d")])
    assert result.exit_code == 1 and "no analog channel q1" in result.stderr


def test_gauge_values_are_shown_as_not_judged(outs):
    _, typical = outs
    result = CliRunner().invoke(main, ["validate", str(typical), "--against", str(typical / "robot.urdf")])
    assert result.exit_code == 0, result.output
    rows = {line.split()[1]: line for line in result.stdout.splitlines() if line[:1].isdigit()}
    assert rows["wrist_3_joint"].count("(gauge)") == 5  # the last row: no axis follows it
    assert rows["shoulder_pan_joint"].count("(gauge)") == 2  # d1 and theta1: where frame 0 sits on axis 1
    assert "(gauge): gauge, not judged" in result.stdout
    document = json.loads(CliRunner().invoke(main, ["validate", str(typical), "--against", str(typical / "robot.urdf"),
                                                    "--json"]).stdout)
    last = document["nominal"]["joints"][-1]
    assert last["status"]["a"] == "gauge" and last["judged"] == {key: False for key in ("a", "alpha", "d", "theta", "beta")}


@pytest.mark.parametrize("nominal, message", [
    ("melfa_rv2a", "wrong robot: melfa_rv2a is not the calibrated robot (ur5): joint 1 (shoulder_pan_joint) a differs by"),
    ("stanford_arm", "wrong robot: stanford_arm has 6 joints (RRPRRR), the calibrated robot (ur5) 6 (RRRRRR)"),
])
def test_another_robot_of_the_same_joint_count_is_the_wrong_robot(outs, nominal, message):
    _, typical = outs
    result = CliRunner().invoke(main, ["validate", str(typical), "--against", nominal])
    assert result.exit_code == 2 and message in result.stderr


def test_a_model_under_the_calibrated_robots_name_with_other_geometry_is_said_so(outs, tmp_path):
    """A file named like the calibrated robot (ur5) holding another geometry (the RV-2A's): the message says
    the names agree and the geometry does not, instead of "ur5 is not the calibrated robot (ur5)"."""
    from conftest import REPO

    _, typical = outs
    model = tmp_path / "ur5.toml"
    model.write_text((REPO / "robots/melfa_rv2a.toml").read_text().replace('name = "melfa_rv2a"', 'name = "ur5"'))
    result = CliRunner().invoke(main, ["validate", str(typical), "--against", str(model)])
    assert result.exit_code == 2
    assert "is not the robot calibrated under the same name (the name agrees, the geometry does not)" in result.stderr
    assert "differs by" in result.stderr and "(ur5)" not in result.stderr


def test_calibrate_arm_refuses_a_nominal_that_is_another_robot(tmp_path):
    from conftest import REPO

    result = CliRunner().invoke(main, ["arm", str(REPO / "samples/rv2a"), "-o", str(tmp_path / "o"), "--nominal", "ur5"])
    assert result.exit_code == 2 and "wrong robot: the nominal ur5 is not the session's robot melfa_rv2a" in result.stderr
    assert not (tmp_path / "o").exists()


def test_against_and_poses_in_one_call_pass_only_together(outs):
    good, _ = outs
    session = str(good.parent / "good_session")
    both = CliRunner().invoke(main, ["validate", str(good), "--against", "ur5", "--poses", session, "--tol-mm", "2"])
    assert both.exit_code == 0, both.output
    assert both.stdout.startswith("PASS: nominal and poses checks")
    assert "PASS: nominal check against ur5" in both.stdout and f"PASS: poses check against {session}" in both.stdout
    strict = CliRunner().invoke(main, ["validate", str(good), "--against", "ur5", "--poses", session, "--tol-mm", "0.05",
                                       "--json"])
    assert strict.exit_code == 3 and "error: outside tolerance (" in strict.stderr   # --json: the failures on stderr
    document = assert_valid(strict.stdout, "validation")
    assert document["poses"]["passed"] is False and document["nominal"] is not None
    assert any(failure.startswith("pose ") for failure in document["failures"])


def test_the_library_result_is_si_with_the_units_in_the_keys(outs):
    good, _ = outs
    result = calibrate.validate(good, against="ur5", poses=good.parent / "good_session", tol_mm=2.0)
    assert result.tolerance.length == pytest.approx(2e-3) and result.tolerance.angle == pytest.approx(math.radians(0.1))
    assert set(result.nominal.tcp) == {"mean_m", "rms_m", "max_m", "configurations"}
    assert set(result.poses.tcp) == {"mean_m", "rms_m", "max_m", "poses"}
    assert set(result.nominal.alignment) == {"translation_m", "rotation_rad"}
    document = result.to_dict()
    assert document["nominal"]["tcp"]["max_mm"] == pytest.approx(result.nominal.tcp["max_m"] * 1e3)
    assert document["poses"]["poses_mm"][0] == pytest.approx(result.poses.poses_m[0] * 1e3)
    joint = result.nominal.joints[1]
    assert document["nominal"]["joints"][1]["differences"]["alpha_deg"] == pytest.approx(
        math.degrees(joint.differences["alpha"]))
    assert result.poses.tcp["max_m"] < 2e-3  # within 2 mm, in metres


def test_the_tool_point_fails_on_its_largest_deviation_not_its_rms(outs):
    """A tolerance between the tool point's RMS and its largest deviation over the configurations fails, naming the
    largest; just above the largest, the tool point passes."""
    _, typical = outs
    wide = 1e3                                                    # deg: no joint's direction or angle is judged
    tcp = calibrate.validate(typical, against="ur5", tol_mm=1e3, tol_deg=wide).nominal.tcp
    assert tcp["rms_m"] < 0.9 * tcp["max_m"]
    between = calibrate.validate(typical, against="ur5", tol_mm=(tcp["rms_m"] + tcp["max_m"]) / 2 * 1e3, tol_deg=wide)
    named = [f for f in between.nominal.failures if f.startswith("tool point deviates by up to")]
    assert named == [f"tool point deviates by up to {tcp['max_m'] * 1e3:.3f} mm over 1000 configurations"]
    above = calibrate.validate(typical, against="ur5", tol_mm=tcp["max_m"] * 1.01e3, tol_deg=wide)
    assert not [f for f in above.nominal.failures if f.startswith("tool point")]
