"""Serial kinematic chains: joints, placements, forward kinematics and joint axis lines.

A :class:`SerialChain` is the one in-memory robot model of calibrate, whatever it was built
from. Its convention is the URDF one: the frame of link ``i`` is

    link_i = link_{i-1} @ joint_i.origin @ motion_i(q_i),     link_0 = the chain's root frame,

where ``motion_i`` rotates about (revolute) or translates along (prismatic) the unit
``joint_i.axis`` expressed in the joint frame, and ``q_i`` is the controller reading in SI
units (rad or m). The tool point frame is ``link_n @ tool``.

A standard DH table ``T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) [Ry(beta_i)]`` maps onto
this with ``origin_1 = I``, ``origin_{i+1} = DH_i`` (the constant part of row i), axis z, and
``tool = DH_n @ tool_dh``: link frame i is then DH frame i-1 turned by q_i.

Built from a DH TOML file (``robots/``), a URDF plus root and tip links (a plain serial URDF read
directly by :mod:`.urdf_chain`, anything else parsed by Pinocchio), or an example-robot-data name.
"""

from __future__ import annotations

import contextlib
import math
import os
import site
import sys
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..documents import loads_toml
from ..errors import ModelError
from ..names import did_you_mean, key_hint, missing_file_hint
from ..paths import MIB, file_problem, read_text
from .coupling import Coupling, coupling_from_toml
from .geometry import matrix_from_rpy, rotation_about, transform, transform_from_dh
from .rating import rated_payload_value
from .truth import read_truth
from .urdf_chain import direct_chain
from .urdf_checks import check_urdf_file, checked_limits

REVOLUTE, PRISMATIC = "revolute", "prismatic"


@dataclass(frozen=True, eq=False)
class Joint:
    """One 1-DOF joint of a chain.

    Attributes
    ----------
    name : str
    kind : str
        ``"revolute"`` or ``"prismatic"``.
    origin : ndarray, shape (4, 4)
        Pose of the joint frame in the previous link frame (at zero reading).
    axis : ndarray, shape (3,)
        Unit axis of motion in the joint frame.
    limits : tuple of float
        Lower and upper joint value (rad or m): the reading, or with a coupling the physical value.
    """

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float] = (-math.pi, math.pi)

    def motion(self, q) -> np.ndarray:
        """Poses of the joint motion for readings ``q`` (m,), shape (m, 4, 4)."""
        q = np.atleast_1d(np.asarray(q, dtype=float))
        poses = np.tile(np.eye(4), (q.size, 1, 1))
        if self.kind == REVOLUTE:
            poses[:, :3, :3] = rotation_about(self.axis, q)
        else:
            poses[:, :3, 3] = q[:, None] * self.axis
        return poses


@dataclass(frozen=True, eq=False)
class DHRow:
    """One row of a DH (or Hayati) table, SI units.

    ``theta`` is the offset added to a revolute reading, ``d`` the offset added to a prismatic
    reading; ``beta`` is the Hayati rotation about y (0 for a standard DH row).
    """

    name: str
    kind: str
    a: float
    alpha: float
    d: float
    theta: float
    beta: float = 0.0
    limits: tuple[float, float] = (-math.pi, math.pi)
    convention: str = "DH"  #: "DH" or "Hayati" (near-parallel axes: d fixed at 0, beta identified)

    def constant_pose(self) -> np.ndarray:
        return transform_from_dh(self.a, self.alpha, self.d, self.theta, self.beta)


