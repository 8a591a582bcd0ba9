"""Reading a ROS bag (ROS 1 ``.bag``, ROS 2 ``.mcap`` / ``.db3``) as a :class:`~calibrate.io.capture.Capture`.

The bag is read with ``rosbags`` (pure Python, no ROS installation), an optional extra imported only
here and only when a bag is read: without it one error names the extra. Every time is a message's
header stamp (a topic whose stamps are all zero falls back to the time it was logged, with a warning).
A sweep's capture has one frame per marker frame (the union of the marker topics' stamps, snapped to
their median frame interval; a marker missing in a frame is NaN), its readings interpolated at each
frame's stamp minus the latency (:mod:`.bag_time`), the frames beyond the joint states trimmed. A capture
of static poses has one frame per stop: each window where every joint is still for at least
``still_s``, the median of the readings over it and of each marker over the frames it shows, the
markers' robust spread per coordinate kept in ``Capture.spread``.
"""

from __future__ import annotations

import threading
import warnings
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..errors import CaptureFormatError
from ..paths import file_problem
from .bag_layout import BAG_SUFFIXES, BagSource
from .bag_time import estimate_latency, readings_at, robust_spread, still_windows
from .capture import AnalogChannel, Capture

EXTRA = "pip install 'mocap-calibrate[ros]'"  #: how the optional extra that reads bags is installed
JOINT_STATE = "sensor_msgs/msg/JointState"
POINT, POSE, TRANSFORM, ARRAY = ("geometry_msgs/msg/PointStamped", "geometry_msgs/msg/PoseStamped",
                                 "geometry_msgs/msg/TransformStamped", "visualization_msgs/msg/MarkerArray")
MARKER_TYPES = (POINT, POSE, TRANSFORM, ARRAY)
STOP_RATE = 1.0        #: the nominal rate of a capture of stops, Hz
MIN_STOP_FRAMES = 3    #: a marker seen in fewer frames of a still window is missing at that stop
#: most messages read from one bag's declared topics (a sweep of 20 marker topics at 120 Hz for 2.3 hours)
MESSAGE_LIMIT = 20_000_000


def rosbags():
    """The ``rosbags`` modules this reader uses: ``(AnyReader, typestore of ROS 1, typestore of ROS 2)``.

    Raises
    ------
    CaptureFormatError
        ``rosbags`` is not installed: the message names the extra that installs it.
    """
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise CaptureFormatError(f"reading a ROS bag needs the optional extra 'ros' (the rosbags library): {EXTRA}") from None
    return AnyReader, get_typestore(Stores.ROS1_NOETIC), get_typestore(Stores.ROS2_HUMBLE)


def _cut(text: str, size: int = 80) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= size else text[:size - 3] + "..."


def open_bag(path: Path):
    """An opened ``AnyReader`` of the bag at ``path`` (close it: it is a context manager)."""
    try:
        AnyReader, ros1, ros2 = rosbags()
    except CaptureFormatError as exc:
        raise CaptureFormatError(f"{path}: {exc}") from None
    if path.suffix.lower() not in BAG_SUFFIXES:
        raise CaptureFormatError(f"{path}: expected a ROS bag ({', '.join(BAG_SUFFIXES)}), found '{path.suffix}'")
    problem = file_problem(path)
    if problem:                     # a FIFO would hang the reader, as a C3D file's would
        raise CaptureFormatError(f"{path}: {problem}; expected a ROS bag file")
    try:
        reader = AnyReader([path], default_typestore=ros1 if path.suffix.lower() == ".bag" else ros2)
        reader.open()
    except Exception as exc:        # rosbags raises its own, struct's, sqlite's, yaml's...: one line, no traceback
        raise CaptureFormatError(f"{path}: cannot be read as a ROS bag ({type(exc).__name__}: {_cut(exc)}); "
                                 "a corrupt or truncated file?") from None
    return reader


