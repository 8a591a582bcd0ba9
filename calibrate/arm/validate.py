"""Scripted checks of a calibrated robot: against a nominal model, at held-out poses, or both.

:func:`validate` is what ``calibrate validate`` runs; it reads an output folder of
``calibrate arm`` (``calibration.json``) and returns a :class:`ValidationResult` (SI units, every
key naming its unit) whose ``passed`` decides the exit status (0 pass, 3 fail; bad input raises
:class:`ValidationInputError`, 1; a nominal that is another robot, :class:`WrongRobotError`, 2).

A nominal is the wrong robot when its joint count or joint types differ, or when an identified
``a``, ``d`` or ``alpha`` differs from the calibrated one by more than :data:`WRONG_ROBOT_LENGTH`
or :data:`WRONG_ROBOT_ANGLE` (by magnitude, so a description that chose the other sign of an
``x`` axis is still the same robot): no calibration moves an axis that far, another model does.

Against a nominal model the nominal table is placed at the identified base (the gauge makes the
two tables line up), then the remaining rigid offset is removed by a best-fit alignment of the tool
point over the workspace: how the robot stands in the cell is not an error of the robot. Per
joint, the axis direction and position deviations at home and the identified DH parameters are
judged; over random configurations within the limits, the tool point (the nominal tool point, fixed
in the last link, on both models, so the tool definition does not count as a deviation).

At held-out poses, the measured TCP marker is compared with the calibrated model's prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import CalibrationError, FitError
from ..io.capture import Capture
from ..io.session import ArmSession
from ..kinematics.chain import DHRow, SerialChain, chain_from_dh, load_model
from ..kinematics.geometry import angle_between, rotation_angle, transform_from_points
from .compliance import compliance_from_document
from .document import read_calibration_document

KEYS = ("a", "alpha", "d", "theta", "beta")
_ANGLES = ("alpha", "theta", "beta")
#: the JSON Schema of ``calibrate validate --json`` (``calibrate/schemas/validation.schema.json``, its ``$id``)
VALIDATION_FORMAT = 1
VALIDATION_SCHEMA = f"urn:calibrate:schema:validation:{VALIDATION_FORMAT}"
#: a nominal whose identified a or d differs by more than this (m), or alpha (rad), is another robot
WRONG_ROBOT_LENGTH = 0.05
WRONG_ROBOT_ANGLE = math.radians(10.0)


class ValidationInputError(CalibrationError, ValueError):
    """Input that ``calibrate validate`` cannot judge (exit status 1, refused input)."""


class WrongRobotError(ValidationInputError):
    """A nominal model that describes another robot: other joints, or geometry no calibration explains."""


@dataclass(frozen=True)
class Tolerance:
    """Tolerances, SI: ``length`` in m, ``angle`` in rad."""

    length: float = 1e-3
    angle: float = math.radians(0.1)

    def limit(self, key: str) -> float:
        return self.angle if key in _ANGLES else self.length


@dataclass(frozen=True, eq=False)
class CalibratedRobot:
    """What ``calibration.json`` says about the robot (SI units)."""

    path: Path
    rows: tuple[DHRow, ...]
    status: list
    base: np.ndarray
    tool_point: np.ndarray
    home: np.ndarray
    tcp_marker: str | None
    nominal: str
    axis_points: np.ndarray
    markers: dict = field(default_factory=dict)   #: label -> (link, position (3,) on it, m), where calibrated
    coupling: tuple | None = None                  #: (matrix, offset): physical = matrix @ readings + offset
    compliance: object | None = None               #: the :class:`~calibrate.arm.compliance.Compliance` identified
    #: sha256 -> file name of every capture the calibration fitted (calibration.json's inputs: sweeps, poses)
    fitted: dict = field(default_factory=dict)

    def chain(self, tool_point=None):
        return chain_from_dh(self.rows, tool_point=self.tool_point if tool_point is None else tool_point)

    def deflected(self, q) -> np.ndarray:
        """The joint values the calibrated arm takes at physical joint values ``q`` (m, n), under gravity."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return q if self.compliance is None else self.compliance.deflected(q)


