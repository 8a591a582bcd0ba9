"""The declaration of a ROS bag capture (``[bags.<name>]`` in session.toml; a contract, docs/bags.md).

A bag holds time series on topics: the joint readings (``sensor_msgs/JointState``) and the markers
(``geometry_msgs/PointStamped`` per marker, a rigid body's ``PoseStamped`` or ``TransformStamped``
whose origin or declared body-frame points are the markers, or a ``visualization_msgs/MarkerArray``
of labelled points). The declaration says which topic is which, which names of the joint states are
the robot's joints (in the robot's order), how the two recorders' clocks are aligned (a declared
latency, or one estimated: :mod:`.bag_time`), and how the stops of static poses are found (every
joint slower than ``still_speed`` for at least ``still_s``). Nothing here reads a bag (:mod:`.bag`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..names import key_hint
from .table import ANGLE_UNITS, LENGTH_UNITS, declared_twice

BAG_SUFFIXES = (".bag", ".mcap", ".db3")  #: ROS 1 bags; ROS 2 bags' storage files (MCAP, SQLite)
ESTIMATE = "estimate"
DEFAULT_BRACKET_MS = (-100.0, 100.0)
DEFAULT_STILL_S = 0.5
#: default still speeds: revolute 0.5 deg/s, prismatic 1 mm/s (SI per second)
DEFAULT_STILL = {"revolute": math.radians(0.5), "prismatic": 1e-3}
_KEYS = {"joint_states", "joints", "markers", "latency_ms", "latency_bracket_ms", "still_speed", "still_s", "length_unit"}
_MARKER_KEYS = {"topic", "point", "id", "ns"}


@dataclass(frozen=True)
class BagMarker:
    """Where one marker's positions are in a bag.

    Attributes
    ----------
    label : str
    topic : str
    point : tuple of 3 floats or None
        On a pose topic: the marker's position in the body frame, m (None: the body's origin).
    id : int or None
        On a MarkerArray topic: the marker's id (with ``ns`` when given).
    ns : str or None
        On a MarkerArray topic: the marker's namespace.
    """

    label: str
    topic: str
    point: tuple[float, float, float] | None = None
    id: int | None = None
    ns: str | None = None


@dataclass(frozen=True)
class BagLayout:
    """A validated ``[bags.<name>]`` declaration, SI.

    Attributes
    ----------
    name : str
    joint_states : str
        The ``sensor_msgs/JointState`` topic.
    joints : tuple of str
        The names in the joint states of the robot's joints, in the robot's order.
    markers : tuple of BagMarker
    latency : float or None
        s, how much later the markers are stamped than the readings; None: estimated.
    bracket : (float, float)
        s, the lags the estimate searches.
    still_speed : tuple of float
        Per joint, the speed below which it is still (rad/s or m/s).
    still_s : float
        s, the shortest still window that is a stop.
    """

    name: str
    joint_states: str
    joints: tuple[str, ...]
    markers: tuple[BagMarker, ...]
    latency: float | None = None
    bracket: tuple[float, float] = (DEFAULT_BRACKET_MS[0] * 1e-3, DEFAULT_BRACKET_MS[1] * 1e-3)
    still_speed: tuple[float, ...] = ()
    still_s: float = DEFAULT_STILL_S
    kinds: tuple[str, ...] = ()


@dataclass(frozen=True)
class BagSource:
    """One bag read as one capture: frames (a sweep) or its stops (static poses).

    ``peers``: the other bags of the session that its declaration describes (its sweeps): an estimated
    latency is one for all of them, from their motions pooled.
    """

    path: Path
    layout: BagLayout
    stops: bool = False
    peers: tuple[Path, ...] = ()

    @property
    def name(self) -> str:
        return self.path.name


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value, where: str, what: str, error) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise error(f"{where}: expected {what} (a finite number), found {_shown(value)}")
    return float(value)


def _topic(value, where: str, error) -> str:
    if not isinstance(value, str) or not value.strip() or value != value.strip():
        raise error(f"{where}: expected a topic name (such as \"/joint_states\"), found {_shown(value)}")
    return value


def _marker(label: str, value, where: str, scale: float, error) -> BagMarker:
    if isinstance(value, str):
        return BagMarker(label=label, topic=_topic(value, where, error))
    if not isinstance(value, dict):
        raise error(f"{where}: expected a topic, or a table {{topic = ..., point = [x, y, z]}} or {{topic = ..., "
                    f"id = ...}}, found {_shown(value)}")
    unknown = set(value) - _MARKER_KEYS
    if unknown:
        raise error(f"{where}: {', '.join(sorted(unknown))}: unknown key{key_hint(unknown, _MARKER_KEYS)}; "
                    f"expected {', '.join(sorted(_MARKER_KEYS))}")
    if "topic" not in value:
        raise error(f"{where}: topic: missing (required)")
    topic = _topic(value["topic"], f"{where}: topic", error)
    point = None
    if "point" in value:
        if "id" in value or "ns" in value:
            raise error(f"{where}: give a body-frame point (a pose topic) or an id/ns (a MarkerArray topic), not both")
        raw = value["point"]
        if not isinstance(raw, list) or len(raw) != 3:
            raise error(f"{where}: point: expected [x, y, z] in the body frame, found {_shown(raw)}")
        point = tuple(_number(v, f"{where}: point", "a coordinate", error) * scale for v in raw)
    marker_id = None
    if "id" in value:
        raw = value["id"]
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise error(f"{where}: id: expected the marker's integer id in the MarkerArray, found {_shown(raw)}")
        marker_id = raw
    ns = None
    if "ns" in value:
        if not isinstance(value["ns"], str):
            raise error(f"{where}: ns: expected the marker's namespace (text), found {_shown(value['ns'])}")
        ns = value["ns"]
    return BagMarker(label=label, topic=topic, point=point, id=marker_id, ns=ns)


def bag_layout_from_toml(name: str, table, *, where: str, kinds, joint_names, joint_units: str, error) -> BagLayout:
    """A :class:`BagLayout` from its ``[bags.<name>]`` TOML table, validated (``error`` raised naming ``where``,
    the key, what was expected and what was found). ``joint_units``: the session's, the unit of ``still_speed``
    for revolute joints (prismatic: ``length_unit`` per second)."""
    kinds, joint_names = tuple(kinds), tuple(joint_names)
    if not isinstance(table, dict):
        raise error(f"{where}: expected a table of keys ({', '.join(sorted(_KEYS))}), found {_shown(table)}")
    unknown = set(table) - _KEYS
    if unknown:
        raise error(f"{where}: {', '.join(sorted(unknown))}: unknown key{key_hint(unknown, _KEYS)}; "
                    f"expected {', '.join(sorted(_KEYS))}")
    unit = table.get("length_unit", "m")
    if not isinstance(unit, str) or unit not in LENGTH_UNITS:
        raise error(f"{where}: length_unit: expected one of {', '.join(LENGTH_UNITS)} (of declared body points), "
                    f"found {_shown(unit)}")
    joint_states = _topic(table.get("joint_states", "/joint_states"), f"{where}: joint_states", error)
    joints = table.get("joints", list(joint_names))
    if (not isinstance(joints, list) or len(joints) != len(joint_names) or not all(isinstance(j, str) and j for j in joints)
            or len(set(joints)) != len(joints)):
        raise error(f"{where}: joints: expected {len(joint_names)} different names, the joint states' names of the "
                    f"robot's joints in its order ({', '.join(joint_names)}), found {_shown(joints)}")
    markers_doc = table.get("markers")
    if not isinstance(markers_doc, dict) or not markers_doc:
        raise error(f"{where}: markers: expected a table LABEL = \"topic\" (or an inline table with topic and point "
                    f"or id), found {_shown(markers_doc)}")
    markers = tuple(_marker(label, value, f"{where}: markers: {label}", LENGTH_UNITS[unit], error)
                    for label, value in markers_doc.items())
    twice = declared_twice(((m.topic, m.point, m.id, m.ns), m.label) for m in markers)
    if twice is not None:
        (topic, point, marker_id, ns), first, second = twice
        what = ("one body point on " if point is not None else
                f"id {marker_id}{f' (ns {ns!r})' if ns is not None else ''} on " if marker_id is not None else "")
        raise error(f"{where}: markers: {second}: {what}topic {topic} is declared twice: marker '{first}' and "
                    f"marker '{second}'; expected each marker on a topic, body point or id of its own")
    latency = table.get("latency_ms", ESTIMATE)
    if latency != ESTIMATE:
        latency = _number(latency, f"{where}: latency_ms", f"the markers' latency behind the joint states in ms, or "
                                                           f"\"{ESTIMATE}\"", error) * 1e-3
    else:
        latency = None
    bracket = table.get("latency_bracket_ms", list(DEFAULT_BRACKET_MS))
    if not isinstance(bracket, list) or len(bracket) != 2:
        raise error(f"{where}: latency_bracket_ms: expected [lowest, highest] lag in ms, found {_shown(bracket)}")
    low, high = (_number(v, f"{where}: latency_bracket_ms", "a lag in ms", error) * 1e-3 for v in bracket)
    if not (low < high and high - low <= 2.0):
        raise error(f"{where}: latency_bracket_ms: expected lowest < highest, at most 2000 ms apart, found {bracket!r}")
    still_s = _number(table.get("still_s", DEFAULT_STILL_S), f"{where}: still_s", "seconds", error)
    if still_s <= 0:
        raise error(f"{where}: still_s: expected the shortest stop in seconds (> 0), found {still_s!r}")
    if "still_speed" in table:
        speed = _number(table["still_speed"], f"{where}: still_speed", f"a speed in {joint_units}/s", error)
        if speed <= 0:
            raise error(f"{where}: still_speed: expected a speed > 0 ({joint_units}/s, prismatic joints m/s), "
                        f"found {speed!r}")
        still = tuple(speed * (ANGLE_UNITS[joint_units] if kind == "revolute" else 1.0) for kind in kinds)
    else:
        still = tuple(DEFAULT_STILL[kind] for kind in kinds)
    return BagLayout(name=name, joint_states=joint_states, joints=tuple(joints), markers=markers, latency=latency,
                     bracket=(low, high), still_speed=still, still_s=still_s, kinds=kinds)
