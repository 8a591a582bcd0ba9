"""Joint compliance under gravity (issue 29): the torques against Pinocchio and a hand-derived arm, the
compliances of simulated deflecting arms recovered, none found on rigid ones, the CLI's switch and its errors."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.errors import ModelError
from calibrate.kinematics.chain import EXAMPLE_ROBOTS, example_robot_data_dir, load_model
from calibrate.kinematics.gravity import chain_masses, gravity_torques
from cli import main
from support import simulated, tcp_rms

UR10_COMPLIANCE = (0.0, 1.5e-5, 1.0e-5, 0.0, 0.0, 0.0)    # shoulder and elbow: a few mm at the tool of a UR10


@pytest.mark.parametrize("robot", ["ur10", "panda"])
def test_gravity_torques_are_pinocchios_generalised_gravity(robot):
    """Against pin.computeGeneralizedGravity on the same URDF (its gravity set to standard gravity): the
    force gravity exerts is minus the holding torque; the panda's fingers hang off the chain at zero."""
    import pinocchio as pin

    chain = load_model(robot)
    masses = chain_masses(chain)
    model = pin.buildModelFromUrdf(str(example_robot_data_dir() / EXAMPLE_ROBOTS[robot][0]))
    model.gravity.linear = np.array([0.0, 0.0, -9.80665])
    data = model.createData()
    ids = [model.getJointId(joint.name) for joint in chain.joints]
    q = chain.random_configurations(20, np.random.default_rng(1))
    torques = gravity_torques(chain, masses, q)
    for k in range(len(q)):
        full = pin.neutral(model)
        for j, jid in enumerate(ids):
            full[model.joints[jid].idx_q] = q[k, j]
        holding = pin.computeGeneralizedGravity(model, data, full)
        expected = -np.array([holding[model.joints[jid].idx_v] for jid in ids])
        np.testing.assert_allclose(torques[k], expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))
    assert np.abs(torques).max() > 10.0          # not a trivially zero comparison


PLANAR = """name = "planar2"
length_unit = "m"
angle_unit = "deg"
gravity = [0.0, -9.81, 0.0]

[[joint]]
name = "j1"
type = "revolute"
a = 1.0
alpha = 0.0
d = 0.0
theta = 0.0
mass = 3.0
centre = [-0.5, 0.0, 0.0]

[[joint]]
name = "j2"
type = "revolute"
a = 0.5
alpha = 0.0
d = 0.0
theta = 0.0
mass = 2.0
centre = [-0.25, 0.0, 0.0]
"""


def test_gravity_torques_of_a_planar_arm_declared_in_a_dh_table(tmp_path):
    """A two-link arm in a vertical plane, its torques derived by hand: tau1 = -g (m1 l1/2 cos q1 + m2 (l1 cos q1
    + l2/2 cos(q1 + q2))), tau2 = -g m2 l2/2 cos(q1 + q2). Each centre is declared in its DH frame (at the
    link's far end: half a link back along x), a payload in the last DH frame."""
    path = tmp_path / "planar2.toml"
    path.write_text(PLANAR)
    chain = load_model(str(path))
    masses = chain_masses(chain)
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, (10, 2))
    g, m1, m2, l1, l2 = 9.81, 3.0, 2.0, 1.0, 0.5
    c1, c12 = np.cos(q[:, 0]), np.cos(q.sum(axis=1))
    expected = np.c_[-g * (m1 * l1 / 2 * c1 + m2 * (l1 * c1 + l2 / 2 * c12)), -g * m2 * l2 / 2 * c12]
    np.testing.assert_allclose(gravity_torques(chain, masses, q), expected, rtol=0, atol=1e-12)
    path.write_text(PLANAR + "\n[payload]\nmass = 4.0\ncentre = [0.1, 0.0, 0.0]\n")
    loaded = chain_masses(load_model(str(path)))
    m2, centre2 = 6.0, (2.0 * -0.25 + 4.0 * 0.1) / 6.0          # the payload joins the last link
    expected = np.c_[-g * (m1 * l1 / 2 * c1 + m2 * (l1 * c1 + (l2 + centre2) * c12)), -g * m2 * (l2 + centre2) * c12]
    np.testing.assert_allclose(gravity_torques(chain, loaded, q), expected, rtol=0, atol=1e-12)


def test_a_dh_table_that_declares_masses_for_some_joints_only_is_refused_naming_file_and_joint(tmp_path):
    path = tmp_path / "planar2.toml"
    path.write_text(PLANAR.replace("mass = 2.0\n", ""))
    with pytest.raises(ModelError, match=r"planar2\.toml: joint 2: mass: missing"):
        chain_masses(load_model(str(path)))
    path.write_text(PLANAR.replace("mass = 2.0", "mass = -2.0"))
    with pytest.raises(ModelError, match=r"planar2\.toml: joint 2: mass: expected a mass in kg"):
        chain_masses(load_model(str(path)))


