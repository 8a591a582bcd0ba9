"""Arm calibration sessions: ``session.toml`` and the captures it names (a contract; see docs/sessions.md).

An :class:`ArmSession` is a validated session: the nominal model is loaded, every reading is
converted to SI (rad for revolute joints; m for prismatic ones, declared in ``length_unit``),
every named capture is a regular file inside the session folder (unless ``allow_outside``),
every tabular capture has been read once against its declaration. Anything malformed is refused
with a :class:`~calibrate.errors.SessionError` that names the file, the key, what was expected
and what was found. This is the only module that parses ``session.toml``;
:mod:`.session_text` renders it, so both directions follow one contract.

Readings here are the controller's. With a ``coupling`` (the session's, else the robot file's)
the physical joint values are ``coupling.physical(readings)``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CalibrationError, ModelError, SessionError
from ..kinematics.chain import REVOLUTE, SerialChain, load_model, robot_path
from ..kinematics.coupling import Coupling, coupling_from_toml
from ..names import key_hint
from .bag_layout import BAG_SUFFIXES, BagLayout, BagSource, bag_layout_from_toml
from .capture import Capture
from .declaration import capture_file, check_keys, fail, marker_links, number, read_toml, shown, table, text
from .hand_session import (
    HAND_FILE,
    RESERVED_FINGER_NAMES,
    FingerSpec,
    HandSession,
    hand_session_toml_text,
    load_hand_session,
)
from .joint_units import check_omitted_joint_units
from .limits import limit_warnings
from .meta import meta_from_toml
from .pose_spread import check_pose_spread
from .reader import read_capture
from .scale_bar import ScaleBar, scale_bar_from_toml
from .session_text import session_toml_text
from .table import ANGLE_UNITS, LENGTH_UNITS, TABLE_SUFFIXES, TableLayout, TableSource, layout_from_toml

#: the hand session's names are re-exported: ``calibrate.io.session`` is where callers find both kinds
__all__ = ["ArmSession", "FingerSpec", "HAND_FILE", "HandSession", "PoseSet", "RESERVED_FINGER_NAMES", "SESSION_FILE",
           "Sweep", "Validation", "channel_readings", "hand_session_toml_text", "load_arm_session", "load_hand_session",
           "reading_scale", "session_toml_text"]

SESSION_FILE = "session.toml"
_TOP_KEYS = {"robot", "root", "tip", "joint_units", "length_unit", "home", "tcp_marker", "sweep", "validation",
             "markers", "poses", "coupling", "continuous", "tables", "meta", "payload", "scale_bar",
             "bags"}
_SWEEP_KEYS = {"joint", "capture", "start", "end", "table", "select", "bag"}
_POSE_KEYS = {"capture", "table", "select", "readings", "markers", "tcp_marker", "bag"}


@dataclass(frozen=True)
class Sweep:
    """One joint moved alone, the others at home.

    Attributes
    ----------
    joint : int
        0-based index of the moving joint along the chain.
    capture : Path
        The capture file of the sweep (C3D or table).
    start, end : float
        Readings (rad or m) of the moving joint at the first and last frame (or stop): declared,
        or the table's readings; ``start`` defaults to the home reading.
    table : TableSource or None
        For a tabular capture: its declaration and rows (read it with ``read_capture(sweep.source)``).
    bag : BagSource or None
        For a ROS bag: its declaration (``[bags.<name>]``).
    """

    joint: int
    capture: Path
    start: float
    end: float
    table: TableSource | None = None
    bag: BagSource | None = None

    @property
    def source(self) -> Path | TableSource | BagSource:
        """What :func:`calibrate.io.read_capture` reads for this sweep."""
        return self.table or self.bag or self.capture


@dataclass(frozen=True, eq=False)
class PoseSet:
    """Static poses (``[[poses]]`` or ``[validation]``): frame or row k shows the robot at ``poses[k]``.

    Attributes
    ----------
    capture : Path
    poses : ndarray, shape (m, n)
        Readings of every joint per pose, SI: declared inline, from the table's columns, or from
        the C3D's analog channels ``q1..qn`` (read when the session is loaded).
    table : TableSource or None
        For a tabular capture: its declaration and rows.
    bag : BagSource or None
        For a ROS bag: its declaration; its frames are the stops found in it.
    markers : dict
        Link index (0: base, 1..n) -> labels of the markers fixed on it.
    tcp_marker : str or None
        The marker that is the tool point (on the last link).
    """

    capture: Path
    poses: np.ndarray
    table: TableSource | None = None
    markers: dict[int, tuple[str, ...]] = field(default_factory=dict)
    tcp_marker: str | None = None
    bag: BagSource | None = None

    @property
    def source(self) -> Path | TableSource | BagSource:
        return self.table or self.bag or self.capture


Validation = PoseSet  #: held-out static poses (``[validation]``) are a pose set


def _distinct_pose_sets(path: Path, validation, poses) -> None:
    """Refuse two pose sets of one capture (the same file and, for a table, the same rows): a doubled [[poses]]
    counted every pose twice, and a [validation] of the training capture reported a held-out error of poses the
    calibration had fitted."""
    seen = {}
    for key, pose_set in [(f"poses {k}", p) for k, p in enumerate(poses, start=1)] + [("validation", validation)]:
        if pose_set is None:
            continue
        rows = pose_set.table.select if pose_set.table is not None else None
        same = (os.path.realpath(pose_set.capture), None if rows is None else str(rows))
        if same in seen:
            held = " is not held out" if key == "validation" else ""
            raise SessionError(f"{path}: {key}: capture '{pose_set.capture.name}'{held}: its poses are those of "
                               f"{seen[same]} (the same file{' and rows' if rows is not None else ''}); expected "
                               "each pose set from a capture of its own")
        seen[same] = key


@dataclass(frozen=True, eq=False)
class ArmSession:
    """A validated arm calibration session (see docs/sessions.md)."""

    path: Path
    robot: str
    model: SerialChain
    home: np.ndarray
    sweeps: tuple[Sweep, ...]
    joint_units: str = "deg"
    tcp_marker: str | None = None
    validation: PoseSet | None = None
    markers: dict[int, tuple[str, ...]] = field(default_factory=dict)  #: link index (0: base) -> labels
    root: str | None = None
    tip: str | None = None
    length_unit: str = "m"                          #: of prismatic readings in the session file
    poses: tuple[PoseSet, ...] = ()                 #: ``[[poses]]``: static poses to calibrate with
    coupling: Coupling | None = None                #: readings -> physical joint values (session's, else the robot's)
    continuous: frozenset[int] = frozenset()        #: 0-based revolute joints whose readings may wrap
    tables: dict[str, TableLayout] = field(default_factory=dict)
    bags: dict[str, BagLayout] = field(default_factory=dict)   #: [bags.<name>] declarations
    home_declared: bool = True                      #: False: ``home`` was omitted (no sweeps) and is the model's or 0
    warnings: tuple[str, ...] = ()                  #: what loading had to decide (e.g. which robot file)
    allow_outside: bool = False                     #: captures outside the session folder were allowed
    meta: dict[str, str] = field(default_factory=dict)  #: [meta]: io.meta.META_KEYS, text
    payload: tuple | None = None                    #: [payload]: (kg, centre (3,) in the tool frame, m)
    scale_bar: "ScaleBar | None" = None             #: [scale_bar]: a known length in the captures

    @property
    def directory(self) -> Path:
        return self.path.parent

    def sweep_for(self, joint: int) -> Sweep | None:
        return next((sweep for sweep in self.sweeps if sweep.joint == joint), None)


def reading_scale(model: SerialChain, joint: int, joint_units: str, length_unit: str = "m") -> float:
    """SI units per session unit of joint ``joint``'s reading (0-based)."""
    if model.joints[joint].kind == REVOLUTE:
        return ANGLE_UNITS[joint_units]
    return LENGTH_UNITS[length_unit]


