"""A simulated arm session written as ROS bags: what a ROS cell records, with its truth.

Each sweep of a :class:`~calibrate.simulate.arm.SimulatedArm` becomes one bag: the joint states
(``sensor_msgs/JointState`` on ``/joint_states``, at ``joint_rate``, stamped at the instant they
describe) and every marker as a ``geometry_msgs/PointStamped`` on ``/mocap/<label>`` at the
simulation's frame rate, stamped ``latency`` later than the instant they show (a motion-capture
driver stamping on receipt). The marker samples are the session's own captures (the same noise as
its C3D files), so the two writings of one session differ only by the clocks. The joints follow the
simulator's sweep profile as a function of time (:func:`sweep_progress`, equal to
:func:`~calibrate.simulate.arm.sweep_profile` at the frames). The held-out poses, when the session has
them, become one bag of static poses: the arm dwells ``dwell`` s at each pose and moves between
them in ``move`` s (every joint at once, a cosine profile), the markers sampled with fresh noise.
Bags are ROS 1 (``.bag``) or ROS 2 (an MCAP bag folder, the capture its ``<name>_0.mcap`` file, as
``ros2 bag record`` names it). :func:`write_body_bags` writes a mocap rigid body on the last link instead
of the markers (a ``geometry_msgs/PoseStamped`` per frame), for a declaration of body-frame points.
"""

from __future__ import annotations

from dataclasses import replace

import json
import math
from pathlib import Path

import numpy as np

from ..io.files import atomic_directory
from ..io.session import session_toml_text
from .arm import SimulatedArm, _readings_in_units, dwell_frames, truth_dict

EPOCH = 1_767_225_600      #: s, the first sweep's first stamp (2026-01-01 UTC); each capture 1000 s later
BAG_NAME = "mocap"         #: the declaration the simulated session names ([bags.mocap])


