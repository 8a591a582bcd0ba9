"""What a ROS bag holds and what its declaration would take (``calibrate inspect BAG``).

Per topic: its message type, count, rate (messages over the span they were logged in) and duration;
then a ``[bags.<name>]`` declaration drafted from what is there: the first ``sensor_msgs/JointState``
topic and the names its first message gives, one marker per point or pose topic (labelled by the
topic's last name that is not ``pose``/``point``/``transform``), one per marker of a MarkerArray's first
message (by its ``ns`` and ``id``). The draft is a start: the joint names must be put in the robot's
order, and a rigid body's markers may be declared as body-frame points.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import CaptureFormatError
from .bag import ARRAY, JOINT_STATE, MARKER_TYPES, _cut, open_bag
from .session_text import _table_lines, toml_value

_GENERIC = {"pose", "point", "transform", "position", "markers", "marker", "data"}


def _label(topic: str, taken: set) -> str:
    parts = [p for p in topic.split("/") if p and p.lower() not in _GENERIC] or ["marker"]
    label, k = parts[-1], 2
    while label in taken:
        label, k = f"{parts[-1]}_{k}", k + 1
    taken.add(label)
    return label


def _first(reader, connection):
    for _, _, raw in reader.messages(connections=[connection]):
        return reader.deserialize(raw, connection.msgtype)
    return None


def bag_summary(path) -> dict:
    """A plain summary of a bag (see module): seconds, Hz; ``declaration`` is TOML text.

    Raises
    ------
    CaptureFormatError
        ``rosbags`` missing (naming the extra), or a file that is not a readable bag.
    """
    path = Path(path)
    reader = open_bag(path)
    try:
        topics, markers, joints = [], {}, None
        taken: set = set()
        for connection in sorted(reader.connections, key=lambda c: c.topic):
            logged = [t for _, t, _ in reader.messages(connections=[connection])]
            span = (max(logged) - min(logged)) * 1e-9 if logged else 0.0
            topics.append({"topic": connection.topic, "type": connection.msgtype, "count": len(logged),
                           "rate_hz": (len(logged) - 1) / span if span > 0 else 0.0, "duration_s": span})
            if connection.msgtype == JOINT_STATE and joints is None:
                message = _first(reader, connection)
                joints = (connection.topic, [str(n) for n in message.name] if message is not None else [])
            elif connection.msgtype == ARRAY:
                message = _first(reader, connection)
                for m in getattr(message, "markers", []):
                    markers[_label(m.ns or f"id{m.id}", taken)] = {"topic": connection.topic, "id": int(m.id),
                                                                  **({"ns": m.ns} if m.ns else {})}
            elif connection.msgtype in MARKER_TYPES:
                markers[_label(connection.topic, taken)] = connection.topic
        duration = (reader.end_time - reader.start_time) * 1e-9 if reader.connections else 0.0
    except CaptureFormatError:
        raise
    except Exception as exc:
        raise CaptureFormatError(f"{path}: cannot be read as a ROS bag ({type(exc).__name__}: {_cut(exc)}); a corrupt or "
                                 "truncated file?") from None
    finally:
        reader.close()
    declaration = {"joint_states": joints[0] if joints else "/joint_states"}
    if joints:
        declaration["joints"] = joints[1]
    declaration["latency_ms"] = "estimate"
    declaration["markers"] = markers
    stem = "".join(c if c.isalnum() or c in "_-" else "_" for c in path.stem) or "bag"
    lines = _table_lines(f"bags.{stem}", declaration)[1:]
    if joints and len(joints[1]) > 3:                # one joint name a line: the draft stays readable in a terminal
        at = next(k for k, line in enumerate(lines) if line.startswith("joints = "))
        lines[at:at + 1] = ["joints = ["] + [f"  {toml_value(name)}," for name in joints[1]] + ["]"]
    text = "\n".join(lines) + "\n"
    notes = [] if joints else [f"no {JOINT_STATE} topic: a capture needs the joint readings"]
    notes += [] if markers else [f"no marker topic ({', '.join(MARKER_TYPES)})"]
    return {"file": str(path), "ros": 1 if path.suffix.lower() == ".bag" else 2, "duration_s": duration,
            "topics": topics, "declaration": text, "warnings": notes}