#: the largest reading taken for a joint: 100 turns (a continuous joint's multi-turn counter) or 1 km of travel
MAX_ANGLE, MAX_TRAVEL = 200.0 * math.pi, 1000.0


def bounded(path, key: str, values, model: SerialChain, joints, units: tuple[str, str] = ("deg", "m")) -> None:
    """Refuse SI readings ``values`` of ``joints`` (0-based, one per value) beyond any robot's reach: a unit
    or a typing error (1e300 would otherwise overflow every product downstream). ``units``: the session's
    (joint_units, length_unit), in which the message shows the reading and the bound."""
    for value, joint in zip(np.ravel(values), joints):
        revolute = model.joints[joint].kind == REVOLUTE
        if not abs(value) <= (MAX_ANGLE if revolute else MAX_TRAVEL):   # NaN is refused too
            unit = units[0] if revolute else units[1]
            scale = reading_scale(model, joint, *units)
            turns = " (100 turns)" if revolute else ""
            raise fail(path, key, f"joint {joint + 1}'s reading is {value / scale:.6g} {unit}, beyond "
                                  f"{(MAX_ANGLE if revolute else MAX_TRAVEL) / scale:.6g} {unit}{turns}; expected a "
                                  f"reading in the session's units ({'joint_units' if revolute else 'length_unit'} = "
                                  f"\"{unit}\")")


