"""The arm pipeline: a session's sweeps to an :class:`ArmCalibration` (seed, section 5.3).

1. The per-sweep stage (:mod:`calibrate.arm.sweeps`): captures cleaned (label swaps exchanged
   back, spikes left out), markers assigned to links, one axis line per sweep (``thesis`` or
   ``fused``), every marker's position at home.
2. DH/Hayati rows from the lines at home (:mod:`calibrate.kinematics.dh`), gauge from the nominal.
3. Tool point from the TCP marker; uncertainties propagated from the fits' covariances.
4. Fused method: the session-wide refinement (:mod:`calibrate.arm.refine`) with outliers rejected
   and the shared-home and fixed-marker assumptions tested (:mod:`calibrate.arm.assumptions`).
5. Residuals per sweep and the verdict (:mod:`calibrate.arm.verdict`): the calibrated model
   must explain every sweep as well as the sweep's own fit does.

Nothing here reads or writes files except the captures the session names (through
:func:`calibrate.io.reader.read_capture`); :mod:`calibrate.arm.outputs` writes the results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import FitError, SessionError
from ..estimation.axis import PRISMATIC, AxisFit
from ..estimation.circle import METHODS as CIRCLE_METHODS
from ..estimation.robust import runs_text
from ..estimation.verdict import Verdict
from ..io.capture import Capture
from ..io.reader import read_capture
from ..io.session import ArmSession
from ..kinematics.chain import DHRow, SerialChain, chain_from_dh
from ..kinematics.dh import (
    DHResult,
    ParallelThresholds,
    dh_chain_rows,
    dh_from_axes,
    fixed_parameters,
    line_jacobian,
    parameter_status,
    row_angle_mask,
    rows_vector,
)
from ..kinematics.geometry import transform_from_points
from ..kinematics.gravity import chain_masses, flange_payload
from ..parallel import blas_one_thread
from .assemble import refine, refine_from, refine_inputs
from .compliance import refine_with_compliance
from .crossval import cross_validated
from .coupled import (coupled_joints, coupled_reach, coupling_contradictions, identify_coupling, physical_session,
                      register_coupled)
from .model import tool_jacobian
from .drift import sweep_drifts
from .posed import combined_verdict, load_pose_sets, pose_calibration, pose_effect
from .scale import with_scale_bar, with_scale_covariance, with_scale_std
from .sweeps import (
    assign_links,
    check_contradictions,
    clean_captures,
    cleaning_warnings,
    duplicates,
    fit_sweep,
    frame_configurations,
    frame_readings,
    home_disagreements,
    home_positions,
    load_captures,
    movement,
    sweep_angles,
    sweep_start,
    where,
)
from .validate import held_out_reasons, validation_errors
from .residual_table import residual_table
from .verdict import frame_moves, freed_extras_notes, judge, untested_notes


@dataclass(frozen=True)
class ArmOptions:
    """How :func:`calibrate_arm` works."""

    method: str = "fused"                  #: "fused" (default) or "thesis"
    circle_fit: str | None = None          #: thesis: the circle fit (default Kasa, the seed's)
    thresholds: ParallelThresholds = ParallelThresholds()
    motion_factor: float = 6.0             #: a marker moves when its spread exceeds this many noise sigmas
    refine: bool = True                    #: fused only: session-wide maximum likelihood over all samples
    robust: bool = True                    #: fused only: reject outliers in the fits
    assumptions: bool = True               #: fused+refine: test the shared home and fixed markers, free what fails
    #: fused+refine: identify joint compliance under gravity where the nominal declares masses and the data support it
    compliance: bool = True
    #: m: structure beyond a sweep's own fit (or its fit's beyond the noise) up to this RMS is measured, not suspect
    tolerance: float = 0.0


@dataclass(frozen=True, eq=False)
class ArmCalibration:
    """The identified kinematics of an arm, with the evidence behind them.

    Attributes
    ----------
    rows : tuple of DHRow
        Calibrated DH/Hayati table (SI), row by row against ``nominal_rows``.
    std : list of dict
        Per row, the standard deviation of each identified parameter (``a``, ``alpha``,
        ``d``, ``theta``, ``beta``); ``None`` where the data does not determine it or the
        method has no error model.
    base : ndarray, shape (4, 4)
        DH frame 0 in the capture frame.
    tool_point : ndarray, shape (3,)
        Tool point in the last DH frame, m.
    axes : tuple of AxisFit
        One per joint, in the capture frame at home.
    marker_links : dict
        Marker label -> link index (0: base, not moved by any sweep).
    moved_by : dict
        Marker label -> 1-based joints whose sweeps moved it.
    forward_rms : tuple of float
        Per sweep, RMS of measured minus predicted marker positions, m.
    """

    session: ArmSession
    nominal: SerialChain
    nominal_rows: tuple[DHRow, ...]
    nominal_tool_point: np.ndarray
    rows: tuple[DHRow, ...]
    std: list
    base: np.ndarray
    tool_point: np.ndarray
    axes: tuple[AxisFit, ...]
    marker_links: dict
    moved_by: dict
    method: str
    dh: DHResult
    forward_rms: tuple[float, ...]
    warnings: tuple[str, ...]
    inputs: tuple[Path, ...]
    tool_from_marker: bool = False
    status: list = field(default_factory=list)  #: per row and parameter: identified / convention / gauge
    validation: dict | None = None         #: held-out poses: measured vs predicted TCP (see :func:`validation_errors`)
    plots: list = field(default_factory=list)  #: per joint, decimated marker paths in the PCA plane and the circles
    options: ArmOptions = field(default_factory=ArmOptions)
    refinement: object | None = None       #: the :class:`calibrate.refine.Refinement`, when it ran
    base_std: dict | None = None           #: {"rotation_rad": (3,), "translation_m": (3,)} about the capture axes
    tool_std: np.ndarray | None = None     #: (3,) standard deviation of the tool point in frame n, m
    residuals: tuple = ()                  #: per sweep, :class:`calibrate.arm.verdict.SweepResiduals`
    verdict: Verdict = field(default_factory=lambda: Verdict("ok", ()))
    rejected: tuple = ()                   #: per sweep and marker, the samples left out (see :func:`_rejected`)
    swaps: tuple = ()                      #: per sweep, label swaps exchanged back (joint, label a, label b, first, last)
    poses: object | None = None            #: the :class:`calibrate.arm.posed.PoseFit` of the session's [[poses]]
    declared_coupling: object | None = None  #: the coupling as declared (the controller's), before any identification
    compliance: object | None = None       #: the :class:`calibrate.arm.compliance.Compliance` the data supported, if any
    cross_validation: object | None = None  #: the :class:`calibrate.arm.crossval.CrossValidation` of stops or poses
    scale_bar: object | None = None         #: the :class:`calibrate.arm.scale.ScaleReading` the captures were scaled by

    def refinement_group_joint(self, group: int) -> int | None:
        """The 1-based joint swept by the refinement's frame group ``group`` (sweeps in joint order, a sweep split
        at a knock two groups; None: poses)."""
        frames = getattr(self.refinement, "frames", None)
        if frames is not None:
            joint = frames.group_moving(group)
            return joint + 1 if joint >= 0 else None
        joints = sorted(sweep.joint for sweep in self.session.sweeps)
        return joints[group] + 1 if group < len(joints) else None

    def chain(self) -> SerialChain:
        """The calibrated robot as a chain from DH frame 0 to the tool point."""
        return chain_from_dh(self.rows, name=f"{self.nominal.name} (calibrated)", tool_point=self.tool_point,
                             home=self.session.home)

    def deflected(self, q) -> np.ndarray:
        """The joint values the calibrated arm takes at physical joint values ``q`` (m, n): with its gravity deflection."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return q if self.compliance is None else self.compliance.deflected(q)

    def tool_positions(self, q) -> np.ndarray:
        """Tool point in the capture frame for readings ``q`` (m, n), shape (m, 3), the joints' deflection included."""
        return (self.base @ self.chain().tool_pose(self.deflected(q)))[:, :3, 3]

    def tool_covariance(self, q) -> np.ndarray | None:
        """Covariance of the predicted tool point for readings ``q`` (m, n), shape (m, 3, 3), m^2.

        First-order propagation of the refinement's covariance of the base, the free DH
        parameters and the TCP marker's position on its link; None without a refinement or
        without a TCP marker.
        """
        refinement = self.refinement
        if refinement is None or refinement.covariance is None or not self.tool_from_marker:
            return None
        jacobian = tool_jacobian(self.rows, refinement.free, self.base, self.tool_point, np.asarray(q, dtype=float))
        local = refinement.block(self.session.tcp_marker)
        index = np.r_[np.arange(6), np.arange(6, 6 + len(refinement.free)), np.arange(local.start, local.stop)]
        covariance = refinement.covariance[np.ix_(index, index)]
        if not np.isfinite(covariance).all():      # the tool point is not determined (its marker's samples rejected)
            return None
        return jacobian @ covariance @ np.swapaxes(jacobian, 1, 2)