@dataclass(frozen=True, eq=False)
class JointCheck:
    """One joint against the nominal (SI): axis direction and position at home, DH row differences.

    ``status`` per parameter is "identified", "gauge" or "convention"; only identified ones are judged.
    """

    joint: int
    name: str
    direction_rad: float
    position_m: float | None
    differences: dict          #: parameter -> calibrated minus nominal (m or rad, angles wrapped)
    status: dict
    failures: tuple[str, ...]

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass(frozen=True, eq=False)
class Check:
    """One check and its evidence, SI units (the keys say which).

    ``kind`` "nominal": ``joints``, ``tcp`` over random configurations (``mean_m``, ``rms_m``,
    ``max_m``, ``configurations``) and the rigid ``alignment`` removed (``translation_m``,
    ``rotation_rad``). ``kind`` "poses": ``tcp`` over the poses (``poses`` counts those seen) and
    ``poses_m``, the error per pose (None where the marker is missing).
    """

    kind: str
    against: str
    joints: tuple[JointCheck, ...] = ()
    tcp: dict = field(default_factory=dict)
    poses_m: list = field(default_factory=list)
    alignment: dict = field(default_factory=dict)
    markers: dict = field(default_factory=dict)     #: poses: label -> {"rms_m", "max_m", "samples"} of every calibrated marker
    failures: tuple[str, ...] = ()
    #: poses: the captures checked that the calibration itself fitted (by sha256): then these poses are not held out
    fitted: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass(frozen=True, eq=False)
class ValidationResult:
    """The verdict of ``calibrate validate``: a nominal check, a poses check, or both."""

    tolerance: Tolerance
    nominal: Check | None = None
    poses: Check | None = None

    @property
    def checks(self) -> tuple[Check, ...]:
        return tuple(check for check in (self.nominal, self.poses) if check is not None)

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    @property
    def failures(self) -> tuple[str, ...]:
        return tuple(failure for check in self.checks for failure in check.failures)

    def to_dict(self) -> dict:
        """The document of ``calibrate validate --json``: mm and degrees, every key naming its unit."""
        def joint(j: JointCheck) -> dict:
            return {"joint": j.joint, "name": j.name, "direction_deg": math.degrees(j.direction_rad),
                    "position_mm": None if j.position_m is None else j.position_m * 1e3,
                    "differences": {f"{key}_{'deg' if key in _ANGLES else 'mm'}":
                                    math.degrees(value) if key in _ANGLES else value * 1e3
                                    for key, value in j.differences.items()},
                    "status": dict(j.status), "judged": {key: value == "identified" for key, value in j.status.items()},
                    "passed": j.passed, "failures": list(j.failures)}

        def check(c: Check | None) -> dict | None:
            if c is None:
                return None
            tcp = {key.replace("_m", "_mm"): value * 1e3 for key, value in c.tcp.items() if key.endswith("_m")}
            tcp.update({key: value for key, value in c.tcp.items() if not key.endswith("_m")})
            out = {"kind": c.kind, "against": c.against, "passed": c.passed, "failures": list(c.failures), "tcp": tcp}
            if c.kind == "nominal":
                out["joints"] = [joint(j) for j in c.joints]
                out["alignment"] = {"translation_mm": c.alignment["translation_m"] * 1e3,
                                    "rotation_deg": math.degrees(c.alignment["rotation_rad"])}
            else:
                out["poses_mm"] = [None if e is None else e * 1e3 for e in c.poses_m]
                out["held_out"] = not c.fitted
                out["fitted_captures"] = list(c.fitted)
                out["markers_mm"] = {label: {"mean": m["mean_m"] * 1e3, "rms": m["rms_m"] * 1e3, "max": m["max_m"] * 1e3,
                                             "samples": m["samples"]}
                                     for label, m in c.markers.items()}
            return out

        return {"format": VALIDATION_FORMAT, "schema": VALIDATION_SCHEMA, "passed": self.passed,
                "tolerance": {"length_mm": self.tolerance.length * 1e3, "angle_deg": math.degrees(self.tolerance.angle)},
                "failures": list(self.failures), "nominal": check(self.nominal), "poses": check(self.poses)}