def _readings(path: Path, key: str, value, model: SerialChain, units: tuple[str, str]) -> np.ndarray:
    if not isinstance(value, list) or len(value) != model.n_joints:
        found = f"{len(value)} values" if isinstance(value, list) else shown(value)
        raise fail(path, key, f"expected {model.n_joints} readings (one per joint of {model.name}), found {found}")
    out = np.empty(model.n_joints)
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise fail(path, key, f"reading {i + 1} must be a finite number, found {shown(v)}")
        out[i] = v * reading_scale(model, i, *units)
    bounded(path, key, out, model, range(model.n_joints), units)
    return out


def _joint_index(path: Path, key: str, value, model: SerialChain) -> int:
    if isinstance(value, bool):
        raise fail(path, key, f"expected a joint number 1..{model.n_joints} or a joint name, found {shown(value)}")
    if isinstance(value, int):
        if not 1 <= value <= model.n_joints:
            raise fail(path, key, f"joint {value} is out of range: {model.name} has joints 1..{model.n_joints}")
        return value - 1
    if isinstance(value, str) and value in model.joint_names:
        return model.joint_names.index(value)
    raise fail(path, key, f"expected a joint number 1..{model.n_joints} or one of {', '.join(model.joint_names)}, "
                          f"found {shown(value)}")


def channel_readings(capture: Capture, joint: int, kind: str, joint_units: str = "deg", length_unit: str = "m"):
    """Readings of joint ``joint`` (0-based) per frame from channel ``q<joint+1>``, SI; None without one.

    The channel's unit decides (deg, rad; m, mm, cm for prismatic joints); an empty unit means
    the session's ``joint_units`` (revolute) or ``length_unit`` (prismatic).

    Raises
    ------
    SessionError
        A unit that is not one of these.
    """
    name = f"q{joint + 1}"
    try:
        channel = capture.analog(name)
    except KeyError:
        return None
    table_ = ANGLE_UNITS if kind == REVOLUTE else LENGTH_UNITS
    unit = channel.unit.strip().lower() or (joint_units if kind == REVOLUTE else length_unit)
    unit = {"degree": "deg", "degrees": "deg", "radian": "rad", "radians": "rad"}.get(unit, unit)
    if unit not in table_:
        raise SessionError(f"{capture.name}: analog channel '{name}' has unit '{channel.unit}'; expected one of "
                           f"{', '.join(table_)} for a {kind} joint")
    return capture.analog_at_frames(name) * table_[unit]


def _read(path: Path, key: str, source, read=read_capture) -> Capture:
    try:
        return read(source)
    except CalibrationError as exc:
        raise fail(path, key, str(exc)) from None