@pytest.mark.parametrize("edit, message", [
    (("mass = 2.0", "mass = 1e300"), r"joint 2: mass: 1e\+300 is beyond 1e\+06; expected a mass in kg"),
    (("centre = [-0.5, 0.0, 0.0]", "centre = [-1e300, 0.0, 0.0]"), r"joint 1: centre: 1e\+300 is beyond 1000"),
    (("gravity = [0.0, -9.81, 0.0]", "gravity = [0.0, -1e300, 0.0]"), r"gravity: 1e\+300 is beyond 1000"),
    (("", "\n[payload]\nmass = 2.0\ncentre = [0.0, 5e3, 0.0]\n"), r"\[payload\]: centre: 5000 is beyond"),
])
def test_finite_but_absurd_masses_centres_and_gravity_are_refused_naming_the_key(tmp_path, edit, message):
    """1e300 kg or a centre 1e300 m out overflow the gravity torques; the reader refuses them (fuzz campaign)."""
    path = tmp_path / "planar2.toml"
    old, new = edit
    assert old in PLANAR
    path.write_text(PLANAR.replace(old, new, 1) if old else PLANAR + new)
    with pytest.raises(ModelError, match=message):
        chain_masses(load_model(str(path)))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_compliances_of_a_deflecting_ur10_are_recovered(tmp_path, seed):
    """Truth: the simulator deflects the shoulder and the elbow (c = 1.5e-5 and 1e-5 rad/(N m), deflections of
    a few mdeg); 0.05 mm noise. Both are found within 3 % (their sigma some 1 %), the verdict is ok and the
    tool point within 0.05 mm of the true deflected arm's; the rigid model is left millimetres off."""
    sim, session = simulated(tmp_path, "ur10", seed, compliance=UR10_COMPLIANCE, noise=5e-5)
    calibration = calibrate_arm(session)
    compliance = calibration.compliance
    assert compliance is not None and compliance.kept == (1, 2)
    truth = np.array(UR10_COMPLIANCE)
    for j in compliance.kept:
        assert abs(compliance.values[j] - truth[j]) < 0.03 * truth[j]
        assert 0 < compliance.std[j] < 0.02 * truth[j]
    assert compliance.rms < 1.02 * math.sqrt(3.0) * 5e-5 < compliance.rms_rigid     # the noise left, no more
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    assert tcp_rms(sim, calibration) < 5e-5
    rigid = calibrate_arm(session, ArmOptions(compliance=False))
    assert rigid.compliance is None and tcp_rms(sim, rigid) > 1e-3


def test_a_deflecting_ur10_with_little_noise_is_recovered_closely(tmp_path):
    """At 2 um of noise the deflection dominates every sweep's rigid fit by far: the markers of links before the
    swept joint move by it (not with the sweep), each sweep's samples are judged by their own spread; the
    compliances come out within 0.3 % and the verdict is ok."""
    sim, session = simulated(tmp_path, "ur10", 0, compliance=UR10_COMPLIANCE, noise=2e-6)
    calibration = calibrate_arm(session)
    assert calibration.marker_links["L2_A"] == 2 and calibration.marker_links["L2_B"] == 2
    compliance = calibration.compliance
    assert compliance is not None and compliance.kept == (1, 2)
    for j in compliance.kept:
        assert abs(compliance.values[j] - UR10_COMPLIANCE[j]) < 3e-3 * UR10_COMPLIANCE[j]
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    assert tcp_rms(sim, calibration) < 1e-5
    # the summary states each kept joint's largest deflection in mdeg (the model holds it in rad)
    from calibrate.arm.outputs import summary_lines
    stated = {int(j) - 1: float(value) for j, value in
              (re.match(r"  joint (\d+): c = .*deflection up to (-?[\d.]+) mdeg;", line).groups()
               for line in summary_lines(calibration) if re.match(r"  joint \d+: c = ", line))}
    assert set(stated) == set(compliance.kept)
    for j, value in stated.items():
        assert value == pytest.approx(math.degrees(compliance.max_deflection[j]) * 1e3, abs=0.051)
        assert value > 0.5                              # a few mdeg: the check above is not one of zeros


@pytest.mark.parametrize("robot, seed, faults", [
    ("ur5", 0, {}), ("ur5", 1, {}), ("ur10", 2, {}),
    ("ur3", 4, {"dropout": 0.02, "spikes": 0.002, "off_home": ((2, 0, 0.01),)}),
])
def test_a_rigid_arm_is_given_no_compliance(tmp_path, robot, seed, faults):
    """A rigid simulated arm (torques spanning tens of N m, so every shoulder is a candidate) keeps no compliance,
    with or without faults, and calibrates as the geometric-only fit does."""
    sim, session = simulated(tmp_path, robot, seed, noise=0.3e-3, **faults)
    calibration = calibrate_arm(session)
    assert chain_masses(calibration.nominal) is not None
    assert calibration.compliance is None
    rigid = calibrate_arm(session, ArmOptions(compliance=False))
    assert calibration.verdict.status == rigid.verdict.status
    assert abs(tcp_rms(sim, calibration) - tcp_rms(sim, rigid)) < 1e-9