def load_calibration(out) -> CalibratedRobot:
    """Read an output folder (or its ``calibration.json``) of ``calibrate arm``."""
    path, document = read_calibration_document(out, error=ValidationInputError)
    try:
        rows = tuple(DHRow(name=j["name"], kind=j["type"], a=j["a"], alpha=j["alpha"], d=j["d"], theta=j["theta"],
                           beta=j["beta"], limits=tuple(j["limits"]), convention=j["convention"]) for j in document["joints"])
        source = document.get("tool_source", "")
        return CalibratedRobot(path=path, rows=rows, status=[j.get("status", {}) for j in document["joints"]],
                               base=np.array(document["base"], dtype=float),
                               tool_point=np.array(document["tool"], dtype=float)[:3, 3], home=np.array(document["home"]),
                               tcp_marker=source[len("marker "):] if source.startswith("marker ") else None,
                               nominal=document["robot"]["nominal"],
                               axis_points=np.array([a["point"] for a in document["axes"]], dtype=float),
                               markers={label: (int(m["link"]), np.array(m["local_m"], dtype=float))
                                        for label, m in document.get("markers", {}).items() if "local_m" in m},
                               coupling=None if not document.get("coupling") else (
                                   np.array(document["coupling"]["matrix"], dtype=float),
                                   np.array(document["coupling"]["offset"], dtype=float)),
                               compliance=compliance_from_document(document, path, error=ValidationInputError),
                               fitted={str(entry["sha256"]): str(entry["file"]) for entry in document.get("inputs") or []
                                       if entry.get("role") in ("sweep", "poses") and "sha256" in entry})
    except (KeyError, TypeError, ValueError) as exc:
        raise ValidationInputError(f"{path}: missing or malformed entry ({exc})") from exc


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _kinds(kinds) -> str:
    return "".join(kind[0].upper() for kind in kinds)


def _check_joints(kinds, candidate: SerialChain, label: str, what: str) -> None:
    found = [joint.kind for joint in candidate.joints]
    if len(found) != len(kinds) or found != list(kinds):
        raise WrongRobotError(f"wrong robot: {label} has {len(found)} joints ({_kinds(found)}), {what} "
                              f"{len(kinds)} ({_kinds(kinds)})")


def _check_geometry(rows, status, candidate: SerialChain, home, label: str, what: str) -> None:
    from ..kinematics.dh import dh_chain_rows

    candidate_rows, _ = dh_chain_rows(candidate, home, sign_reference=rows)
    for k, (row, other) in enumerate(zip(rows, candidate_rows)):
        for key in ("a", "d", "alpha"):
            if status[k].get(key, "identified") != "identified":
                continue
            if key == "alpha":
                difference, limit = abs(abs(_wrap(row.alpha)) - abs(_wrap(other.alpha))), WRONG_ROBOT_ANGLE
                shown, unit, bound = math.degrees(difference), "deg", math.degrees(limit)
            else:
                mine, theirs = getattr(row, key), getattr(other, key)
                difference = abs(abs(mine) - abs(theirs)) if key == "a" else abs(mine - theirs)
                limit, shown, unit, bound = WRONG_ROBOT_LENGTH, difference * 1e3, "mm", WRONG_ROBOT_LENGTH * 1e3
            if difference > limit:
                raise WrongRobotError(f"wrong robot: {label} is not {what}: joint {k + 1} ({row.name}) {key} differs by "
                                      f"{shown:.1f} {unit}, more than the {bound:g} {unit} any calibration explains")


def check_same_robot(reference: SerialChain, candidate: SerialChain, home, *, label: str | None = None) -> None:
    """Refuse ``candidate`` (a nominal model) when it is not a description of the ``reference`` robot.

    Raises
    ------
    WrongRobotError
        Another joint count or joint types, or an identified ``a``, ``d`` or ``alpha`` that differs
        by more than :data:`WRONG_ROBOT_LENGTH` / :data:`WRONG_ROBOT_ANGLE` (see the module docstring).
    """
    from ..kinematics.dh import ParallelThresholds, dh_chain_rows, parameter_status

    label = label or f"the nominal {candidate.name}"
    what = f"the session's robot {reference.name}"
    _check_joints([joint.kind for joint in reference.joints], candidate, label, what)
    home = np.asarray(home, dtype=float)
    rows, _ = dh_chain_rows(reference, home)
    _, directions = reference.axis_lines(home)
    _check_geometry(rows, parameter_status(rows, directions, ParallelThresholds()), candidate, home, label, what)