def _propagate(fits, session, nominal_rows, thresholds, rows) -> list:
    """Standard deviations of the DH parameters from the line covariances (first order, sweeps independent)."""
    n = len(fits)
    if any(fit.covariance is None for fit in fits if fit.kind != PRISMATIC):
        return [None] * n

    def table(points, directions):
        return rows_vector(dh_from_axes(points, directions, [f.kind for f in fits], session.home, reference=nominal_rows,
                                        thresholds=thresholds).rows)

    points = np.array([f.point for f in fits])
    directions = np.array([f.direction for f in fits])
    identified = [j for j, fit in enumerate(fits) if fit.kind != PRISMATIC and fit.covariance is not None]
    jacobian = line_jacobian(points, directions, [fit.basis for fit in fits], table, joints=identified,
                             angles=row_angle_mask(n))
    variances = [fits[j].covariance for j in identified]
    from scipy.linalg import block_diag

    covariance = jacobian @ block_diag(*variances) @ jacobian.T
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0)).reshape(n, 5)
    fixed = fixed_parameters(rows, directions, thresholds)
    out = []
    for j, row in enumerate(rows):
        entry = {}
        for key, value in zip(("a", "alpha", "d", "theta", "beta"), std[j].tolist()):
            # a first-order spread beyond a quarter turn or a metre is no standard deviation: the lines do not
            # determine the parameter (e.g. beside a prismatic axis, which has no location); say so with None
            meaningless = not math.isfinite(value) or value > (math.pi / 2 if key != "a" and key != "d" else 1.0)
            entry[key] = None if (j, key) in fixed or meaningless else value
        out.append(entry)
    return out


