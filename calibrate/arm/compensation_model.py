"""The two models a compensation needs (the calibrated and the nominal chain, both from DH frame 0), read from a
``calibrate arm`` folder or an in-memory calibration (:mod:`calibrate.arm.compensate` uses them).

**Tool frame.** The calibrated tool point (from the TCP marker when the session had one, else the
nominal's) on the calibrated last link; its orientation is that of the nominal tool frame, fixed
in the last DH frame as the nominal model fixes it (the last DH row is the nominal's: the gauge).
A TCP marker farther than :data:`TOOL_MATCH` from the nominal tool point is no tool's error but a
marker elsewhere on the last link (TIAGo's BL, a corner of a plate 92 mm from the flange): taken as
the tool, the compensation would bring that marker where the nominal flange was and move the robot
by the whole offset (the torso of TIAGo 3-13 cm). Then (``tool="auto"``, the default) the nominal
tool point on the calibrated last link is the tool, with a warning: the correction of the kinematics
alone; ``tool="marker"`` or ``"nominal"`` choose either.

**Coupled readings** (FANUC's J2/J3): the chains take physical joint values; the file edge maps
a table's readings to physical values through the controller's coupling (calibration.json's
declared one), and the compensating joints back to readings through the calibrated robot's (its
identified ratios), so the written ``q1..qn`` are what the controller commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ModelError
from ..kinematics.chain import REVOLUTE, DHRow, SerialChain, chain_from_dh, load_model
from ..kinematics.coupling import Coupling
from ..kinematics.dh import dh_from_axes
from ..kinematics.geometry import transform
from .compliance import compliance_from_document
from .document import contradiction, read_calibration_document
from .program_tables import CompensationError

TOOLS = ("auto", "marker", "nominal")
#: a calibrated tool point (the TCP marker) farther than this from the nominal one is not the nominal tool (m): a
#: tool's real offset from its CAD value is millimetres, a marker placed beside the tool centimetres
TOOL_MATCH = 0.010


@dataclass(frozen=True, eq=False)
class CompensationModel:
    """The two models a compensation needs, both rooted at DH frame 0 (SI units).

    Attributes
    ----------
    calibrated, nominal : SerialChain
        From frame 0 to the tool frame: the calibrated table with the calibrated tool point, the
        nominal table with the nominal tool point; both tool frames carry ``tool_rotation``.
    base : ndarray, shape (4, 4)
        Frame 0 in the capture frame (the identified mount).
    root2frame0 : ndarray, shape (4, 4)
        The nominal frame 0 in the nominal model's root frame (identity for a DH table).
    joint_units : str
        ``"deg"`` or ``"rad"``: how tables give revolute readings (prismatic ones in m).
    coupling, nominal_coupling : Coupling or None
        Controller readings to physical joint values (:mod:`calibrate.kinematics.coupling`): the
        calibrated robot's (identified entries at their values) and the controller's (as declared).
        Both chains take physical values; programs and results are readings.
    """

    calibrated: SerialChain
    nominal: SerialChain
    base: np.ndarray
    root2frame0: np.ndarray
    joint_units: str
    home: np.ndarray
    source: str = ""
    warnings: tuple[str, ...] = ()  #: about the calibration itself (a suspect verdict)
    coupling: Coupling | None = None
    nominal_coupling: Coupling | None = None
    compliance: object | None = None   #: the calibration's joint compliance and backlash (None: a rigid arm)

    def physical(self, readings: np.ndarray, *, nominal: bool) -> np.ndarray:
        """Physical joint values of readings (m, n), through the controller's coupling or the calibrated one."""
        coupling = self.nominal_coupling if nominal else self.coupling
        return readings if coupling is None else coupling.physical(readings)

    def readings(self, physical: np.ndarray, *, nominal: bool) -> np.ndarray:
        coupling = self.nominal_coupling if nominal else self.coupling
        return physical if coupling is None else coupling.readings(physical)

    @property
    def n_joints(self) -> int:
        return self.calibrated.n_joints

    @property
    def revolute(self) -> np.ndarray:
        return np.array([j.kind == REVOLUTE for j in self.calibrated.joints])

    def reading_scale(self) -> np.ndarray:
        """SI per table unit of each joint (rad per deg, or 1), shape (n,)."""
        per = math.pi / 180.0 if self.joint_units == "deg" else 1.0
        return np.where(self.revolute, per, 1.0)


