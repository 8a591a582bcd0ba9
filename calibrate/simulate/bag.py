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
Bags are ROS 1 (``.bag``) or ROS 2 (an MCAP bag folder, the capture its ``.mcap`` file).
"""

from __future__ import annotations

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
                                                            position=np.asarray(q, dtype=float),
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


def _capture_name(stem: str, ros: int) -> tuple[str, str]:
    """(what is written, the capture session.toml names): ``stem.bag``, or a ROS 2 folder and its MCAP file."""
    return (f"{stem}.bag", f"{stem}.bag") if ros == 1 else (stem, f"{stem}/{stem}.mcap")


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
            duration = (options.frames - 1) / options.rate
            joint_times = np.arange(0.0, duration + 0.5 / joint_rate, 1.0 / joint_rate)
            q = np.tile(sim.home, (joint_times.size, 1))
            q[:, i] = sim.home[i] + (sim.sweep_ends[i] - sim.home[i]) * sweep_progress(options, joint_times * options.rate)
            positions = sim.captures[sim.sweep_file(i)].positions
            frame_times = np.arange(options.frames) / options.rate + latency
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