def _table_source(path, key, entry, layouts, capture: Path, joint: int | None) -> TableSource | None:
    """The declared table of a sweep or pose set, or None for a C3D capture."""
    if "table" not in entry:
        if "select" in entry:
            raise fail(path, f"{key}: select", "selects rows of a table; expected 'table' naming a [tables.<name>]")
        if capture.suffix.lower() in TABLE_SUFFIXES:
            raise fail(path, f"{key}: capture", f"'{capture.name}' is a table; expected table = \"<name>\" naming its "
                                                f"[tables.<name>] declaration ({', '.join(layouts) or 'none declared'})")
        return None
    name = entry["table"]
    if not isinstance(name, str) or name not in layouts:
        raise fail(path, f"{key}: table", f"expected the name of a [tables.<name>] declaration "
                                          f"({', '.join(layouts) or 'none declared'}), found {shown(name)}")
    layout = layouts[name]
    select = entry.get("select")
    if select is not None and layout.sweep_column is None:
        raise fail(path, f"{key}: select", f"table '{name}' declares no sweep_column to select rows by")
    if select is None and layout.sweep_column is not None and joint is not None:
        select = joint + 1  # a sweep's rows: those whose sweep column holds its joint number
    if select is not None and (isinstance(select, bool) or not isinstance(select, (int, str))):
        raise fail(path, f"{key}: select", f"expected the sweep column's value (a number or a text), found {shown(select)}")
    return TableSource(path=capture, layout=layout, select=None if select is None else str(select), joint=joint)


def _bag_source(path, key, entry, bags, capture: Path, *, stops: bool) -> BagSource | None:
    """The declared bag of a sweep or pose set, or None for another capture (``bags``: name -> (layout, the sweeps'
    bags it describes))."""
    if "bag" not in entry:
        if capture.suffix.lower() in BAG_SUFFIXES:
            raise fail(path, f"{key}: capture", f"'{capture.name}' is a ROS bag; expected bag = \"<name>\" naming its "
                                                f"[bags.<name>] declaration ({', '.join(bags) or 'none declared'})")
        return None
    name = entry["bag"]
    if not isinstance(name, str) or name not in bags:
        declared = ", ".join(bags) or "none declared"
        raise fail(path, f"{key}: bag", f"expected the name of a [bags.<name>] declaration ({declared}), found "
                                        f"{shown(name)}")
    if "table" in entry or "select" in entry:
        raise fail(path, f"{key}: bag", "a bag is not a table; remove 'table' and 'select'")
    layout, peers = bags[name]
    return BagSource(path=capture, layout=layout, stops=stops, peers=peers)


def _sweep(path, k, entry, model, home, units, layouts, allow_outside, sweeps, taken=(), bags=None) -> Sweep:
    key = f"sweep {k}"
    entry = table(path, key, entry, "a [[sweep]] table")
    check_keys(path, key, entry, _SWEEP_KEYS, required={"joint", "capture"})
    joint = _joint_index(path, f"{key}: joint", entry["joint"], model)
    if any(s.joint == joint for s in sweeps):
        raise fail(path, f"{key}: joint", f"joint {joint + 1} ({model.joint_names[joint]}) is swept twice; expected one "
                                          "sweep per joint")
    capture = capture_file(path, f"{key}: capture", entry["capture"], allow_outside=allow_outside, taken=taken)
    bag = _bag_source(path, key, entry, bags or {}, capture, stops=False)
    source = _table_source(path, key, entry, layouts, capture, joint) if bag is None else None
    scale = reading_scale(model, joint, *units)
    declared = {name: number(path, f"{key}: {name}", entry[name], f"the reading at the {where} frame")
                for name, where in (("start", "first"), ("end", "last")) if name in entry}
    readings = None
    if (source or bag) is not None and capture.exists():  # (a capture not recorded yet: declaration.before_capturing)
        captured = _read(path, f"{key}: capture", source or bag)
        readings = channel_readings(captured, joint, model.joints[joint].kind)
    if readings is not None:
        finite = readings[np.isfinite(readings)]
        if finite.size:
            bounded(path, f"{key}: capture '{capture.name}'", [finite[np.argmax(np.abs(finite))]], model, [joint],
                    units)
        ends = {"start": float(readings[0]), "end": float(readings[-1])}
        for name, value in declared.items():
            if abs(value * scale - ends[name]) > 1e-9 * max(1.0, abs(ends[name])):
                raise fail(path, f"{key}: {name}", f"{value:g} disagrees with the table's reading "
                                                   f"{ends[name] / scale:g} at the {name} of the sweep; give one")
        start, end = ends["start"], ends["end"]
    else:
        if "end" not in declared:
            raise fail(path, f"{key}: end", "missing (required): the reading at the last frame (the capture holds no "
                                            "readings of this joint)")
        start = declared["start"] * scale if "start" in declared else float(home[joint])
        end = declared["end"] * scale
        for name in declared:
            bounded(path, f"{key}: {name}", [start if name == "start" else end], model, [joint], units)
    return Sweep(joint=joint, capture=capture, start=start, end=end, table=source, bag=bag)


