"""robot.urdf for URDF nominals (the nominal's own file, calibrated origins) and the exports that go with it.

Truth is built independently of the code under test: the nominal UR5 file is read with ElementTree here,
FK goes through Pinocchio and yourdfpy, and the UR kinematics file is turned back into a chain by the
few lines of URDF maths below.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from support import simulated

from calibrate.arm.exports import export_texts, ur_calibration_yaml, ur_kinematics
from calibrate.arm.origins import calibrated_origins
from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.arm.urdf import joint_origins, model_file, robot_urdf_text, urdf_text
from calibrate.kinematics.chain import chain_from_dh

#: the closed form alone: the session-wide refinement is not what these tests are about, and it costs seconds
FAST = ArmOptions(refine=False)
UR5_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _pose(xyz, rpy):
    """A URDF origin as a pose, written out here (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pose = np.eye(4)
    pose[:3, :3] = _rz(rpy[2]) @ _ry(rpy[1]) @ _rx(rpy[0])
    pose[:3, 3] = xyz
    return pose


def _origin(element):
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    return _pose([float(v) for v in origin.get("xyz", "0 0 0").split()], [float(v) for v in origin.get("rpy", "0 0 0").split()])


def _shape(element):
    """An element and everything below it, as comparable data (tags, attributes, text)."""
    return [(e.tag, sorted(e.attrib.items()), (e.text or "").strip()) for e in element.iter() if isinstance(e.tag, str)]


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    directory = tmp_path_factory.mktemp("ur5_structure")
    sim, session = simulated(directory / "session", "ur5", seed=5, noise=0.3e-3, frames=150)
    calibration = calibrate_arm(session, FAST, captures=sim.captures)
    paths = {}
    for root in ("world", "base"):
        paths[root] = directory / f"robot_{root}.urdf"
        paths[root].write_text(robot_urdf_text(calibration, root=root), encoding="utf-8")
    return sim, calibration, paths


@pytest.fixture(scope="module")
def perfect_ur5(tmp_path_factory):
    """A UR5 built exactly as its nominal, seen without noise: the calibration must give the nominal back."""
    directory = tmp_path_factory.mktemp("ur5_perfect")
    sim, session = simulated(directory / "session", "ur5", seed=6, noise=0.0, frames=120, placement_translation=0.0,
                             placement_rotation=0.0)
    return calibrate_arm(session, FAST, captures=sim.captures)


def test_the_calibrated_ur5_urdf_has_every_link_visual_collision_and_joint_of_the_nominal(ur5):
    _, calibration, paths = ur5
    nominal = ET.parse(model_file(calibration.nominal)).getroot()
    written = ET.parse(paths["world"]).getroot()
    assert written.get("name") == nominal.get("name") == "ur5"  # an SRDF for "ur5" still fits
    links = {link.get("name"): link for link in written.findall("link")}
    assert set(links) == {link.get("name") for link in nominal.findall("link")} | {"tcp"}
    for link in nominal.findall("link"):
        assert _shape(links[link.get("name")]) == _shape(link), link.get("name")  # visuals, collisions, inertials
    meshes = [m.get("filename") for m in written.iter("mesh")]
    assert len(meshes) >= 12 and meshes == [m.get("filename") for m in nominal.iter("mesh")]  # 7 links, visual + collision
    joints = {joint.get("name"): joint for joint in written.findall("joint")}
    assert set(joints) == {joint.get("name") for joint in nominal.findall("joint")} | {"tcp_joint"}
    # the chain's joints and the mount move; joint 1 stays: the gauge puts it where the nominal has it
    moved = set(UR5_JOINTS[1:]) | {"world_joint"}
    for joint in nominal.findall("joint"):
        mine = joints[joint.get("name")]
        for tag in ("parent", "child", "axis", "limit", "dynamics"):
            assert _shape(mine.find(tag)) == _shape(joint.find(tag)) if joint.find(tag) is not None else \
                mine.find(tag) is None
        assert mine.get("type") == joint.get("type")
        same = np.allclose(_origin(mine), _origin(joint), atol=1e-12)
        assert same == (joint.get("name") not in moved), joint.get("name")
    assert joints["tcp_joint"].find("parent").get("link") == "tool0"


def test_the_calibrated_urdf_moves_like_the_calibrated_model_in_pinocchio(ur5):
    sim, calibration, paths = ur5
    q = sim.nominal.random_configurations(100, np.random.default_rng(7))
    expected = calibration.tool_positions(q)
    points, directions = calibration.chain().axis_lines(q[0])
    points = (calibration.base[:3, :3] @ points.T).T + calibration.base[:3, 3]
    directions = (calibration.base[:3, :3] @ directions.T).T
    mount = calibrated_origins(calibration).root
    for root in ("world", "base"):
        model = pin.buildModelFromUrdf(str(paths[root]))
        data = model.createData()
        assert [model.names[i] for i in range(1, model.njoints)] == UR5_JOINTS
        tcp = model.getFrameId("tcp")
        # rooted at world, the URDF's world is the capture frame; rooted at the base, the capture frame is not in it
        place = np.eye(4) if root == "world" else mount
        for qi, want in zip(q, expected):
            pin.framesForwardKinematics(model, data, qi)
            got = place @ np.append(data.oMf[tcp].translation, 1.0)
            assert np.abs(got[:3] - want).max() < 1e-9
        pin.forwardKinematics(model, data, q[0])
        for k in range(6):  # every joint axis is the calibrated one, in the capture frame
            frame = place @ data.oMi[k + 1].homogeneous
            axis = frame[:3, :3] @ sim.nominal.joints[k].axis
            assert np.linalg.norm(np.cross(axis, directions[k])) < 1e-9 and axis @ directions[k] > 0
            offset = frame[:3, 3] - points[k]
            assert np.linalg.norm(offset - (offset @ directions[k]) * directions[k]) < 1e-9


def test_link_frames_stay_where_the_nominal_puts_them_so_meshes_sit_on_their_links(ur5):
    sim, calibration, _ = ur5
    from calibrate.kinematics.geometry import rotation_angle

    nominal, structured = sim.nominal, calibrated_origins(calibration).chain()
    home = calibration.session.home
    for origin, reference in zip(structured.joints, nominal.joints):   # each link relative to the previous one
        assert np.linalg.norm(origin.origin[:3, 3] - reference.origin[:3, 3]) < 15e-3
        assert math.degrees(rotation_angle(origin.origin[:3, :3].T @ reference.origin[:3, :3])) < 2.0
    # today's DH-frame URDF puts its link frames elsewhere on the links (the issue saw 136 mm / 120 deg)
    dh = chain_from_dh(calibration.rows, tool_point=calibration.tool_point)
    frames_dh = calibration.base @ dh.link_poses(home)[0]
    frames_nominal = calibrated_origins(calibration).root @ nominal.link_poses(home)[0]
    offsets = [np.linalg.norm(a[:3, 3] - b[:3, 3]) for a, b in zip(frames_dh, frames_nominal)]
    assert max(offsets) > 0.1


def test_the_calibrated_urdf_loads_in_yourdfpy_and_passes_check_urdf(ur5):
    sim, calibration, paths = ur5
    robot = yourdfpy.URDF.load(str(paths["world"]), load_meshes=False, build_collision_scene_graph=False)
    assert robot.base_link == "world"
    q = sim.nominal.random_configurations(1, np.random.default_rng(8))[0]
    robot.update_cfg(dict(zip(UR5_JOINTS, q)))
    np.testing.assert_allclose(robot.get_transform("tcp", "world")[:3, 3], calibration.tool_positions(q[None])[0],
                               atol=1e-9)
    checker = shutil.which("check_urdf", path=os.pathsep.join([os.path.dirname(sys.executable), os.environ.get("PATH", "")]))
    if checker is None:
        pytest.skip("check_urdf (urdfdom, shipped with the pip stack) is not on PATH")
    for path in paths.values():
        result = subprocess.run([checker, str(path)], capture_output=True, text=True)
        assert result.returncode == 0 and "Successfully Parsed XML" in result.stdout, result.stderr


def test_a_perfect_robot_gets_the_nominal_origins_back(perfect_ur5):
    nominal = ET.parse(model_file(perfect_ur5.nominal)).getroot()
    written = ET.fromstring(robot_urdf_text(perfect_ur5, root="base"))
    for name in UR5_JOINTS:
        mine = next(j for j in written.findall("joint") if j.get("name") == name)
        theirs = next(j for j in nominal.findall("joint") if j.get("name") == name)
        np.testing.assert_allclose(_origin(mine), _origin(theirs), atol=1e-9)


# ---------------------------------------------------------------------------------------------
# exports

def _ur_yaml(text):
    """kinematics -> segment -> {x, y, z, roll, pitch, yaw} of the ur_description file (two levels, read by hand)."""
    segments, current = {}, None
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#") or line.strip() == "kinematics:":
            continue
        key, _, value = line.strip().partition(":")
        if line.startswith("    "):
            segments[current][key] = float(value)
        elif value.strip():
            segments[key] = value.strip()
        else:
            current = key
            segments[current] = {}
    return segments


UR5_DH = {"d1": 0.089159, "a2": -0.425, "a3": -0.39225, "d4": 0.10915, "d5": 0.09465, "d6": 0.0823}


def test_the_ur_kinematics_file_of_a_perfect_ur5_is_ur_descriptions_default(perfect_ur5):
    segments = _ur_yaml(ur_calibration_yaml(perfect_ur5))
    assert segments["hash"].startswith("calibrate_")
    p = UR5_DH
    expected = {"shoulder": _pose([0, 0, p["d1"]], [0, 0, 0]), "upper_arm": _pose([0, 0, 0], [math.pi / 2, 0, 0]),
                "forearm": _pose([p["a2"], 0, 0], [0, 0, 0]), "wrist_1": _pose([p["a3"], 0, p["d4"]], [0, 0, 0]),
                "wrist_2": _pose([0, -p["d5"], 0], [math.pi / 2, 0, 0]),
                "wrist_3": _pose([0, p["d6"], 0], [math.pi / 2, math.pi, math.pi])}  # as UR writes it (= roll -pi/2)
    for name, pose in expected.items():
        s = segments[name]
        np.testing.assert_allclose(_pose([s["x"], s["y"], s["z"]], [s["roll"], s["pitch"], s["yaw"]]), pose, atol=1e-9)


def test_the_ur_kinematics_file_moves_like_the_calibrated_ur5(ur5):
    sim, calibration, paths = ur5
    model, origins = ur_kinematics(calibration)
    assert model == "ur5"
    segments = _ur_yaml(ur_calibration_yaml(calibration))
    model_pin = pin.buildModelFromUrdf(str(paths["world"]))
    data = model_pin.createData()
    tool0 = model_pin.getFrameId("tool0")
    mount = calibrated_origins(calibration).root
    inertia = mount @ _pose([0, 0, 0], [0, 0, math.pi])  # base_link_inertia: base_link turned by pi about z
    for q in sim.nominal.random_configurations(50, np.random.default_rng(9)):
        pose = inertia.copy()
        for name, qi in zip(("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3"), q):
            s = segments[name]
            pose = pose @ _pose([s["x"], s["y"], s["z"]], [s["roll"], s["pitch"], s["yaw"]]) @ _pose([0, 0, 0], [0, 0, qi])
        pin.framesForwardKinematics(model_pin, data, q)
        # ur_description's wrist_3_link and the flange frame tool0 of the calibrated UR5 file share their origin
        assert np.abs(pose[:3, 3] - data.oMf[tool0].translation).max() < 1e-9


def test_joint_origins_csv_holds_what_robot_urdf_writes(ur5):
    _, calibration, paths = ur5
    rows = list(csv.DictReader(io.StringIO(export_texts(calibration)["joint_origins.csv"])))
    assert [r["joint"] for r in rows] == ["world_joint", *UR5_JOINTS, "tcp_joint"]
    written = {j.get("name"): j for j in ET.parse(paths["world"]).getroot().findall("joint")}
    for row in rows:
        pose = _pose([float(row[k]) for k in ("x_m", "y_m", "z_m")], [float(row[k]) for k in ("roll_rad", "pitch_rad", "yaw_rad")])
        np.testing.assert_allclose(pose, _origin(written[row["joint"]]), atol=1e-10)
        assert row["parent"] == written[row["joint"]].find("parent").get("link")
    assert rows[0]["difference_mm"] == "" and float(rows[2]["difference_mm"]) > 0  # the mount is not a deviation


def test_a_dh_nominal_keeps_the_dh_frame_urdf_and_gets_no_ur_file(tmp_path):
    sim, session = simulated(tmp_path / "session", "melfa_rv2a", seed=2, noise=0.0, frames=100)
    calibration = calibrate_arm(session, FAST, captures=sim.captures)
    assert ur_calibration_yaml(calibration) is None and set(export_texts(calibration)) == {"joint_origins.csv"}
    text = robot_urdf_text(calibration, root="base")
    assert text == urdf_text(calibration.chain(), calibration.base, name="melfa_rv2a_calibrated", root="base")
    links = [link.get("name") for link in ET.fromstring(text).findall("link")]
    assert links == ["base", "link1", "link2", "link3", "link4", "link5", "link6", "tcp"]
    world = [j.name for j in joint_origins(calibration, root="world")]
    assert world == ["base_joint", "j1", "j2", "j3", "j4", "j5", "j6", "tcp_joint"]


def test_the_terminal_summary_fits_long_joint_names_and_shows_standard_deviations(ur5):
    from calibrate.arm.outputs import summary_lines

    _, calibration, _ = ur5
    names = [f"{k + 1} {name}" for k, name in enumerate(UR5_JOINTS)]
    width = max(len(name) for name in names)
    for ascii in (False, True):
        lines = summary_lines(calibration, ascii=ascii)
        table = lines[1:8]  # the header and six joints: the values, each column's decimal points in one place
        assert all(len(line) <= 100 and line == line.rstrip() for line in table)
        assert [line.split()[0] for line in table[1:]] == [str(k + 1) for k in range(6)]
        points = {tuple(m.end(2) for m in re.finditer(r"(±|\+-)? (-?\d+)\.\d+", line) if not m.group(1))
                  for line in table[1:]}
        assert len(points) == 1 and len(next(iter(points))) == 5, table
        assert (" +- " if ascii else " ± ") in lines[2]
        changes = lines.index(next(line for line in lines if line.startswith("joint") and ("da mm" if ascii else "Δa mm")
                                   in line))
        table = lines[changes:changes + 7]   # the change from the nominal beside the joints' names
        assert [line[:width].rstrip() for line in table[1:]] == names and all(line[width:width + 2] == "  " for line in table)
        assert all(len(line) <= 100 and line == line.rstrip() for line in table)
        if ascii:
            assert all(line.isascii() for line in lines)


def test_written_origins_hold_no_rounding_noise_and_stay_exact(ur5, monkeypatch):
    """2.5e-18 rad in an rpy, -0.0: written as 0.0; every origin still the exact pose (to 1e-9 mm)."""
    import calibrate.arm.urdf as urdf
    from calibrate.io.urdf import origin_of

    _, calibration, paths = ur5
    noisy = []
    for root, path in paths.items():
        written = ET.parse(path).getroot()
        numbers = [(joint.get("name"), text) for joint in written.findall("joint") if joint.find("origin") is not None
                   for key in ("xyz", "rpy") for text in joint.find("origin").get(key).split()]
        assert numbers and not [(name, text) for name, text in numbers
                                if text.startswith("-0.0") and float(text) == 0 or 0 < abs(float(text)) < urdf.ORIGIN_NOISE]
        with monkeypatch.context() as patch:
            patch.setattr(urdf, "ORIGIN_NOISE", 0.0)    # nothing tidied: the origins as computed
            raw = ET.fromstring(robot_urdf_text(calibration, root=root).split("?>", 1)[-1])
        exact = {joint.get("name"): origin_of(joint) for joint in raw.findall("joint")}
        noisy += [text for joint in raw.findall("joint") if joint.find("origin") is not None for key in ("xyz", "rpy")
                  for text in joint.find("origin").get(key).split() if 0 < abs(float(text)) < 1e-13 or text == "-0.0"]
        for joint in written.findall("joint"):
            difference = origin_of(joint) - exact[joint.get("name")]
            assert np.abs(difference[:3, 3]).max() < 1e-12 and np.abs(difference[:3, :3]).max() < 1e-12   # 1e-9 mm
    assert noisy   # what was tidied: the computed origins do hold such noise
    assert urdf.tidy_origins('<origin xyz="0 -0.0 1e-20" rpy="2.5e-18 0.5 -1.5e-12"/>') == \
        '<origin xyz="0 0.0 0.0" rpy="0.0 0.5 -1.5e-12"/>'


def test_joint_origins_csv_differences_are_those_of_its_own_origin_columns(ur5):
    """difference_mm and difference_deg: the distance of the calibrated origin from the nominal one and the angle of
    the rotation between them (R_nominal^T R), recomputed here from the file's own x..yaw and nominal_x..yaw."""
    _, calibration, _ = ur5
    rows = list(csv.DictReader(io.StringIO(export_texts(calibration)["joint_origins.csv"])))
    judged = [row for row in rows if row["difference_deg"] != ""]
    assert len(judged) >= 6
    turned = []
    for row in judged:
        pose = _pose([float(row[k]) for k in ("x_m", "y_m", "z_m")],
                     [float(row[k]) for k in ("roll_rad", "pitch_rad", "yaw_rad")])
        nominal = _pose([float(row[f"nominal_{k}"]) for k in ("x_m", "y_m", "z_m")],
                        [float(row[f"nominal_{k}"]) for k in ("roll_rad", "pitch_rad", "yaw_rad")])
        cosine = np.clip((np.trace(nominal[:3, :3].T @ pose[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
        assert float(row["difference_deg"]) == pytest.approx(math.degrees(math.acos(cosine)), abs=1e-5), row["joint"]
        assert float(row["difference_mm"]) == pytest.approx(
            1e3 * np.linalg.norm(pose[:3, 3] - nominal[:3, 3]), abs=1e-5), row["joint"]
        turned.append(abs(np.trace(nominal[:3, :3]) - 3.0) > 0.1)
    assert any(turned)              # some nominal origins are turned (R_nominal R would differ from R_nominal^T R)