def test_the_cli_simulates_a_deflecting_arm_and_geometric_only_switches_the_compliance_off(tmp_path):
    runner = CliRunner()
    session = tmp_path / "session"
    result = runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(session), "--seed", "2", "--noise-mm", "0.05",
                                  "--compliance", ",".join(map(str, UR10_COMPLIANCE))])
    assert result.exit_code == 0, result.output
    truth = json.loads((session / "truth.json").read_text())
    assert truth["compliance_rad_per_Nm"] == list(UR10_COMPLIANCE)
    result = runner.invoke(main, ["arm", str(session), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert "compliance under gravity" in result.output and re.search(r"joint 2: c = 1\.[45]\d*e-05 ± ", result.output)
    assert "effects beyond the model" not in result.output        # the deflection explained, the noise left
    document = json.loads((tmp_path / "out" / "calibration.json").read_text())
    joints = {entry["joint"]: entry for entry in document["compliance"]["joints"]}
    assert set(joints) == {2, 3}
    assert abs(joints[2]["c_rad_per_Nm"] - 1.5e-5) < 0.05 * 1.5e-5 and joints[2]["std"] > 0
    result = runner.invoke(main, ["arm", str(session), "-o", str(tmp_path / "rigid"), "--geometric-only"])
    assert result.exit_code in (0, 3) and "compliance under gravity" not in result.output   # ok or suspect, not failed
    assert "verdict: failed" not in result.output
    assert re.search(r"effects beyond the model: 0\.0\d\d mm RMS beyond the noise \(or the sweep's own fit\), largest on joint \d's sweep .*"
                     r"joint compliance was not tested \(--geometric-only\)", " ".join(result.output.split()))  # unwrapped
    document = json.loads((tmp_path / "rigid" / "calibration.json").read_text())
    assert document["compliance"] is None and document["beyond_model"]["rms_m"] > 1e-5


def test_the_simulator_refuses_compliance_it_cannot_apply(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["simulate", "arm", "melfa_rv2a", "-o", str(tmp_path / "a"), "--compliance", "1e-5,0,0,0,0,0"])
    assert result.exit_code == 2 and "--compliance" in result.output and "declares no link masses" in result.output
    assert "robots/melfa_rv2a.toml" in result.output or "melfa_rv2a" in result.output
    result = runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(tmp_path / "b"), "--compliance", "1e-5,0"])
    assert result.exit_code == 2 and "2 values for 6 joints" in result.output
    result = runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(tmp_path / "c"), "--compliance", "nan,0,0,0,0,0"])
    assert result.exit_code == 2 and "finite values" in result.output
    result = runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(tmp_path / "d"), "--compliance", "1e-5,,0,0,0,0"])
    assert result.exit_code == 2 and "expected numbers separated by commas" in result.output   # not one fewer
    result = runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(tmp_path / "e"), "--compliance", "1,1,1,1,1,1"])
    assert result.exit_code == 2 and "beyond 5 deg: no joint's compliance" in result.output
    partial = tmp_path / "partial.toml"
    partial.write_text(PLANAR.replace("mass = 2.0\n", ""))
    result = runner.invoke(main, ["simulate", "arm", str(partial), "-o", str(tmp_path / "f"), "--compliance", "1e-5,0"])
    assert result.exit_code != 0 and "partial.toml: joint 2: mass: missing" in result.output
    assert "--compliance" not in result.output                  # the robot file's fault, not the option's
    assert not any((tmp_path / name).exists() for name in "abcdef")


def test_a_payload_without_joint_masses_is_refused():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "payload_only.toml"
        text = PLANAR.replace("mass = 2.0\n", "").replace("mass = 3.0\n", "")
        path.write_text(text + "\n[payload]\nmass = 1.0\n")
        with pytest.raises(ModelError, match=r"payload_only\.toml: \[payload\] or gravity is declared but no joint"):
            chain_masses(load_model(str(path)))
        path.write_text(text.replace("gravity = [0.0, -9.81, 0.0]\n", ""))
        assert chain_masses(load_model(str(path))) is None         # no masses at all: a rigid model, no error


def test_the_direct_reader_of_urdf_inertials_equals_pinocchios_on_every_example_robot():
    """calibrate.kinematics.urdf_chain.direct_masses (no Pinocchio import) against Pinocchio's inertias, on every
    arm of example-robot-data: the same masses, centres and gravity; and it answers (no silent fallback)."""
    from calibrate.kinematics.gravity import _pinocchio_masses, _urdf_masses
    from calibrate.kinematics.urdf_chain import direct_masses

    for name, (relative, *_) in EXAMPLE_ROBOTS.items():
        chain = load_model(name)
        path = example_robot_data_dir() / relative
        assert direct_masses(path, [joint.name for joint in chain.joints], chain.root_link) is not None, name
        direct, reference = _urdf_masses(chain, path), _pinocchio_masses(chain, path)
        np.testing.assert_allclose(direct.masses, reference.masses, rtol=1e-12, atol=0)
        np.testing.assert_allclose(direct.centres, reference.centres, rtol=0, atol=1e-12)
        np.testing.assert_allclose(direct.gravity, reference.gravity, rtol=0, atol=1e-12)


def test_validate_and_compensate_read_the_compliance_of_a_calibration(tmp_path):
    """calibrate validate --poses predicts the held-out poses through the calibrated deflection, as calibrate arm's
    own validation does (before, a rigid prediction: 2.4 mm off on markers, a false FAIL); calibrate compensate
    commands the joints less their deflection; a document whose nominal has no masses is refused by name."""
    from calibrate.arm.compensate import read_compensation_model
    from calibrate.arm.validate import ValidationInputError, load_calibration

    runner = CliRunner()
    session, out = tmp_path / "session", tmp_path / "out"
    assert runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(session), "--seed", "3", "--noise-mm", "0.05",
                                "--validation-poses", "30", "--compliance",
                                ",".join(map(str, UR10_COMPLIANCE))]).exit_code == 0
    assert runner.invoke(main, ["arm", str(session), "-o", str(out), "--quiet"]).exit_code == 0
    document = json.loads((out / "calibration.json").read_text())
    assert document["compliance"] is not None
    result = runner.invoke(main, ["validate", str(out), "--poses", str(session), "--json"])
    assert result.exit_code == 0, result.output
    checked = json.loads(result.output)["poses"]
    assert checked["passed"] and abs(checked["tcp"]["rms_mm"] * 1e-3 - document["validation"]["calibrated"]["rms_m"]) < 1e-9
    robot = load_calibration(out)
    assert robot.compliance is not None and robot.compliance.kept == (1, 2)
    model = read_compensation_model(out)
    assert model.compliance is not None and model.compliance.kept == (1, 2)
    # a program compensated through the deflection: the commands under which the deflecting calibrated arm
    # reaches the nominal's tool frames; commanded rigidly instead, it would sag by millimetres
    from dataclasses import replace as replaced

    from calibrate.arm.compensate import compensate_program

    program = np.radians([[10.0, -60.0, 70.0, -90.0, -90.0, 0.0], [-20.0, -100.0, 40.0, -60.0, 80.0, 30.0]])
    compensated = compensate_program(model, program)
    assert np.all(compensated.after_position < 1e-9) and not any("did not settle" in w for w in compensated.warnings)
    rigid = compensate_program(replaced(model, compliance=None), program)
    sagged = model.calibrated.tool_pose(model.compliance.deflected(rigid.q))[:, :3, 3]
    assert np.linalg.norm(sagged - compensated.targets[:, :3, 3], axis=1).max() > 0.5e-3
    assert np.abs(compensated.q - rigid.q).max() > 1e-4     # the commands differ by the deflection
    document["robot"]["nominal_source"] = "melfa_rv2a"       # a nominal without masses: no deflection to compute
    document["robot"]["nominal"] = "melfa_rv2a"              # (named alike: a source contradicting it is refused first)
    (out / "calibration.json").write_text(json.dumps(document))
    with pytest.raises(ValidationInputError, match=r"calibration\.json: compliance: the nominal model 'melfa_rv2a'"):
        load_calibration(out)