def _stamp(message) -> int:
    """A message's header stamp, ns (a MarkerArray's: its first marker's; 0 without a header)."""
    header = getattr(message, "header", None)
    if header is None and getattr(message, "markers", None):
        header = message.markers[0].header
    return 0 if header is None else int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _read_topics(reader, path: Path, topics) -> dict[str, tuple[str, list]]:
    """Topic -> (message type, [(header stamp ns, logged ns, message)] in log order), every topic in one pass."""
    connections = [c for c in reader.connections if c.topic in set(topics)]
    missing = [t for t in topics if not any(c.topic == t for c in connections)]
    if missing:
        have = sorted({c.topic for c in reader.connections})
        raise CaptureFormatError(f"{path}: topic {missing[0]}: not in the bag (its topics: {', '.join(have) or 'none'})")
    out = {c.topic: (c.msgtype, []) for c in connections}
    count = sum(c.msgcount for c in connections)
    if count > MESSAGE_LIMIT:
        raise CaptureFormatError(f"{path}: its declared topics hold {count:,} messages, beyond {MESSAGE_LIMIT:,}; "
                                 "expected one bag per sweep (split the recording)")
    topic = topics[0]
    try:
        for connection, logged, raw in reader.messages(connections=connections):
            topic = connection.topic
            message = reader.deserialize(raw, connection.msgtype)
            out[topic][1].append((_stamp(message), int(logged), message))
    except Exception as exc:        # the error's text may quote the message's bytes: its kind only
        raise CaptureFormatError(f"{path}: topic {topic}: a message cannot be read ({type(exc).__name__}); a corrupt or "
                                 "truncated bag?") from None
    for topic, (_, messages) in out.items():
        if not messages:
            raise CaptureFormatError(f"{path}: topic {topic}: no messages")
    return out


def _times(messages, notes: list, path: Path, topic: str) -> list[int]:
    stamps = [s for s, _, _ in messages]
    if not any(stamps):
        notes.append(f"{path.name}: topic {topic}: header stamps are all zero; the times the messages were logged are used")
        return [logged for _, logged, _ in messages]
    return stamps


def _joint_states(topics: dict, source: BagSource, notes: list):
    layout, path = source.layout, source.path
    kind, messages = topics[layout.joint_states]
    if kind != JOINT_STATE:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: expected {JOINT_STATE}, found {kind}")
    times = _times(messages, notes, path, layout.joint_states)
    rows, stamps, others = [], [], 0
    for stamp, (_, _, message) in zip(times, messages):
        names = list(message.name)
        index = {name: k for k, name in enumerate(names)}
        missing = [name for name in layout.joints if name not in index]
        if missing:
            # another publisher on the topic (a gripper's driver) names none of the arm's joints: its messages are
            # not the arm's; a message naming some of them but not all is the declaration's mistake
            if len(missing) < len(layout.joints):
                raise CaptureFormatError(f"{path}: topic {layout.joint_states}: no joint '{missing[0]}' in a message "
                                         f"naming {_cut(', '.join(names), 120)}; expected every joint of the robot (or "
                                         "of joints = [...] in the bag's declaration) in each message that names one")
            others += 1
            last_names = names
            continue
        position = np.asarray(message.position, dtype=float)
        if position.size != len(names):
            raise CaptureFormatError(f"{path}: topic {layout.joint_states}: a message has {position.size} positions for "
                                     f"{len(names)} names")
        rows.append(position[[index[name] for name in layout.joints]])
        stamps.append(stamp)
    if not rows:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: no joint '{layout.joints[0]}' in its messages "
                                 f"(they name {_cut(', '.join(last_names), 120) or 'none'}); expected the robot's joint "
                                 "names, or joints = [...] in the bag's declaration naming them in the robot's order")
    if others:
        notes.append(f"{path.name}: topic {layout.joint_states}: {others} message(s) name none of the arm's joints "
                     "(another publisher on the topic) and are left out")
    order = np.argsort(stamps, kind="stable")
    stamps, readings = np.asarray(stamps, dtype=np.int64)[order], np.asarray(rows)[order]
    keep = np.concatenate([[True], np.diff(stamps) > 0])            # one reading per stamp
    if not np.isfinite(readings).all():
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: a position is not a finite number")
    if keep.sum() < 2:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: fewer than two joint states")
    return stamps[keep], readings[keep]