def _nominal_frames(nominal: SerialChain, home: np.ndarray):
    """The nominal DH rows, tool point, frame 0 in the root and the tool rotation in frame n."""
    if nominal.dh is not None:
        return tuple(nominal.dh), np.asarray(nominal.dh_tool, dtype=float), np.eye(4), np.eye(3)
    points, directions = nominal.axis_lines(home)
    tool = nominal.tool_pose(home)[0]
    result = dh_from_axes(points, directions, [j.kind for j in nominal.joints], home, names=nominal.joint_names,
                          limits=[j.limits for j in nominal.joints], root_pose=np.eye(4), tool_pose=tool)
    tool_point = np.linalg.solve(result.frames[-1], tool[:, 3])[:3]
    return result.rows, tool_point, result.base, result.frames[-1][:3, :3].T @ tool[:3, :3]


def _with_tool(rows, tool_point, rotation, name: str, home) -> SerialChain:
    chain = chain_from_dh(rows, name=name, tool_point=tool_point, home=home)
    return SerialChain(name=chain.name, joints=chain.joints, tool=chain.tool @ transform(rotation), home=chain.home,
                       dh=chain.dh, dh_tool=chain.dh_tool, source=chain.source, root_link="frame0", tip_link="tool")


def _tool(tool_point, tool_n, tool: str, source: str) -> tuple[np.ndarray, tuple[str, ...]]:
    """The tool point of the calibrated chain (see the module docstring) and the warning of the choice."""
    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}; expected one of {TOOLS}")
    apart = float(np.linalg.norm(np.asarray(tool_point) - tool_n))
    if tool == "nominal" or (tool == "auto" and apart > TOOL_MATCH):
        why = ("" if tool == "nominal" else f" (more than {TOOL_MATCH * 1e3:g} mm: a marker beside the tool, not "
               "the tool; --tool marker takes it as the tool)")
        return tool_n, ((f"{source}: the calibrated tool point (the TCP marker) lies {apart * 1e3:.1f} mm from the "
                         f"nominal tool point{why}; the nominal tool point on the calibrated last link is the tool: "
                         "the compensation corrects the kinematics only"),) if apart > 1e-9 else ()
    return np.asarray(tool_point, dtype=float), ()


def _model(rows, tool_point, nominal: SerialChain, base, joint_units: str, home, source: str,
           nominal_rows=None, tool: str = "auto") -> CompensationModel:
    rows_n, tool_n, frame0, rotation = _nominal_frames(nominal, home)
    tool_point, warnings = _tool(tool_point, tool_n, tool, source)
    if nominal_rows is not None:
        mismatch = [r.name for r, s in zip(rows_n, nominal_rows)
                    if max(abs(getattr(r, k) - getattr(s, k)) for k in ("a", "alpha", "d", "theta", "beta")) > 1e-9]
        if mismatch or len(rows_n) != len(nominal_rows):
            raise CompensationError(f"{source}: the nominal model '{nominal.name}' does not match nominal_joints "
                                    f"(rows {', '.join(mismatch) or 'count'} differ); was it changed since the calibration?")
    limits = [tuple(r.limits) for r in rows]
    rows_n = [DHRow(r.name, r.kind, r.a, r.alpha, r.d, r.theta, r.beta, limits=lim, convention=r.convention)
              for r, lim in zip(rows_n, limits)]
    return CompensationModel(calibrated=_with_tool(rows, tool_point, rotation, "calibrated", home),
                             nominal=_with_tool(rows_n, tool_n, rotation, "nominal", home),
                             base=np.asarray(base, dtype=float), root2frame0=frame0, joint_units=joint_units,
                             home=np.asarray(home, dtype=float), source=source, warnings=warnings)


def _verdict_notes(status, reasons, where) -> tuple[str, ...]:
    """Refuse a calibration whose verdict failed; a suspect one becomes a warning of every compensation."""
    text = "; ".join(str(r) for r in reasons) or "no reasons recorded"
    if status == "failed":
        raise CompensationError(f"{where}: the calibration's verdict is 'failed' ({text}); its outputs are for "
                                "inspection, not for moving the robot")
    return (f"the calibration's verdict is 'suspect' ({text})",) if status == "suspect" else ()


def model_from_calibration(cal, *, tool: str = "auto") -> CompensationModel:
    """The compensation model of an in-memory :class:`ArmCalibration` (refused when its verdict failed)."""
    verdict = getattr(cal, "verdict", None)
    notes = () if verdict is None else _verdict_notes(verdict.status, verdict.reasons, cal.session.path)
    coupling = getattr(cal.session, "coupling", None)
    declared = getattr(cal, "declared_coupling", None) or coupling
    model = _model(cal.rows, cal.tool_point, cal.nominal, cal.base, cal.session.joint_units, cal.session.home,
                   str(cal.session.path), tool=tool)
    return replace(model, warnings=notes + model.warnings, coupling=coupling, nominal_coupling=declared,
                   compliance=getattr(cal, "compliance", None))