def test_a_compliance_too_small_to_matter_is_not_kept_however_significant(tmp_path):
    """c2 = 1e-7 rad/(N m) deflects the UR10's shoulder by about 1e-5 rad, below MIN_DEFLECTION (2e-5 rad, 0.02 mm
    at a metre): at 2 um of noise it is dozens of sigmas, and still not kept, the arm calibrates as rigid (ok)."""
    sim, session = simulated(tmp_path, "ur10", 1, compliance=(0.0, 1e-7, 0.0, 0.0, 0.0, 0.0), noise=2e-6)
    calibration = calibrate_arm(session)
    assert calibration.compliance is None
    assert calibration.verdict.status == "ok", calibration.verdict.reasons


@pytest.mark.parametrize("seed", [1, 2])
def test_compliance_is_found_at_half_a_millimetre_of_noise(tmp_path, seed):
    """The review's case: the test's UR10 at the simulator's default 0.5 mm of noise. The deflection (2 mm at the
    tool) is many sigmas; the selection asks for significance and size, not for a share of the residual (which
    grows with the noise): found within 4 of its sigmas, the tool point 0.2 mm of the truth against 2 mm rigid."""
    sim, session = simulated(tmp_path, "ur10", seed, compliance=UR10_COMPLIANCE, noise=5e-4)
    calibration = calibrate_arm(session)
    compliance = calibration.compliance
    assert compliance is not None and compliance.kept == (1, 2)
    for j in compliance.kept:
        assert abs(compliance.values[j] - UR10_COMPLIANCE[j]) < 4 * compliance.std[j]
        assert compliance.std[j] < 0.2 * UR10_COMPLIANCE[j]
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    assert tcp_rms(sim, calibration) < 0.2e-3


R2000_COMPLIANCE = (0.0, 0.5e-6, 1e-6, 2e-6, 5e-6, 5e-6)   # the range; the shoulder bends 0.1 deg


@pytest.mark.parametrize("seed", [1, 2])
def test_a_heavy_arm_tracker_session_identifies_its_compliance(tmp_path, seed):
    """The FANUC R-2000iC/165F of robots/ (estimated masses, J3 coupled to J2), a tracker CPA: 6 stops per joint,
    3 reflectors, 0.02 mm noise, every joint's reading per stop. Its shoulder and elbow compliances come out
    within 3 % (the wrist's torques, tens of N m, leave theirs undetermined at 6 stops), the verdict ok, no stop
    left out, the tool point within 0.1 mm of the deflected truth; the same data --geometric-only: 3 mm off,
    suspect (a structure named, no stop thrown out), not failed, and the effects beyond the model measured."""
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.tracker import write_tracker_session

    written = write_tracker_session(tmp_path, np.random.default_rng(seed), robot="fanuc_r2000ic165f",
                                    compliance=R2000_COMPLIANCE, readings="every")
    session = load_arm_session(tmp_path)
    q = written.sim.true_chain.random_configurations(300, np.random.default_rng(7))
    truth = (written.sim.base @ written.sim.true_chain.tool_pose(written.sim.deflected(q)))[:, :3, 3]

    def tcp(calibration):
        return float(np.sqrt(((calibration.tool_positions(q) - truth) ** 2).sum(axis=1).mean()))

    calibration = calibrate_arm(session)
    compliance = calibration.compliance
    assert compliance is not None and {1, 2} <= set(compliance.kept)
    for j in (1, 2):
        assert abs(compliance.values[j] - R2000_COMPLIANCE[j]) < 0.03 * R2000_COMPLIANCE[j]
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    assert all(r.rejected == 0 for r in calibration.residuals)
    assert tcp(calibration) < 1e-4
    # the wrist's candidates were tested and dropped, their sigma saying what the stops determine of them
    for (term, j), (value, std) in compliance.dropped.items():
        assert j not in (compliance.kept if term == "c" else compliance.kept_backlash)
        assert math.isfinite(value) and std > 0
    assert any(term == "c" and j >= 3 for term, j in compliance.dropped)
    from calibrate.arm.outputs import calibration_dict

    assert {(d["term"], d["joint"] - 1) for d in calibration_dict(calibration)["compliance"]["dropped"]} == \
        set(compliance.dropped)
    rigid = calibrate_arm(session, ArmOptions(compliance=False))
    assert rigid.verdict.status == "suspect", rigid.verdict.reasons
    assert all(r.rejected == 0 for r in rigid.residuals)
    assert any("a structure the model does not include" in r for r in rigid.verdict.reasons)
    from calibrate.arm.verdict import beyond_model

    excess = beyond_model(rigid.residuals)
    assert excess is not None and excess["rms_m"] > 2e-4 and excess["largest_joint"] in (2, 3)
    assert tcp(rigid) > 2e-3