def _pose_set(path, key, entry, model, units, layouts, allow_outside, tcp_default, *, legacy: bool,
              taken=(), bags=None) -> PoseSet:
    allowed = _POSE_KEYS | ({"poses"} if legacy else set())
    entry = table(path, key, entry, f"a [{key}] table")
    check_keys(path, key, entry, allowed, required={"capture"})
    if legacy and "poses" in entry and "readings" in entry:
        raise fail(path, key, "give the readings once: 'readings' (or its older name 'poses'), not both")
    inline_key = "poses" if legacy and "poses" in entry else "readings"
    capture = capture_file(path, f"{key}: capture", entry["capture"], allow_outside=allow_outside, taken=taken)
    bag = _bag_source(path, key, entry, bags or {}, capture, stops=True)
    source = _table_source(path, key, entry, layouts, capture, None) if bag is None else None
    if (source or bag) is not None and inline_key in entry:
        raise fail(path, f"{key}: {inline_key}", f"the {'table' if bag is None else 'bag'} gives the readings; give "
                                                 "them once")
    if inline_key in entry:
        value = entry[inline_key]
        if not isinstance(value, list) or not value:
            raise fail(path, f"{key}: {inline_key}", f"expected a list of poses, one list of readings each, found {shown(value)}")
        poses = np.stack([_readings(path, f"{key}: {inline_key}[{i}]", pose, model, units) for i, pose in enumerate(value)])
        if capture.exists():   # frame k shows pose k: one deleted or extra shifts every later one onto another frame
            frames = _read(path, f"{key}: capture", capture).n_frames
            if frames != len(poses):
                raise fail(path, f"{key}: {inline_key}", f"{len(poses)} poses but '{capture.name}' has {frames} frames; "
                                                         "expected one frame per pose, in order (a pose deleted from "
                                                         "the list shifts every later one onto the wrong frame)")
    elif not capture.exists():  # not recorded yet (declaration.before_capturing): its readings are unknown
        poses = np.empty((0, model.n_joints))
    else:  # the readings travel in the capture: a table's columns or a C3D's channels q1..qn
        captured = _read(path, f"{key}: capture", source or bag or capture)
        columns = [channel_readings(captured, k, joint.kind, *units) for k, joint in enumerate(model.joints)]
        missing = [k + 1 for k, c in enumerate(columns) if c is None]
        if missing:
            where = (f"table '{source.layout.name}' gives" if source is not None else
                     f"'{capture.name}' has no analog channel q<joint> with")
            raise fail(path, key, f"{where} no reading of joint(s) {', '.join(map(str, missing))}; static poses need "
                                  f"every joint's (or readings = [[...], ...] in the session)")
        poses = np.column_stack(columns)
        worst = np.nanmax(np.where(np.isfinite(poses), np.abs(poses), 0.0), axis=0)
        bounded(path, f"{key}: capture '{capture.name}'", worst, model, range(model.n_joints), units)
    markers = marker_links(path, f"{key}: markers", entry["markers"], model.n_joints) if "markers" in entry else {}
    tcp = text(path, f"{key}: tcp_marker", entry["tcp_marker"], "a marker label") if "tcp_marker" in entry else tcp_default
    _check_tcp(path, f"{key}: markers", markers, tcp, model.n_joints)
    if not legacy and not markers and not tcp:
        raise fail(path, key, "expected [poses.markers] (which link each marker is on) or a tcp_marker; static poses "
                              "cannot tell a marker's link from motion")
    return PoseSet(capture=capture, poses=poses, table=source, markers=markers, tcp_marker=tcp, bag=bag)