@dataclass(frozen=True, eq=False)
class SerialChain:
    """A serial kinematic chain from its root link frame to a tool point.

    Attributes
    ----------
    name : str
    joints : tuple of Joint
    tool : ndarray, shape (4, 4)
        Tool point frame in the last link frame.
    home : ndarray, shape (n,) or None
        Readings of the home configuration, when the model defines one.
    dh : tuple of DHRow or None
        The DH table the chain was built from, if any.
    dh_tool : ndarray, shape (3,) or None
        The tool point in the last DH frame, if built from a DH table.
    source : str
        Where the model came from (file path or example-robot-data name).
    root_link, tip_link : str
    coupling : Coupling or None
        How the controller's readings map to the joint values this chain moves by (FANUC J2/J3);
        None when they are the same. :meth:`link_poses` takes the physical values.
    """

    name: str
    joints: tuple[Joint, ...]
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    home: np.ndarray | None = None
    dh: tuple[DHRow, ...] | None = None
    dh_tool: np.ndarray | None = None
    source: str = ""
    root_link: str = "base"
    tip_link: str = "tool"
    coupling: Coupling | None = None

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [joint.name for joint in self.joints]

    @property
    def limits(self) -> np.ndarray:
        """Joint limits, shape (n, 2)."""
        return np.array([joint.limits for joint in self.joints], dtype=float)

    def _readings(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        q2 = np.atleast_2d(q)
        if q2.shape[-1] != self.n_joints:
            raise ValueError(f"{self.name}: {q2.shape[-1]} readings for {self.n_joints} joints")
        return q2

    def link_poses(self, q) -> np.ndarray:
        """Poses of link frames 0..n in the root frame.

        Parameters
        ----------
        q : array-like, shape (n,) or (m, n)
            Readings (rad or m).

        Returns
        -------
        ndarray, shape (m, n + 1, 4, 4)
        """
        q = self._readings(q)
        poses = np.empty((q.shape[0], self.n_joints + 1, 4, 4))
        current = np.tile(np.eye(4), (q.shape[0], 1, 1))
        poses[:, 0] = current
        for i, joint in enumerate(self.joints):
            current = current @ joint.origin @ joint.motion(q[:, i])
            poses[:, i + 1] = current
        return poses

    def tool_pose(self, q) -> np.ndarray:
        """Pose of the tool point frame in the root frame, shape (m, 4, 4)."""
        return self.link_poses(q)[:, -1] @ self.tool

    def axis_lines(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Joint axis lines in the root frame at one configuration.

        Returns
        -------
        points, directions : ndarray, shape (n, 3)
            A point on each joint axis (the joint frame origin) and its unit direction.
        """
        poses = self.link_poses(q)[0]
        points, directions = np.empty((self.n_joints, 3)), np.empty((self.n_joints, 3))
        for i, joint in enumerate(self.joints):
            frame = poses[i] @ joint.origin
            points[i] = frame[:3, 3]
            directions[i] = frame[:3, :3] @ joint.axis
        return points, directions

    def random_configurations(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Uniform random readings within the joint limits, shape (count, n)."""
        lower, upper = self.limits.T
        return lower + (upper - lower) * rng.random((count, self.n_joints))


# ---------------------------------------------------------------------------------------------
# from a DH table

def chain_from_dh(rows, *, name: str = "dh", tool_point=None, home=None, source: str = "", base=None,
                  coupling: Coupling | None = None) -> SerialChain:
    """Build a chain from DH/Hayati rows (see the module docstring for the mapping).

    Parameters
    ----------
    rows : sequence of DHRow
    tool_point : array-like, shape (3,), optional
        Tool point in the last DH frame, metres.
    home : array-like, shape (n,), optional
        Home readings (rad or m).
    base : array-like, shape (4, 4), optional
        DH frame 0 in the chain's root frame (default: the same frame).
    coupling : Coupling, optional
        Readings to joint values (see :mod:`calibrate.kinematics.coupling`).
    """
    rows = tuple(rows)
    tool_point = np.zeros(3) if tool_point is None else np.asarray(tool_point, dtype=float)
    joints = []
    previous = np.eye(4) if base is None else np.asarray(base, dtype=float)
    for row in rows:
        joints.append(Joint(name=row.name, kind=row.kind, origin=previous, axis=np.array([0.0, 0.0, 1.0]),
                            limits=tuple(row.limits)))
        previous = row.constant_pose()
    tool = previous @ transform(translation=tool_point)
    return SerialChain(name=name, joints=tuple(joints), tool=tool,
                       home=None if home is None else np.asarray(home, dtype=float), dh=rows,
                       dh_tool=tool_point, source=source, root_link="frame0" if base is None else "base",
                       tip_link="tool", coupling=coupling)


_DH_TOP_KEYS = {"name", "length_unit", "angle_unit", "home", "joint", "tool", "description", "base", "coupling",
                "gravity", "payload", "rated_payload"}
# mass and centre (and the file's gravity and [payload]) are read by calibrate.kinematics.gravity
_DH_JOINT_KEYS = {"name", "type", "a", "alpha", "d", "theta", "beta", "limits", "mass", "centre"}
_LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}
_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
TOML_LIMIT = 16 * MIB  #: largest DH table or session file read


def _shown(value) -> str:
    """``repr`` of a value from a user's file, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ModelError(f"{where}: expected a finite number, found {_shown(value)}")
    return float(value)


#: the largest length (m) and angle (rad) a DH table may hold: a kilometre, about 160 turns. Far beyond any
#: robot, but finite values such as 1e300 overflow the kinematics (the writers' guard then met NaN)
LENGTH_BOUND, ANGLE_BOUND = 1e3, 1e3


def _bounded(value: float, scale: float, angle: bool, where: str, what: str) -> float:
    """``value`` (in the file's unit) times ``scale`` (to SI), refused beyond :data:`ANGLE_BOUND` (an ``angle``)
    or :data:`LENGTH_BOUND`."""
    bound, units = (ANGLE_BOUND, _ANGLE_UNITS) if angle else (LENGTH_BOUND, _LENGTH_UNITS)
    if abs(value * scale) > bound:
        unit = next((f" {name}" for name, factor in units.items() if factor == scale), "")
        raise ModelError(f"{where}: {value:g} is beyond +-{bound / scale:g}{unit}; expected {what}")
    return value * scale


def _numbers(value, count: int, where: str, what: str) -> list[float]:
    if not isinstance(value, list) or len(value) != count:
        raise ModelError(f"{where}: expected {what}, found {_shown(value)}")
    return [_number(v, where) for v in value]


def _unit(doc: dict, key: str, table: dict, default: str, where: str) -> str:
    value = doc.get(key, default)
    if not isinstance(value, str) or value not in table:
        raise ModelError(f"{where}: {key}: expected one of {', '.join(table)}, found {_shown(value)}")
    return value


def _dh_row(entry, k: int, path: Path, to_m: float, to_rad: float, angle_unit: str) -> DHRow:
    where = f"{path}: joint {k}"
    if not isinstance(entry, dict):
        raise ModelError(f"{where}: expected a [[joint]] table with a, alpha, d, theta, found {_shown(entry)}")
    unknown = set(entry) - _DH_JOINT_KEYS
    if unknown:
        raise ModelError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}"
                         f"{key_hint(unknown, _DH_JOINT_KEYS)}; expected "
                         f"{', '.join(sorted(_DH_JOINT_KEYS))}")
    for key in ("a", "alpha", "d", "theta"):
        if key not in entry:
            raise ModelError(f"{where}: missing key '{key}'")
    kind = entry.get("type", REVOLUTE)
    if kind not in (REVOLUTE, PRISMATIC):
        raise ModelError(f"{where}: type: expected 'revolute' or 'prismatic', found {_shown(kind)}")
    name = entry.get("name", f"joint{k}")
    if not isinstance(name, str) or not name:
        raise ModelError(f"{where}: name: expected a joint name, found {_shown(name)}")
    reading_unit = to_rad if kind == REVOLUTE else to_m
    limits = entry.get("limits", [-180.0, 180.0] if kind == REVOLUTE and angle_unit == "deg" else [-math.pi, math.pi])
    lower, upper = (_bounded(v, reading_unit, kind == REVOLUTE, f"{where}, limits", "a joint limit")
                    for v in _numbers(limits, 2, f"{where}, limits", "[lower, upper] (2 numbers)"))
    if not lower < upper:
        raise ModelError(f"{where}: limits [{limits[0]}, {limits[1]}] are not increasing")
    def length(key):
        return _bounded(_number(entry[key], f"{where}, {key}"), to_m, False, f"{where}, {key}", "a length")

    def angle(key):
        value = _number(entry.get(key, 0.0), f"{where}, {key}")
        if angle_unit == "rad" and abs(value) > 2 * math.pi * (1 + 1e-9):   # a constant angle: degrees, mislabelled
            raise ModelError(f"{where}, {key}: {value:g} rad is beyond 2 pi; expected an angle in rad as angle_unit "
                             "says (a value in degrees? then angle_unit = \"deg\")")
        return _bounded(value, to_rad, True, f"{where}, {key}", "an angle")

    return DHRow(name=name, kind=kind, a=length("a"), alpha=angle("alpha"), d=length("d"), theta=angle("theta"),
                 beta=angle("beta"),
                 limits=(lower, upper), convention="Hayati" if "beta" in entry else "DH")


def load_dh_toml(path: str | os.PathLike) -> SerialChain:
    """Read a DH table file (TOML; format in docs/robots.md) into a chain.

    Raises
    ------
    ModelError
        On a file that is not a readable regular TOML file of at most 16 MiB, an unknown or
        missing key, a wrong type, or an unknown unit, naming the file and key, what was
        expected and what was found (never the file's text).
    """
    path = Path(path)
    return dh_chain_from_text(read_text(path, error=ModelError, what="a DH table (TOML text)", limit=TOML_LIMIT), path)


def dh_chain_from_text(text: str, path: str | os.PathLike = "<DH table>") -> SerialChain:
    """A chain from the text of a DH table file (:func:`load_dh_toml`); ``path`` names it in messages."""
    path = Path(path)
    doc = loads_toml(text, path, error=ModelError, what="a DH table")
    unknown = set(doc) - _DH_TOP_KEYS
    if unknown:
        raise ModelError(f"{path}: unknown key(s) {', '.join(sorted(unknown))}"
                         f"{key_hint(unknown, _DH_TOP_KEYS)}; expected "
                         f"{', '.join(sorted(_DH_TOP_KEYS))}")
    for key in ("name", "description"):
        if key in doc and not isinstance(doc[key], str):
            raise ModelError(f"{path}: {key}: expected a string, found {_shown(doc[key])}")
    length_unit = _unit(doc, "length_unit", _LENGTH_UNITS, "m", str(path))
    angle_unit = _unit(doc, "angle_unit", _ANGLE_UNITS, "deg", str(path))
    to_m, to_rad = _LENGTH_UNITS[length_unit], _ANGLE_UNITS[angle_unit]
    entries = doc.get("joint")
    if not isinstance(entries, list) or not entries:
        raise ModelError(f"{path}: joint: expected one [[joint]] table per joint, found {_shown(entries)}")
    rows = [_dh_row(entry, k, path, to_m, to_rad, angle_unit) for k, entry in enumerate(entries, start=1)]
    names = [row.name for row in rows]
    if len(set(names)) != len(names):
        twice = sorted({name for name in names if names.count(name) > 1})
        raise ModelError(f"{path}: joint name(s) {', '.join(twice)} used twice; expected one name per joint")
    tool = doc.get("tool", {})
    if not isinstance(tool, dict) or set(tool) - {"point"}:
        raise ModelError(f"{path}: [tool]: expected a table with only 'point', found {_shown(tool)}")
    tool_point = np.array([_bounded(v, to_m, False, f"{path}: [tool] point", "a length") for v in
                           _numbers(tool.get("point", [0.0, 0.0, 0.0]), 3, f"{path}: [tool] point", "[x, y, z] (3 numbers)")])
    base = None
    if "base" in doc:
        table = doc["base"]
        if not isinstance(table, dict) or set(table) - {"xyz", "rpy"}:
            raise ModelError(f"{path}: [base]: expected a table with xyz and rpy (DH frame 0 in the root frame), "
                             f"found {_shown(table)}")
        xyz = np.array([_bounded(v, to_m, False, f"{path}: [base] xyz", "a length") for v in
                        _numbers(table.get("xyz", [0.0, 0.0, 0.0]), 3, f"{path}: [base] xyz", "[x, y, z] (3 numbers)")])
        rpy = np.array([_bounded(v, to_rad, True, f"{path}: [base] rpy", "an angle") for v in
                        _numbers(table.get("rpy", [0.0, 0.0, 0.0]), 3, f"{path}: [base] rpy", "[roll, pitch, yaw] (3 numbers)")])
        base = transform(matrix_from_rpy(rpy), xyz)
    scales = [to_rad if row.kind == REVOLUTE else to_m for row in rows]
    home = doc.get("home")
    if home is not None:
        home = np.array([_bounded(v, scale, row.kind == REVOLUTE, f"{path}: home",
                                  f"a reading of joint {k + 1} ({row.name})") for k, (v, scale, row) in
                         enumerate(zip(_numbers(home, len(rows), f"{path}: home", f"{len(rows)} readings (one per joint)"),
                                       scales, rows))])
    coupling = None
    if "coupling" in doc:
        coupling = coupling_from_toml(doc["coupling"], scales, where=f"{path}: coupling", error=ModelError,
                                      source=str(path))
    if "rated_payload" in doc:       # read again where a session declares a [payload]; checked as the file is read
        rated_payload_value(doc["rated_payload"], f"{path}: rated_payload")
    name = doc.get("name", path.stem)
    return chain_from_dh(rows, name=name, tool_point=tool_point, home=home, source=str(path), base=base,
                         coupling=coupling)


# ---------------------------------------------------------------------------------------------
# from a URDF (through Pinocchio)

URDF_LIMIT = 64 * MIB  #: largest URDF parsed


@contextlib.contextmanager
def _quiet_stderr():
    """Send file descriptor 2 to /dev/null for the block (C libraries' messages), then restore it."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)

def load_urdf(path: str | os.PathLike, root: str | None = None, tip: str | None = None,
              name: str | None = None) -> SerialChain:
    """Build the chain from link ``root`` to link ``tip`` of a URDF (a tree is cut to that chain).

    Fixed joints are folded into the placements; continuous joints become revolute joints with
    limits of +-2 pi. Without ``root``, the URDF's root link is used; without ``tip``, the
    deepest link of the tree. A plain serial URDF is read directly (:mod:`.urdf_chain`, the
    same chain without Pinocchio's import); anything else through Pinocchio.
    """
    path = Path(path)
    for key, link in (("root", root), ("tip", tip)):
        if link is not None and (not isinstance(link, str) or not link):
            raise ModelError(f"{path}: {key}: expected a link name, found {_shown(link)}")
    problem = file_problem(path)
    if problem:
        raise ModelError(f"{path}: {problem}; expected a URDF file")
    if path.stat().st_size > URDF_LIMIT:
        raise ModelError(f"{path}: {path.stat().st_size / MIB:.1f} MiB; expected a URDF of at most {URDF_LIMIT // MIB} MiB")
    check_urdf_file(path)                # (the writers of robot.urdf walk its tree)
    direct = direct_chain(path, root, tip)
    if direct is None:
        return checked_limits(_pinocchio_chain(path, root, tip, name), path)
    joints, tool, root, tip = direct
    return checked_limits(SerialChain(name=name or path.stem, source=str(path), root_link=root, tip_link=tip, tool=tool,
                                      joints=tuple(Joint(name=n, kind=kind, origin=origin, axis=axis, limits=limits)
                                                   for n, kind, origin, axis, limits in joints)), path)


def _pinocchio_chain(path: Path, root: str | None, tip: str | None, name: str | None) -> SerialChain:
    """:func:`load_urdf` through Pinocchio's URDF parser (its messages for a file it refuses)."""
    import pinocchio as pin

    try:
        with _quiet_stderr():  # urdfdom prints the file's names and lines to stderr on errors
            model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError):
        raise ModelError(f"{path}: not a valid URDF (Pinocchio's URDF parser refused it)") from None
    bodies = {frame.name: i for i, frame in enumerate(model.frames) if frame.type == pin.FrameType.BODY}
    if root is None:
        root = next(iter(bodies))
    if tip is None:
        depth = {i: len(model.supports[model.frames[i].parentJoint]) for i in bodies.values()}
        tip = model.frames[max(depth, key=lambda i: (depth[i], i))].name
    for link in (root, tip):
        if link not in bodies:
            raise ModelError(f"{path}: no link '{link}' (links: {', '.join(bodies)})")
    root_frame, tip_frame = model.frames[bodies[root]], model.frames[bodies[tip]]
    path_ids = []
    joint_id = tip_frame.parentJoint
    while joint_id != root_frame.parentJoint:
        if joint_id == 0:
            raise ModelError(f"{path}: link '{root}' is not an ancestor of link '{tip}'")
        path_ids.append(joint_id)
        joint_id = model.parents[joint_id]
    path_ids.reverse()
    if not path_ids:
        raise ModelError(f"{path}: no moving joint between '{root}' and '{tip}'")
    joints = []
    neutral = pin.neutral(model)
    for k, jid in enumerate(path_ids):
        joint_model = model.joints[jid]
        short = joint_model.shortname()
        if joint_model.nv != 1:
            raise ModelError(f"{path}: joint '{model.names[jid]}' ({short}) has {joint_model.nv} degrees of freedom; only 1-DOF joints are supported")
        data = joint_model.createData()
        joint_model.calc(data, neutral)
        motion = np.asarray(data.S).ravel()
        prismatic = np.linalg.norm(motion[:3]) > 0.5
        axis = motion[:3] if prismatic else motion[3:]
        origin = np.asarray(model.jointPlacements[jid].homogeneous)
        if k == 0:
            origin = np.asarray(root_frame.placement.inverse().homogeneous) @ origin
        if joint_model.nq == 2:  # continuous (unbounded) joint
            limits = (-2 * math.pi, 2 * math.pi)
        else:
            iq = joint_model.idx_q
            limits = (float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq]))
            if not (math.isfinite(limits[0]) and math.isfinite(limits[1]) and limits[0] < limits[1]):
                limits = (-2 * math.pi, 2 * math.pi) if not prismatic else (-1.0, 1.0)
        length = float(np.linalg.norm(axis)) if np.isfinite(axis).all() else 0.0
        if not length > 1e-9:
            raise ModelError(f"{path}: joint '{model.names[jid]}': its axis is {_shown(axis.tolist())}; expected a "
                             "direction (a nonzero 'xyz' of its <axis>)")
        joints.append(Joint(name=model.names[jid], kind=PRISMATIC if prismatic else REVOLUTE,
                            origin=origin, axis=axis / length, limits=limits))
    return SerialChain(name=name or path.stem, joints=tuple(joints), tool=np.asarray(tip_frame.placement.homogeneous),
                       source=str(path), root_link=root, tip_link=tip)


# ---------------------------------------------------------------------------------------------
# example-robot-data and the shipped robots/

#: Arms of example-robot-data: URDF path below its robots/ folder, root link, tip link.
EXAMPLE_ROBOTS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "base_link", "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "base_link", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_link8"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_base", "link_eef"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_link_base", "j2s6s200_end_effector"),
    "z1": ("z1_description/urdf/z1.urdf", "link00", "gripperStator"),
    "so101": ("so_arm_description/urdf/so101.urdf", "base_link", "gripper_frame_link"),
    "so100": ("so_arm_description/urdf/so100.urdf", "base", "gripper"),
    "tiago": ("tiago_description/robots/tiago.urdf", "base_footprint", "wrist_ft_tool_link"),
}


