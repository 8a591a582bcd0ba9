"""Serial chains: FK against Pinocchio, DH rows against the thesis' matrices, loaders' errors."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from calibrate.errors import ModelError
from calibrate.kinematics.chain import (
    EXAMPLE_ROBOTS,
    DHRow,
    chain_from_dh,
    example_robot_data_dir,
    load_dh_toml,
    load_model,
    load_urdf,
)
from calibrate.kinematics.geometry import rotation_about, transform_from_dh


def _dh_matrix_eq_5_2(a, alpha, d, theta):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


def _hayati_matrix_eq_5_3(a, alpha, theta, beta):
    ct, st, ca, sa, cb, sb = (math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha),
                              math.cos(beta), math.sin(beta))
    return np.array([[ct * cb - sa * st * sb, -st * ca, ct * sb + st * sa * cb, a * ct],
                     [st * cb + sa * ct * sb, ct * ca, st * sb - ct * sa * cb, a * st],
                     [-ca * sb, sa, ca * cb, 0], [0, 0, 0, 1]])


def test_transform_from_dh_matches_eq_5_2_and_eq_5_3():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, d = rng.normal(size=2)
        alpha, theta, beta = rng.uniform(-math.pi, math.pi, size=3)
        np.testing.assert_allclose(transform_from_dh(a, alpha, d, theta), _dh_matrix_eq_5_2(a, alpha, d, theta), atol=1e-14)
        np.testing.assert_allclose(transform_from_dh(a, alpha, 0.0, theta, beta), _hayati_matrix_eq_5_3(a, alpha, theta, beta), atol=1e-14)


def _pinocchio_from_chain(chain):
    """An independent Pinocchio model with the same joints, to check our FK against."""
    model = pin.Model()
    parent = 0
    for joint in chain.joints:
        if joint.kind == "revolute":
            joint_model = pin.JointModelRevoluteUnaligned(*joint.axis)
        else:
            joint_model = pin.JointModelPrismaticUnaligned(*joint.axis)
        parent = model.addJoint(parent, joint_model, pin.SE3(joint.origin), joint.name)
    return model


def test_melfa_fk_matches_pinocchio_and_dh_product():
    chain = load_model("melfa_rv2a")
    model = _pinocchio_from_chain(chain)
    data = model.createData()
    q = chain.random_configurations(1000, np.random.default_rng(1))
    ours = chain.tool_pose(q)
    worst = 0.0
    for qi, pose in zip(q, ours):
        pin.forwardKinematics(model, data, qi)
        ref = data.oMi[chain.n_joints].homogeneous @ chain.tool
        worst = max(worst, np.abs(ref - pose).max())
        product = np.eye(4)
        for row, v in zip(chain.dh, qi):
            product = product @ _dh_matrix_eq_5_2(row.a, row.alpha, row.d, row.theta + v)
        assert np.abs(product - pose).max() < 1e-12
    assert worst < 1e-12


@pytest.mark.parametrize("name", ["ur5", "panda", "xarm7"])
def test_urdf_chain_fk_matches_pinocchio_frames(name):
    chain = load_model(name)
    relative, root, tip = EXAMPLE_ROBOTS[name]
    model = pin.buildModelFromUrdf(str(example_robot_data_dir() / relative))
    data = model.createData()
    root_id, tip_id = model.getFrameId(root), model.getFrameId(tip)
    q = chain.random_configurations(1000, np.random.default_rng(2))
    ours = chain.tool_pose(q)
    worst = 0.0
    for qi, pose in zip(q, ours):
        full = pin.neutral(model)
        for joint, v in zip(chain.joints, qi):
            full[model.joints[model.getJointId(joint.name)].idx_q] = v
        pin.framesForwardKinematics(model, data, full)
        ref = (data.oMf[root_id].inverse() * data.oMf[tip_id]).homogeneous
        worst = max(worst, np.abs(ref[:3, 3] - pose[:3, 3]).max(), np.abs(ref[:3, :3] - pose[:3, :3]).max())
    assert worst < 1e-12


def test_panda_tree_is_cut_to_the_arm_chain():
    chain = load_model("panda")
    assert chain.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert chain.root_link == "panda_link0" and chain.tip_link == "panda_link8"


def test_continuous_joints_become_revolute():
    chain = load_model("kinova")
    assert [j.kind for j in chain.joints] == ["revolute"] * 6
    assert chain.joints[0].limits == (-2 * math.pi, 2 * math.pi)


def test_axis_lines_are_the_lines_each_joint_turns_about():
    for chain in (load_model("melfa_rv2a"), load_model("ur5")):
        rng = np.random.default_rng(3)
        q = chain.random_configurations(1, rng)[0]
        points, directions = chain.axis_lines(q)
        before = chain.link_poses(q)[0]
        for i in range(chain.n_joints):
            dq = np.zeros(chain.n_joints)
            dq[i] = 0.3
            after = chain.link_poses(q + dq)[0]
            # every later link moved by the rotation of 0.3 rad about line i
            motion = after[-1] @ np.linalg.inv(before[-1])
            np.testing.assert_allclose(motion[:3, :3], rotation_about(directions[i], 0.3), atol=1e-12)
            np.testing.assert_allclose(motion[:3, :3] @ points[i] + motion[:3, 3], points[i], atol=1e-12)


def test_prismatic_joint_translates_along_its_axis():
    chain = load_model("stanford_arm")
    assert [j.kind for j in chain.joints] == ["revolute", "revolute", "prismatic", "revolute", "revolute", "revolute"]
    q = chain.home.copy()
    points, directions = chain.axis_lines(q)
    q2 = q.copy()
    q2[2] += 0.1
    shift = chain.tool_pose(q2)[0, :3, 3] - chain.tool_pose(q)[0, :3, 3]
    np.testing.assert_allclose(shift, 0.1 * directions[2], atol=1e-12)


def test_melfa_file_holds_the_thesis_values():
    chain = load_model("melfa_rv2a")
    table = [(row.a, math.degrees(row.alpha), row.d) for row in chain.dh]
    np.testing.assert_allclose(table, [(0.1, 90, 0), (0.25, 0, 0), (0.13, 90, 0), (0, -90, 0.25), (0, 90, 0), (0, 0, 0.085)],
                               atol=1e-12)
    np.testing.assert_allclose(np.degrees(chain.home), [-41, 64, 74, 14, -6, -3])
    np.testing.assert_allclose(np.degrees(chain.limits), [[-43, 125], [2, 92], [52, 150], [-56, 160], [-40, 80], [-54, 155]])


def test_chain_from_dh_hayati_row():
    rows = [DHRow("j1", "revolute", 0.3, 0.01, 0.0, 0.2, beta=0.02), DHRow("j2", "revolute", 0.2, 0.0, 0.0, 0.0)]
    chain = chain_from_dh(rows)
    pose = chain.tool_pose([0.1, -0.4])[0]
    expected = _hayati_matrix_eq_5_3(0.3, 0.01, 0.3, 0.02) @ _dh_matrix_eq_5_2(0.2, 0.0, 0.0, -0.4)
    np.testing.assert_allclose(pose, expected, atol=1e-14)


@pytest.mark.parametrize("text, message", [
    ("length_unit = 'm'\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\ncolour = 1\n", "joint 1: unknown key"),
    ("[[joint]]\na = 0\nalpha = 0\nd = 0\n", "joint 1: missing key 'theta'"),
    ("length_unit = 'furlong'\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", "length_unit: expected one of m, mm, cm, found 'furlong'"),
    ("[[joint]]\na = 'x'\nalpha = 0\nd = 0\ntheta = 0\n", "a: expected a finite number"),
    ("speed = 3\n", "unknown key"),
    ("home = [1, 2]\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"home: expected 1 readings \(one per joint\), found \[1, 2\]"),
    ("[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\nlimits = [10, -10]\n", "not increasing"),
    ("not toml [", "not valid TOML"),
    # finite but absurd values overflow the kinematics: refused at the reader, in the file's unit
    ("length_unit = 'mm'\n[[joint]]\na = 1e300\nalpha = 0\nd = 0\ntheta = 0\n", r"joint 1, a: 1e\+300 is beyond \+-1e\+06 mm"),
    ("[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = -1e300\n", r"joint 1, theta: -1e\+300 is beyond \+-57295.8 deg"),
    ("home = [1e300]\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", "home: 1e\\+300 is beyond"),
    ("[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\nlimits = [-1e300, 10]\n", "limits: -1e\\+300 is beyond"),
    ("[tool]\npoint = [0, 0, 2e3]\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"\[tool\] point: 2000 is beyond \+-1000 m"),
    ("[base]\nrpy = [0, 1e6, 0]\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"\[base\] rpy: 1e\+06 is beyond"),
])
def test_load_dh_toml_refuses_malformed_tables(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError, match=message) as info:
        load_dh_toml(path)
    assert "bad.toml" in str(info.value)


def test_load_model_errors_name_the_problem(tmp_path):
    with pytest.raises(ModelError, match="unknown robot 'nosuchbot'"):
        load_model("nosuchbot")
    with pytest.raises(ModelError, match="absent.urdf: does not exist; expected a URDF file"):
        load_model(tmp_path / "absent.urdf")
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(ModelError, match="no moving joint|not a valid URDF"):
        load_urdf(tmp_path / "bad.urdf")
    with pytest.raises(ModelError, match="no link 'nolink'"):
        load_model("ur5", tip="nolink")
    with pytest.raises(ModelError, match="is not an ancestor"):
        load_model("ur5", root="tool0", tip="base_link")


def test_transform_from_points_recovers_a_rigid_motion():
    from calibrate.kinematics.geometry import transform, transform_from_points

    rng = np.random.default_rng(8)
    pose = transform(rotation_about(rng.normal(size=3), 2.0), rng.normal(size=3))
    points = rng.normal(size=(50, 3))
    moved = points @ pose[:3, :3].T + pose[:3, 3]
    np.testing.assert_allclose(transform_from_points(points, moved), pose, atol=1e-12)


def test_rotation_about_one_angle_equals_the_stacked_rotations_bit_for_bit():
    """The scalar path (plain floats) computes the same Rodrigues sums as the array path, and is a rotation."""
    rng = np.random.default_rng(11)
    for k in range(500):
        axis = rng.normal(size=3) if k % 5 else np.eye(3)[k % 3] * (-1) ** k        # unit axes: signed zeros
        angle = rng.uniform(-7.0, 7.0) if k % 7 else (0.0, np.pi, -np.pi / 2, 1e-12)[k % 4]
        one, stacked = rotation_about(axis, angle), rotation_about(axis, np.array([angle]))[0]
        assert np.array_equal(one, stacked) and np.array_equal(np.signbit(one), np.signbit(stacked))
        np.testing.assert_allclose(one @ one.T, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(one @ (axis / np.linalg.norm(axis)), axis / np.linalg.norm(axis), atol=1e-15)
    with np.errstate(invalid="ignore"):
        assert np.isnan(rotation_about([1.0, 0.0, 0.0], np.inf)).all()    # not finite: the array path's NaN


def test_a_dh_table_in_millimetres_gives_the_same_chain_as_in_metres(tmp_path):
    """Every length of a DH table is in its length_unit: the rows, the [tool] point and the [base] offset."""
    body = ("[[joint]]\na = {a}\nalpha = 90\nd = {d}\ntheta = 0\n[[joint]]\na = {a}\nalpha = 0\nd = 0\ntheta = 30\n"
            "[tool]\npoint = [{t}, 0, {t}]\n[base]\nxyz = [0, {d}, 0]\nrpy = [0, 0, 45]\n")
    metres, millimetres = tmp_path / "m.toml", tmp_path / "mm.toml"
    metres.write_text("length_unit = 'm'\n" + body.format(a=0.3, d=0.15, t=0.1))
    millimetres.write_text("length_unit = 'mm'\n" + body.format(a=300, d=150, t=100))
    q = np.array([[0.3, -0.7], [1.1, 0.4]])
    a, b = load_dh_toml(metres), load_dh_toml(millimetres)
    assert np.allclose(b.dh_tool, [0.1, 0.0, 0.1], atol=1e-12)
    assert np.allclose(a.tool_pose(q), b.tool_pose(q), atol=1e-12)
