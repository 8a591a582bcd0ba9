"""The shipped industrial arms against their sources, the J2/J3 coupling, and ``calibrate nominal``.

Truth is built here, independently of the DH code: chains in the URDF convention from the joint
origins and axes of ROS-Industrial's models (numbers transcribed from the xacro files the robot
files cite), and the FANUC J3 reading's documented meaning (the forearm's angle to the horizontal).
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.errors import ModelError
from calibrate.kinematics.chain import REVOLUTE, Joint, SerialChain, dh_chain_from_text, load_dh_toml, load_model
from calibrate.kinematics.geometry import transform
from calibrate.kinematics.nominal import dh_table
from cli import main


def _urdf_chain(spec, tool=(0.0, 0.0, 0.0)):
    joints = [Joint(f"j{k + 1}", REVOLUTE, transform(translation=xyz), np.array(axis, dtype=float),
                    tuple(np.radians(limits))) for k, (xyz, axis, limits) in enumerate(spec)]
    return SerialChain(name="urdf", joints=tuple(joints), tool=transform(translation=tool))


ROS_INDUSTRIAL = {
    # kuka_kr6_support/urdf/kr6r900sixx_macro.xacro; root base_link, tip tool0 (origin of link_6)
    "kuka_kr6_r900": [([0, 0, 0.400], [0, 0, -1], (-170, 170)), ([0.025, 0, 0], [0, 1, 0], (-190, 45)),
                      ([0.455, 0, 0], [0, 1, 0], (-120, 156)), ([0, 0, 0.035], [-1, 0, 0], (-185, 185)),
                      ([0.420, 0, 0], [0, 1, 0], (-120, 120)), ([0.080, 0, 0], [-1, 0, 0], (-350, 350))],
    # abb_irb120_support/urdf/irb120_3_58_macro.xacro; root base_link, tip tool0
    "abb_irb120": [([0, 0, 0], [0, 0, 1], (-165, 165)), ([0, 0, 0.290], [0, 1, 0], (-110, 110)),
                   ([0, 0, 0.270], [0, 1, 0], (-110, 70)), ([0, 0, 0.070], [1, 0, 0], (-160, 160)),
                   ([0.302, 0, 0], [0, 1, 0], (-120, 120)), ([0.072, 0, 0], [1, 0, 0], (-400, 400))],
    # fanuc_lrmate200id_support/urdf/lrmate200id_macro.xacro, from its `base` (330 mm above base_link)
    "fanuc_lrmate200id": [([0, 0, 0], [0, 0, 1], (-170, 170)), ([0.050, 0, 0], [0, 1, 0], (-100, 145)),
                          ([0, 0, 0.330], [0, -1, 0], (-140.43, 280)), ([0, 0, 0.035], [-1, 0, 0], (-190, 190)),
                          ([0.335, 0, 0], [0, -1, 0], (-125, 125)), ([0.080, 0, 0], [-1, 0, 0], (-360, 360))],
    # fanuc_experimental: fanuc_r2000ic_support/urdf/r2000ic165f_macro.xacro, from its `base` (670 mm above base_link)
    "fanuc_r2000ic165f": [([0, 0, 0], [0, 0, 1], (-185, 185)), ([0.312, 0, 0], [0, 1, 0], (-60, 76)),
                          ([0, 0, 1.075], [0, -1, 0], (-132, 180)), ([0, 0, 0.225], [-1, 0, 0], (-360, 360)),
                          ([1.280, 0, 0], [0, -1, 0], (-125, 125)), ([0.215, 0, 0], [-1, 0, 0], (-360, 360))],
}


@pytest.mark.parametrize("name", sorted(ROS_INDUSTRIAL))
def test_industrial_tables_equal_their_ros_industrial_chains(name):
    table, truth = load_model(name), _urdf_chain(ROS_INDUSTRIAL[name])
    q = truth.random_configurations(1000, np.random.default_rng(4))  # the chain's joint values (physical)
    error = np.linalg.norm(table.tool_pose(q)[:, :3, 3] - truth.tool_pose(q)[:, :3, 3], axis=1)
    assert error.max() < 1e-12
    np.testing.assert_allclose(table.limits, truth.limits, atol=1e-9)
    assert table.source.endswith(f"robots/{name}.toml") and "Source: ROS-Industrial" in open(table.source).read()


def test_fanuc_j3_reading_is_the_forearm_angle_to_the_horizontal():
    fanuc = load_model("fanuc_lrmate200id")
    assert fanuc.coupling is not None and fanuc.coupling.identify == ()

    def flange(j2, j3):
        readings = np.radians([0.0, j2, j3, 0.0, 0.0, 0.0])
        return fanuc.tool_pose(fanuc.coupling.physical(readings))[0, :3, 3]

    # J2 tilts the upper arm (330 mm) forward from vertical; J3 = 0 keeps the forearm horizontal
    # whatever J2 is: the forearm (35 mm up, 335 + 80 mm forward) keeps its direction
    for j2 in (0.0, 30.0, -45.0):
        elbow = np.array([0.05 + 0.33 * math.sin(math.radians(j2)), 0.0, 0.33 * math.cos(math.radians(j2))])
        np.testing.assert_allclose(flange(j2, 0.0), elbow + [0.415, 0.0, 0.035], atol=1e-12)
        up = math.radians(25.0)  # J3 = 25: the forearm raised 25 deg above the horizontal
        forearm = 0.415 * np.array([math.cos(up), 0, math.sin(up)]) + 0.035 * np.array([-math.sin(up), 0, math.cos(up)])
        np.testing.assert_allclose(flange(j2, 25.0), elbow + forearm, atol=1e-12)


@pytest.mark.parametrize("name", ["ur5", "panda", "tiago", "stanford_arm"])
def test_dh_table_of_a_chain_reproduces_it_and_round_trips(name, tmp_path):
    chain = load_model(name)
    table = dh_table(chain, np.random.default_rng(5), configurations=500)
    assert table.fk_error < 1e-11
    path = tmp_path / f"{name}.toml"
    path.write_text(table.text)
    again = load_dh_toml(path)
    q = chain.random_configurations(200, np.random.default_rng(6))
    assert np.abs(again.tool_pose(q)[:, :3, 3] - chain.tool_pose(q)[:, :3, 3]).max() < 1e-11
    assert again.joint_names == chain.joint_names and [j.kind for j in again.joints] == [j.kind for j in chain.joints]
    np.testing.assert_allclose(again.limits, chain.limits, atol=1e-8)


def test_dh_base_and_coupling_keys():
    text = ("name = 'two'\nlength_unit = 'mm'\nangle_unit = 'deg'\n[[joint]]\na = 100\nalpha = 0\nd = 0\ntheta = 0\n"
            "[[joint]]\ntype = 'prismatic'\na = 0\nalpha = 0\nd = 0\ntheta = 0\nlimits = [0, 300]\n"
            "[base]\nxyz = [10, 20, 30]\nrpy = [0, 0, 90]\n"
            "[coupling]\nmatrix = [[1, 0], [2, 1]]\noffset = [90, 5]\nidentify = [[2, 1]]\n")
    chain = dh_chain_from_text(text)
    np.testing.assert_allclose(chain.joints[0].origin, transform(np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]),
                                                                 [0.01, 0.02, 0.03]), atol=1e-15)
    # physical = C @ readings + offset: row 2 is mm per deg in the file, m per rad inside
    np.testing.assert_allclose(chain.coupling.matrix, [[1, 0], [2e-3 * 180 / math.pi, 1]], rtol=1e-15)
    np.testing.assert_allclose(chain.coupling.offset, [math.pi / 2, 0.005], rtol=1e-15)
    assert chain.coupling.identify == ((1, 0),)
    tip = chain.tool_pose([0.0, 0.1])[0, :3, 3]  # a = 100 mm along frame 0's x, turned 90 deg: along root y
    np.testing.assert_allclose(tip, [0.01, 0.02 + 0.1, 0.03 + 0.1], atol=1e-15)
    with pytest.raises(ModelError, match=r"coupling: matrix: expected 2 rows of 2 numbers"):
        dh_chain_from_text(text.replace("matrix = [[1, 0], [2, 1]]", "matrix = [1, 2]"))
    # issue 31: an entry to identify must be a coupling ratio, off the diagonal and declared non-zero
    with pytest.raises(ModelError, match=r"identify: entry \[2, 2\] is on the diagonal; expected an off-diagonal"):
        dh_chain_from_text(text.replace("identify = [[2, 1]]", "identify = [[2, 2]]"))
    with pytest.raises(ModelError, match=r"identify: entry \[1, 2\] is zero"):
        dh_chain_from_text(text.replace("identify = [[2, 1]]", "identify = [[1, 2]]"))


def test_calibrate_nominal_writes_a_table_and_sets_a_session_beside_it(tmp_path):
    from calibrate.kinematics.chain import EXAMPLE_ROBOTS, example_robot_data_dir

    urdf = example_robot_data_dir() / EXAMPLE_ROBOTS["ur5"][0]
    session = tmp_path / "s"
    session.mkdir()
    for k in range(1, 7):
        (session / f"joint{k}.c3d").write_bytes(b"")
    (session / "session.toml").write_text(
        'robot = "ur5"\nhome = [20, -70, 80, -100, -90, 30]\n' + "".join(
            f'[[sweep]]\njoint = {k}\ncapture = "joint{k}.c3d"\nend = {e}\n'
            for k, e in zip(range(1, 7), (-150, 100, -90, 70, 80, 400))))
    out = tmp_path / "ur5.toml"
    result = CliRunner().invoke(main, ["nominal", str(urdf), "--root", "base_link", "--tip", "tool0", "-o", str(out),
                                       "--session", str(session)])
    assert result.exit_code == 0, result.output
    printed = tomllib.loads(result.output)  # the sense lines are comments: stdout is a DH table file
    assert [j["name"] for j in printed["joint"]] == load_model("ur5").joint_names
    assert out.read_text() == result.output.split("# forward kinematics")[0]
    assert "largest tool point difference" in result.output
    assert "joint 2 shoulder_lift_joint: -70 -> +100 deg (sense +)" in result.output
    assert "joint 1 shoulder_pan_joint: +20 -> -150 deg (sense -)" in result.output
    assert "joint 6 wrist_3_joint: +30 -> +400 deg (sense +)" in result.output and \
        "OUTSIDE the limits of wrist_3_joint" in result.output
    assert result.output.count("OUTSIDE") == 1
    chain, written = load_model("ur5"), load_dh_toml(out)
    q = chain.random_configurations(100, np.random.default_rng(7))
    assert np.abs(written.tool_pose(q)[:, :3, 3] - chain.tool_pose(q)[:, :3, 3]).max() < 1e-11


def test_calibrate_nominal_errors_are_one_line(tmp_path):
    bad = CliRunner().invoke(main, ["nominal", str(tmp_path / "nothing.urdf"), "-o", str(tmp_path / "x.toml")])
    assert bad.exit_code == 1 and bad.output.strip().count("\n") == 0 and "does not exist" in bad.output
    assert not (tmp_path / "x.toml").exists()
    other = CliRunner().invoke(main, ["nominal", "melfa_rv2a", "--session", str(tmp_path)])
    assert other.exit_code == 1 and "session.toml: does not exist" in other.output


def test_robots_lists_the_industrial_arms():
    result = CliRunner().invoke(main, ["robots", "--json"])
    rows = {row["name"]: row for row in json.loads(result.output)["robots"]}
    assert {"fanuc_lrmate200id", "kuka_kr6_r900", "abb_irb120", "sawyer", "tiago"} <= set(rows)
    assert rows["fanuc_lrmate200id"]["coupled"] and not rows["kuka_kr6_r900"]["coupled"]
    assert rows["sawyer"]["joints"] == 7 and rows["tiago"]["types"] == "PRRRRRRR"


@pytest.mark.parametrize("name", ["loop.toml", "loop.urdf", "loop.json"])
def test_a_robot_argument_that_is_a_symlink_loop_is_refused_in_one_line(tmp_path, monkeypatch, name):
    """`calibrate nominal loop.toml` with loop.toml -> loop.toml: Path.resolve raised RuntimeError (a traceback)
    when the name was looked up in the working directory and the session folder alike."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).symlink_to(name)
    result = CliRunner().invoke(main, ["nominal", name])
    assert result.exit_code == 1 and "symbolic link loop" in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_a_dh_table_in_rad_holding_degrees_is_refused_naming_the_key():
    """issue 31: angle_unit = "rad" on alpha = 90 (degrees) was read as 90 rad, a `suspect` calibration later; a
    constant DH angle beyond 2 pi is never meant, so it is refused naming the joint and key. Limits and home may
    exceed 2 pi (multi-turn joints) and are not checked so."""
    text = ("name = 'two'\nangle_unit = 'rad'\n[[joint]]\na = 0.1\nalpha = 1.5707963\nd = 0\ntheta = -3.14159\n"
            "limits = [-12.0, 12.0]\n[[joint]]\na = 0.1\nalpha = 0\nd = 0\ntheta = 0\n")
    chain = dh_chain_from_text(text)
    assert chain.limits[0].tolist() == [-12.0, 12.0]
    for key, old, new in (("alpha", "alpha = 1.5707963", "alpha = 90.0"), ("theta", "theta = -3.14159", "theta = -180")):
        with pytest.raises(ModelError) as caught:
            dh_chain_from_text(text.replace(old, new, 1), "arm.toml")
        assert str(caught.value).startswith(f"arm.toml: joint 1, {key}: ") and "rad is beyond 2 pi" in str(caught.value)
        assert 'then angle_unit = "deg"' in str(caught.value)
    assert dh_chain_from_text(text.replace("angle_unit = 'rad'", "angle_unit = 'deg'").replace(
        "alpha = 1.5707963", "alpha = 90.0")).joints[0] is not None