def _forward(chain: SerialChain, base: np.ndarray, session: ArmSession, captures, links, homes, angles):
    """Per sweep, the calibrated model at the per-sweep fits' angles: (labels, residual (T, M, 3), used (T, M))."""
    home = session.home
    poses_home = base @ chain.link_poses(home)[0]
    local = {label: (links[label], np.linalg.solve(poses_home[links[label]], np.append(position, 1.0)))
             for label, position in homes.items() if links[label] > 0}
    out = {}
    for sweep in session.sweeps:
        capture, motion = captures[sweep.joint], angles[sweep.joint]
        q = frame_configurations(session, sweep, capture)      # every joint as read, where the capture says
        if q is None:
            q = np.tile(home, (capture.n_frames, 1))
        q[:, sweep.joint] = sweep_start(session, sweep, capture) + np.nan_to_num(motion)
        poses = base @ chain.link_poses(q)
        labels = [label for label in capture.labels if label in local]
        residual = np.zeros((capture.n_frames, len(labels), 3))
        for m, label in enumerate(labels):
            link, point = local[label]
            residual[:, m] = capture.marker(label) - (poses[:, link] @ point)[:, :3]
        used = np.isfinite(residual).all(axis=2) & np.isfinite(motion)[:, None]
        out[sweep.joint] = (labels, np.where(used[..., None], residual, 0.0), used)
    return out


def _senses(nominal: SerialChain, home, directions) -> list[str]:
    """Joints whose fitted axis points opposite to the nominal's, once the rest are registered."""
    _, nominal_directions = nominal.axis_lines(home)
    notes = []
    n = len(directions)
    for j in range(n):
        others = [k for k in range(n) if k != j]
        if np.linalg.matrix_rank(nominal_directions[others], tol=1e-3) < 2:
            continue
        rotation = transform_from_points(np.r_[nominal_directions[others], -nominal_directions[others]],
                                         np.r_[directions[others], -directions[others]])[:3, :3]
        if float((rotation @ nominal_directions[j]) @ directions[j]) < 0:
            notes.append(f"joint {j + 1}: the fitted axis points opposite to the nominal's (the sweep's 'end' reading "
                         "has the wrong sign, or the joint's sense differs from the nominal model's)")
    return notes