def example_robot_data_dir() -> Path:
    """The installed ``share/example-robot-data/robots`` folder of the example-robot-data wheel."""
    candidates = []
    if os.environ.get("EXAMPLE_ROBOT_DATA_DIR"):
        candidates.append(Path(os.environ["EXAMPLE_ROBOT_DATA_DIR"]))
    prefixes = [Path(sys.prefix)] + [Path(p) for p in site.getsitepackages()] + [Path(p) for p in sys.path if p]
    for prefix in prefixes:
        candidates += [prefix / "share/example-robot-data/robots",
                       prefix / "cmeel.prefix/share/example-robot-data/robots"]
    for candidate in candidates:
        if (candidate / "ur_description").is_dir():
            return candidate
    raise ModelError("example-robot-data is not installed (pip install example-robot-data): "
                     "its URDF folder share/example-robot-data/robots was not found")


def shipped_robots() -> dict[str, Path]:
    """The DH tables shipped in ``robots/`` by name (file stem)."""
    folder = resources.files("calibrate.robots")
    return {Path(entry.name).stem: Path(str(entry)) for entry in folder.iterdir()
            if entry.name.endswith(".toml") and not entry.name.startswith("hand")}


def robot_path(spec: str | os.PathLike, base_dir: str | os.PathLike | None = None) -> tuple[Path, str | None]:
    """Where a robot file named by ``spec`` is, and a note when the choice was not obvious.

    An absolute path is taken as it is. A relative one is looked up in ``base_dir`` (the
    session's folder) and in the working directory: the session folder's wins when both exist
    (a session means the same wherever it is run from), and the note says so; the working
    directory's is used when only it exists.

    Raises
    ------
    ModelError
        When neither place holds anything by that name.
    """
    path = Path(spec)
    if path.is_absolute() or base_dir is None:
        return path, None
    in_session, in_cwd = Path(base_dir) / path, Path.cwd() / path
    found = [p for p in (in_session, in_cwd) if os.path.lexists(p)]
    if not found:
        raise ModelError(f"robot file '{spec}' does not exist in the session folder {Path(base_dir)} nor in the working "
                         f"directory {Path.cwd()}{missing_file_hint(base_dir, str(path), 'the session folder')}; expected a .toml DH table "
                         "or a .urdf")
    if len(found) == 2 and os.path.realpath(in_session) != os.path.realpath(in_cwd):   # (realpath: a loop is no error)
        return in_session, (f"robot file '{spec}' exists in the session folder and in the working directory; the "
                            "session folder's is used")
    return found[0], None


