"""ROS bags as captures: what a [bags.<name>] declaration reads from ROS 1 and ROS 2 bags, and what it refuses.

The bags are written here with rosbags' own writers (not the simulator's), holding signals known in
closed form: a joint ramping at constant speed (which linear interpolation reproduces exactly), markers
as points, a rigid body's pose with a body-frame point, a transform's origin and a MarkerArray's
labelled points.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.errors import CaptureFormatError, SessionError
from calibrate.io.bag_layout import BagSource, bag_layout_from_toml
from calibrate.io.reader import read_capture

pytest.importorskip("rosbags", reason="the optional extra 'ros' (rosbags) is not installed")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

EPOCH = 1_700_000_000
NAMES = ("a", "b")


def _default(store, name):
    """A message of type ``name`` with every field zero or empty (the nodetypes of rosbags' field definitions)."""
    fields = {}
    for field, (node, detail) in store.fielddefs[name][1]:
        if node == 2:                                           # a nested message
            fields[field] = _default(store, detail)
        elif node == 1:                                         # a base type
            fields[field] = "" if detail[0] == "string" else False if detail[0] == "bool" else 0
        elif node == 3:                                         # a fixed array
            fields[field] = np.zeros(detail[1])
        else:                                                   # a sequence
            inner = detail[0]
            fields[field] = np.zeros(0) if inner[0] == 1 and inner[1][0] != "string" else []
    return store.types[name](**fields)


class _Bag:
    def __init__(self, path, ros):
        self.ros, self.store = ros, get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
        self.writer = Writer1(path) if ros == 1 else Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}

    def message(self, kind, /, **fields):
        message = _default(self.store, kind)
        for key, value in fields.items():
            setattr(message, key, value)
        return message

    def header(self, t):
        ns = EPOCH * 10**9 + int(round(t * 1e9))
        return self.message("std_msgs/msg/Header", stamp=self.message("builtin_interfaces/msg/Time", sec=ns // 10**9,
                                                                       nanosec=ns % 10**9), frame_id="world")

    def write(self, topic, message, t):
        kind = message.__msgtype__
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, kind, typestore=self.store)
        data = self.store.serialize_ros1(message, kind) if self.ros == 1 else self.store.serialize_cdr(message, kind)
        self.writer.write(self.connections[topic], EPOCH * 10**9 + int(round(t * 1e9)), data)

    def point(self, p):
        return self.message("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def close(self):
        self.writer.close()


def _ramp(t):
    return np.column_stack([0.5 * t, np.full(np.shape(t), 0.2)])       # joint a at 0.5 rad/s, joint b still


def _tracks(s):
    """Positions (m) of the four markers at frame stamps ``s``: closed-form functions of time."""
    origin = np.column_stack([0.1 + 0.2 * s, 0.3 * np.sin(s), 0.5 + 0 * s])
    theta = 0.7 * s
    body = origin + np.column_stack([0.1 * np.cos(theta), 0.1 * np.sin(theta), 0 * s])   # point (0.1, 0, 0) of the body
    return {"P": origin + [0.0, 0.0, 0.2], "B": body, "T": origin - [0.0, 0.1, 0.0], "M": origin + [0.05, 0.0, 0.0]}


def _write(path, ros, *, joint_names=("x", "b", "a"), duration=2.0, latency=0.01, joints=_ramp, gripper=False):
    """A bag of joint states at 100 Hz (names in ``joint_names``, positions by name) and markers at 120 Hz stamped
    ``latency`` later; returns the marker frame stamps (s from the epoch). ``gripper``: a second publisher on
    /joint_states, 5 ms after each, naming only its own joint (a gripper's driver)."""
    bag = _Bag(path, ros)
    for t in np.arange(0.0, duration + 1e-9, 0.01):
        q = dict(zip(NAMES, joints(np.array([t]))[0]))
        bag.write("/joint_states", bag.message("sensor_msgs/msg/JointState", header=bag.header(t), name=list(joint_names),
                                               position=np.array([q.get(n, 9.0) for n in joint_names])), t)
        if gripper:
            bag.write("/joint_states", bag.message("sensor_msgs/msg/JointState", header=bag.header(t + 0.005),
                                                   name=["finger"], position=np.array([0.04])), t + 0.005)
    frames = np.arange(0.0, duration, 1 / 120) + latency
    tracks = _tracks(frames)
    for k, s in enumerate(frames):
        bag.write("/mocap/P", bag.message("geometry_msgs/msg/PointStamped", header=bag.header(s),
                                          point=bag.point(tracks["P"][k])), s)
        origin = tracks["P"][k] - [0.0, 0.0, 0.2]
        turn = 0.7 * s
        quaternion = bag.message("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(turn / 2), w=math.cos(turn / 2))
        pose = bag.message("geometry_msgs/msg/Pose", position=bag.point(origin), orientation=quaternion)
        bag.write("/body/pose", bag.message("geometry_msgs/msg/PoseStamped", header=bag.header(s), pose=pose), s)
        translation = bag.message("geometry_msgs/msg/Vector3", x=origin[0], y=origin[1] - 0.1, z=origin[2])
        transform = bag.message("geometry_msgs/msg/Transform", translation=translation, rotation=quaternion)
        bag.write("/tool/transform", bag.message("geometry_msgs/msg/TransformStamped", header=bag.header(s),
                                                 child_frame_id="tool", transform=transform), s)
        markers = [bag.message("visualization_msgs/msg/Marker", header=bag.header(s), ns=ns, id=i,
                               pose=bag.message("geometry_msgs/msg/Pose", position=bag.point(p),
                                                orientation=bag.message("geometry_msgs/msg/Quaternion", w=1.0)))
                   for ns, i, p in (("other", 1, [9.0, 9.0, 9.0]), ("labelled", 7, tracks["M"][k]))]
        bag.write("/markers", bag.message("visualization_msgs/msg/MarkerArray", markers=markers), s)
    bag.close()
    return frames


DECLARATION = {"joint_states": "/joint_states", "joints": ["a", "b"], "latency_ms": 10.0,
               "markers": {"P": "/mocap/P", "B": {"topic": "/body/pose", "point": [100.0, 0.0, 0.0]},
                           "T": "/tool/transform", "M": {"topic": "/markers", "id": 7, "ns": "labelled"}},
               "length_unit": "mm"}


def _layout(**keys):
    return bag_layout_from_toml("cell", {**DECLARATION, **keys}, where="session.toml: bags.cell",
                                kinds=("revolute", "revolute"), joint_names=("j1", "j2"), joint_units="deg",
                                error=SessionError)


def _file(tmp_path, ros, name="sweep"):
    return tmp_path / f"{name}.bag" if ros == 1 else tmp_path / name


def _capture_file(path, ros):
    return path if ros == 1 else path / f"{path.name}.mcap"


@pytest.mark.parametrize("ros", [1, 2])
def test_read_bag_sweep_points_poses_transforms_and_marker_arrays_exactly(tmp_path, ros):
    path = _file(tmp_path, ros)
    frames = _write(path, ros)
    capture = read_capture(BagSource(path=_capture_file(path, ros), layout=_layout()))
    assert capture.labels == ("P", "B", "T", "M")
    assert capture.n_frames == frames.size and capture.rate == pytest.approx(120.0, rel=1e-6)
    truth = _tracks(frames)
    for label in capture.labels:
        assert np.allclose(capture.marker(label), truth[label], atol=1e-9), label
    assert np.allclose(capture.analog("q1").samples, 0.5 * (frames - 0.01), atol=1e-9)   # the readings 10 ms earlier
    assert np.allclose(capture.analog("q2").samples, 0.2, atol=1e-12) and capture.analog("q1").unit == "rad"


@pytest.mark.parametrize("ros", [1, 2])
def test_read_bag_stops_are_medians_over_the_still_windows(tmp_path, ros):
    def dwell_and_move(t):      # still 0-1 s at 0, moves to 1 rad by 1.5 s, still until 3 s
        u = np.clip((t - 1.0) / 0.5, 0.0, 1.0)
        return np.column_stack([0.5 - 0.5 * np.cos(math.pi * u), np.full(np.shape(t), 0.2)])

    path = _file(tmp_path, ros)
    _write(path, ros, duration=3.0, joints=dwell_and_move)
    capture = read_capture(BagSource(path=_capture_file(path, ros), layout=_layout(still_s=0.5), stops=True))
    assert capture.stops and capture.n_frames == 2
    assert np.allclose(capture.analog("q1").samples, [0.0, 1.0], atol=1e-12)
    assert capture.spread.shape == (2, 4, 3) and np.all(capture.spread[:, 0, 0] > 0)
    assert any("2 stops" in w for w in capture.warnings)


def _refused(tmp_path, ros=1, **keys):
    path = _file(tmp_path, ros)
    if not path.exists():
        _write(path, ros, duration=0.5)
    with pytest.raises(CaptureFormatError) as caught:
        read_capture(BagSource(path=_capture_file(path, ros), layout=_layout(**keys), stops=keys.pop("stops", False)))
    message = str(caught.value)
    assert "\n" not in message and _capture_file(path, ros).name in message
    return message


def test_read_bag_refuses_a_missing_topic_naming_it(tmp_path):
    assert "topic /js: not in the bag" in _refused(tmp_path, joint_states="/js")
    assert "topic /gone: not in the bag" in _refused(tmp_path, markers={"P": "/gone"})


def test_read_bag_refuses_a_joint_name_the_joint_states_do_not_give(tmp_path):
    message = _refused(tmp_path, joints=["a", "elbow"])
    assert "topic /joint_states: no joint 'elbow'" in message and "x, b, a" in message


def test_read_bag_refuses_a_topic_of_the_wrong_type_and_a_point_without_orientation(tmp_path):
    assert "expected sensor_msgs/msg/JointState" in _refused(tmp_path, joint_states="/mocap/P")
    assert "no orientation" in _refused(tmp_path, markers={"P": {"topic": "/mocap/P", "point": [1.0, 0.0, 0.0]}})
    assert "no marker with id 3" in _refused(tmp_path, markers={"M": {"topic": "/markers", "id": 3}})


def test_read_bag_stops_refused_without_a_still_window(tmp_path):
    path = tmp_path / "moving.bag"
    _write(path, 1, duration=0.5)                                   # joint a ramps the whole time
    with pytest.raises(CaptureFormatError, match=r"moving\.bag: topic /joint_states: no still window"):
        read_capture(BagSource(path=path, layout=_layout(), stops=True))


@pytest.mark.parametrize("ros", [1, 2])
def test_read_bag_refuses_a_corrupt_or_truncated_bag_in_one_line(tmp_path, ros):
    path = _file(tmp_path, ros)
    _write(path, ros)
    good = _capture_file(path, ros)
    data = good.read_bytes()
    for name, content in (("cut", data[:len(data) // 2]), ("noise", bytes(np.random.default_rng(0).integers(0, 256, 4000,
                                                                                                             dtype=np.uint8)))):
        bad = tmp_path / f"{name}{good.suffix}"
        bad.write_bytes(content)
        with pytest.raises(CaptureFormatError) as caught:
            read_capture(BagSource(path=bad, layout=_layout()))
        assert str(caught.value).startswith(str(bad)) and "\n" not in str(caught.value)


def test_a_bag_without_the_extra_is_one_error_naming_it(tmp_path, monkeypatch):
    path = tmp_path / "sweep.bag"
    _write(path, 1, duration=0.2)
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)         # import rosbags.highlevel now fails
    import calibrate.io.bag as bag

    bag._CACHE.clear()
    with pytest.raises(CaptureFormatError, match=r"optional extra 'ros'.*pip install 'mocap-calibrate\[ros\]'"):
        read_capture(BagSource(path=path, layout=_layout()))