def _rotations(quaternions: np.ndarray) -> np.ndarray:
    """Rotation matrices (k, 3, 3) of quaternions (k, 4) as x, y, z, w (normalised here)."""
    x, y, z, w = (quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)).T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1)], axis=1)


def _xyz(v) -> tuple[float, float, float]:
    return v.x, v.y, v.z


def _samples(topic: str, kind: str, messages, stamps, markers, path: Path) -> dict[str, tuple]:
    """label -> (stamps ns (k,), positions (k, 3) m) of the markers declared on one topic."""
    stamps = np.asarray(stamps, dtype=np.int64)
    out = {}
    if kind == ARRAY:
        for marker in markers:
            if marker.point is not None:
                raise CaptureFormatError(f"{path}: topic {topic}: marker '{marker.label}' declares a body-frame point, "
                                         f"but the topic is {ARRAY}; expected an id (and ns) of one of its markers")
            found = [(stamp, _xyz(hit.pose.position)) for stamp, (_, _, message) in zip(stamps, messages)
                     for hit in [next((m for m in message.markers if (marker.id is None or m.id == marker.id)
                                       and (marker.ns is None or m.ns == marker.ns)), None)] if hit is not None]
            if not found:
                raise CaptureFormatError(f"{path}: topic {topic}: no marker with id {marker.id} / ns {marker.ns!r} in "
                                         f"any message (marker '{marker.label}')")
            out[marker.label] = (np.array([f[0] for f in found], dtype=np.int64), np.array([f[1] for f in found]))
        return out
    for marker in markers:
        if marker.id is not None or marker.ns is not None:
            raise CaptureFormatError(f"{path}: topic {topic}: marker '{marker.label}' declares an id/ns, but the topic "
                                     f"is {kind}; expected {ARRAY}")
    if kind == POINT:
        origins, rotations = np.array([_xyz(m.point) for _, _, m in messages]), None
    else:
        poses = [m.pose if kind == POSE else m.transform for _, _, m in messages]
        origins = np.array([_xyz(p.position if kind == POSE else p.translation) for p in poses])
        quaternions = np.array([(*_xyz(q), q.w) for q in (p.orientation if kind == POSE else p.rotation for p in poses)])
        valid = np.isfinite(quaternions).all(axis=1) & (np.abs(quaternions).sum(axis=1) > 0)
        rotations = np.full((len(poses), 3, 3), np.nan)
        rotations[valid] = _rotations(quaternions[valid])
    for marker in markers:
        if marker.point is None:
            out[marker.label] = (stamps, origins)
        elif rotations is None:
            raise CaptureFormatError(f"{path}: topic {topic}: marker '{marker.label}' declares a body-frame point, "
                                     f"but the topic is {POINT} (no orientation); expected {POSE} or {TRANSFORM}")
        else:
            out[marker.label] = (stamps, rotations @ np.asarray(marker.point) + origins)
    return out