def validate_against(robot: CalibratedRobot, nominal_spec: str, tolerance: Tolerance = Tolerance(), *,
                     configurations: int = 1000, rng: np.random.Generator | None = None) -> Check:
    """Compare the calibrated robot with a nominal model (see module docstring)."""
    from ..kinematics.dh import dh_chain_rows

    try:
        nominal_model = load_model(nominal_spec, base_dir=".")
    except CalibrationError as exc:
        raise ValidationInputError(str(exc)) from exc
    what = f"the calibrated robot ({robot.nominal})"
    same_name = robot.nominal in (str(nominal_spec), nominal_model.name)   # say so, not "ur5 is not ... (ur5)"
    _check_joints([row.kind for row in robot.rows], nominal_model, str(nominal_spec),
                  "the robot calibrated under the same name" if same_name else what)
    _check_geometry(robot.rows, robot.status, nominal_model, robot.home, str(nominal_spec),
                    "the robot calibrated under the same name (the name agrees, the geometry does not)" if same_name
                    else what)
    rng = rng or np.random.default_rng(0)
    nominal_rows, nominal_tool = dh_chain_rows(nominal_model, robot.home, sign_reference=robot.rows)
    nominal = chain_from_dh(nominal_rows, tool_point=nominal_tool)
    # one physical point on both: the nominal tool point fixed in the last link's frame (frame n
    # itself is a gauge choice that may differ between the two tables)
    calibrated = replace(robot.chain(), tool=nominal.tool)
    lower = np.array([row.limits[0] for row in robot.rows])
    upper = np.array([row.limits[1] for row in robot.rows])
    q = lower + (upper - lower) * rng.random((configurations, len(robot.rows)))
    target = (robot.base @ calibrated.tool_pose(q))[:, :3, 3]
    placed = (robot.base @ nominal.tool_pose(q))[:, :3, 3]
    alignment = transform_from_points(placed, target)
    nominal_base = alignment @ robot.base
    predicted = (nominal_base @ nominal.tool_pose(q))[:, :3, 3]
    deviation = np.linalg.norm(target - predicted, axis=1)
    tcp = {"mean_m": float(deviation.mean()), "rms_m": float(np.sqrt((deviation ** 2).mean())),
           "max_m": float(deviation.max()), "configurations": configurations}
    aligned = {"translation_m": float(np.linalg.norm(alignment[:3, 3])), "rotation_rad": rotation_angle(alignment[:3, :3])}
    points_c, directions_c = calibrated.axis_lines(robot.home)
    points_n, directions_n = nominal.axis_lines(robot.home)
    rc, tc = robot.base[:3, :3], robot.base[:3, 3]
    rn, tn = nominal_base[:3, :3], nominal_base[:3, 3]
    joints, failures = [], []
    for k, (row, reference) in enumerate(zip(robot.rows, nominal_rows)):
        dc, dn = rc @ directions_c[k], rn @ directions_n[k]
        direction = angle_between(dc, dn)
        pc = rc @ points_c[k] + tc
        reference_point = robot.axis_points[k] if k < len(robot.axis_points) else pc
        on_line = pc + ((reference_point - pc) @ dc) * dc
        offset = on_line - (rn @ points_n[k] + tn)
        position = float(np.linalg.norm(offset - (offset @ dn) * dn)) if row.kind == "revolute" else None
        differences, status, joint_failures = {}, {}, []
        for key in KEYS:
            delta = getattr(row, key) - getattr(reference, key)
            differences[key] = _wrap(delta) if key in _ANGLES else delta
            status[key] = robot.status[k].get(key, "identified")
            if status[key] == "identified" and abs(differences[key]) > tolerance.limit(key):
                joint_failures.append(f"{key} differs by {_shown(key, differences[key])}")
        if direction > tolerance.angle:
            joint_failures.append(f"axis direction off by {math.degrees(direction):.4g} deg")
        if position is not None and position > tolerance.length:
            joint_failures.append(f"axis position off by {position * 1e3:.4g} mm")
        joints.append(JointCheck(k + 1, row.name, direction, position, differences, status, tuple(joint_failures)))
        failures += [f"joint {k + 1} ({row.name}): {text}" for text in joint_failures]
    if tcp["max_m"] > tolerance.length:
        failures.append(f"tool point deviates by up to {tcp['max_m'] * 1e3:.3f} mm over {configurations} configurations")
    return Check(kind="nominal", against=str(nominal_spec), joints=tuple(joints), tcp=tcp, alignment=aligned,
                 failures=tuple(failures))


def _shown(key: str, value: float) -> str:
    return f"{math.degrees(value):+.4g} deg" if key in _ANGLES else f"{value * 1e3:+.4g} mm"