def test_bag_declarations_refused_with_the_key(tmp_path):
    for keys, text in (({"joints": ["a"]}, "joints: expected 2 different names"),
                       ({"latency_ms": "late"}, "latency_ms: expected"),
                       ({"latency_bracket_ms": [10, -10]}, "latency_bracket_ms: expected lowest < highest"),
                       ({"markers": {}}, "markers: expected a table"),
                       ({"markers": {"P": {"topic": "/p", "point": [1, 2]}}}, "point: expected [x, y, z]"),
                       ({"markers": {"P": {"topic": "/p", "id": 1, "point": [1, 2, 3]}}}, "not both"),
                       ({"still_s": 0}, "still_s: expected"), ({"rate": 3}, "rate: unknown key")):
        with pytest.raises(SessionError) as caught:
            _layout(**keys)
        assert str(caught.value).startswith("session.toml: bags.cell") and text in str(caught.value), (keys, caught.value)
    assert _layout(latency_ms="estimate").latency is None
    assert _layout(still_speed=2.0).still_speed == pytest.approx((math.radians(2.0),) * 2)


def test_a_bag_given_by_its_path_alone_is_refused(tmp_path):
    path = tmp_path / "sweep.bag"
    path.write_bytes(b"")
    with pytest.raises(CaptureFormatError, match=r"read through its declaration \(\[bags.<name>\]"):
        read_capture(path)


