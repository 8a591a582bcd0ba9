"""Compensation: the joint commands that bring the calibrated (real) robot to where the nominal model meant.

A controller computes with the nominal model. For a program written with it (joint
configurations), :func:`compensate_program` finds for every row the joints at which the
calibrated model puts its tool where the nominal model puts its tool at the programmed joints,
by CLIK (:mod:`calibrate.ik`) from the programmed joints. For tool targets,
:func:`compensate_targets` first solves the nominal inverse kinematics (what the controller would
command: from given start configurations, else from home and then from fixed multi-starts), then
the calibrated one from there; the corrected target is the nominal model's tool
frame at the calibrated solution, so a controller that runs its nominal inverse kinematics on the
corrected target commands the compensating joints.

**Base frame.** Targets are in the nominal model's root frame (DH frame 0 of a DH table; the
URDF's root link, e.g. ``base_link``, of a URDF model) placed at the identified mount: frame 0 of
the calibration (``calibration.json``'s ``base``, with the nominal ``d1`` and ``theta1``, see the
gauge) carries the nominal frame 0, and the root link sits where the nominal model puts it
relative to its frame 0. How the robot stands in the cell is thereby the calibration's estimate;
a program's nominal poses need no base at all (both models share frame 0).

**Tool frame** and **coupled readings**: :mod:`calibrate.arm.compensation_model`, which reads the two
models (the calibrated and the nominal chain from DH frame 0).

The file edge (:func:`compensate`) reads ``calibration.json``, a CSV table (``q1..qn`` in the
session's joint units, prismatic joints in m; ``x, y, z`` in mm; ``rx, ry, rz`` in deg, URDF
roll-pitch-yaw: ``R = Rz(rz) Ry(ry) Rx(rx)`` about the fixed base axes) and writes the corrected
table atomically; any row that cannot be compensated is an error naming it, and nothing is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..ik import CLIKOptions, IKResult, pose_task, position_task
from ..ik.clik import gain_warnings, row_warnings
from ..ik.limits import solve_ik_within_limits
from ..io.files import write_text_atomic
from ..paths import output_clash
from ..kinematics.chain import REVOLUTE, SerialChain
from ..kinematics.geometry import matrix_from_rpy
from .compensation_model import CompensationModel, model_from_calibration, read_compensation_model
from .compliance import UNSETTLED, commands_for, deflected_by
from .program_tables import (
    OUTPUT_COLUMNS,
    POSITION_COLUMNS,
    ROTATION_COLUMNS,
    CompensationError,
    Table,
    joint_columns,
    output_text,
    read_table,
)

NULL_SPACE = (None, "mid-range", "nearest")
#: a table's joint beyond its limit by at most this share of the range is taken as read (a reading at a soft limit,
#: TIAGo's torso 0.14 mm over); beyond it, refused: a program in degrees read as radians is 57 times off
READING_SLACK = 0.005
#: a row whose compensating commands leave the calibrated (deflecting) arm's tool farther than this from its target
#: (m, rad) is refused: the IK converges to 1e-11 and the deflection's fixed point to 1e-10 rad, so beyond a micrometre
#: the fixed point did not settle (a compliance of 1e-2 rad/(N m) on a heavy joint left 4.6 m, written with exit 0)
AFTER_LIMIT = (1e-6, 1e-6)
UNSETTLED_ROW = "unsettled"
LARGE_CHANGE = (math.radians(5.0), 5e-3)  #: a joint change above this (revolute, prismatic) is flagged
DEFAULT_OPTIONS = CLIKOptions(method="pinv", tolerance=1e-11, max_iterations=100)


# ---------------------------------------------------------------------------------------------
# the maths

@dataclass(frozen=True, eq=False)
class Compensation:
    """Compensated joints and targets with the calibrated model's errors before and after.

    Attributes
    ----------
    mode : str
        ``"program"`` or ``"targets"``.
    q_input : ndarray, shape (m, n)
        The joints the nominal controller commands: the program, or the nominal IK of the targets.
    q : ndarray, shape (m, n)
        The compensating joints (rad or m).
    targets : ndarray, shape (m, 4, 4)
        The tool frames asked for, in frame 0.
    corrected_targets : ndarray, shape (m, 4, 4)
        The nominal tool frame at ``q`` in the nominal root frame (what to give a nominal controller).
    before_position, after_position : ndarray, shape (m,)
        Calibrated model's tool point minus the target at ``q_input`` and at ``q``, m.
    before_angle, after_angle : ndarray, shape (m,)
        Angle between the calibrated tool frame and the target frame, rad.
    status : tuple of str
        Per row: ``"converged"``, ``"unreachable"`` or ``"limit"`` (of the calibrated IK; in
        targets mode a row whose nominal IK failed carries that status).
    """

    mode: str
    position_only: bool
    orientation_given: bool
    q_input: np.ndarray
    q: np.ndarray
    targets: np.ndarray
    corrected_targets: np.ndarray
    before_position: np.ndarray
    before_angle: np.ndarray
    after_position: np.ndarray
    after_angle: np.ndarray
    status: tuple[str, ...]
    ik: IKResult
    nominal_ik: IKResult | None
    warnings: tuple[str, ...]

    @property
    def ok(self) -> np.ndarray:
        return np.array([s == "converged" for s in self.status])

    def summary(self) -> dict:
        """RMS and max of the errors before and after (mm, deg), as the calibrated model predicts them."""
        def stats(values, scale):
            v = values[np.isfinite(values)] * scale
            return {"rms": float(np.sqrt((v ** 2).mean())) if v.size else 0.0, "max": float(v.max()) if v.size else 0.0}

        out = {"mode": self.mode, "rows": int(len(self.q)), "position_only": self.position_only,
               "solved": int(self.ok.sum()),
               "before_mm": stats(self.before_position, 1e3), "after_mm": stats(self.after_position, 1e3)}
        if self.orientation_given:
            out.update(before_deg=stats(self.before_angle, 180 / math.pi), after_deg=stats(self.after_angle, 180 / math.pi))
        out.update(max_iterations=int(self.ik.iterations.max()) if len(self.q) else 0, warnings=list(self.warnings))
        return out


def _errors(chain: SerialChain, q, targets) -> tuple[np.ndarray, np.ndarray]:
    tool = chain.tool_pose(q)
    position = np.linalg.norm(tool[:, :3, 3] - targets[:, :3, 3], axis=1)
    r = np.swapaxes(tool[:, :3, :3], 1, 2) @ targets[:, :3, :3]
    skew = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1)
    angle = np.arctan2(0.5 * np.linalg.norm(skew, axis=1), 0.5 * (np.trace(r, axis1=1, axis2=2) - 1.0))
    return position, angle


def _solve(model: CompensationModel, chain: SerialChain, targets, start, position_only: bool, null_space,
           options: CLIKOptions) -> IKResult:
    if null_space not in NULL_SPACE:
        raise ValueError(f"unknown null-space task {null_space!r}; expected one of {NULL_SPACE}")
    task = position_task(chain) if position_only else pose_task(chain)
    secondary = null_space if task.redundancy else None
    return solve_ik_within_limits(task, targets, start, replace(options, secondary=secondary))


def compensate_program(model: CompensationModel, q_program, *, position_only: bool = False,
                       null_space: str | None = None, options: CLIKOptions = DEFAULT_OPTIONS) -> Compensation:
    """The joints at which the calibrated model reaches the nominal model's tool frames at ``q_program``.

    Parameters
    ----------
    q_program : array-like, shape (m, n)
        Joint configurations written with the nominal model (rad or m), as physical joint values (a
        coupled robot's readings through ``model.physical(..., nominal=True)`` first; the result's
        ``q`` back through ``model.readings(..., nominal=False)``, as :func:`compensate` does).
    position_only : bool
        Only the tool point is asked for (3 rows; the orientation is free).
    null_space : str or None
        Secondary task of redundant problems (7 joints, or ``position_only``): None (default: the
        pseudo-inverse from the programmed joints, a minimum-norm correction to first order),
        ``"mid-range"`` (the seed's: towards the middle of the joint ranges) or ``"nearest"``
        (towards the programmed joints, normalised by the ranges).
    """
    q_program = np.atleast_2d(np.asarray(q_program, dtype=float))
    targets = model.nominal.tool_pose(q_program)
    result = _solve(model, model.calibrated, targets, q_program, position_only, null_space, options)
    return _finish(model, "program", position_only, True, q_program, targets, result, None)


def compensate_targets(model: CompensationModel, targets, *, start=None, position_only: bool = False,
                       null_space: str | None = None, options: CLIKOptions = DEFAULT_OPTIONS,
                       orientation_given: bool | None = None) -> Compensation:
    """Nominal and calibrated inverse kinematics of tool targets in the nominal root frame (see the module docstring).

    Parameters
    ----------
    targets : array-like, shape (m, 4, 4)
        Tool frames in the nominal model's root frame, m (rotation ignored with ``position_only``).
    start : array-like, shape (n,) or (m, n), optional
        Start of the nominal IK (rad or m), e.g. the configurations the controller would choose;
        used alone. Without it, the nominal IK starts from the calibration's home; a row that fails
        from there starts again from the solution of the nearest solved target, then from each of
        :data:`MULTI_STARTS` fixed configurations spread over the joint ranges (nearest home first),
        until it is solved: CLIK is local, and far from home it may land on a branch beyond a limit.
    orientation_given : bool, optional
        Whether the targets' rotations mean anything (default: not ``position_only``); without,
        no angle is reported.
    """
    targets = np.asarray(targets, dtype=float).reshape(-1, 4, 4)
    in_frame0 = np.linalg.solve(model.root2frame0, targets)
    given_start = start is not None
    start = model.home if start is None else np.asarray(start, dtype=float)
    nominal = _solve(model, model.nominal, in_frame0, start, position_only, null_space, options)
    if not given_start:
        hopeless = _beyond_reach(model.nominal, in_frame0, position_only)
        solved, failed = np.flatnonzero(nominal.ok), np.flatnonzero(~nominal.ok & ~hopeless)
        if solved.size and failed.size:
            points = in_frame0[:, :3, 3]
            distance = np.linalg.norm(points[failed][:, None] - points[solved][None], axis=2)
            nominal = _retry(model, model.nominal, in_frame0, nominal, failed, nominal.q[solved[np.argmin(distance, axis=1)]],
                             position_only, null_space, options)
        quick = replace(options, max_iterations=min(options.max_iterations, MULTI_START_ITERATIONS))
        for configuration in _spread_starts(model):
            failed = np.flatnonzero(~nominal.ok & ~hopeless)
            if not failed.size:
                break
            nominal = _retry(model, model.nominal, in_frame0, nominal, failed, configuration, position_only, null_space,
                             quick)
    result = _solve(model, model.calibrated, in_frame0, nominal.q, position_only, null_space, options)
    given = not position_only if orientation_given is None else orientation_given
    return _finish(model, "targets", position_only, given, nominal.q, in_frame0, result, nominal)


MULTI_STARTS = 32  #: fixed start configurations for targets that fail from home (a Halton set, no randomness)
MULTI_START_ITERATIONS = 40  #: iterations per multi-start attempt (Newton converges in far fewer when it does)


def _beyond_reach(chain: SerialChain, targets: np.ndarray, position_only: bool) -> np.ndarray:
    """Targets (m, 4, 4) whose tool point is farther from joint 1's frame than the chain can stretch, (m,) bool.

    The bound is the triangle inequality over the placements after joint 1, the tool and the
    longest travel of each prismatic joint; a target beyond it is out of reach from any start.
    """
    first = chain.joints[0].origin[:3, 3]
    length = sum(float(np.linalg.norm(j.origin[:3, 3])) for j in chain.joints[1:]) + float(np.linalg.norm(chain.tool[:3, 3]))
    length += sum(max(abs(lo), abs(hi)) for j, (lo, hi) in zip(chain.joints, chain.limits) if j.kind != REVOLUTE)
    return np.linalg.norm(targets[:, :3, 3] - first, axis=1) > length


def _spread_starts(model: CompensationModel) -> np.ndarray:
    """:data:`MULTI_STARTS` configurations of a Halton sequence inside 90 % of the ranges, nearest home first."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37][:model.n_joints]
    points = np.empty((MULTI_STARTS, model.n_joints))
    for j, base in enumerate(primes):
        for k in range(MULTI_STARTS):
            value, fraction, index = 0.0, 1.0 / base, k + 1
            while index:
                value, index, fraction = value + fraction * (index % base), index // base, fraction / base
            points[k, j] = value
    limits = model.nominal.limits
    middle, half = limits.mean(axis=1), 0.45 * (limits[:, 1] - limits[:, 0])
    starts = middle + half * (2 * points - 1)
    order = np.argsort(np.linalg.norm((starts - model.home) / (limits[:, 1] - limits[:, 0]), axis=1))
    return starts[order]


def _retry(model, chain, targets, result: IKResult, failed, starts, position_only, null_space, options) -> IKResult:
    """Rows ``failed`` solved again from ``starts``; a row takes the new solution only where it is solved."""
    again = _solve(model, chain, targets[failed], starts, position_only, null_space, options)
    improved = again.ok
    rows = failed[improved]
    fields = {name: getattr(result, name).copy() for name in ("q", "error", "iterations", "converged", "within_limits")}
    for name in fields:
        fields[name][rows] = getattr(again, name)[improved]
    status, violations = list(result.status), list(result.violations)
    for k in np.flatnonzero(improved):
        status[failed[k]], violations[failed[k]] = again.status[k], again.violations[k]
    warnings = gain_warnings(options, None, result.initial_error) + \
        row_warnings(fields["converged"], fields["within_limits"], options)
    return replace(result, **fields, status=tuple(status), violations=tuple(violations), warnings=tuple(warnings))


def _finish(model, mode, position_only, orientation_given, q_input, targets, result: IKResult,
            nominal: IKResult | None) -> Compensation:
    q, settled = commands_for(model.compliance, result.q)   # the IK's joints less the arm's gravity deflection
    result = replace(result, q=q)
    before = _errors(model.calibrated, deflected_by(model.compliance, q_input), targets)
    after = _errors(model.calibrated, deflected_by(model.compliance, q), targets)
    status = list(result.status)
    if nominal is not None:
        status = [n if n != "converged" else c for n, c in zip(nominal.status, status)]
    off = (after[0] > AFTER_LIMIT[0]) | (~np.isfinite(after[0]))
    if not position_only:
        off |= (after[1] > AFTER_LIMIT[1]) | (~np.isfinite(after[1]))
    status = [UNSETTLED_ROW if s == "converged" and bad else s for s, bad in zip(status, off)]
    corrected = model.root2frame0 @ model.nominal.tool_pose(result.q)
    warnings = list(dict.fromkeys(model.warnings + (nominal.warnings if nominal is not None else ()) + result.warnings))
    warnings += [] if settled else [UNSETTLED]
    revolute = np.array([j.kind == REVOLUTE for j in model.calibrated.joints])
    large = np.abs(result.q - q_input) > np.where(revolute, LARGE_CHANGE[0], LARGE_CHANGE[1])
    rows = np.flatnonzero(large.any(axis=1) & (np.array(status) == "converged"))
    if rows.size:
        listed = ", ".join(str(r + 1) for r in rows[:10]) + (f" and {rows.size - 10} more" if rows.size > 10 else "")
        warnings.append(f"row(s) {listed} change a joint by more than 5 deg (5 mm): near a singular configuration "
                        "the exact correction needs large joint motions, and a null-space task moves the posture; "
                        "check them before running")
    return Compensation(mode=mode, position_only=position_only, orientation_given=orientation_given, q_input=q_input,
                        q=result.q, targets=targets, corrected_targets=corrected, before_position=before[0], before_angle=before[1],
                        after_position=after[0], after_angle=after[1], status=tuple(status), ik=result,
                        nominal_ik=nominal, warnings=tuple(warnings))


# ---------------------------------------------------------------------------------------------
# the file edge

def _check_limits(table: Table, model: CompensationModel, q: np.ndarray) -> list[str]:
    """Refuse a table's joints beyond their limits by more than :data:`READING_SLACK` of the range; the warnings of
    those within it (a controller's reading at its soft limit overshoots it a little: TIAGo's torso 0.35014 m)."""
    scale, warnings = model.reading_scale(), []
    for i, (lower, upper) in enumerate(model.calibrated.limits):
        slack = READING_SLACK * (upper - lower) if np.isfinite(upper - lower) else 0.0
        over = np.flatnonzero((q[:, i] < lower - 1e-12) | (q[:, i] > upper + 1e-12))
        bad = np.flatnonzero((q[:, i] < lower - slack - 1e-12) | (q[:, i] > upper + slack + 1e-12))
        if over.size and not bad.size:
            rows = ", ".join(str(r + 1) for r in over[:5]) + (f" and {over.size - 5} more" if over.size > 5 else "")
            warnings.append(f"{table.path.name}: row(s) {rows}: q{i + 1} beyond the joint's limits [{lower / scale[i]:.6g}, "
                            f"{upper / scale[i]:.6g}] ({_unit(model, i)}) by at most "
                            f"{max(lower - q[over, i].min(), q[over, i].max() - upper) / scale[i]:.3g}, within "
                            f"{READING_SLACK:.1%} of the range: taken as read (a reading at a soft limit); the "
                            "compensating joints stay within the limits")
        if bad.size:
            r = bad[0]
            what = (f"physical joint {i + 1} = {q[r, i] / scale[i]:.6g} (the readings through the controller's coupling)"
                    if model.coupling is not None else f"{q[r, i] / scale[i]:.6g}")
            raise CompensationError(f"{table.where(r)}, column q{i + 1}: {what} is beyond the joint's "
                                    f"limits [{lower / scale[i]:.6g}, {upper / scale[i]:.6g}] ({_unit(model, i)})")
    return warnings


def _unit(model: CompensationModel, i: int) -> str:
    return model.joint_units if model.revolute[i] else "m"


def _refuse_failures(table: Table, model: CompensationModel, result: Compensation) -> None:
    problems = []
    scale = model.reading_scale()
    for r in np.flatnonzero(~result.ok):
        status = result.status[r]
        ik = result.nominal_ik if result.nominal_ik is not None and result.nominal_ik.status[r] != "converged" else result.ik
        which = "the nominal model" if ik is result.nominal_ik else "the calibrated model"
        if status == UNSETTLED_ROW:
            left = f"{result.after_position[r] * 1e3:.4g} mm"
            if not result.position_only:
                left += f" and {math.degrees(result.after_angle[r]):.4g} deg"
            problems.append(f"{table.where(r)}: the commands under which the calibrated arm deflects to the solution "
                            f"leave its tool {left} off (the gravity deflection's fixed point did not settle: check "
                            "calibration.json's compliance)")
        elif status == "limit":
            i, value = ik.violations[r][0]
            lower, upper = model.calibrated.limits[i]
            needed = f"physical joint {i + 1}" if model.coupling is not None else f"column q{i + 1}"
            problems.append(f"{table.where(r)}: {which} needs {needed} = {value / scale[i]:.6g} {_unit(model, i)}, "
                            f"beyond its limits [{lower / scale[i]:.6g}, {upper / scale[i]:.6g}]")
        else:
            closest = f"{np.linalg.norm(ik.error[r][:3]) * 1e3:.4g} mm"
            if not result.position_only:
                closest += f" and {math.degrees(np.linalg.norm(ik.error[r][3:])):.4g} deg"
            problems.append(f"{table.where(r)}: out of reach of {which}: the closest the inverse kinematics came is "
                            f"{closest} after {ik.iterations[r]} iterations")
    if problems:
        more = f"; and {len(problems) - 5} more rows" if len(problems) > 5 else ""
        hint = ("; the inverse kinematics is local: columns q1..qn give it a start configuration to search from"
                if result.mode == "targets" and "q1" not in table.header else "")
        raise CompensationError("; ".join(problems[:5]) + more + hint)


def compensate(out, *, program=None, targets=None, output, position_only: bool = False,
               null_space: str | None = None, options: CLIKOptions = DEFAULT_OPTIONS, tool: str = "auto") -> Compensation:
    """``calibrate compensate``: read OUT's calibration and a table, compensate every row, write the corrected table.

    Exactly one of ``program`` (CSV with ``q1..qn``) or ``targets`` (CSV with ``x, y, z`` in mm,
    ``rx, ry, rz`` in deg unless ``position_only``, optionally ``q1..qn`` as start configurations)
    is given. Other columns are carried through unchanged. The output (``output``, written
    atomically) has the input's columns with corrected values (targets: the corrected targets and
    the compensating joints ``q1..qn``), the change ``d<column>`` (joint units; mm; deg), and
    ``before_mm, before_deg, residual_mm, residual_deg``: the calibrated model's tool error at
    the input (nominal) joints and at the corrected joints.

    Raises
    ------
    CompensationError
        Naming the file, row and column: not a calibration folder, a wrong joint count, a cell that is not a
        number, joints beyond their limits, targets out of reach, an output over what is read."""
    if (program is None) == (targets is None):
        raise CompensationError("give exactly one of a program (joint table) or targets (tool table)")
    source = program if program is not None else targets
    clash = output_clash(output, [source], [out if Path(out).is_dir() else Path(out).parent])
    if clash:   # -o naming the program, or calibration.json or report.html of OUT, would destroy what is read
        raise CompensationError(f"{output}: {clash}; expected a new file for the corrected table")
    model = read_compensation_model(out, tool=tool)
    n, scale = model.n_joints, model.reading_scale()
    table = read_table(source)
    taken = [h for h in table.header if h in OUTPUT_COLUMNS or h.startswith("d") and h[1:] in table.header]
    if taken:
        raise CompensationError(f"{table.path.name}: column(s) {', '.join(taken)} are names of output columns; rename them")
    if program is not None:
        joints = joint_columns(table, n, required=True)
        q_in = model.physical(np.column_stack([table.numbers(c) for c in joints]) * scale, nominal=True)
        read = _check_limits(table, model, q_in)
        result = compensate_program(model, q_in, position_only=position_only, null_space=null_space, options=options)
    else:
        missing = [c for c in POSITION_COLUMNS if c not in table.header]
        if missing:
            raise CompensationError(f"{table.path.name}: no column(s) {', '.join(missing)}; targets need x, y, z (mm)")
        has_rotation = [c in table.header for c in ROTATION_COLUMNS]
        if any(has_rotation) and not all(has_rotation):
            raise CompensationError(f"{table.path.name}: give all of rx, ry, rz (deg) or none")
        if not all(has_rotation) and not position_only:
            raise CompensationError(f"{table.path.name}: no rx, ry, rz columns (deg) for the tool orientation; give them, "
                                    "or compensate the position only (--position-only)")
        poses = np.tile(np.eye(4), (len(table.cells), 1, 1))
        poses[:, :3, 3] = table.target_points()
        if all(has_rotation):
            angles = np.radians(table.within(ROTATION_COLUMNS, 360.0, "deg (roll-pitch-yaw angles)"))
            poses[:, :3, :3] = [matrix_from_rpy(a) for a in angles]
        joints = joint_columns(table, n, required=False)
        start, read = None, []
        if joints is not None:
            start = model.physical(np.column_stack([table.numbers(c) for c in joints]) * scale, nominal=True)
            read = _check_limits(table, model, start)
        result = compensate_targets(model, poses, start=start, position_only=position_only, null_space=null_space,
                                    options=options, orientation_given=all(has_rotation))
    result = replace(result, warnings=tuple(read) + result.warnings)
    _refuse_failures(table, model, result)
    if model.coupling is not None:   # what the controllers read: the program's through its own coupling, ours through ours
        readings_in, readings_out = model.readings(result.q_input, nominal=True), model.readings(result.q, nominal=False)
        before = _errors(model.calibrated, model.physical(readings_in, nominal=False), result.targets)  # the real robot
        corrected = model.root2frame0 @ model.nominal.tool_pose(model.physical(readings_out, nominal=True))
        result = replace(result, q_input=readings_in, q=readings_out, before_position=before[0], before_angle=before[1],
                         corrected_targets=corrected)
    write_text_atomic(output, output_text(table, model, result))
    return result


def summary_lines(result: Compensation, output=None) -> list[str]:
    """A short report for the terminal: rows, errors before and after (calibrated model), warnings."""
    summary = result.summary()
    task = "tool point only" if result.position_only else "tool pose"
    lines = [f"compensated {summary['rows']} {result.mode} rows ({task}); the calibrated model's tool error:"]
    header = f"{'':<28}{'RMS mm':>10}{'max mm':>10}"
    if "before_deg" in summary:
        header += f"{'RMS deg':>10}{'max deg':>10}"
    lines.append(header)
    source = "nominal joints" if result.mode == "program" else "nominal IK joints"
    for label, key in ((f"before ({source})", "before"), ("after (corrected joints)", "after")):
        line = f"{label:<28}{summary[key + '_mm']['rms']:>10.6f}{summary[key + '_mm']['max']:>10.6f}"
        if "before_deg" in summary:
            line += f"{summary[key + '_deg']['rms']:>10.6f}{summary[key + '_deg']['max']:>10.6f}"
        lines.append(line)
    lines.append(f"at most {summary['max_iterations']} CLIK iterations per row")
    lines += [f"warning: {w}" for w in summary["warnings"]]
    if output is not None:
        lines.append(f"wrote {output}")
    return lines


__all__ = ["Compensation", "CompensationError", "CompensationModel", "compensate", "compensate_program",
           "compensate_targets", "model_from_calibration", "read_compensation_model", "summary_lines"]