def _check_tcp(path, key, markers, tcp, n):
    for link, labels in markers.items():
        if tcp and tcp in labels and link != n:
            raise fail(path, key, f"the tcp_marker '{tcp}' is listed on link{link}; the tool point is on the last link "
                                  f"(link{n}): remove it there or list it under link{n}")


def _continuous(path, value, model) -> frozenset[int]:
    if isinstance(value, bool):
        joints = [k for k, j in enumerate(model.joints) if j.kind == REVOLUTE] if value else []
    elif isinstance(value, list):
        joints = [_joint_index(path, "continuous", v, model) for v in value]
    else:
        raise fail(path, "continuous", f"expected a list of joints (numbers or names) whose readings may wrap, or true "
                                       f"for every revolute joint, found {shown(value)}")
    for k in joints:
        if model.joints[k].kind != REVOLUTE:
            raise fail(path, "continuous", f"joint {k + 1} ({model.joint_names[k]}) is prismatic; only revolute "
                                           "readings wrap")
    return frozenset(joints)


def load_arm_session(path, *, allow_outside: bool = False) -> ArmSession:
    """Read and validate an arm session.

    Parameters
    ----------
    path : path-like
        A ``session.toml`` file or the directory holding it.
    allow_outside : bool
        Accept captures outside the session folder (docs/sessions.md, "Paths in session files").

    Raises
    ------
    SessionError
        Missing or unreadable file, unknown key, missing key, a value of the wrong type, wrong
        number of readings, joint out of range, a capture that is missing, not a regular file
        or outside the session folder, a table whose declaration does not fit its file, two
        sweeps of one joint, a contradictory marker table, or an unknown robot.
    """
    path, doc = read_toml(path, SESSION_FILE, "session")
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise fail(path, ", ".join(sorted(unknown)),
                   f"unknown key{key_hint(unknown, _TOP_KEYS)}; expected {', '.join(sorted(_TOP_KEYS))}")
    if "robot" not in doc:
        raise fail(path, "robot", "missing (required)")
    if "sweep" not in doc and "poses" not in doc:
        raise fail(path, "sweep", "missing: expected one [[sweep]] table per joint, or [[poses]] of static poses")
    robot = text(path, "robot", doc["robot"], "a robot name or path")
    root = text(path, "root", doc["root"], "a link name") if "root" in doc else None
    tip = text(path, "tip", doc["tip"], "a link name") if "tip" in doc else None
    warnings = []
    try:
        if robot.lower().endswith((".toml", ".urdf")):
            _, note = robot_path(robot, path.parent)
            warnings += [note] if note else []
        model = load_model(robot, root=root, tip=tip, base_dir=path.parent)
    except ModelError as exc:
        raise fail(path, "robot", str(exc)) from None
    joint_units = doc.get("joint_units", "deg")
    if joint_units not in ("deg", "rad"):
        raise fail(path, "joint_units", f"expected 'deg' or 'rad', found {shown(joint_units)}")
    length_unit = doc.get("length_unit", "m")
    if length_unit not in ("m", "cm", "mm"):
        raise fail(path, "length_unit", f"expected 'm', 'cm' or 'mm' (of prismatic readings), found {shown(length_unit)}")
    units = (joint_units, length_unit)
    entries = doc.get("sweep", [])
    if not isinstance(entries, list) or ("sweep" in doc and not entries):
        raise fail(path, "sweep", f"expected one [[sweep]] table per joint, found {shown(entries)}")
    if entries and "home" not in doc:
        raise fail(path, "home", "missing (required with sweeps): the readings of every joint while another is swept")
    home_declared = "home" in doc
    if home_declared:
        home = _readings(path, "home", doc["home"], model, units)
    else:
        home = model.home.copy() if model.home is not None else np.zeros(model.n_joints)
    tcp_marker = text(path, "tcp_marker", doc["tcp_marker"], "a marker label") if "tcp_marker" in doc else None

    layouts = {}
    for name, entry in table(path, "tables", doc.get("tables", {}), "[tables.<name>] declarations").items():
        layouts[name] = layout_from_toml(name, entry, where=f"{path}: tables.{name}", kinds=[j.kind for j in model.joints],
                                         joint_names=model.joint_names, length_unit=length_unit, angle_unit=joint_units,
                                         error=SessionError)
    bags = {name: bag_layout_from_toml(name, entry, where=f"{path}: bags.{name}", kinds=[j.kind for j in model.joints],
                                       joint_names=model.joint_names, joint_units=joint_units, error=SessionError)
            for name, entry in table(path, "bags", doc.get("bags", {}), "[bags.<name>] declarations").items()}
    named = _named_captures(doc)
    bag_sweeps = [(k, e["bag"], capture_file(path, f"sweep {k}: capture", e["capture"], allow_outside=allow_outside,
                                             taken=named))
                  for k, e in enumerate(entries, start=1)
                  if isinstance(e, dict) and isinstance(e.get("bag"), str) and e["bag"] in bags and "capture" in e]
    for k, name, capture in bag_sweeps:   # each bag alone, in order: a sweep's read pools its peers (the latency)
        from .bag import read_recording   # (only for bags: the reader of bags stays unloaded otherwise)

        if capture.exists():
            _read(path, f"sweep {k}: capture", capture, lambda bag: read_recording(bag, bags[name]))
    bags = {name: (layout, tuple(capture for _, of, capture in bag_sweeps if of == name))
            for name, layout in bags.items()}        # the sweeps of one declaration share its estimated latency
    sweeps: list[Sweep] = []
    rows_of: dict = {}
    for k, entry in enumerate(entries, start=1):
        sweeps.append(_sweep(path, k, entry, model, home, units, layouts, allow_outside, sweeps, taken=named, bags=bags))
        rows = (sweeps[-1].capture.resolve(), sweeps[-1].table.select) if sweeps[-1].table else None
        if rows in rows_of:
            raise fail(path, f"sweep {k}: capture", f"sweeps {rows_of[rows]} and {k} read the same rows of "
                                                    f"'{sweeps[-1].capture.name}'; expected one file per sweep, or a "
                                                    "sweep_column in the table's declaration to tell their rows apart")
        if rows is not None:
            rows_of[rows] = k
    poses_doc = doc.get("poses", [])
    if not isinstance(poses_doc, list) or ("poses" in doc and not poses_doc):
        raise fail(path, "poses", f"expected [[poses]] tables of static poses, found {shown(poses_doc)}")
    poses = tuple(_pose_set(path, f"poses {k}", entry, model, units, layouts, allow_outside, tcp_marker, legacy=False,
                            taken=named, bags=bags)
                  for k, entry in enumerate(poses_doc, start=1))
    validation = None
    if "validation" in doc:
        validation = _pose_set(path, "validation", doc["validation"], model, units, layouts, allow_outside, tcp_marker,
                               legacy=True, taken=named, bags=bags)
    markers = marker_links(path, "markers", doc["markers"], model.n_joints) if "markers" in doc else {}
    _check_tcp(path, "markers", markers, tcp_marker, model.n_joints)
    coupling = model.coupling
    if "coupling" in doc:
        scales = [reading_scale(model, k, *units) for k in range(model.n_joints)]
        coupling = coupling_from_toml(doc["coupling"], scales, where=f"{path}: coupling", error=SessionError,
                                      source=str(path))
    continuous = _continuous(path, doc["continuous"], model) if "continuous" in doc else frozenset()
    payload = _payload(path, doc["payload"], model) if "payload" in doc else None
    scale_bar = scale_bar_from_toml(path, doc["scale_bar"], allow_outside, named) if "scale_bar" in doc else None
    _distinct_pose_sets(path, validation, poses)
    check_omitted_joint_units(path, doc, model, home, home_declared, sweeps, [p for p in (validation, *poses) if p])
    if home_declared:
        warnings += limit_warnings("home", home[None], model, coupling=coupling, continuous=continuous, units=units)
    for key, pose_set in [("validation", validation)] + [(f"poses {k}", p) for k, p in enumerate(poses, start=1)]:
        if pose_set is not None:
            warnings += limit_warnings(key, pose_set.poses, model, coupling=coupling, continuous=continuous, units=units)
            if pose_set.capture.exists() and len(pose_set.poses):   # its positions' unit against the nominal's reach
                check_pose_spread(path, key, pose_set, _read(path, f"{key}: capture", pose_set.source), model,
                                  coupling.physical(pose_set.poses) if coupling else pose_set.poses, markers, tcp_marker)
    return ArmSession(path=path, robot=robot, model=model, home=home, sweeps=tuple(sweeps), joint_units=joint_units,
                      tcp_marker=tcp_marker, validation=validation, markers=markers, root=root, tip=tip,
                      length_unit=length_unit, poses=poses, coupling=coupling, continuous=continuous, tables=layouts,
                      bags={name: layout for name, (layout, _) in bags.items()},
                      home_declared=home_declared, warnings=tuple(warnings), allow_outside=allow_outside,
                      meta=meta_from_toml(path, doc.get("meta", {})), payload=payload, scale_bar=scale_bar)