def _couplings(document: dict, n: int, path) -> tuple[Coupling | None, Coupling | None]:
    """calibration.json's coupling (the calibrated robot's) and its declared one (the controller's); a file that
    records only the first (written before the declared one was) is refused: its matrix may hold identified
    ratios, and compensating through them as the controller's would write wrong commands."""
    entry = document.get("coupling")
    if entry is None:
        return None, None
    try:
        def one(table):
            matrix, offset = np.array(table["matrix"], dtype=float), np.array(table["offset"], dtype=float)
            if matrix.shape != (n, n) or offset.shape != (n,) or not (np.isfinite(matrix).all() and np.isfinite(offset).all()):
                raise ValueError(f"expected a {n} x {n} matrix and {n} offsets")
            if abs(np.linalg.det(matrix)) < 1e-9:
                raise ValueError("the matrix is singular: readings cannot be recovered from physical values")
            return Coupling(matrix=matrix, offset=offset, source=str(path))
        if entry.get("declared") is None:   # files before it was recorded hold the identified matrix only
            raise ValueError("the file records the coupling used but not the one declared (the controller's): it "
                             "was written by an earlier version; run calibrate arm again to compensate")
        return one(entry), one(entry["declared"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CompensationError(f"{path}: coupling: {exc}") from exc


def read_compensation_model(out, *, tool: str = "auto") -> CompensationModel:
    """The compensation model of a ``calibrate arm`` folder (or its ``calibration.json``).

    The nominal tool point is not in ``calibration.json``: it comes from the nominal model the
    document names (``robot.nominal_source``, ``robot.nominal``, ``robot.session_robot``), which must
    reproduce the stored ``nominal_joints``.
    """
    path, document = read_calibration_document(out, error=CompensationError)
    try:
        rows = tuple(DHRow(name=j["name"], kind=j["type"], a=float(j["a"]), alpha=float(j["alpha"]), d=float(j["d"]),
                           theta=float(j["theta"]), beta=float(j["beta"]), limits=tuple(float(v) for v in j["limits"]),
                           convention=j["convention"]) for j in document["joints"])
        nominal_rows = tuple(DHRow(name=j["name"], kind=j["type"], a=float(j["a"]), alpha=float(j["alpha"]),
                                   d=float(j["d"]), theta=float(j["theta"]), beta=float(j["beta"]))
                             for j in document["nominal_joints"])
        base = np.array(document["base"], dtype=float)
        tool_point = np.array(document["tool"], dtype=float)[:3, 3]
        home = np.array(document["home"], dtype=float)
        robot = document["robot"]
        joint_units = document.get("joint_units", "deg")
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise CompensationError(f"{path}: missing or malformed entry ({exc!r}); expected a calibration.json of "
                                "calibrate arm") from exc
    coupling, declared = _couplings(document, len(rows), path)
    verdict = document.get("verdict") or {}
    notes = _verdict_notes(verdict.get("status"), verdict.get("reasons", []), path)
    compliance = compliance_from_document(document, path, error=CompensationError)
    if joint_units not in ("deg", "rad"):
        raise CompensationError(f"{path}: joint_units {joint_units!r}; expected 'deg' or 'rad'")
    if base.shape != (4, 4) or home.shape != (len(rows),) or len(nominal_rows) != len(rows):
        raise CompensationError(f"{path}: base, home, joints and nominal_joints do not describe one {len(rows)}-joint robot")
    source = str(robot.get("nominal_source", ""))
    candidates = [source.split(":", 1)[1] if source.startswith("example-robot-data:") else source,
                  robot.get("nominal"), robot.get("session_robot")]
    tried = []
    for spec in dict.fromkeys(c for c in candidates if c):
        try:
            nominal = load_model(spec, base_dir=path.parent)
        except (ModelError, OSError) as exc:
            tried.append(f"{spec}: {exc}")
            continue
        if spec == candidates[0] and nominal.name != robot.get("nominal"):   # the document contradicts itself
            raise CompensationError(contradiction(path, source, nominal.name, robot.get("nominal")))
        if nominal.n_joints != len(rows):
            tried.append(f"{spec}: {nominal.n_joints} joints")
            continue
        try:
            model = _model(rows, tool_point, nominal, base, joint_units, home, str(path), nominal_rows=nominal_rows,
                           tool=tool)
            return replace(model, warnings=notes + model.warnings, coupling=coupling, nominal_coupling=declared,
                           compliance=compliance)
        except CompensationError as exc:
            tried.append(str(exc))
    raise CompensationError(f"{path}: the nominal model of the calibration could not be loaded (needed for the nominal "
                            f"tool point): {'; '.join(tried) or 'robot names none'}")