def sweep_progress(options, frames) -> np.ndarray:
    """Progress 0..1 of a sweep at (fractional) frame indices ``frames``: the simulator's profile in continuous time
    (rest for the dwell, a cosine profile, rest again)."""
    count = dwell_frames(options)
    moving = options.frames - 2 * count
    u = np.clip((np.asarray(frames, dtype=float) - count) / max(moving - 1, 1), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(math.pi * u)


def _pose_path(poses: np.ndarray, dwell: float, move: float, times: np.ndarray) -> np.ndarray:
    """Readings (len(times), n) of a tour of ``poses``: dwell at each, cosine moves between them."""
    period = dwell + move
    k = np.clip(np.floor(times / period).astype(int), 0, len(poses) - 1)
    into = times - k * period
    u = np.clip((into - dwell) / move, 0.0, 1.0)
    s = (0.5 - 0.5 * np.cos(math.pi * u))[:, None]
    after = poses[np.minimum(k + 1, len(poses) - 1)]
    return poses[k] + (after - poses[k]) * s


class _Writer:
    """One bag, ROS 1 or ROS 2, written through rosbags."""

    def __init__(self, path: Path, ros: int):
        from ..io.bag import rosbags

        rosbags()        # the extra is installed (or one error naming it)
        from rosbags.rosbag1 import Writer as Writer1
        from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
        from rosbags.typesys import Stores, get_typestore

        self.ros = ros
        self.store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
        self.writer = Writer1(path) if ros == 1 else Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.types = self.store.types

    def header(self, ns: int):
        stamp = self.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        extra = {"seq": 0} if self.ros == 1 else {}
        return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id="world", **extra)

    def write(self, topic: str, message, ns: int) -> None:
        kind = message.__msgtype__
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, kind, typestore=self.store)
        data = self.store.serialize_ros1(message, kind) if self.ros == 1 else self.store.serialize_cdr(message, kind)
        self.writer.write(self.connections[topic], ns, data)

    def joint_state(self, ns: int, names, q) -> None:
        message = self.types["sensor_msgs/msg/JointState"](header=self.header(ns), name=list(names),
                                                            position=np.array(q, dtype=float),
                                                            velocity=np.zeros(0), effort=np.zeros(0))
        self.write("/joint_states", message, ns)

    def point(self, topic: str, ns: int, p) -> None:
        point = self.types["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))
        self.write(topic, self.types["geometry_msgs/msg/PointStamped"](header=self.header(ns), point=point), ns)

    def close(self) -> None:
        self.writer.close()


def _write_bag(path: Path, ros: int, start: int, names, joint_times, readings, frame_times, labels, positions) -> None:
    """Joint states at ``joint_times`` and the markers' frames at ``frame_times`` (s from ``start``, s since the
    epoch); NaN samples are not written (a marker unseen in a frame has no message)."""
    writer = _Writer(path, ros)
    try:
        events = [(start * 10**9 + int(round(t * 1e9)), 0, k) for k, t in enumerate(joint_times)]
        events += [(start * 10**9 + int(round(t * 1e9)), 1, k) for k, t in enumerate(frame_times)]
        for ns, what, k in sorted(events):
            if what == 0:
                writer.joint_state(ns, names, readings[k])
                continue
            for m, label in enumerate(labels):
                if np.isfinite(positions[k, m]).all():
                    writer.point(f"/mocap/{label}", ns, positions[k, m])
    finally:
        writer.close()
    _as_recorded(path, ros)


def _capture_name(stem: str, ros: int) -> tuple[str, str]:
    """(what is written, the capture session.toml names): ``stem.bag``, or a ROS 2 folder and its MCAP file (named
    as ``ros2 bag record`` names it)."""
    return (f"{stem}.bag", f"{stem}.bag") if ros == 1 else (stem, f"{stem}/{stem}_0.mcap")


def _as_recorded(target: Path, ros: int) -> Path:
    """The file of a bag just written at ``target``: a ROS 2 bag's MCAP file renamed ``<stem>_0.mcap`` (and its
    metadata.yaml told), as ``ros2 bag record`` writes it."""
    if ros == 1:
        return target
    stem = target.name
    (target / f"{stem}.mcap").rename(target / f"{stem}_0.mcap")
    metadata = target / "metadata.yaml"
    metadata.write_text(metadata.read_text(encoding="utf-8").replace(f"{stem}.mcap", f"{stem}_0.mcap"), encoding="utf-8")
    return target / f"{stem}_0.mcap"


def write_bag_session(sim: SimulatedArm, directory, rng: np.random.Generator, *, ros: int = 2, latency: float = 0.015,
                      joint_rate: float = 100.0, dwell: float = 1.0, move: float = 1.5,
                      latency_ms: float | str = "estimate", comment: str = "") -> Path:
    """Write ``sim`` as a session of ROS bags into ``directory`` (atomically): session.toml, the bags, truth.json.

    Parameters
    ----------
    sim : SimulatedArm
        Its sweeps' frames are the marker frames (their rate the markers' rate).
    rng : numpy.random.Generator
        The noise of the static poses' marker samples (the sweeps reuse the captures' own).
    ros : int
        1 (``.bag``) or 2 (MCAP).
    latency : float
        s, how much later the markers are stamped than the instant they show.
    joint_rate : float
        Hz of the joint states.
    dwell, move : float
        s, each static pose's rest and the move to the next.
    latency_ms : float or "estimate"
        What the session declares.
    """
    if ros not in (1, 2):
        raise ValueError(f"ros: expected 1 or 2, found {ros!r}")
    directory, chain, options = Path(directory), sim.nominal, sim.options
    labels = tuple(sim.marker_links)
    names = chain.joint_names
    sweeps = []
    with atomic_directory(directory) as staging:
        for i in range(chain.n_joints):
            written, named = _capture_name(f"joint{i + 1}", ros)
            start = EPOCH + 1000 * i
            # as sim.sweep_readings moves the arm: a plan's own frames and start per sweep
            own = replace(options, frames=int(options.sweep_frames[i])) if options.sweep_frames else options
            first = float(options.sweep_starts[i]) if options.sweep_starts else sim.home[i]
            duration = (own.frames - 1) / own.rate
            joint_times = np.arange(0.0, duration + 0.5 / joint_rate, 1.0 / joint_rate)
            q = np.tile(sim.home, (joint_times.size, 1))
            q[:, i] = first + (sim.sweep_ends[i] - first) * sweep_progress(own, joint_times * own.rate)
            positions = sim.captures[sim.sweep_file(i)].positions
            frame_times = np.arange(own.frames) / own.rate + latency
            _write_bag(staging / written, ros, start, names, joint_times, q, frame_times, labels, positions)
            sweeps.append({"joint": i + 1, "capture": named, "bag": BAG_NAME})
        validation = None
        if sim.validation_poses is not None:
            written, named = _capture_name("validation", ros)
            poses = np.asarray(sim.validation_poses)
            total = len(poses) * (dwell + move) - move
            joint_times = np.arange(0.0, total + 0.5 / joint_rate, 1.0 / joint_rate)
            frames = np.arange(0.0, total, 1.0 / options.rate)
            true = sim.true_marker_positions(_pose_path(poses, dwell, move, frames))
            seen = np.stack([true[label] for label in labels], axis=1)
            seen = seen + rng.normal(0.0, options.noise, seen.shape)
            _write_bag(staging / written, ros, EPOCH + 1000 * chain.n_joints, names, joint_times,
                       _pose_path(poses, dwell, move, joint_times), frames + latency, labels, seen)
            validation = {"capture": named, "bag": BAG_NAME}
        declaration = {"joint_states": "/joint_states", "latency_ms": latency_ms,
                       "markers": {label: f"/mocap/{label}" for label in labels}}
        text = session_toml_text(robot=sim.robot, home=_readings_in_units(chain, sim.home), sweeps=sweeps,
                                 tcp_marker="TCP" if "TCP" in sim.marker_links else None, validation=validation,
                                 comment=comment, bags={BAG_NAME: declaration})
        (staging / "session.toml").write_text(text, encoding="utf-8")
        truth = truth_dict(sim)
        truth["latency_s"] = latency
        truth["joint_rate_hz"], truth["marker_rate_hz"] = joint_rate, options.rate
        (staging / "truth.json").write_text(json.dumps(truth, indent=1) + "\n", encoding="utf-8")
    return directory / "session.toml"



def _small_rotation(rng: np.random.Generator, sigma: float) -> np.ndarray:
    """A rotation by a rotation vector drawn N(0, sigma^2) per component (rad)."""
    from ..kinematics.geometry import rotation_about

    vector = rng.normal(0.0, sigma, 3)
    angle = float(np.linalg.norm(vector))
    return np.eye(3) if angle == 0.0 else rotation_about(vector / angle, angle)


def _quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """x, y, z, w of a rotation matrix (w >= 0)."""
    w = math.sqrt(max(0.0, 1.0 + np.trace(rotation))) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + rotation[0, 0] - rotation[1, 1] - rotation[2, 2])) / 2.0,
                      rotation[2, 1] - rotation[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - rotation[0, 0] + rotation[1, 1] - rotation[2, 2])) / 2.0,
                      rotation[0, 2] - rotation[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - rotation[0, 0] - rotation[1, 1] + rotation[2, 2])) / 2.0,
                      rotation[1, 0] - rotation[0, 1])
    return x, y, z, w