@pytest.mark.parametrize("ros", [1, 2])
def test_inspect_lists_topics_rates_and_drafts_a_declaration(tmp_path, ros):
    import tomllib

    from cli import main

    path = _file(tmp_path, ros)
    _write(path, ros)
    result = CliRunner().invoke(main, ["inspect", str(_capture_file(path, ros))])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert f"ROS {ros} bag, 5 topics" in lines[1]
    row = next(line.split() for line in lines if line.strip().startswith("/joint_states"))
    assert row[1:] == ["sensor_msgs/msg/JointState", "201", "100.0"]
    row = next(line.split() for line in lines if line.strip().startswith("/mocap/P"))
    assert row[1:] == ["geometry_msgs/msg/PointStamped", "240", "120.0"]
    draft = tomllib.loads("\n".join(line[4:] for line in lines[lines.index(next(x for x in lines if "[bags." in x)):]))
    (name, declaration), = draft["bags"].items()
    assert declaration["joints"] == ["x", "b", "a"] and declaration["latency_ms"] == "estimate"
    assert declaration["markers"] == {"P": "/mocap/P", "body": "/body/pose", "tool": "/tool/transform",
                                      "other": {"topic": "/markers", "id": 1, "ns": "other"},
                                      "labelled": {"topic": "/markers", "id": 7, "ns": "labelled"}}
    layout = bag_layout_from_toml(name, {**declaration, "joints": ["a", "b"]}, where="draft", kinds=("revolute",) * 2,
                                  joint_names=("j1", "j2"), joint_units="deg", error=SessionError)
    assert len(layout.markers) == 5                      # the draft is a declaration the session reads
    import json

    import jsonschema

    from calibrate.io.schemas import json_schema

    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 50)
    printed = CliRunner().invoke(main, ["inspect", "--json", str(_capture_file(path, ros)), str(bad)])
    document = json.loads(printed.stdout)
    jsonschema.validate(document, json_schema("inspect"))
    assert document["files"][0]["ros"] == ros and "error" in document["files"][1] and printed.exit_code == 1
    refused = CliRunner().invoke(main, ["inspect", str(bad)])
    assert refused.exit_code == 1 and "Traceback" not in refused.output
    assert len(refused.stderr.strip().splitlines()) == 1 and str(bad) in refused.stderr