def load_model(spec: str | os.PathLike, *, root: str | None = None, tip: str | None = None,
               base_dir: str | os.PathLike | None = None) -> SerialChain:
    """A chain from a robots/ name, an example-robot-data name, or a path to a .toml, a .urdf or the
    ``truth.json`` of a simulated arm session (:func:`calibrate.kinematics.truth.load_truth`).

    Relative paths are looked up in ``base_dir`` (e.g. the folder of a session file) and in the
    working directory, the former first (:func:`robot_path`).
    """
    if not isinstance(spec, (str, os.PathLike)) or not str(spec):
        raise ModelError(f"robot: expected a robots/ name, an example-robot-data name or a path, found {_shown(spec)}")
    for key, link in (("root", root), ("tip", tip)):
        if link is not None and (not isinstance(link, str) or not link):
            raise ModelError(f"{key}: expected a link name, found {_shown(link)}")
    text = str(spec)
    shipped = shipped_robots()
    if text in shipped:
        return load_dh_toml(shipped[text])
    if text in EXAMPLE_ROBOTS:
        relative, default_root, default_tip = EXAMPLE_ROBOTS[text]
        chain = load_urdf(example_robot_data_dir() / relative, root or default_root, tip or default_tip, name=text)
        return replace(chain, source=f"example-robot-data:{text}")
    suffix = Path(text).suffix.lower()
    if suffix == ".json":                       # a simulator's truth.json: the true robot is a robot model too
        return load_truth(robot_path(text, base_dir)[0])
    if suffix not in (".toml", ".urdf"):
        known = list(shipped) + list(EXAMPLE_ROBOTS)
        raise ModelError(
            f"unknown robot '{text}'{did_you_mean(text, known)}: expected a robots/ name ({', '.join(sorted(shipped))}), an "
            f"example-robot-data name ({', '.join(EXAMPLE_ROBOTS)}), a path to a .toml DH table or a .urdf, or a "
            "simulated arm session's truth.json")
    path, _ = robot_path(text, base_dir)
    return load_dh_toml(path) if suffix == ".toml" else load_urdf(path, root, tip)


def load_truth(path: str | os.PathLike) -> SerialChain:
    """The true robot of a simulated arm session, from its ``truth.json`` (:mod:`.truth`)."""
    table = read_truth(path)
    return chain_from_dh([DHRow(**row) for row in table.rows], name=f"{table.robot} (truth)",
                         tool_point=table.tool_point, home=table.home, source=table.source)