def validate_poses(robot: CalibratedRobot, source, tolerance: Tolerance = Tolerance(), *,
                   allow_outside: bool = False) -> Check:
    """Measured TCP marker vs the calibrated prediction at held-out poses.

    ``source`` is a session folder (its ``[validation]`` table, else its ``[[poses]]`` held out:
    the same static-pose declaration ``calibrate arm`` reads, readings through the session's
    coupling) or a C3D file whose analog channels ``q1..qn`` carry the readings of every frame.
    With a session, every marker the calibration placed on a link is compared too (``markers``).
    """
    from ..io.reader import read_capture
    from ..io.session import load_arm_session

    source = Path(source)
    if robot.tcp_marker is None and not robot.markers:
        raise ValidationInputError(f"{robot.path}: the calibration has no TCP marker, so poses cannot be checked")
    try:
        if source.is_dir() or source.suffix == ".toml":
            session = load_arm_session(source, allow_outside=allow_outside)
            sets = [session.validation] if session.validation is not None else list(session.poses)
            if not sets:
                raise ValidationInputError(f"{session.path}: no [validation] table or [[poses]] with held-out poses")
            captures = [read_capture(pose_set.source) for pose_set in sets]
            for pose_set, capture in zip(sets, captures):
                if capture.n_frames != len(pose_set.poses):
                    raise ValidationInputError(f"{capture.name}: {len(pose_set.poses)} poses but {capture.n_frames} frames; "
                                               "expected one frame per pose, in order")
            readings = [session.coupling.physical(p.poses) if session.coupling is not None else p.poses for p in sets]
            if readings[0].shape[1] != len(robot.rows):
                raise ValidationInputError(f"{session.path}: poses have {readings[0].shape[1]} readings, the robot "
                                           f"{len(robot.rows)} joints")
            markers = _marker_errors(robot, captures, readings)
            capture = _stacked(captures, [len(p.poses) for p in sets])
            poses = np.concatenate(readings)
            files = [Path(p.capture) for p in sets]
        else:
            capture = read_capture(source)
            poses = _poses_from_channels(capture, robot)
            if robot.coupling is not None:   # the channels are the controller's readings, the model physical
                matrix, offset = robot.coupling
                poses = poses @ matrix.T + offset
            markers = {}
            files = [source]
    except ValidationInputError:
        raise
    except CalibrationError as exc:
        raise ValidationInputError(str(exc)) from exc
    fitted = _fitted(robot, files)
    if robot.tcp_marker is None:
        if not markers:
            raise ValidationInputError(f"{source}: none of the calibration's markers ({', '.join(robot.markers)}) is in "
                                       "the held-out captures")
        failures = [f"marker '{label}': off by up to {m['max_m'] * 1e3:.3f} mm" for label, m in markers.items()
                    if m["max_m"] > tolerance.length]
        return Check(kind="poses", against=str(source), markers=markers, failures=tuple(failures), fitted=fitted,
                     tcp={"mean_m": max(m["mean_m"] for m in markers.values()),
                          "rms_m": max(m["rms_m"] for m in markers.values()),
                          "max_m": max(m["max_m"] for m in markers.values()), "poses": len(poses)})
    if poses.shape[1] != len(robot.rows):
        raise ValidationInputError(f"{source}: poses have {poses.shape[1]} readings, the robot {len(robot.rows)} joints")
    if capture.n_frames != len(poses):
        raise ValidationInputError(f"{capture.name}: {len(poses)} poses but {capture.n_frames} frames; expected one "
                                   "frame per pose, in order")
    try:
        measured = capture.marker(robot.tcp_marker)[:len(poses)]
    except KeyError as exc:
        raise ValidationInputError(f"{capture.name}: no marker '{robot.tcp_marker}' (the calibration's TCP marker)") from exc
    predicted = (robot.base @ robot.chain().tool_pose(robot.deflected(poses)))[:, :3, 3]
    error = np.linalg.norm(measured - predicted, axis=1)
    seen = np.isfinite(error)
    if not seen.any():
        raise ValidationInputError(f"{capture.name}: marker '{robot.tcp_marker}' is missing in every pose")
    tcp = {"mean_m": float(error[seen].mean()), "rms_m": float(np.sqrt((error[seen] ** 2).mean())),
           "max_m": float(error[seen].max()), "poses": int(seen.sum())}
    failures = [f"pose {k + 1}: TCP off by {e * 1e3:.3f} mm" for k, e in enumerate(error)
                if np.isfinite(e) and e > tolerance.length]
    failures += [f"marker '{label}': off by up to {m['max_m'] * 1e3:.3f} mm" for label, m in markers.items()
                 if label != robot.tcp_marker and m["max_m"] > tolerance.length]
    return Check(kind="poses", against=str(source), tcp=tcp, markers=markers, fitted=fitted,
                 poses_m=[None if not np.isfinite(e) else float(e) for e in error], failures=tuple(failures))