def _marker_frames(topics: dict, source: BagSource, notes: list):
    """(frame stamps ns (n,), positions (n, m, 3), rate Hz) of the declared markers."""
    path, layout = source.path, source.layout
    by_topic: dict[str, list] = {}
    for marker in layout.markers:
        by_topic.setdefault(marker.topic, []).append(marker)
    samples = {}
    for topic, markers in by_topic.items():
        kind, messages = topics[topic]
        if kind not in MARKER_TYPES:
            raise CaptureFormatError(f"{path}: topic {topic}: expected one of {', '.join(MARKER_TYPES)}, found {kind}")
        samples.update(_samples(topic, kind, messages, _times(messages, notes, path, topic), markers, path))
    stamps = np.unique(np.concatenate([samples[m.label][0] for m in layout.markers]))
    if stamps.size < 2:
        raise CaptureFormatError(f"{path}: topic {layout.markers[0].topic}: fewer than two marker frames")
    interval = float(np.median(np.diff(stamps)))
    index = np.rint((stamps - stamps[0]) / interval).astype(np.int64)
    frames = int(index[-1]) + 1
    times = stamps[0] + np.rint(np.arange(frames) * interval).astype(np.int64)    # the grid where no stamp lands
    first = np.concatenate([[True], np.diff(index) > 0])
    times[index[first]] = stamps[first]
    positions = np.full((frames, len(layout.markers), 3), np.nan)
    for m, marker in enumerate(layout.markers):
        at, values = samples[marker.label]
        positions[index[np.searchsorted(stamps, at)], m] = values
    return times, positions, 1e9 / interval


def _analogs(readings: np.ndarray, kinds, rate: float) -> tuple[AnalogChannel, ...]:
    return tuple(AnalogChannel(name=f"q{k + 1}", unit="rad" if kind == "revolute" else "m", rate=rate,
                               samples=readings[:, k].copy(), label=f"q{k + 1}") for k, kind in enumerate(kinds))


_CACHE: OrderedDict = OrderedDict()
_CACHE_LOCK = threading.Lock()
CACHE_SIZE = 64   #: recordings and captures of bags kept (a session reads each when loaded and again when calibrated)


def _cached(key, make):
    with _CACHE_LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    value = make()
    with _CACHE_LOCK:
        _CACHE[key] = value
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return value


def _file_key(path: Path):
    try:
        status = path.stat()
    except OSError as exc:
        raise CaptureFormatError(f"{path}: cannot be read ({exc.strerror})") from None
    return str(path.resolve()), status.st_mtime_ns, status.st_size


def _recording(path: Path, layout) -> tuple:
    """(notes, joint stamps s, readings, frame stamps s, positions, rate) of one bag, times from its first joint state."""
    def read():
        notes: list[str] = []
        source = BagSource(path=path, layout=layout)
        reader = open_bag(path)
        try:
            topics = _read_topics(reader, path, list(dict.fromkeys([layout.joint_states] + [m.topic for m in layout.markers])))
        finally:
            reader.close()
        stamps, readings = _joint_states(topics, source, notes)
        times, positions, rate = _marker_frames(topics, source, notes)
        return tuple(notes), (stamps - stamps[0]) * 1e-9, readings, (times - stamps[0]) * 1e-9, positions, rate

    return _cached(("recording", _file_key(path), layout), read)


def read_recording(path: Path, layout) -> None:
    """Read one bag of a declaration alone (kept for its sweep's read), so that a damaged one is named under its
    own sweep: a sweep's read also reads its peers, to estimate their shared latency."""
    _recording(Path(path), layout)


def _latency(source: BagSource, notes: list) -> float | None:
    """The declared latency, or the one estimated from this bag and its peers pooled (None: nothing to use)."""
    layout, path = source.layout, source.path
    if layout.latency is not None:
        return layout.latency
    paths = tuple(dict.fromkeys([path, *source.peers]))

    def estimate():
        segments = [_recording(p, layout)[1:5] for p in paths]
        segments = [(times, positions, stamps, readings) for stamps, readings, times, positions in segments]
        return estimate_latency(segments, bracket=layout.bracket, still_speed=layout.still_speed,
                                revolute=[kind == "revolute" for kind in layout.kinds])

    fit = _cached(("latency", layout, tuple(_file_key(p) for p in paths)), estimate)
    if fit is None:
        return None
    if fit.at_edge:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: the latency estimate lies at the edge of "
                                 f"latency_bracket_ms [{layout.bracket[0] * 1e3:g}, {layout.bracket[1] * 1e3:g}]; "
                                 "expected it inside: widen the bracket or declare latency_ms")
    notes.append(f"{path.name}: markers {fit.latency * 1e3:.2f} ms behind the joint states (estimated for "
                 f"[bags.{layout.name}] from {fit.frames} frames of joint(s) {', '.join(str(j + 1) for j in fit.joints)} "
                 f"moving alone in {fit.recordings} bag(s))")
    return fit.latency