def _write_body_bag(path: Path, ros: int, start: int, joint_states: str, names, joint_times, readings, topic: str,
                    frame_times, poses) -> None:
    writer = _Writer(path, ros)
    types = writer.types
    try:
        events = sorted([(start * 10**9 + int(round(t * 1e9)), 0, k) for k, t in enumerate(joint_times)]
                        + [(start * 10**9 + int(round(t * 1e9)), 1, k) for k, t in enumerate(frame_times)])
        for ns, what, k in events:
            if what == 0:
                message = types["sensor_msgs/msg/JointState"](header=writer.header(ns), name=list(names),
                                                              position=np.array(readings[k], dtype=float),
                                                              velocity=np.zeros(0), effort=np.zeros(0))
                writer.write(joint_states, message, ns)
                continue
            x, y, z, w = _quaternion(poses[k, :3, :3])
            pose = types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=float(poses[k, 0, 3]), y=float(poses[k, 1, 3]),
                                                         z=float(poses[k, 2, 3])),
                orientation=types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))
            writer.write(topic, types["geometry_msgs/msg/PoseStamped"](header=writer.header(ns), pose=pose), ns)
    finally:
        writer.close()


def write_body_bags(sim: SimulatedArm, directory, rng: np.random.Generator, *, topic: str, tool_point, ros: int = 2,
                    latency: float = 0.015, joint_rate: float = 100.0, dwell: float = 1.0, move: float = 1.5,
                    joint_states: str = "/joint_states", joint_order=None, body_noise: float = 0.05) -> dict[str, Path]:
    """Bags of a mocap rigid body on the last link (a ``geometry_msgs/PoseStamped`` on ``topic`` per frame) beside the
    joint states, one per sweep and one of the held-out poses, into the existing ``directory``.

    The body's frame is the last link's moved so that ``tool_point`` (body frame, m) is the true tool point: a
    declaration naming that point as its tool marker describes the simulated robot. The pose's position gets
    Gaussian noise of the simulation's marker noise per coordinate, its orientation a rotation of that noise over
    ``body_noise`` (m, the body's size) per axis. Joint states name ``joint_order`` (default the robot's, in its
    order). Files as ``ros2 bag record`` names them: ``joint<k>/joint<k>_0.mcap``, ``validation/validation_0.mcap``
    (ROS 1: ``joint<k>.bag``). Returns name -> the file written.
    """
    directory, chain, options = Path(directory), sim.nominal, sim.options
    order = list(joint_order or chain.joint_names)
    columns = [chain.joint_names.index(name) for name in order]
    link2body = np.eye(4)
    link2body[:3, 3] = sim.true_chain.tool[:3, 3] - np.asarray(tool_point, dtype=float)
    sigma_rotation = options.noise / body_noise

    def body_poses(q):
        poses = sim.base @ sim.true_chain.link_poses(q)[:, -1] @ link2body
        for pose in poses:
            pose[:3, :3] = pose[:3, :3] @ _small_rotation(rng, sigma_rotation)
            pose[:3, 3] += rng.normal(0.0, options.noise, 3)
        return poses

    written = {}
    plans = []
    for i in range(chain.n_joints):
        duration = (options.frames - 1) / options.rate
        joint_times = np.arange(0.0, duration + 0.5 / joint_rate, 1.0 / joint_rate)
        frames = np.arange(options.frames) / options.rate

        def path_of(t, i=i):
            q = np.tile(sim.home, (np.size(t), 1))
            q[:, i] = sim.home[i] + (sim.sweep_ends[i] - sim.home[i]) * sweep_progress(options, np.asarray(t) * options.rate)
            return q

        plans.append((f"joint{i + 1}", joint_times, frames, path_of))
    if sim.validation_poses is not None:
        poses = np.asarray(sim.validation_poses)
        total = len(poses) * (dwell + move) - move
        plans.append(("validation", np.arange(0.0, total + 0.5 / joint_rate, 1.0 / joint_rate),
                      np.arange(0.0, total, 1.0 / options.rate), lambda t: _pose_path(poses, dwell, move, t)))
    for k, (stem, joint_times, frames, path_of) in enumerate(plans):
        target = directory / (f"{stem}.bag" if ros == 1 else stem)
        _write_body_bag(target, ros, EPOCH + 1000 * k, joint_states, order, joint_times, path_of(joint_times)[:, columns],
                        topic, frames + latency, body_poses(path_of(frames)))
        written[stem] = _as_recorded(target, ros)
    return written