def _rejected(ordered, notes, refinement, fits, spans) -> list[dict]:
    """Per sweep and marker: how many samples were left out as spikes and as outliers, and where."""
    out = []
    for sweep in ordered:
        note, fit = notes[sweep.joint], fits[sweep.joint]
        if refinement is not None:
            block = refinement.rejected[spans[sweep.joint]]
            outlier = {label: np.flatnonzero(block[:, m]) for m, label in enumerate(refinement.labels) if block[:, m].any()}
        elif fit.rejected is not None:
            outlier = {label: np.flatnonzero(fit.rejected[:, m]) for m, label in enumerate(fit.markers)
                       if fit.rejected[:, m].any()}
        else:
            outlier = {}
        for label in sorted(set(note.spikes) | set(outlier)):
            spikes = note.spikes.get(label, np.zeros(0, dtype=int))
            found = outlier.get(label, np.zeros(0, dtype=int))
            out.append({"joint": sweep.joint + 1, "file": sweep.capture.name, "marker": label, "spikes": int(len(spikes)),
                        "outliers": int(len(found)), "frames": runs_text(np.union1d(spikes, found), limit=8)})
    return out


def _marker_rejections(ordered, captures, refinement, fits, spans) -> list[tuple]:
    """(sweep name, marker, samples the model left out, samples seen) for each marker with some left out."""
    out = []
    for sweep in ordered:
        if refinement is not None:
            labels, left = refinement.labels, refinement.rejected[spans[sweep.joint]]
            finite = left | refinement.used[spans[sweep.joint]]
        else:
            fit = fits[sweep.joint]
            if fit.rejected is None:
                continue
            labels, left = fit.markers, fit.rejected
            finite = np.stack([np.isfinite(captures[sweep.joint].marker(label)).all(axis=1) for label in labels], axis=1)
        for m, label in enumerate(labels):
            if left[:, m].any():
                out.append((where(sweep), label, int(left[:, m].sum()), int(finite[:, m].sum())))
    return out


PLOT_SAMPLES = 150  #: samples kept per marker and sweep for the report's pictures