def _fitted(robot: CalibratedRobot, files) -> tuple[str, ...]:
    """The names of ``files`` whose content (sha256) is a capture the calibration fitted: poses it has seen."""
    from ..io.files import sha256_of

    return tuple(Path(f).name for f in files if Path(f).is_file() and sha256_of(f) in robot.fitted)


def _stacked(captures, counts) -> Capture:
    """The first ``counts[k]`` frames of every capture, one after the other (the TCP check's frames)."""
    labels = sorted({label for capture in captures for label in capture.labels})
    blocks = []
    for capture, count in zip(captures, counts):
        block = np.full((count, len(labels), 3), np.nan)
        for m, label in enumerate(labels):
            if label in capture.labels:
                block[:, m] = capture.marker(label)[:count]
        blocks.append(block)
    return Capture(labels=tuple(labels), positions=np.concatenate(blocks), rate=captures[0].rate,
                   source=captures[0].name if len(captures) == 1 else ", ".join(c.name for c in captures))


def _marker_errors(robot: CalibratedRobot, captures, readings) -> dict:
    """Per calibrated marker seen in the held-out captures: RMS and largest 3D error (m) and samples."""
    chain = robot.chain()
    errors: dict[str, list] = {}
    for capture, q in zip(captures, readings):
        poses = robot.base @ chain.link_poses(robot.deflected(q))
        for label, (link, local) in robot.markers.items():
            if label in capture.labels:
                predicted = poses[:, link, :3, :3] @ local + poses[:, link, :3, 3]
                error = np.linalg.norm(capture.marker(label)[:len(q)] - predicted, axis=1)
                errors.setdefault(label, []).append(error[np.isfinite(error)])
    out = {}
    for label, parts in errors.items():
        e = np.concatenate(parts)
        if e.size:
            out[label] = {"mean_m": float(e.mean()), "rms_m": float(np.sqrt((e ** 2).mean())), "max_m": float(e.max()),
                          "samples": int(e.size)}
    return out


def _poses_from_channels(capture, robot: CalibratedRobot) -> np.ndarray:
    columns = []
    for k, row in enumerate(robot.rows):
        try:
            channel = capture.analog(f"q{k + 1}")
        except KeyError as exc:
            raise ValidationInputError(f"{capture.name}: no analog channel q{k + 1} with the readings of joint {k + 1}; "
                                       "give a session folder with a [validation] table instead") from exc
        unit = channel.unit.strip().lower()
        scale = {"deg": math.pi / 180, "": math.pi / 180, "rad": 1.0}.get(unit) if row.kind == "revolute" else \
            {"m": 1.0, "": 1.0, "mm": 1e-3}.get(unit)
        if scale is None:
            raise ValidationInputError(f"{capture.name}: channel q{k + 1} has unit '{channel.unit}'")
        columns.append(capture.analog_at_frames(f"q{k + 1}") * scale)
    return np.column_stack(columns)


def validate(out, *, against: str | None = None, poses=None, tol_mm: float = 1.0, tol_deg: float = 0.1,
             configurations: int = 1000, rng: np.random.Generator | None = None,
             allow_outside: bool = False) -> ValidationResult:
    """Validate a calibration folder against a nominal model (``against``), at held-out ``poses``, or both.

    Parameters
    ----------
    out : path-like
        An output folder of ``calibrate arm`` (or its ``calibration.json``).
    against : str, optional
        A nominal model: a robots/ name, an example-robot-data name, a URDF or DH file.
    poses : path-like, optional
        A session folder with a ``[validation]`` table, or a C3D file with channels ``q1..qn``.
    tol_mm, tol_deg : float
        Tolerances of lengths (mm) and angles (degrees), as on the command line.
    configurations : int
        Random configurations of the nominal check's tool-point comparison.
    rng : numpy.random.Generator, optional
        Draws those configurations (default: seed 0, so a check repeats exactly).

    Returns
    -------
    ValidationResult
        SI units: ``result.nominal.tcp["max_m"]``, ``result.poses.poses_m``, ...
    """
    if against is None and poses is None:
        raise ValidationInputError("give against (a nominal model), poses (a session or C3D file), or both")
    robot = load_calibration(out)
    tolerance = Tolerance(length=tol_mm * 1e-3, angle=math.radians(tol_deg))
    nominal = None if against is None else validate_against(robot, against, tolerance, configurations=configurations,
                                                            rng=rng)
    checked = None if poses is None else validate_poses(robot, poses, tolerance, allow_outside=allow_outside)
    return ValidationResult(tolerance=tolerance, nominal=nominal, poses=checked)