def test_a_declared_payload_enters_the_torques_and_a_bad_one_is_refused(tmp_path):
    """A simulated R-2000iC carrying 100 kg 0.2 m out from the flange: with the session's [payload] its compliances
    come out within 3 % and the tool point within 0.05 mm; without it they absorb the load wrongly (the tool
    point millimetres off) and the calibration says that an undeclared load does that. A payload beyond the
    robot file's rated_payload, or on a robot without masses, is refused naming the files."""
    from dataclasses import replace as replaced

    from calibrate.errors import SessionError
    from calibrate.io.session import load_arm_session

    compliance = (0.0, 0.5e-6, 1e-6, 2e-6, 5e-6, 5e-6)
    sim, session = simulated(tmp_path / "s", "fanuc_r2000ic165f", 1, compliance=compliance, noise=0.02e-3,
                             payload=(100.0, (0.0, 0.0, 0.2)), max_sweep=math.radians(60.0))
    assert session.payload[0] == 100.0
    calibration = calibrate_arm(session)
    found = calibration.compliance
    assert found is not None and {1, 2} <= set(found.kept)
    for j in (1, 2):
        assert abs(found.values[j] - compliance[j]) < 0.03 * compliance[j]
    assert tcp_rms(sim, calibration) < 5e-5
    assert not any("declare it ([payload]" in w for w in calibration.warnings)
    undeclared = calibrate_arm(replaced(session, payload=None))
    assert tcp_rms(sim, undeclared) > 1e-3
    assert any("declare it ([payload]" in w for w in undeclared.warnings)
    text = (tmp_path / "s" / "session.toml").read_text()
    (tmp_path / "s" / "session.toml").write_text(text.replace("mass = 100.0", "mass = 200.0"))
    with pytest.raises(SessionError, match=r"session\.toml: \[payload\]: mass 200 kg is beyond the rated payload of "
                                           r".*fanuc_r2000ic165f\.toml \(165 kg\)"):
        load_arm_session(tmp_path / "s")
    other, _ = simulated(tmp_path / "m", "melfa_rv2a", 1)
    text = (tmp_path / "m" / "session.toml").read_text()
    (tmp_path / "m" / "session.toml").write_text(text + "\n[payload]\nmass = 1.0\n")
    with pytest.raises(SessionError, match=r"session\.toml: \[payload\]: the robot model .*melfa_rv2a\.toml declares no "
                                           r"link masses"):
        load_arm_session(tmp_path / "m")


def test_a_heavy_arm_with_backlash_identifies_the_play_where_the_load_crosses_zero(tmp_path):
    """The R-2000iC tracker CPA with backlash 0.005-0.02 deg beside its compliance (the issue's heavy arm): the
    joints whose gravity torque changes sign over the stops (2 and 3) show their play as a step; it comes out
    within 4 of its sigmas (sigma below 0.002 deg), the compliances still within 4 %, the verdict ok, the tool
    point within 0.15 mm; J1's play, on a vertical axis no torque loads, is not claimed."""
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.tracker import write_tracker_session

    backlash = tuple(np.radians([0.01, 0.02, 0.01, 0.005, 0.01, 0.02]))
    written = write_tracker_session(tmp_path, np.random.default_rng(1), robot="fanuc_r2000ic165f",
                                    compliance=R2000_COMPLIANCE, backlash=backlash, readings="every")
    calibration = calibrate_arm(load_arm_session(tmp_path))
    found = calibration.compliance
    assert found is not None and {1, 2} <= set(found.kept_backlash) and 0 not in found.kept_backlash
    for j in (1, 2):
        assert abs(found.backlash[j] - backlash[j]) < 4 * found.backlash_std[j] < math.radians(0.008)
        assert abs(found.values[j] - R2000_COMPLIANCE[j]) < 0.04 * R2000_COMPLIANCE[j]
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    q = written.sim.true_chain.random_configurations(300, np.random.default_rng(7))
    truth = (written.sim.base @ written.sim.true_chain.tool_pose(written.sim.deflected(q)))[:, :3, 3]
    assert np.sqrt(((calibration.tool_positions(q) - truth) ** 2).sum(axis=1).mean()) < 0.15e-3
    from calibrate.arm.outputs import calibration_dict, summary_lines

    entry = calibration_dict(calibration)["compliance"]["backlash"]
    assert {e["joint"] for e in entry} == {j + 1 for j in found.kept_backlash}
    assert any(line.startswith("  joint 2: backlash b = ") for line in summary_lines(calibration))