def _plot_data(fits: dict[int, AxisFit], captures: dict[int, Capture]) -> list[dict]:
    """Per joint: each moving marker's path in the PCA plane (decimated) and its fitted circle."""
    plots = []
    for joint in sorted(fits):
        fit, capture = fits[joint], captures[joint]
        markers = {}
        for label in fit.markers:
            path = capture.marker(label)
            valid = path[np.isfinite(path).all(axis=1)]
            step = max(1, len(valid) // PLOT_SAMPLES)
            xy = (valid[::step] @ fit.plane)[:, :2]
            circle = fit.circles.get(label)
            entry = {"xy": xy.tolist(), "samples": int(len(valid))}
            if circle is not None and fit.kind != PRISMATIC:
                entry.update(center=np.asarray(circle.center).tolist(), radius=float(circle.radius),
                             mse_m2=float(circle.mse) if circle.n_used else None)   # None: every sample left out
            markers[label] = entry
        plots.append({"joint": joint + 1, "kind": fit.kind, "method": fit.method, "markers": markers})
    return plots


def calibrate_arm(session: ArmSession, options: ArmOptions = ArmOptions(), *, captures: dict | None = None,
                  nominal: SerialChain | None = None, progress=None) -> ArmCalibration:
    """Calibrate an arm from a validated session.

    Parameters
    ----------
    session : ArmSession
    options : ArmOptions
    captures : dict, optional
        Capture file name -> :class:`Capture`, to use in place of reading the files (the
        simulator's exact in-memory captures, for tests).
    nominal : SerialChain, optional
        Nominal model for the gauge and the comparison (default: the session's robot).
    progress : callable, optional
        Called with a short message as each stage starts (the CLI prints them on a terminal).

    The refinement uses the cores by threads of its own (:mod:`calibrate.parallel`; the results
    do not depend on their number); every BLAS product runs on one thread.
    """
    with blas_one_thread():
        return _calibrate(session, options, captures, nominal, progress)


def _calibrate(session: ArmSession, options: ArmOptions, captures, nominal, progress) -> ArmCalibration:
    report = progress or (lambda message: None)
    declared = session
    session = physical_session(session)       # home, start and end as physical joint values (a coupling maps them)
    if options.method not in ("fused", "thesis"):
        raise ValueError(f"unknown method '{options.method}'; expected 'fused' or 'thesis'")
    if options.circle_fit is not None and options.circle_fit not in CIRCLE_METHODS:
        raise ValueError(f"unknown circle fit '{options.circle_fit}'; expected one of {', '.join(CIRCLE_METHODS)}")
    nominal = nominal or session.model
    if nominal.n_joints != session.model.n_joints:
        raise SessionError(f"the nominal model has {nominal.n_joints} joints, the session's robot {session.model.n_joints}")
    n = nominal.n_joints
    captures, scale_bar = with_scale_bar(session, captures)   # a known length fixes the captures' scale
    scale_failed, scale_warnings = scale_bar.notes() if scale_bar is not None else ([], [])
    if not session.sweeps:  # static poses alone: the whole-model fit from the nominal (calibrate.arm.posed)
        fields = pose_calibration(session, options, load_pose_sets(session, captures), nominal, report, captures)
        if scale_bar is not None:
            verdict = fields["verdict"]
            fields.update(scale_bar=scale_bar, warnings=tuple(dict.fromkeys(list(fields["warnings"]) + scale_warnings)))
            if scale_failed:       # failed reasons come first
                fields["verdict"] = Verdict("failed", tuple(scale_failed) + verdict.reasons)
        return ArmCalibration(**fields)
    swept = {sweep.joint for sweep in session.sweeps}
    missing = [j + 1 for j in range(n) if j not in swept]
    if missing:
        raise SessionError(f"{session.path}: no [[sweep]] for joint(s) {', '.join(map(str, missing))}; every joint "
                           "must be swept once to locate its axis")
    for sweep in session.sweeps:
        if sweep.end == sweep.start:
            raise SessionError(f"{session.path}: {where(sweep)}: 'end' equals the home reading, so the readings say the "
                               "joint did not move")
    report(f"reading {len(session.sweeps)} captures")
    raw = load_captures(session, captures)
    report("cleaning the captures, assigning markers to links")
    duplicates(session, raw)
    captures_by_joint, notes = clean_captures(session, raw)
    labels, moved = movement(session, captures_by_joint, options.motion_factor,
                             {joint: note.levels for joint, note in notes.items()})
    links = assign_links(session, labels, moved)
    warnings: list[str] = list(session.warnings)      # what loading the session noticed (poses beyond limits ...)
    for capture in raw.values():
        warnings += list(capture.warnings)
    warnings += scale_warnings
    warnings += cleaning_warnings(session, notes)
    follows = options.method == "fused" and options.refine      # the session-wide refinement takes the readings
    home_notes = home_disagreements(session, captures_by_joint, follows=follows)
    warnings += home_notes if follows else []
    fits: dict[int, AxisFit] = {}
    reach, registered = coupled_reach(session, options, nominal, captures_by_joint), []
    for sweep in sorted(session.sweeps, key=lambda s: s.joint):
        capture = captures_by_joint[sweep.joint]
        report(f"fitting axis {sweep.joint + 1} of {n} ({capture.name}, {capture.n_frames} frames)")
        movers = [label for label in capture.labels if reach.get(sweep.joint, n) >= links.get(label, 0) > sweep.joint
                  and sweep.joint in moved[label]]
        if not movers and sweep.joint in reach:
            registered.append(sweep)      # no marker turns about this axis alone: started from the nominal below
            continue
        fits[sweep.joint] = fit_sweep(session, sweep, capture, movers, options, warnings, notes[sweep.joint].unresolved)
    register_coupled(session, nominal, fits, registered, captures_by_joint, reach, warnings)
    check_contradictions(session, captures_by_joint, links, moved, fits)
    pose_data = load_pose_sets(session, captures, known_links=links)
    warnings += list(pose_data.warnings) if pose_data is not None else []
    report("closed form: DH rows from the axes, tool point")
    ordered = tuple(fits[j] for j in range(n))
    nominal_rows, nominal_tool = dh_chain_rows(nominal, session.home)
    points = np.array([f.point for f in ordered])
    directions = np.array([f.direction for f in ordered])
    dh = dh_from_axes(points, directions, [j.kind for j in nominal.joints], session.home, names=nominal.joint_names,
                      limits=[j.limits for j in nominal.joints], reference=nominal_rows, thresholds=options.thresholds)
    tool_point = np.asarray(nominal_tool, dtype=float)
    from_marker = False
    angles = {s.joint: sweep_angles(fits[s.joint], captures_by_joint[s.joint],
                                    frame_readings(session, s, captures_by_joint[s.joint])) for s in session.sweeps}
    contradicted = coupling_contradictions(session, captures_by_joint, links, fits, angles, reach)
    starts = {s.joint: sweep_start(session, s, captures_by_joint[s.joint]) for s in session.sweeps}
    homes = home_positions(links, captures_by_joint, fits, angles, {j: starts[j] - session.home[j] for j in starts},
                           reach=reach)
    if session.tcp_marker:
        if session.tcp_marker not in homes:
            raise FitError(f"tcp_marker '{session.tcp_marker}' has no valid sample in any sweep")
        tool_point = np.linalg.solve(dh.frames[-1], np.append(homes[session.tcp_marker], 1.0))[:3]
        from_marker = True
    for j, kind in enumerate(dh.kinds[:-1]):
        if kind == "Hayati":
            warnings.append(f"axes {j + 1} and {j + 2} are near parallel (|1 - |cos|| = {dh.parallelism[j]:.1e}): "
                            f"row {j + 1} uses the Hayati convention (d fixed at 0, beta identified); expected where the design "
                            "has parallel axes, no action needed")
        elif kind == "DH-parallel":
            warnings.append(f"axes {j + 1} and {j + 2} are parallel: d{j + 1} is fixed at 0 by the convention "
                            "(not measurable); no action needed")
    rows, base = dh.rows, dh.base
    refines = options.method == "fused" and options.refine
    # the closed form's standard deviations, where no refinement will replace them
    std = [None] * n if refines else with_scale_std(_propagate(ordered, session, nominal_rows, options.thresholds,
                                                                 dh.rows), dh.rows, scale_bar)
    refinement, compliance, cross = None, None, None
    base_std, tool_std = None, None
    if refines:
        report("refining over all samples of all sweeps")
        if session.coupling is not None and session.coupling.identify:
            report("identifying the coupling ratios")
            session = identify_coupling(declared, refine, (captures_by_joint, links, homes, angles, fits, dh, tool_point,
                                                   directions), options, warnings)
            if pose_data is not None:  # the poses' readings through the identified ratios
                pose_data = load_pose_sets(session, captures, known_links=links)
        inputs = refine_inputs(session, captures_by_joint, links, homes, angles, fits, dh, tool_point, directions,
                               options, pose_data)
        refinement = refine_from(inputs, options)
        if refinement.frames is not None and refinement.frames is not inputs["frames"]:
            inputs = dict(inputs, frames=refinement.frames)     # a sweep split where a marker was knocked in it
        masses = chain_masses(nominal) if options.compliance else None
        if masses is not None and session.payload is not None:   # what the arm carried during the session
            masses = flange_payload(nominal, masses, *session.payload)
        if masses is not None:
            report("testing joint compliance under gravity")
            compliance, refinement, said = refine_with_compliance(inputs, nominal, masses, options, refinement,
                                                                  session.payload)
            warnings += said
        cross = cross_validated(inputs, refinement, compliance, session.tcp_marker)
        refinement = with_scale_covariance(refinement, scale_bar, links)   # the bar's std moves every length together
        rows, base, std = refinement.rows, refinement.base, refinement.std
        covariance = refinement.covariance
        if covariance is not None and np.isfinite(covariance[refinement.block("base"), refinement.block("base")]).all():
            spread = np.sqrt(np.maximum(np.diag(covariance[refinement.block("base"), refinement.block("base")]), 0.0))
            base_std = {"rotation_rad": spread[:3], "translation_m": spread[3:]}
        if session.tcp_marker:
            last = rows[-1].constant_pose()
            tool_point = np.linalg.solve(last, np.append(refinement.local[session.tcp_marker], 1.0))[:3]
            block = refinement.block(session.tcp_marker)
            if covariance is not None and np.isfinite(covariance[block, block]).all():
                local_cov = covariance[block, block]
                tool_std = np.sqrt(np.maximum(np.diag(last[:3, :3].T @ local_cov @ last[:3, :3]), 0.0))
    if refinement is None and session.coupling is not None and session.coupling.identify:
        warnings.append("coupling: identify is only acted on by the session-wide refinement (fused method); every "
                        "ratio keeps its declared value")
    report("residuals, verdict, validation")
    calibrated = chain_from_dh(rows, tool_point=tool_point)
    in_order = sorted(session.sweeps, key=lambda s: s.joint)
    starts = np.cumsum([0] + [captures_by_joint[s.joint].n_frames for s in in_order])
    spans = {s.joint: slice(starts[g], starts[g + 1]) for g, s in enumerate(in_order)}
    forward = _forward(calibrated, base, session, captures_by_joint, links, homes, angles) if refinement is None else None
    residuals, forward_rms = residual_table(session, in_order, captures_by_joint, notes, fits, refinement, spans, forward,
                                            angles, compliance)
    groups = dict(enumerate(refinement.frames.group_names if refinement is not None and refinement.frames is not None
                            else [where(s) for s in in_order] + list(pose_data.names if pose_data is not None else [])))
    verdict = judge(residuals, rows=rows, nominal_rows=nominal_rows,
                    status=parameter_status(dh.rows, directions, options.thresholds),
                    extras_notes=freed_extras_notes(refinement, groups) + untested_notes(refinement)
                    + ([] if follows else home_notes)
                    + [drift.reason() for drift in sweep_drifts(refinement, spans, in_order, links, captures_by_joint)],
                    sense_notes=_senses(nominal, session.home, directions) + [  # a label exchange left unrepaired
                        w for s in in_order for w in notes[s.joint].unresolved_warnings(where(s))],
                    marker_rejections=_marker_rejections(in_order, captures_by_joint, refinement, fits, spans),
                    failed_notes=scale_failed + contradicted + frame_moves(refinement, groups, links),
                    coupled=coupled_joints(session.coupling),
                    deflecting=compliance is not None, tolerance=options.tolerance)
    pose_fit = None
    if pose_data is not None:
        pose_fit, verdict, note = pose_effect(pose_data, refinement, verdict, int(starts[-1]), links)
        warnings += [note] if note else []
    validation = None
    if session.validation is not None:
        if not session.tcp_marker:
            warnings.append("the session has validation poses but no tcp_marker: they cannot be checked")
        else:
            vcapture = (captures or {}).get(session.validation.capture.name) or read_capture(session.validation.source)
            nominal_chain = chain_from_dh(nominal_rows, tool_point=nominal_tool)
            held = session
            if session.coupling is not None and session.validation.poses is not None:  # the controller's readings too
                held = replace(session, validation=replace(session.validation,
                                                           poses=session.coupling.physical(session.validation.poses)))
            validation = validation_errors(held, calibrated, base, nominal_chain, vcapture,
                                           deflected=None if compliance is None else compliance.deflected)
            verdict = combined_verdict(verdict, [], held_out_reasons(validation))
    method = ("fused+refine" if refinement is not None else "fused") if options.method == "fused" else (
        "thesis" if not options.circle_fit or options.circle_fit == "kasa" else f"thesis-{options.circle_fit}")
    return ArmCalibration(session=session, nominal=nominal, nominal_rows=tuple(nominal_rows),
                          nominal_tool_point=np.asarray(nominal_tool, dtype=float), rows=rows, std=std, base=base,
                          tool_point=tool_point, axes=ordered, marker_links=links,
                          moved_by={label: sorted(j + 1 for j in moved[label]) for label in labels}, method=method,
                          dh=dh, forward_rms=forward_rms,
                          warnings=tuple(dict.fromkeys(warnings)),
                          inputs=tuple(sweep.capture for sweep in session.sweeps), tool_from_marker=from_marker,
                          options=options, refinement=refinement, base_std=base_std, tool_std=tool_std,
                          status=parameter_status(dh.rows, directions, options.thresholds), validation=validation,
                          plots=_plot_data(fits, captures_by_joint), residuals=tuple(residuals), verdict=verdict,
                          rejected=tuple(_rejected(in_order, notes, refinement, fits, spans)),
                          swaps=tuple((s.joint + 1,) + swap for s in in_order for swap in notes[s.joint].swaps),
                          poses=pose_fit, declared_coupling=declared.coupling, compliance=compliance,
                          cross_validation=cross, scale_bar=scale_bar)