def _named_captures(doc: dict) -> frozenset[str]:
    """Every capture name the session file gives (sweeps, poses, validation, scale bar): a missing
    capture's hint suggests none of them, since another entry reads it."""
    entries = [e for key in ("sweep", "poses") if isinstance(doc.get(key), list) for e in doc[key]]
    entries += [doc[key] for key in ("validation", "scale_bar") if key in doc]
    return frozenset(e["capture"] for e in entries if isinstance(e, dict) and isinstance(e.get("capture"), str))


#: a [payload] heavier than this many times the arm's own moving mass is refused where no rating is declared
PAYLOAD_PER_ARM_MASS = 2.0
#: a [payload] centre farther than this from the tool frame is refused, m
PAYLOAD_REACH = 2.0


def _payload(path: Path, table, model: SerialChain) -> tuple:
    """``[payload]``: mass (kg) and centre ([x, y, z] m in the tool frame) the arm carried, checked against the
    robot file: its masses must be known (the payload only adds to them) and the mass within its rating."""
    from ..kinematics.gravity import chain_masses, payload_from_toml, rated_payload

    try:
        mass, centre = payload_from_toml(table, f"{path}: [payload]")
        masses = chain_masses(model)
        if masses is None:
            raise SessionError(f"{path}: [payload]: the robot model {model.source or model.name} declares no link "
                               "masses, so no gravity torque (and no joint compliance) can be computed: use a URDF "
                               "with <inertial> elements or add mass and centre to every [[joint]] of the DH table")
        limit = rated_payload(model)
    except ModelError as exc:
        raise SessionError(str(exc)) from None
    if limit is not None and mass > limit:
        raise SessionError(f"{path}: [payload]: mass {mass:g} kg is beyond the rated payload of {model.source} "
                           f"({limit:g} kg)")
    arm = float(masses.masses.sum())
    if limit is None and mass > PAYLOAD_PER_ARM_MASS * arm:     # no rating declared: an arm lifts less than itself twice
        raise SessionError(f"{path}: [payload]: mass {mass:g} kg is more than {PAYLOAD_PER_ARM_MASS:g} times the arm's "
                           f"own moving mass ({arm:.1f} kg, {model.source}): a unit mistake? (declare rated_payload in "
                           "a DH table to set the limit)")
    if not np.all(np.abs(centre) <= PAYLOAD_REACH):
        raise SessionError(f"{path}: [payload]: centre {np.round(centre, 3).tolist()} m is more than {PAYLOAD_REACH:g} m "
                           "along an axis of the tool frame: a unit mistake? (m, in the tool frame)")
    return mass, centre