def validation_errors(session: ArmSession, chain: SerialChain, base: np.ndarray, nominal_chain: SerialChain,
                      capture: Capture, covariance=None, deflected=None) -> dict:
    """Measured TCP marker vs the calibrated and the nominal model at the held-out poses.

    ``deflected`` maps joint values to those the calibrated arm takes under gravity (its identified
    compliance, :meth:`calibrate.arm.pipeline.ArmCalibration.deflected`); None: a rigid arm.

    The nominal prediction is the nominal DH table placed at the identified base with the nominal
    tool point (what the controller computes, for the robot where it really stands).
    """
    label = session.tcp_marker
    poses = session.validation.poses
    if capture.n_frames != len(poses):
        raise FitError(f"{capture.name}: {len(poses)} validation poses but {capture.n_frames} frames; expected one frame "
                       "per pose, in order (a pose deleted from the list shifts every later one onto the wrong frame)")
    measured = capture.marker(label)[:len(poses)]
    calibrated = (base @ chain.tool_pose(poses if deflected is None else deflected(poses)))[:, :3, 3]
    nominal = (base @ nominal_chain.tool_pose(poses))[:, :3, 3]
    seen = np.isfinite(measured).all(axis=1)
    if not seen.any():
        raise FitError(f"{capture.name}: the TCP marker '{label}' is missing in all {len(poses)} validation poses; "
                       "the held-out poses cannot be checked (is it the right capture and marker?)")
    error_cal = np.linalg.norm(measured - calibrated, axis=1)
    error_nom = np.linalg.norm(measured - nominal, axis=1)

    def stats(errors):
        e = errors[seen]
        return {"mean_m": float(e.mean()), "rms_m": float(np.sqrt((e ** 2).mean())), "max_m": float(e.max())}

    result = {"capture": capture.name, "poses": len(poses), "seen": int(seen.sum()), "marker": label,
              "errors_calibrated_m": [float(e) if ok else None for e, ok in zip(error_cal, seen)],
              "errors_nominal_m": [float(e) if ok else None for e, ok in zip(error_nom, seen)],
              "calibrated": stats(error_cal), "nominal": stats(error_nom)}
    result["improvement_percent"] = 100.0 * (1.0 - result["calibrated"]["rms_m"] / result["nominal"]["rms_m"])
    if covariance is not None:
        result["predicted_std_m"] = np.sqrt(np.einsum("mii->m", covariance)).tolist()
    return result


#: a held-out pose this far (m) from the calibrated model's prediction is no model error: a robot calibrated to a
#: millimetre predicts its own poses to a few (the real TIAGo's worst held-out pose), so its readings, their order or
#: their unit, or its frame of the capture, is wrong
HELD_OUT_SUSPECT = 20e-3


def held_out_reasons(validation: dict | None) -> list[str]:
    """Verdict reasons (suspect) of the held-out poses :func:`validation_errors` measured beyond
    :data:`HELD_OUT_SUSPECT`: two poses' readings swapped in ``[validation]`` gave 261 mm RMS held out and ``ok``."""
    if not validation:
        return []
    far = [(k + 1, e) for k, e in enumerate(validation["errors_calibrated_m"]) if e is not None and e > HELD_OUT_SUSPECT]
    if not far:
        return []
    named = ", ".join(f"{k} ({e * 1e3:.1f} mm)" for k, e in far[:5]) + (", ..." if len(far) > 5 else "")
    return [f"held-out poses {named} of {validation['poses']} in {validation['capture']} lie more than "
            f"{HELD_OUT_SUSPECT * 1e3:.0f} mm from the calibrated model: check their readings in [validation] (order, "
            "unit) against the capture's frames"]