def _sweep_capture(source: BagSource, times, positions, rate, stamps, readings, notes) -> Capture:
    path, layout = source.path, source.layout
    latency = _latency(source, notes)
    if latency is None:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: no stretch of one joint moving alone to estimate "
                                 "the latency from; expected a sweep, or latency_ms declared")
    q = readings_at(times - latency, stamps, readings)
    inside = np.nonzero(np.isfinite(q).all(axis=1))[0]
    if inside.size < 2:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: the joint states do not span the marker frames")
    keep = slice(inside[0], inside[-1] + 1)
    return Capture(labels=tuple(m.label for m in layout.markers), positions=positions[keep], rate=rate,
                   analogs=_analogs(q[keep], layout.kinds, rate), source=str(path), warnings=tuple(notes))


def _stops_capture(source: BagSource, times, positions, stamps, readings, notes) -> Capture:
    path, layout = source.path, source.layout
    latency = _latency(source, notes)
    trim = 0.0
    if latency is None:         # no joint moves alone: the windows are trimmed by the bracket instead
        latency, trim = 0.0, max(abs(layout.bracket[0]), abs(layout.bracket[1]))
        notes.append(f"{path.name}: no joint moves alone to estimate the latency from; each still window is trimmed by "
                     f"{trim * 1e3:g} ms at both ends instead")
    windows = still_windows(stamps, readings, still_speed=layout.still_speed, duration=layout.still_s)
    rows, spreads, poses = [], [], []
    for first, last in windows:
        shown = (times - latency >= stamps[first] + trim) & (times - latency <= stamps[last] - trim)
        window = positions[shown]
        seen = np.isfinite(window).all(axis=2).sum(axis=0) >= MIN_STOP_FRAMES
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)         # a marker unseen in the window: NaN, as intended
            median = np.nanmedian(window, axis=0) if window.size else np.full(positions.shape[1:], np.nan)
            spread = robust_spread(window) if window.size else np.full(positions.shape[1:], np.nan)
        median[~seen], spread[~seen] = np.nan, np.nan
        rows.append(median)
        spreads.append(spread)
        poses.append(np.median(readings[first:last + 1], axis=0))
    if not rows:
        raise CaptureFormatError(f"{path}: topic {layout.joint_states}: no still window (every joint slower than its "
                                 f"still_speed for at least {layout.still_s:g} s); expected one per static pose")
    spread = np.asarray(spreads)
    if np.isfinite(spread).any():
        notes.append(f"{path.name}: {len(rows)} stops; marker spread over a stop's window {np.nanmedian(spread) * 1e3:.3f} "
                     f"mm per coordinate (median)")
    return Capture(labels=tuple(m.label for m in layout.markers), positions=np.asarray(rows), rate=STOP_RATE,
                   analogs=_analogs(np.asarray(poses), layout.kinds, STOP_RATE), source=str(path), warnings=tuple(notes),
                   stops=True, spread=spread)


def read_bag(source: BagSource) -> Capture:
    """The capture a bag holds as its declaration says (see module): a sweep's frames, or its stops.

    Raises
    ------
    CaptureFormatError
        ``rosbags`` missing (naming the extra), a file that is not a readable bag, a declared topic
        missing or of another type, a joint name not in the joint states, no still window for static
        poses; each names the bag and the topic.
    """
    path = Path(source.path)

    def make():
        notes, stamps, readings, times, positions, rate = _recording(path, source.layout)
        notes = list(notes)
        if source.stops:
            return _stops_capture(source, times, positions, stamps, readings, notes)
        return _sweep_capture(source, times, positions, rate, stamps, readings, notes)

    return _cached(("capture", _file_key(path), source, tuple(_file_key(p) for p in source.peers)), make)