@pytest.mark.parametrize("ros", [1, 2])
def test_a_second_publisher_on_the_joint_states_topic_is_left_out_and_said(tmp_path, ros):
    """An arm driver and a gripper driver both on /joint_states (a real cell): the gripper's messages name none of
    the arm's joints and are left out with a note; the arm's readings are read as without them (before: refused,
    "no joint 'a' in its messages", although every other message held it)."""
    path = _file(tmp_path, ros)
    frames = _write(path, ros, gripper=True)
    capture = read_capture(BagSource(path=_capture_file(path, ros), layout=_layout()))
    assert np.allclose(capture.analog("q1").samples, 0.5 * (frames - 0.01), atol=1e-9)
    assert any("name none of the arm's joints" in w for w in capture.warnings), capture.warnings


def test_two_markers_on_one_topic_are_refused_as_two_markers_on_one_column(tmp_path):
    """Two labels read from one source (a point topic, one body point, one id of a MarkerArray) would coincide,
    as two markers on one table column would: refused naming both, where a second body point or id is fine."""
    for markers, text in (({"P": "/mocap/P", "Q": "/mocap/P"}, "markers: Q: topic /mocap/P is declared twice: "
                                                                "marker 'P' and marker 'Q'"),
                          ({"P": {"topic": "/b", "point": [1, 0, 0]}, "Q": {"topic": "/b", "point": [1.0, 0, 0]}},
                           "markers: Q: one body point on topic /b is declared twice"),
                          ({"P": {"topic": "/m", "id": 7}, "Q": {"topic": "/m", "id": 7}},
                           "markers: Q: id 7 on topic /m is declared twice"),
                          ({"P": {"topic": "/m", "id": 7, "ns": "a"}, "Q": {"topic": "/m", "id": 7, "ns": "a"}},
                           "markers: Q: id 7 (ns 'a') on topic /m is declared twice")):
        with pytest.raises(SessionError) as caught:
            _layout(markers=markers)
        assert str(caught.value).startswith("session.toml: bags.cell: ") and text in str(caught.value), caught.value
        assert "expected each marker on a topic, body point or id of its own" in str(caught.value)
    layout = _layout(markers={"P": {"topic": "/b", "point": [1, 0, 0]}, "Q": {"topic": "/b", "point": [0, 1, 0]},
                              "R": {"topic": "/m", "id": 7, "ns": "a"}, "S": {"topic": "/m", "id": 7, "ns": "b"}})
    assert [m.label for m in layout.markers] == ["P", "Q", "R", "S"]