def test_the_cli_simulates_backlash_and_calibrate_finds_it(tmp_path):
    """calibrate simulate arm --backlash-deg: truth.json carries it; a UR10 whose elbow's load crosses zero during
    the sweeps has its 0.01 deg found within 4 sigmas; the shoulder's, whose load keeps its sign, is not claimed."""
    runner = CliRunner()
    session = tmp_path / "session"
    result = runner.invoke(main, ["simulate", "arm", "ur10", "-o", str(session), "--noise-mm", "0.05",
                                  "--backlash-deg", "0,0.02,0.01,0,0,0"])
    assert result.exit_code == 0, result.output
    truth = json.loads((session / "truth.json").read_text())
    assert truth["backlash_rad"] == pytest.approx(list(np.radians([0, 0.02, 0.01, 0, 0, 0])), abs=1e-15)
    result = runner.invoke(main, ["arm", str(session), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0
    document = json.loads((tmp_path / "out" / "calibration.json").read_text())
    found = {entry["joint"]: entry for entry in document["compliance"]["backlash"]}
    assert set(found) == {3}
    assert abs(found[3]["b_rad"] - math.radians(0.01)) < 4 * found[3]["std"]
    result = runner.invoke(main, ["simulate", "arm", "melfa_rv2a", "-o", str(tmp_path / "x"), "--backlash-deg", "0.01,0,0,0,0,0"])
    assert result.exit_code == 2 and "--backlash-deg" in result.output and "declares no link masses" in result.output


@pytest.mark.parametrize("extra, message", [
    ("mass = 1e300", r"more than 2 times the arm's own moving mass \(28\.7 kg"),
    ("mass = 5.0\ncentre = [1e200, 0.0, 0.0]", r"more than 2 m along an axis of the tool frame"),
])
def test_an_implausible_payload_is_refused(tmp_path, extra, message):
    """The second review: 1e300 kg crashed the compliance fit (SVD did not converge), 1e6 kg passed on a URDF arm."""
    from calibrate.errors import SessionError
    from calibrate.io.session import load_arm_session

    simulated(tmp_path, "ur10", 0, noise=5e-5)
    text = (tmp_path / "session.toml").read_text()
    (tmp_path / "session.toml").write_text(text + "\n[payload]\n" + extra + "\n")
    with pytest.raises(SessionError, match=r"session\.toml: \[payload\]: .*" + message):
        load_arm_session(tmp_path)


@pytest.mark.parametrize("robot, seed", [("ur10", 0), ("ur5", 0), ("melfa_rv2a", 0)])
def test_a_knocked_marker_is_not_kept_as_a_structure(tmp_path, robot, seed):
    """The second review: a marker knocked 5 mm on its link from sweep 4 on; the rejection's ceiling kept its
    samples as a structure and the verdict came out ok, 0.4-0.65 mm off. One marker alone over the ceiling is
    that marker's fault: it stays out and the verdict fails naming it, as before the ceiling."""
    sim, session = simulated(tmp_path, robot, seed, knocks=(("L4_A", 3, (0.005, 0.0, 0.0)),))
    calibration = calibrate_arm(session)
    assert calibration.verdict.status == "failed", calibration.verdict.reasons
    assert any("marker 'L4_A'" in r for r in calibration.verdict.reasons)


def test_an_unloaded_joint_keeps_its_play_centred_in_the_simulator_and_the_model():
    """The R-2000iC's flange centre lies on J6's axis: its gravity torque is a rounded zero (~1e-17 N m) of either
    sign. The play of that joint is not taken up by gravity, so neither the simulated truth nor a calibrated
    backlash may move it; a loaded joint moves by exactly half its play, to the side its torque pushes."""
    from calibrate.arm.compliance import Compliance
    from calibrate.kinematics.gravity import UNLOADED, load_side
    from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm

    assert list(load_side([-1.0, -UNLOADED, 0.0, 1e-17, -1e-17, UNLOADED * 2])) == [-1, 0, 0, 0, 0, 1]
    nominal = load_model("fanuc_r2000ic165f")
    masses = chain_masses(nominal)
    q = nominal.random_configurations(400, np.random.default_rng(3))
    torques = gravity_torques(nominal, masses, q)
    assert np.abs(torques[:, 5]).max() < 1e-12 and np.abs(torques[:, 1]).min() > 1.0
    assert (np.sign(torques[:, 5]) != 0).any()          # the rounded zero: np.sign would throw it by half the play
    play = np.radians([0.0, 0.02, 0.0, 0.0, 0.0, 0.02])
    n = nominal.n_joints
    deflection = Compliance(values=np.zeros(n), std=np.zeros(n), kept=(), candidates=(), shares={}, rms_rigid=0.0,
                            rms=0.0, max_deflection=np.zeros(n), nominal=nominal, masses=masses, backlash=play,
                            backlash_std=np.zeros(n), kept_backlash=(1, 5)).deflection(q)
    assert np.array_equal(deflection[:, 5], np.zeros(len(q)))
    assert np.allclose(deflection[:, 1], np.sign(torques[:, 1]) * play[1] / 2, rtol=0, atol=1e-15)
    sim = simulate_arm(nominal, np.random.default_rng(0), robot="fanuc_r2000ic165f",
                       options=ArmSimulationOptions(backlash=tuple(play)))
    moved = sim.deflected(q) - q
    assert np.array_equal(moved[:, 5], np.zeros(len(q)))
    assert np.allclose(np.abs(moved[:, 1]), play[1] / 2, rtol=0, atol=1e-15)


def test_the_deflected_session_bound_is_the_session_bound_without_terms(tmp_path):
    """calibrate.simulate.bounds.deflected_session_bound (central differences of every sample) against the analytic
    session_model_bound on a rigid tracker CPA: the same TCP bound to 1e-6 relative."""
    from calibrate.io.reader import read_capture
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.bounds import deflected_session_bound, session_model_bound
    from calibrate.simulate.tracker import write_tracker_session

    written = write_tracker_session(tmp_path, np.random.default_rng(1), noise=0.02e-3, readings="every")
    session, sim = load_arm_session(tmp_path), written.sim
    test = sim.true_chain.random_configurations(200, np.random.default_rng(7))
    captures = {sim.sweep_file(j): read_capture(s.source) for j, s in enumerate(session.sweeps)}
    analytic = session_model_bound(sim, 0.02e-3, test, captures, sweep_configurations=written.configurations)
    numeric = deflected_session_bound(sim, 0.02e-3, test, captures, written.configurations, ())
    assert abs(numeric - analytic.tcp_rms_std) < 1e-6 * analytic.tcp_rms_std


@pytest.mark.parametrize("backlash", [None, (0.01, 0.02, 0.01, 0.005, 0.01, 0.02)], ids=["compliance", "and-backlash"])
def test_a_heavy_arm_reaches_the_bound_of_its_extended_model(tmp_path, backlash):
    """The R-2000iC tracker CPA with compliance (issue 29): over six seeds the TCP RMS within 1.25 times the
    Cramer-Rao bound of the session model with the kept terms freed (compliance only: measured 1.09, per seed
    0.65-1.44; with the issue's play on every joint, 0.005-0.02 deg: 1.17, the wrist's barely seen terms dropped).
    The play of the flange, whose load is a rounded zero, stays centred in truth and model (``load_side``): with
    ``np.sign`` of that zero the simulated truth threw J6 by half its play at random and the ratio was 1.36."""
    from calibrate.io.reader import read_capture
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.bounds import deflected_session_bound
    from calibrate.simulate.tracker import write_tracker_session

    errors, bounds = [], []
    for seed in range(1, 7):
        folder = tmp_path / f"s{seed}"
        folder.mkdir()
        written = write_tracker_session(folder, np.random.default_rng(seed), noise=0.02e-3, readings="every",
                                        robot="fanuc_r2000ic165f", compliance=R2000_COMPLIANCE,
                                        **({} if backlash is None else {"backlash": tuple(np.radians(backlash))}))
        session, sim = load_arm_session(folder), written.sim
        calibration = calibrate_arm(session)
        kept = calibration.compliance
        assert bool(kept.kept_backlash) == (backlash is not None)
        test = sim.true_chain.random_configurations(200, np.random.default_rng(7))
        truth = (sim.base @ sim.true_chain.tool_pose(sim.deflected(test)))[:, :3, 3]
        errors.append(float(np.sqrt(((calibration.tool_positions(test) - truth) ** 2).sum(axis=1).mean())))
        captures = {sim.sweep_file(j): read_capture(s.source) for j, s in enumerate(session.sweeps)}
        terms = [("c", j) for j in kept.kept] + [("b", j) for j in kept.kept_backlash]
        bounds.append(deflected_session_bound(sim, 0.02e-3, test, captures, written.configurations, terms))
    ratio = math.sqrt(np.mean(np.square(errors))) / math.sqrt(np.mean(np.square(bounds)))
    assert ratio < 1.25, (ratio, errors, bounds)
    assert ratio > 0.6                     # the bound is a bound of this: far below it the comparison is wrong


def test_calibration_json_with_compliance_backlash_and_cross_validation_meets_its_schema(tmp_path):
    """The new sections of calibration.json (compliance with backlash and the dropped candidates, beyond_model,
    cross_validation) against calibration.schema.json, on a heavy-arm tracker CPA (all three present) and on
    its --geometric-only run (compliance null, beyond_model measured); report.json too."""
    from test_schemas import assert_valid

    from calibrate.simulate.tracker import write_tracker_session

    session = tmp_path / "session"
    session.mkdir()
    write_tracker_session(session, np.random.default_rng(1), robot="fanuc_r2000ic165f", compliance=R2000_COMPLIANCE,
                          backlash=tuple(np.radians([0.01, 0.02, 0.01, 0.005, 0.01, 0.02])), readings="every")
    runner = CliRunner()
    for name, extra in (("out", []), ("rigid", ["--geometric-only"])):
        result = runner.invoke(main, ["arm", str(session), "-o", str(tmp_path / name), "--quiet"] + extra)
        assert result.exit_code == 0, result.output
        document = assert_valid(tmp_path / name / "calibration.json", "calibration")
        from calibrate.io.schemas import json_schema as schema_of

        assert set(document) <= set(schema_of("calibration")["properties"])   # every section is checked by it
        assert_valid(tmp_path / name / "report.json", "report")
        assert document["cross_validation"]["configurations"] == 36
        if extra:
            assert document["compliance"] is None and document["beyond_model"]["rms_m"] > 1e-4
        else:
            assert document["compliance"]["backlash"] and document["compliance"]["dropped"]
            # and the schema refuses what these sections must not hold
            import jsonschema

            from calibrate.io.schemas import json_schema

            validator = jsonschema.Draft202012Validator(json_schema("calibration"))
            for section, key, bad in (("compliance", "rms_m", None), ("cross_validation", "tcp_rms_m", -1.0)):
                broken = json.loads(json.dumps(document))
                broken[section][key] = bad
                assert list(validator.iter_errors(broken)), (section, key)
            broken = json.loads(json.dumps(document))
            broken["compliance"]["backlash"][0]["b_rad"] = 0.0
            assert list(validator.iter_errors(broken))


def _judged(deflecting=False, tolerance=0.0, **figures):
    """The verdict of one sweep's figures (m) on an unchanged Melfa table: only these figures can give reasons."""
    from calibrate.arm.verdict import SweepResiduals, judge
    from calibrate.kinematics.dh import ParallelThresholds, dh_chain_rows, parameter_status

    chain = load_model("melfa_rv2a")
    rows, _ = dh_chain_rows(chain, chain.home)
    _, directions = chain.axis_lines(chain.home)
    noise = figures.pop("noise", 0.1e-3)
    base = dict(joint=2, file="joint2.c3d", samples=1000, rejected=0, noise=noise, sweep_fit_rms=math.sqrt(3) * noise,
                model_rms=math.sqrt(3) * noise, expected_rms=math.sqrt(3) * noise, worst_marker=None,
                worst_marker_rms=None, readings="ends", end_error=None, sweep_fit_sigma=noise, model_sigma=noise)
    base.update(figures)
    return judge([SweepResiduals(**base)], rows=rows, nominal_rows=rows,
                 status=parameter_status(rows, directions, ParallelThresholds()), deflecting=deflecting,
                 tolerance=tolerance)


def test_the_verdicts_structure_reasons_each_fire_and_stay_quiet_where_they_should():
    """The reasons issue 29 added or changed, each at both sides of its threshold (a test that can fail for each):
    the deflected model's noise ratio (suspect over 3, failed over 8, the rigid-rotation ratio then not judged);
    a model/fit consistency over 3 that is suspect as a structure below 2 mm RMS and failed above; and
    --tolerance-mm leaving a structure within it to the measured 'effects beyond the model'."""
    clean = _judged()
    assert clean.status == "ok" and not clean.reasons
    # with a compliance kept the yardstick is the deflected model; the sweep's own rigid fit may be far off
    bent = _judged(deflecting=True, model_sigma=0.4e-3, model_rms=math.sqrt(3) * 0.4e-3, sweep_fit_sigma=2e-3,
                   sweep_fit_rms=math.sqrt(3) * 2e-3)
    assert bent.status == "suspect" and len(bent.reasons) == 1
    assert "the calibrated model with its joint compliance implies 0.400 mm" in bent.reasons[0]
    assert _judged(deflecting=True, model_sigma=0.9e-3, sweep_fit_sigma=0.9e-3).status == "failed"
    assert _judged(deflecting=True, model_sigma=0.25e-3, sweep_fit_sigma=2e-3).status == "ok"
    rigid = _judged(sweep_fit_sigma=0.4e-3, sweep_fit_rms=math.sqrt(3) * 0.4e-3, model_sigma=0.4e-3,
                    model_rms=math.sqrt(3) * 0.4e-3)
    assert rigid.status == "suspect" and "its own rigid-rotation fit implies 0.400 mm" in rigid.reasons[0]
    # consistency 5: suspect as a structure at 1 mm RMS, failed as another session at 3 mm
    structure = _judged(model_sigma=0.5e-3, model_rms=1e-3, sweep_fit_sigma=0.1e-3, sweep_fit_rms=0.2e-3)
    assert structure.status == "suspect"
    assert "a structure the model does not include" in structure.reasons[0]
    wrong = _judged(model_sigma=0.5e-3, model_rms=3e-3, sweep_fit_sigma=0.1e-3, sweep_fit_rms=0.2e-3)
    assert wrong.status == "failed" and "do not describe one robot" in wrong.reasons[0]
    # the tolerance: the structure beyond the fit is sqrt(1^2 - 0.2^2) = 0.98 mm
    assert _judged(tolerance=1.0e-3, model_sigma=0.5e-3, model_rms=1e-3, sweep_fit_sigma=0.1e-3,
                   sweep_fit_rms=0.2e-3).status == "ok"
    assert _judged(tolerance=0.9e-3, model_sigma=0.5e-3, model_rms=1e-3, sweep_fit_sigma=0.1e-3,
                   sweep_fit_rms=0.2e-3).status == "suspect"
    assert _judged(tolerance=1.0, model_sigma=0.5e-3, model_rms=3e-3, sweep_fit_sigma=0.1e-3,
                   sweep_fit_rms=0.2e-3).status == "failed"              # failed is never tolerated away


def test_the_cross_validation_refits_the_kept_terms_in_each_fold():
    """crossval.refit_terms: Gauss-Newton over the kept terms' values around any refit, here a noise-free toy whose
    observations are sin of the deflected joints (truth c = 0.3, b = -0.02 rad on joint 0, c = 0.1 on joint 1), from
    values off by half: the values come back to 1e-8 and the refinement returned is the one at them."""
    from dataclasses import dataclass
    from types import SimpleNamespace

    from calibrate.arm.crossval import refit_terms

    @dataclass(frozen=True)
    class Frames:
        configurations: np.ndarray

    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, (40, 2))
    regressors = np.c_[np.cos(q[:, 0]), np.sign(q[:, 0]) / 2, q[:, 1] ** 2]
    joints = np.array([0, 0, 1])
    truth = np.array([0.3, -0.02, 0.1])
    moved_truth = q.copy()
    np.add.at(moved_truth.T, joints, (regressors * truth).T)
    observed = np.sin(moved_truth)

    def refit(frames):
        residual = np.zeros((len(q), 1, 3))
        residual[:, 0, :2] = observed - np.sin(frames.configurations)
        return SimpleNamespace(residual=residual, used=np.ones((len(q), 1), bool), at=frames.configurations)

    refinement = refit_terms(refit, Frames(q), regressors, truth * 0.5, joints)
    assert np.abs(refinement.residual).max() < 1e-8
    assert np.allclose(refinement.at, moved_truth, atol=1e-8)


def test_a_step_against_the_load_is_found_and_said_to_be_no_play(tmp_path):
    """TIAGo's wrist sits on the side against its modelled load (docs/poses.md). The R-2000iC tracker CPA with
    such a step on joint 2 (-0.02 deg: the joint sits 0.01 deg against its gravity torque) and a play on joint 3:
    the selection keeps both, each within 4 of its sigmas, with their signs; the negative one is reported as a
    step against the load, no play; the tool point within 0.15 mm of the deflected truth."""
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.tracker import write_tracker_session

    backlash = tuple(np.radians([0.0, -0.02, 0.01, 0.0, 0.0, 0.0]))
    written = write_tracker_session(tmp_path, np.random.default_rng(2), robot="fanuc_r2000ic165f",
                                    compliance=R2000_COMPLIANCE, backlash=backlash, readings="every")
    calibration = calibrate_arm(load_arm_session(tmp_path))
    found = calibration.compliance
    assert found is not None and {1, 2} <= set(found.kept_backlash)
    for j in (1, 2):
        assert abs(found.backlash[j] - backlash[j]) < 4 * found.backlash_std[j] < math.radians(0.008)
    assert found.backlash[1] < 0 < found.backlash[2]
    against = [w for w in calibration.warnings if "against the load" in w]
    assert len(against) == 1 and against[0].startswith("joint 2: a step of -0.02 deg") and "no play" in against[0]
    # the frames that fix it: those on the rarer side of joint 2's load over the stops that show it
    below, above = found.backlash_sides[1]
    assert below >= 2 and above >= 2 and f"fixed by the {min(below, above)} of {below + above} frames" in against[0]
    # calibration.json carries the negative step, and its schema takes it (it asked for b > 0 before)
    from test_schemas import assert_valid

    from calibrate.arm.outputs import write_arm_outputs

    write_arm_outputs(calibration, tmp_path / "out")
    document = assert_valid(tmp_path / "out" / "calibration.json", "calibration")
    assert document["compliance"]["backlash"][0]["joint"] == 2 and document["compliance"]["backlash"][0]["b_rad"] < 0
    q = written.sim.true_chain.random_configurations(300, np.random.default_rng(7))
    truth = (written.sim.base @ written.sim.true_chain.tool_pose(written.sim.deflected(q)))[:, :3, 3]
    assert np.sqrt(((calibration.tool_positions(q) - truth) ** 2).sum(axis=1).mean()) < 0.15e-3
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
