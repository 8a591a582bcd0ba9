"""Semantic mutants of the core modules, one at a time: does the suite see a defect a user would see? (issue 26)

Each mutant is a small change a plausible mistake would make (a threshold loosened tenfold, a sign, a factor
left out, a step of a derivative dropped), with the test files that reach the code. The tool copies the
checkout's files (tracked and untracked, not ignored) into a scratch directory beside a link to ``../shared``
(the third-party data the tests read), applies one mutant at a time there, runs its test files in one process
(``-n 0 -x -q``, with a timeout) and prints a table: killed (a test failed), survived (every test passed) or
timeout (counted as killed: a user would see a hang). The working tree is never touched.

A mutant whose old text no longer occurs exactly once in its file is reported ``stale`` (the code moved: update
the entry), one whose mutated file does not compile ``error`` (a syntax error is no kill); a survivor argued
equivalent carries its argument in ``equivalent`` and is listed apart. ``--set r3`` runs the third review's list
only, ``--set r4`` the fourth's, ``--set r5`` the fifth's, ``--set r6`` the sixth's, ``--set base`` the first two
rounds'.

    python bench/mutants.py                 # every list (the r3 list alone took 75 minutes on a shared machine)
    python bench/mutants.py --set r3        # the third review's list only
    python bench/mutants.py --set r4        # the fourth review's list only
    python bench/mutants.py --set r5        # the fifth review's list only
    python bench/mutants.py --set r6        # the sixth review's list only
    python bench/mutants.py --only hyper-constraint-sign --only glove-slope-chain-rule
    python bench/mutants.py --list
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str               #: relative to the checkout
    old: str                #: exact text, occurring once in the file
    new: str
    tests: tuple[str, ...]  #: test files that reach the code
    description: str
    equivalent: str = ""    #: why no user-visible behaviour changes, when it survives by design


MUTANTS = (
    # --- verdicts: thresholds loosened tenfold, reasons dropped -------------------------------------------------
    Mutant("verdict-consistency-suspect", "calibrate/arm/verdict.py",
           "CONSISTENCY_SUSPECT, CONSISTENCY_FAILED = 1.25, 3.0", "CONSISTENCY_SUSPECT, CONSISTENCY_FAILED = 2.9, 3.0",
           ("tests/arm/test_verdict_reasons.py",), "the consistency suspect band alone loosened (1.25 -> 2.9)"),
    Mutant("verdict-noise-ratio", "calibrate/arm/verdict.py",
           "NOISE_SUSPECT, NOISE_FAILED = 3.0, 8.0", "NOISE_SUSPECT, NOISE_FAILED = 30.0, 80.0",
           ("tests/arm/test_verdict_reasons.py",), "noise-ratio limits tenfold (markers wobbling 2 mm are ok)"),
    Mutant("verdict-plausible", "calibrate/arm/verdict.py",
           "PLAUSIBLE_LENGTH, PLAUSIBLE_ANGLE = 0.02, math.radians(5.0)",
           "PLAUSIBLE_LENGTH, PLAUSIBLE_ANGLE = 0.2, math.radians(50.0)",
           ("tests/arm/test_verdict_reasons.py",), "plausibility limits tenfold (a robot 22 mm off its nominal is ok)"),
    Mutant("verdict-wrong-robot", "calibrate/arm/verdict.py",
           "WRONG_LENGTH, WRONG_ANGLE = 0.1, math.radians(45.0)", "WRONG_LENGTH, WRONG_ANGLE = 1.0, math.radians(450.0)",
           ("tests/arm/test_verdict_reasons.py",), "another-robot limits tenfold"),
    Mutant("verdict-rejected-share", "calibrate/arm/verdict.py",
           "REJECTED_SUSPECT = 0.02", "REJECTED_SUSPECT = 0.2",
           ("tests/arm/test_verdict_reasons.py",), "share of samples left out before suspect tenfold"),
    Mutant("verdict-marker-rejected", "calibrate/arm/verdict.py",
           "        if seen and left_out > MARKER_REJECTED_FAILED * seen:",
           "        if seen and left_out > 1.5 * seen:",
           ("tests/arm/test_verdict_reasons.py",), "a marker the model contradicts never fails"),
    Mutant("verdict-gross-model", "calibrate/arm/verdict.py",
           "GROSS_MODEL_RMS = 2e-3", "GROSS_MODEL_RMS = 2e-2",
           ("tests/arm/test_verdict_reasons.py",), "another-session limit (mm beyond the fit) tenfold"),
    Mutant("verdict-coupled-theta", "calibrate/arm/verdict.py",
           "elif key == \"theta\" and j in coupled and abs(delta) > PLAUSIBLE_ANGLE:",
           "elif key == \"theta\" and j in coupled and abs(delta) > WRONG_ANGLE:",
           ("tests/arm/test_verdict_reasons.py",), "a coupled joint's theta off the nominal is only suspect"),
    Mutant("verdict-scale", "calibrate/arm/verdict.py",
           "SCALE_COUNT, SCALE_LENGTH, SCALE_SUSPECT, SCALE_EXPLAINED = 4, 0.05, 0.005, 0.95",
           "SCALE_COUNT, SCALE_LENGTH, SCALE_SUSPECT, SCALE_EXPLAINED = 4, 0.05, 0.05, 0.95",
           ("tests/arm/test_verdict.py",), "a capture 2 % off in scale is not reported"),
    Mutant("verdict-frame-moved", "calibrate/arm/verdict.py",
           "FRAME_MOVED_MARKERS = 3", "FRAME_MOVED_MARKERS = 30",
           ("tests/arm/test_verdict_reasons.py",), "a bumped camera is never named"),
    Mutant("ends-suspect-sigmas", "calibrate/arm/ends.py",
           "FLOOR_ANGLE, FLOOR_TRAVEL, SUSPECT_SIGMAS = math.radians(0.05), 5e-5, 5.0",
           "FLOOR_ANGLE, FLOOR_TRAVEL, SUSPECT_SIGMAS = math.radians(0.5), 5e-4, 5.0",
           ("tests/arm/test_ends.py",), "end-reading floors tenfold (an end 0.4 deg wrong is ok)"),
    Mutant("ends-failed", "calibrate/arm/ends.py",
           "FAILED_ANGLE, FAILED_TRAVEL, FAILED_SIGMAS = math.radians(1.0), 1e-3, 10.0",
           "FAILED_ANGLE, FAILED_TRAVEL, FAILED_SIGMAS = math.radians(10.0), 1e-2, 10.0",
           ("tests/arm/test_ends.py",), "end-reading failed limits tenfold (an end 2 deg wrong is suspect)"),
    Mutant("extras-significant", "calibrate/arm/verdict.py",
           "EXTRA_SIGNIFICANT = 3.0", "EXTRA_SIGNIFICANT = 30.0",
           ("tests/arm/test_rounds.py",), "freed offsets and shifts are dropped from the verdict"),
    Mutant("drift-floor", "calibrate/arm/drift.py",
           "DRIFT_FLOOR = 1e-4", "DRIFT_FLOOR = 1e-3",
           ("tests/arm/test_drift.py",), "a common drift below 1 mm is not named"),
    Mutant("hand-ratio", "calibrate/hand/verdict.py",
           "RATIO_SUSPECT, RATIO_FAILED = 1.5, 3.0", "RATIO_SUSPECT, RATIO_FAILED = 15.0, 30.0",
           ("tests/hand/test_hand_verdict.py",), "hand noise-ratio limits tenfold"),
    Mutant("hand-plausible", "calibrate/hand/verdict.py",
           "PLAUSIBLE, POSSIBLE = (0.008, 0.075), (0.005, 0.15)", "PLAUSIBLE, POSSIBLE = (0.0008, 0.75), (0.005, 0.15)",
           ("tests/hand/test_hand_verdict.py",), "adult phalanx range tenfold wider"),
    Mutant("hand-depth-all", "calibrate/hand/verdict.py",
           "            if len(outside) == len(fingers):", "            if len(outside) > len(fingers):",
           ("tests/hand/test_hand_faults.py",), "dorsum labels exchanged is only suspect"),
    Mutant("outlier-threshold", "calibrate/estimation/robust.py",
           "THRESHOLD = 5.54", "THRESHOLD = 55.4",
           ("tests/estimation/test_swaps.py", "tests/arm/test_faults.py"),
           "the outlier rejection threshold (robust.THRESHOLD, not SPIKE_SIGMAS) tenfold: fewer frames rejected"),
    Mutant("spikes-before-swaps", "calibrate/estimation/cleaning.py",
           "    masks = marker_spikes(repaired, np.where(levels > 0, levels, noise))",
           "    masks = marker_spikes(positions, np.where(levels > 0, levels, noise))",
           ("tests/estimation/test_swaps.py", "tests/arm/test_faults.py"),
           "spikes judged on the paths before the label swaps are exchanged back"),
    Mutant("scale-bar-spread", "calibrate/arm/scale.py",
           "SCALE_SPREAD = 5e-4", "SCALE_SPREAD = 5e-3",
           ("tests/arm/test_scale_bar.py",), "captures whose scale bars disagree by 0.1-0.5 % are not failed"),
    Mutant("coupling-physical", "calibrate/kinematics/coupling.py",
           "        return readings @ self.matrix.T + self.offset", "        return readings @ self.matrix + self.offset",
           ("tests/kinematics/test_robots.py", "tests/arm/test_coupling_check.py"),
           "a coupling applied transposed (physical = C^T readings)"),
    Mutant("coupling-contradiction", "calibrate/arm/coupled.py",
           "COUPLING_TOLERANCE, COUPLING_FLOOR, COUPLING_JUDGED = 0.2, math.radians(2.0), math.radians(5.0)",
           "COUPLING_TOLERANCE, COUPLING_FLOOR, COUPLING_JUDGED = 2.0, math.radians(20.0), math.radians(5.0)",
           ("tests/arm/test_coupling_check.py",), "markers that contradict the declared coupling are not said"),
    # --- sigmas ----------------------------------------------------------------------------------------------
    Mutant("refine-dof-3n", "calibrate/arm/refine.py",
           "    dof = max(3 * n_samples - model.G - free_angles, 1)", "    dof = max(3 * n_samples, 1)",
           ("tests/arm/test_refine_variance.py", "tests/arm/test_uncertainty.py"),
           "the refinement's degrees of freedom taken as 3N (stds 1.4 % too small on the sample, 18.6 % on one target)"),
    Mutant("refine-correlation", "calibrate/arm/refine.py",
           "    variance = factor * cost / dof", "    variance = cost / dof",
           ("tests/arm/test_refine_variance.py", "tests/arm/test_uncertainty.py"),
           "the arm refinement without its serial-correlation factor"),
    Mutant("hand-correlation", "calibrate/hand/fit.py",
           "    variance = factor * cost / dof", "    variance = cost / dof",
           ("tests/hand/test_hand_variance.py", "tests/hand/test_hand.py"),
           "the hand fit without its serial-correlation factor (AR(1): stds 2.6x small)"),
    Mutant("correlation-formula", "calibrate/estimation/noise.py",
           "    return (1.0 + rho) / (1.0 - rho)", "    return 1.0 / (1.0 - rho)",
           ("tests/estimation/test_noise.py", "tests/arm/test_uncertainty.py"),
           "the AR(1) variance inflation as 1/(1 - rho)"),
    Mutant("axis-flip-covariance", "calibrate/estimation/axis.py",
           "        flip = np.diag([1.0, -1.0, -1.0, 1.0])", "        flip = np.diag([1.0, -1.0, 1.0, -1.0])",
           ("tests/estimation/test_bounds.py",),
           "a reversed axis' covariance with a wrong sign map (--no-refine DH stds +64 %/-31 %)"),
    Mutant("axis-carry-covariance", "calibrate/estimation/axis.py",
           "        carry[0, 2] = carry[1, 3] = along", "        carry[0, 2] = carry[1, 3] = 0.0",
           ("tests/estimation/test_bounds.py",),
           "the line's covariance left at the fit's internal point, not the point it reports"),
    # --- derivatives -----------------------------------------------------------------------------------------
    Mutant("glove-slope-chain-rule", "calibrate/hand/sensors.py",
           "np.polynomial.polynomial.polyder(coefficients)) / half",
           "np.polynomial.polynomial.polyder(coefficients))",
           ("tests/hand/test_sensor_curves.py",), "the glove curve's slope without its chain-rule factor"),
    Mutant("jacobian-lever-sign", "calibrate/ik/jacobian.py",
           "np.cross(directions, lever), directions)", "np.cross(lever, directions), directions)",
           ("tests/ik/test_jacobian.py",), "the geometric Jacobian's linear rows with the lever crossed the wrong way"),
    Mutant("geometric-circle-jacobian", "calibrate/estimation/circle.py",
           "        return np.column_stack([-delta / distance[:, None], -np.ones(len(points))])",
           "        return np.column_stack([delta / distance[:, None], -np.ones(len(points))])",
           ("tests/estimation/test_circle.py",), "the geometric circle fit's Jacobian with the centre columns' sign wrong"),
    Mutant("refine-jacobian-lever", "calibrate/arm/model.py",
           "_cross_into(column.transpose(1, 0, 2), omega, (predicted - centre[:, None, :]).transpose(1, 0, 2))",
           "_cross_into(column.transpose(1, 0, 2), omega, (centre[:, None, :] - predicted).transpose(1, 0, 2))",
           ("tests/arm/test_session_model.py",), "the refinement's joint columns with the lever reversed"),
    Mutant("refine-jacobian-points", "calibrate/arm/model.py",
           "_cross_into(part, frame[:, :3, 2], points[own] - frame[:, None, :3, 3].transpose(1, 0, 2))",
           "_cross_into(part, frame[:, :3, 2], frame[:, None, :3, 3].transpose(1, 0, 2) - points[own])",
           ("tests/arm/test_session_model.py",), "the theta columns of a link's own markers with the lever reversed"),
    Mutant("moments-basis", "calibrate/arm/moments.py",
           "    return np.stack([np.cos(theta), np.sin(theta), np.ones_like(theta)], axis=-1)",
           "    return np.stack([np.cos(theta), -np.sin(theta), np.ones_like(theta)], axis=-1)",
           ("tests/arm/test_moments.py",), "the moments' basis u(theta) with sin's sign wrong"),
    Mutant("clik-transpose-sign", "calibrate/ik/clik.py",
           "            dq = step * np.einsum(\"akn,ak->an\", jacobian, e)",
           "            dq = -step * np.einsum(\"akn,ak->an\", jacobian, e)",
           ("tests/ik/test_section_4_6_3.py", "tests/ik/test_clik.py"), "the Jacobian-transpose CLIK step away from the target"),
    Mutant("clik-pinv-weights", "calibrate/ik/clik.py",
           "            inverse = _pinv(jacobian, weights)\n", "            inverse = _pinv(jacobian, None)\n",
           ("tests/ik/test_clik.py",), "the weighted pseudo-inverse without its joint weights"),
    # --- circle fits -----------------------------------------------------------------------------------------
    Mutant("hyper-constraint-sign", "calibrate/estimation/circle.py",
           "\"hyper\": 2 * taubin - pratt}", "\"hyper\": 2 * taubin + pratt}",
           ("tests/estimation/test_circle.py",), "Hyper's constraint with the wrong sign"),
    Mutant("taubin-z-mean", "calibrate/estimation/circle.py",
           "taubin = np.array([[4 * z_mean, 0, 0, 0]", "taubin = np.array([[2 * z_mean, 0, 0, 0]",
           ("tests/estimation/test_circle.py",), "Taubin's constraint with 2 z instead of 4 z"),
    Mutant("kasa-centre", "calibrate/estimation/circle.py",
           "    center = np.array([-d / 2, -e / 2])", "    center = np.array([-d / 2, e / 2])",
           ("tests/estimation/test_circle.py",), "Kasa's centre y with the wrong sign"),
    # --- readers and writers ---------------------------------------------------------------------------------
    Mutant("c3d-unit-guess", "calibrate/io/c3d.py",
           "            scales[i] = 1e-3 if magnitude > 10.0 else 1.0", "            scales[i] = 1e-3 if magnitude > 1e4 else 1.0",
           ("tests/io/test_c3d_units.py",), "C3D without POINT:UNITS: millimetres guessed as metres"),
    Mutant("table-writer-units", "calibrate/io/table_writer.py",
           "    to_length, to_angle = 1.0 / LENGTH_UNITS[length_unit], 1.0 / ANGLE_UNITS[angle_unit]",
           "    to_length, to_angle = 1.0 / LENGTH_UNITS[length_unit], 1.0",
           ("tests/io/test_table.py",), "the CSV writer leaves revolute readings in rad under a 'deg' declaration"),
    Mutant("arm-text-table-deg", "calibrate/arm/outputs.py",
           "            scale, digits = (180 / math.pi, 4) if angle else (1e3, 3)",
           "            scale, digits = (1.0, 4) if angle else (1e3, 3)",
           ("tests/arm/test_outputs.py",), "the summary's DH table prints angles in rad under 'deg'"),
    Mutant("hand-json-lengths", "calibrate/hand/outputs.py",
           "        \"dh\": {\"values\": _list(finger.lengths, 1e3), \"meas_unit\": \"mm\",",
           "        \"dh\": {\"values\": _list(finger.lengths), \"meas_unit\": \"mm\",",
           ("tests/hand/test_hand_cli.py",), "hand.json phalanx lengths in m labelled mm"),
    Mutant("c3d-negative-residual", "calibrate/io/c3d.py",
           "    flagged = ~np.isfinite(xyz).all(axis=2) | (residuals < 0)",
           "    flagged = ~np.isfinite(xyz).all(axis=2)",
           ("tests/io/test_c3d_units.py", "tests/io/test_capture.py"),
           "C3D samples flagged invalid by a negative residual read as positions",
           equivalent="ezc3d (the only C3D backend, calibrate/io/c3d.py) already returns NaN coordinates for every "
                      "sample with a negative residual (checked with ezc3d 1.7.2 on a tests/c3d_bytes.py file), so the "
                      "reader's own test is a second guard; tests/io/test_c3d_units.py asserts the behaviour"),
    Mutant("table-reader-scale", "calibrate/io/table.py",
           "        return self.angle_scale if self.kinds[joint] == \"revolute\" else self.length_scale",
           "        return self.length_scale if self.kinds[joint] == \"revolute\" else self.angle_scale",
           ("tests/io/test_table.py",), "a table's revolute readings scaled as lengths"),
    Mutant("urdf-writer-rpy", "calibrate/io/urdf.py",
           "rpy_from_matrix(pose[:3, :3])))", "rpy_from_matrix(pose[:3, :3].T)))",
           ("tests/kinematics/test_urdf_chain.py", "tests/arm/test_urdf_structure.py"),
           "URDF origins written with the inverse rotation"),
    # --- non-geometric terms ---------------------------------------------------------------------------------
    Mutant("backlash-half", "calibrate/arm/compliance.py",
           "            out = out + self.backlash * load_side(torques) / 2.0",
           "            out = out + self.backlash * load_side(torques)",
           ("tests/arm/test_compliance.py",), "the backlash's whole play instead of half on the loaded side"),
    Mutant("backlash-candidates", "calibrate/arm/compliance.py",
           "and (tau > SIDE_TORQUE).sum() >= 2 and (tau < -SIDE_TORQUE).sum() >= 2]",
           "and ((tau > SIDE_TORQUE).sum() >= 2 or (tau < -SIDE_TORQUE).sum() >= 2)]",
           ("tests/arm/test_compliance_selection.py", "tests/arm/test_compliance.py"), "backlash tested on joints whose load never changes side"),
    Mutant("backlash-negative-dropped", "calibrate/arm/compliance.py",
           "plausible = (c[active] > 0) | (np.array(active) >= n)", "plausible = c[active] > 0",
           ("tests/arm/test_compliance.py", "tests/arm/test_poses_realdata.py"),
           "a step against the load dropped as no play (TIAGo's joint 7: held out 2.46 -> 3.01 mm)"),
    Mutant("compliance-span", "calibrate/arm/compliance.py",
           "MIN_TORQUE_SPAN = 1.0", "MIN_TORQUE_SPAN = 1e4",
           ("tests/arm/test_compliance_selection.py", "tests/arm/test_compliance.py"), "no joint is a compliance candidate (torque span limit 10^4 N m)"),
    Mutant("gravity-arm-sign", "calibrate/kinematics/gravity.py",
           "        arms = centres[:, j:] - frame[:, None, :3, 3]", "        arms = frame[:, None, :3, 3] - centres[:, j:]",
           ("tests/arm/test_compliance.py",), "gravity torques of the wrong sign (arms reversed)"),
    Mutant("gravity-payload-centre", "calibrate/kinematics/gravity.py",
           "            centres[-1] = (masses[-1] * centres[-1] + mass * np.asarray(centre, dtype=float)) / total",
           "            centres[-1] = (centres[-1] + np.asarray(centre, dtype=float)) / 2",
           ("tests/arm/test_compliance.py",), "a payload's centre averaged unweighted with the last link's"),
    # --- review 2: an independent reviewer's mutants (test files widened where the reviewer widened them) ------
    Mutant("r2-html-status-order", "calibrate/io/html.py",
           'STATUSES = ("ok", "suspect", "not judged", "failed")', 'STATUSES = ("ok", "suspect", "failed", "not judged")',
           ("tests/test_report_screens.py", "tests/test_exit_codes.py", "tests/arm/test_batch.py", "tests/hand/test_hand.py", "tests/observe/test_track_cli.py", "tests/arm/test_report.py", "tests/arm/test_outputs_qa.py", "tests/arm/test_verdict_reasons.py"),
           "a page whose verdict failed but a spec criterion was not judged shows the grey NOT JUDGED banner"),
    Mutant("r2-cli-spec-fail-exit", "cli.py",
           '    if verdict == "failed" or spec_result == "FAIL":', '    if verdict == "failed":',
           ("tests/test_exit_codes.py", "tests/arm/test_outputs_qa.py", "tests/test_report_screens.py"),
           "a FAILED tolerance spec exits 0"),
    Mutant("r2-exit-severity", "calibrate/errors.py",
           "_SEVERITY = (EXIT_REFUSED, EXIT_NOT_ACCEPTABLE, EXIT_NOT_JUDGED, EXIT_DONE)",
           "_SEVERITY = (EXIT_REFUSED, EXIT_NOT_JUDGED, EXIT_NOT_ACCEPTABLE, EXIT_DONE)",
           ("tests/test_exit_codes.py", "tests/arm/test_batch.py"), "a batch with a failed and a not-judged session exits 4"),
    Mutant("r2-hand-ratio-dof", "calibrate/hand/verdict.py",
           "    dof = 3 * samples - 4 * frames", "    dof = 3 * samples",
           ("tests/hand/test_hand_verdict.py", "tests/hand/test_hand_faults.py", "tests/hand/test_hand.py"),
           "the finger's implied noise without the fitted angles' dof (ratio 1.2x small)"),
    Mutant("r2-hand-depth-tolerance", "calibrate/hand/verdict.py",
           "for (name, *_), depth in zip(fingers, depths) if depth < 0]",
           "for (name, *_), depth in zip(fingers, depths) if depth < -0.01]",
           ("tests/hand/test_hand_verdict.py", "tests/hand/test_hand_faults.py", "tests/hand/test_hand.py"),
           "a finger base up to 10 mm on the back of the hand is not reported"),
    Mutant("r2-knocks-split-chi2", "calibrate/arm/knocks.py",
           "SPLIT_CHI2 = 23.93", "SPLIT_CHI2 = 239.3",
           ("tests/arm/test_threshold_gaps.py", "tests/arm/test_faults.py", "tests/arm/test_rounds.py", "tests/arm/test_prismatic_refine.py", "tests/estimation/test_swaps.py", "tests/arm/test_compliance.py"),
           "a knock inside a sweep is split only at a tenfold chi-square gain"),
    Mutant("r2-coupled-joints-axis", "calibrate/arm/coupled.py",
           "np.flatnonzero(np.any(off != 0.0, axis=1))", "np.flatnonzero(np.any(off != 0.0, axis=0))",
           ("tests/arm/test_threshold_gaps.py", "tests/arm/test_verdict_reasons.py", "tests/arm/test_coupling_check.py", "tests/kinematics/test_robots.py", "tests/arm/test_poses_session.py", "tests/arm/test_session_model.py", "tests/arm/test_compensate.py", "tests/arm/test_moments.py", "tests/arm/test_realsweeps.py"),
           "the driving joints taken for the coupled ones (FANUC: J2 instead of J3)"),
    Mutant("r2-posed-ratio", "calibrate/arm/posed.py",
           "POSE_SUSPECT, POSE_FAILED = 2.0, 10.0", "POSE_SUSPECT, POSE_FAILED = 20.0, 100.0",
           ("tests/arm/test_threshold_gaps.py", "tests/arm/test_poses_session.py", "tests/arm/test_verdict_reasons.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_validate.py", "tests/arm/test_arm_cli.py", "tests/arm/test_compliance.py"),
           "pose-set model/noise ratio limits tenfold"),
    Mutant("r2-posed-rigid", "calibrate/arm/posed.py",
           "RIGID_FAILED, RIGID_FLOOR = 8.0, 0.5e-3", "RIGID_FAILED, RIGID_FLOOR = 80.0, 5e-3",
           ("tests/arm/test_poses_session.py", "tests/arm/test_verdict_reasons.py", "tests/arm/test_poses_realdata.py"),
           "a link's markers that moved between poses (4 mm) are not failed"),
    Mutant("r2-noise-mad-consistency", "calibrate/estimation/noise.py",
           "    return float(median(residual) / 0.6745)", "    return float(median(residual))",
           ("tests/estimation/test_noise.py",), "noise level as the median absolute residual (1.48x small)"),
    Mutant("r2-noise-tied-share", "calibrate/estimation/noise.py",
           "TIED_SHARE = 0.25", "TIED_SHARE = 2.5",
           ("tests/estimation/test_noise.py", "tests/io/test_table_realdata.py", "tests/io/test_table.py", "tests/arm/test_realsweeps.py"),
           "quantized data (a robot's own log) read as noise-free"),
    Mutant("r2-correlation-negative-rho", "calibrate/estimation/noise.py",
           "    rho = min(max(rho, 0.0), 0.95)", "    rho = min(rho, 0.95)",
           ("tests/estimation/test_noise.py", "tests/arm/test_refine_variance.py", "tests/hand/test_hand_variance.py", "tests/arm/test_uncertainty.py"),
           "anti-correlated residuals shrink the stds (factor below 1)"),
    Mutant("r2-drift-end-to-end", "calibrate/arm/drift.py",
           "    displacement = float(np.linalg.norm(path - path[0], axis=1).max())",
           "    displacement = float(np.linalg.norm(path[-1] - path[0]))",
           ("tests/arm/test_threshold_gaps.py", "tests/arm/test_drift.py", "tests/arm/test_poses_realdata.py", "tests/observe/test_track.py"), "a drift that returns reported by its end-to-end displacement"),
    Mutant("r2-scale-rigid", "calibrate/arm/scale.py",
           "RIGID_SPREAD, RIGID_SHARE = 1e-3, 2e-3", "RIGID_SPREAD, RIGID_SHARE = 1e-2, 2e-2",
           ("tests/arm/test_scale_bar.py",), "a scale bar whose markers wobble 5 mm is trusted"),
    Mutant("r2-ends-unknown", "calibrate/arm/ends.py",
           "UNKNOWN_SUSPECT_ANGLE, UNKNOWN_SUSPECT_TRAVEL = math.radians(1.0), 1e-3",
           "UNKNOWN_SUSPECT_ANGLE, UNKNOWN_SUSPECT_TRAVEL = math.radians(10.0), 1e-2",
           ("tests/arm/test_ends.py",), "an end reading of unknown precision 5 deg off is not suspect"),
    Mutant("r2-compliance-plausible", "calibrate/arm/compliance.py",
           "PLAUSIBLE_DEFLECTION = math.radians(0.5)", "PLAUSIBLE_DEFLECTION = math.radians(5.0)",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_ends.py", "tests/arm/test_moments.py"),
           "a compliance deflecting its joint 2 deg is not warned about"),
    Mutant("r2-compliance-wald", "calibrate/arm/compliance.py",
           "WALD = 23.93", "WALD = 239.3",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py"),
           "compliance/backlash kept only at a tenfold Wald statistic"),
    Mutant("r2-payload-mass", "calibrate/kinematics/gravity.py",
           "        masses[-1] = total\n", "\n",
           ("tests/arm/test_compliance.py", "tests/arm/test_validate_truth.py"),
           "a payload's mass not added to the last link (only its centre moves)"),
    Mutant("r2-outputs-mdeg", "calibrate/arm/outputs.py",
           "f\"to {math.degrees(compliance.max_deflection[j]) * 1e3:.1f} mdeg;",
           "f\"to {compliance.max_deflection[j] * 1e3:.1f} mdeg;",
           ("tests/arm/test_compliance.py", "tests/arm/test_outputs.py"),
           "the summary's maximum deflection in mrad labelled mdeg"),
    Mutant("r2-unit-inch", "calibrate/io/capture.py",
           '"in": 0.0254, "inch"', '"in": 0.254, "inch"',
           ("tests/io/test_c3d_units.py", "tests/io/test_table.py", "tests/io/test_session.py"),
           "a file in 'in' scaled 10x"),
    Mutant("r2-rotvec-pi-sign", "calibrate/ik/task.py",
           "        if skew[i] @ axis < 0:", "        if skew[i] @ axis > 0:",
           ("tests/ik/test_jacobian.py", "tests/ik/test_clik.py"),
           "rotation vectors near pi with the axis reversed (orientation error ~2 pi - angle)"),
    Mutant("r2-transpose-gain", "calibrate/ik/bounds.py",
           "        return 1.0 / (sampling_time * self.delta ** 2)", "        return 2.0 / (sampling_time * self.delta ** 2)",
           ("tests/ik/test_section_4_6_3.py", "tests/ik/test_bench_ik.py"),
           "Theorem 2's gain bound doubled"),
    Mutant("r2-beyond-model", "calibrate/arm/verdict.py",
           "BEYOND_MODEL = 1.2", "BEYOND_MODEL = 12.0",
           ("tests/arm/test_compliance.py", "tests/arm/test_realsweeps.py"),
           "effects beyond the model are reported only at 12x the noise"),
    Mutant("r2-spike-sigmas", "calibrate/estimation/robust.py",
           "SPIKE_SIGMAS = 10.0", "SPIKE_SIGMAS = 100.0",
           ("tests/estimation/test_swaps.py", "tests/arm/test_faults.py"),
           "the spike threshold (not the outlier THRESHOLD that spike-threshold mutates) tenfold"),
)


#: review 3 (issue 26, a fresh reviewer): 50 new semantic mutants, none a variant of the entries above; run with
#: ``--set r3`` (the default run takes both lists). Entries in calibrate/hand (issue 28), calibrate/io and
#: documents.py (issue 31) and arm/ends.py, arm/scale.py, arm/knocks.py (issue 27) touch code that is moving.
MUTANTS_R3 = (
    # --- verdicts (arm, hand, track) -------------------------------------------------------------------------
    Mutant("r3-verdict-angle-wrap", "calibrate/arm/verdict.py",
           "            delta = _wrap(delta) if angle else delta\n", "\n",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_verdict.py", "tests/arm/test_threshold_gaps.py",
            "tests/arm/test_realsweeps.py"),
           "a calibrated angle a whole turn from its nominal (theta 179.9 vs -179.9 deg) fails as 'another robot'"),
    Mutant("r3-verdict-scale-explained", "calibrate/arm/verdict.py",
           "            and after <= (1.0 - SCALE_EXPLAINED) * before):",
           "            and after <= SCALE_EXPLAINED * before):",
           ("tests/arm/test_verdict.py", "tests/arm/test_verdict_reasons.py"),
           "assembly errors of either sign read as a capture off in scale (the common scale need explain only 5 %)"),
    Mutant("r3-verdict-frame-one-link", "calibrate/arm/verdict.py",
           "len({links.get(label) for label in labels}) >= 2:", "len({links.get(label) for label in labels}) >= 1:",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_rounds.py", "tests/arm/test_faults.py"),
           "three markers knocked on one link (a tool remounted) failed as a moved camera"),
    Mutant("r3-verdict-gross-or", "calibrate/arm/verdict.py",
           "if r.consistency > CONSISTENCY_FAILED and r.model_rms > GROSS_MODEL_RMS:",
           "if r.consistency > CONSISTENCY_FAILED or r.model_rms > GROSS_MODEL_RMS:",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_faults.py", "tests/arm/test_threshold_gaps.py"),
           "a consistent session with 2 mm noise (model RMS > 2 mm) fails as 'not one robot'"),
    Mutant("r3-hand-length-index", "calibrate/hand/verdict.py",
           "        for k, length in enumerate(lengths, start=2):", "        for k, length in enumerate(lengths, start=1):",
           ("tests/hand/test_hand_verdict.py", "tests/hand/test_hand_faults.py", "tests/hand/test_hand.py"),
           "the hand verdict names a phalanx one off (a1 for a2): the user checks the wrong bone"),
    Mutant("r3-track-predicted-count", "calibrate/observe/track_outputs.py",
           "    predicted = sum(b - a + 1 for a, b in document[\"dorsum\"][\"predicted\"])",
           "    predicted = sum(b - a for a, b in document[\"dorsum\"][\"predicted\"])",
           ("tests/observe/test_track_status_limits.py", "tests/observe/test_track_cli.py", "tests/observe/test_track.py", "tests/test_report_screens.py"),
           "predicted dorsum frames counted exclusive of the range's end (single-frame gaps count 0)"),
    Mutant("r3-track-nis-low", "calibrate/observe/track_outputs.py",
           "            elif not NIS_SUSPECT[0] <= nis <= NIS_SUSPECT[1]:", "            elif nis > NIS_SUSPECT[1]:",
           ("tests/observe/test_track_status_limits.py", "tests/observe/test_track_cli.py", "tests/observe/test_track.py", "tests/test_report_screens.py"),
           "a track whose 2-std bands are far too wide (NIS 0.1) is ok"),
    # --- sigmas ----------------------------------------------------------------------------------------------
    Mutant("r3-hand-fit-dof-angles", "calibrate/hand/fit.py",
           "    dof = max(3 * n_samples + int(sensor_mask.sum()) - G - free_local_count(d), 1)",
           "    dof = max(3 * n_samples + int(sensor_mask.sum()) - G, 1)",
           ("tests/hand/test_hand_variance.py", "tests/hand/test_hand.py"),
           "the hand fit's dof without the per-frame dorsum pose and angles (stds about 25 % small)"),
    Mutant("r3-hand-angle-std-columns", "calibrate/hand/fit.py",
           "per_frame[:, 6 + 4 * f:10 + 4 * f]", "per_frame[:, 4 * f:4 + 4 * f]",
           ("tests/hand/test_hand_variance.py", "tests/hand/test_hand.py", "tests/hand/test_hand_cli.py"),
           "a finger's per-frame angle stds read from the dorsum pose's block"),
    Mutant("r3-fused-axis-dof", "calibrate/estimation/axis.py",
           "    dof = max(3 * n_samples - (schur.shape[0] + int(mask.any(axis=1).sum())), 1)",
           "    dof = max(3 * n_samples - schur.shape[0], 1)",
           ("tests/estimation/test_bounds.py", "tests/estimation/test_thesis_readings.py"),
           "the fused axis fit's dof without its per-frame angles (--no-refine line stds too small)"),
    Mutant("r3-refine-extras-std", "calibrate/arm/model.py",
           "    spread = np.sqrt(diagonal[k_rows:k_rows + extras.size])", "    spread = diagonal[k_rows:k_rows + extras.size]",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_rounds.py", "tests/arm/test_threshold_gaps.py",
            "tests/arm/test_faults.py"),
           "the freed offsets' and shifts' stds as variances (every freed extra 'significant')"),
    Mutant("r3-compliance-std-correlation", "calibrate/arm/compliance.py",
           "        variance = refinement.correlation_factor * float(r @ r) / dof",
           "        variance = float(r @ r) / dof",
           ("tests/arm/test_compliance_variance.py", "tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py"),
           "compliance and backlash stds without the serial-correlation factor (too small, terms kept on noise)"),
    Mutant("r3-correlation-across-sweeps", "calibrate/estimation/noise.py",
           "    pair = mask[1:] & mask[:-1] & ~boundaries[1:, None]", "    pair = mask[1:] & mask[:-1]",
           ("tests/estimation/test_correlation_sweeps.py", "tests/estimation/test_noise.py", "tests/arm/test_refine_variance.py", "tests/arm/test_uncertainty.py"),
           "lag-1 pairs taken across the boundary of two sweeps (or stops)"),
    Mutant("r3-noise-second-difference", "calibrate/estimation/noise.py",
           "/ np.sqrt(1.0 + 0.25 + 0.25))", "/ np.sqrt(1.0 + 0.5 + 0.5))",
           ("tests/estimation/test_noise.py", "tests/arm/test_verdict_reasons.py", "tests/arm/test_faults.py"),
           "the fast noise path's second difference scaled as sqrt(2) (noise 13 % small, ratios 15 % large)"),
    Mutant("r3-crossval-held-marker", "calibrate/arm/crossval.py",
           "        left_out[held, :] = True", "        left_out[held, marker] = True",
           ("tests/arm/test_crossval_folds.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_compliance.py", "tests/arm/test_realsweeps.py"),
           "a fold leaves out only the tool marker of its configurations (the others still fit them)"),
    # --- derivatives -----------------------------------------------------------------------------------------
    Mutant("r3-jacobian-prismatic-angular", "calibrate/ik/jacobian.py",
           "np.swapaxes(directions * revolute[None, :, None], 1, 2)", "np.swapaxes(directions, 1, 2)",
           ("tests/ik/test_jacobian.py", "tests/ik/test_clik.py", "tests/arm/test_compensate.py"),
           "a prismatic joint given angular velocity in the geometric Jacobian"),
    Mutant("r3-clik-null-space", "calibrate/ik/clik.py",
           "            projected = qdot0 - np.einsum(\"ank,akj,aj->an\", inverse, jacobian, qdot0)",
           "            projected = qdot0",
           ("tests/ik/test_clik.py", "tests/ik/test_section_4_6_3.py"),
           "the secondary task's step not projected into the null space (it disturbs the primary task)"),
    Mutant("r3-clik-weights-inverted", "calibrate/ik/clik.py",
           "    root = 1.0 / np.sqrt(weights)", "    root = np.sqrt(weights)",
           ("tests/ik/test_clik.py", "tests/ik/test_section_4_6_3.py"),
           "the weighted pseudo-inverse with W instead of W^-1 (heavy joints move most)"),
    Mutant("r3-task-error-frame", "calibrate/ik/task.py",
           "rotation_vectors(targets[:, :3, :3] @ np.swapaxes(tool[:, :3, :3], 1, 2))",
           "rotation_vectors(np.swapaxes(tool[:, :3, :3], 1, 2) @ targets[:, :3, :3])",
           ("tests/ik/test_jacobian.py", "tests/ik/test_clik.py", "tests/arm/test_compensate.py"),
           "the orientation error in the tool frame while the Jacobian's rows are in the root frame"),
    Mutant("r3-screw-alpha-lever", "calibrate/arm/model.py",
           "                from_centre = points - (origin + row.d * z + row.a * x)",
           "                from_centre = points - (origin + row.d * z)",
           ("tests/arm/test_session_model.py", "tests/arm/test_arm.py", "tests/arm/test_uncertainty.py"),
           "the alpha (and beta) columns turn about a line through the row's start, not its end (a left out)"),
    Mutant("r3-screw-beta-axis", "calibrate/arm/model.py",
           "                    [0.0, math.cos(row.alpha), math.sin(row.alpha)]))",
           "                    [0.0, math.cos(row.alpha), -math.sin(row.alpha)]))",
           ("tests/arm/test_session_model.py", "tests/arm/test_arm.py", "tests/arm/test_uncertainty.py"),
           "the Hayati beta column about a y axis tilted the wrong way by alpha"),
    Mutant("r3-base-rotation-columns", "calibrate/arm/model.py",
           "            dense[k, ..., i] = -lever[..., j]\n            dense[k, ..., j] = lever[..., i]",
           "            dense[k, ..., i] = lever[..., j]\n            dense[k, ..., j] = -lever[..., i]",
           ("tests/arm/test_session_model.py", "tests/arm/test_arm.py", "tests/arm/test_uncertainty.py"),
           "the base's rotation columns as lever x e_k (the wrong sense)"),
    Mutant("r3-tool-jacobian-lever", "calibrate/arm/model.py",
           "    columns = [np.cross(np.eye(3)[k], tip - base[:3, 3]) for k in range(3)]",
           "    columns = [np.cross(tip - base[:3, 3], np.eye(3)[k]) for k in range(3)]",
           ("tests/arm/test_tool_jacobian.py", "tests/arm/test_uncertainty.py", "tests/arm/test_outputs.py", "tests/arm/test_validate.py"),
           "the tool point's base-rotation columns reversed (the TCP std's correlations with the base wrong)"),
    Mutant("r3-joint-column-links", "calibrate/arm/model.py",
           "        column[:, self.links <= joint] = 0.0", "        column[:, self.links < joint] = 0.0",
           ("tests/arm/test_session_model.py", "tests/arm/test_moments.py", "tests/arm/test_ends.py",
            "tests/arm/test_compliance.py"),
           "d prediction / d reading moves the markers of the joint's own parent link"),
    Mutant("r3-compliance-difference-sign", "calibrate/arm/compliance.py",
           "            jacobian[:, column] = (run(trial)[1] - r0) / step",
           "            jacobian[:, column] = (r0 - run(trial)[1]) / step",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py"),
           "the compliance selection's finite-difference Jacobian with the wrong sign"),
    Mutant("r3-crossval-terms-jacobian", "calibrate/arm/crossval.py",
           "            jacobian[:, t] = (r - r0) / steps[t]", "            jacobian[:, t] = (r0 - r) / steps[t]",
           ("tests/arm/test_compliance.py", "tests/arm/test_poses_realdata.py"),
           "the per-fold refit of the kept terms steps away (the terms stay at their all-configuration values)"),
    # --- fits ------------------------------------------------------------------------------------------------
    Mutant("r3-pratt-constraint-sign", "calibrate/estimation/circle.py",
           "pratt = np.array([[0, 0, 0, -2], [0, 1, 0, 0], [0, 0, 1, 0], [-2, 0, 0, 0]], dtype=float)",
           "pratt = np.array([[0, 0, 0, 2], [0, 1, 0, 0], [0, 0, 1, 0], [2, 0, 0, 0]], dtype=float)",
           ("tests/estimation/test_circle.py",), "Pratt's constraint B^2 + C^2 + 4AD (and Hyper's with it)"),
    Mutant("r3-algebraic-largest-eta", "calibrate/estimation/circle.py",
           "    best = candidates[np.argmin(values[candidates])]", "    best = candidates[np.argmax(values[candidates])]",
           ("tests/estimation/test_circle.py",), "the algebraic fits take the largest admissible eigenvalue"),
    Mutant("r3-kasa-radius", "calibrate/estimation/circle.py",
           "    radius_sq = center @ center - f", "    radius_sq = center @ center + f",
           ("tests/estimation/test_circle.py",), "Kasa's radius with the constant's sign wrong"),
    Mutant("r3-algebraic-radius", "calibrate/estimation/circle.py",
           "    radius_sq = (b * b + c * c - 4 * a * d) / (4 * a * a)",
           "    radius_sq = (b * b + c * c - 2 * a * d) / (4 * a * a)",
           ("tests/estimation/test_circle.py", "tests/estimation/test_bounds.py"),
           "the algebraic fits' radius with 2AD for 4AD"),
    Mutant("r3-pca-uncentred", "calibrate/estimation/axis.py",
           "            centred.append(valid - valid.mean(axis=0))", "            centred.append(valid)",
           ("tests/estimation/test_thesis_readings.py", "tests/estimation/test_bounds.py", "tests/arm/test_arm.py"),
           "PCA of the marker paths not mean-centred (eq. 5.6: the plane's normal drawn to the origin)"),
    Mutant("r3-line-bound-point", "calibrate/estimation/bounds.py",
           "    point = axis_point + ((centroid - axis_point) @ v) * v", "    point = axis_point",
           ("tests/estimation/test_bounds.py",), "the Cramer-Rao bound of a line given at a point far from the markers"),
    # --- non-geometric terms ---------------------------------------------------------------------------------
    Mutant("r3-compliance-negative-kept", "calibrate/arm/compliance.py",
           "plausible = (c[active] > 0) | (np.array(active) >= n)", "plausible = np.ones(len(active), dtype=bool)",
           ("tests/arm/test_compliance_selection.py", "tests/arm/test_compliance.py"),
           "a negative compliance (a joint stiffening against its load) kept"),
    Mutant("r3-compliance-max-deflection", "calibrate/arm/compliance.py",
           "max_deflection=np.abs(values * torques).max(axis=0)", "max_deflection=(values * torques).max(axis=0)",
           ("tests/arm/test_compliance_deflection.py", "tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py", "tests/arm/test_outputs.py"),
           "the maximum deflection signed (a joint loaded negatively reports 0 or less, never implausible)"),
    Mutant("r3-commands-fixed-point", "calibrate/arm/compliance.py",
           "        command = q - compliance.deflection(command)", "        command = q - compliance.deflection(q)",
           ("tests/arm/test_compliance.py", "tests/arm/test_compensate.py"),
           "the commands under deflection taken after one step (the deflection at q, not at the command)"),
    Mutant("r3-gravity-prismatic-load", "calibrate/kinematics/gravity.py",
           "            out[:, j] = axis @ forces[j:].sum(axis=0)", "            out[:, j] = axis @ forces[j]",
           ("tests/kinematics/test_gravity_cases.py", "tests/arm/test_compliance.py", "tests/kinematics/test_robots.py"),
           "a prismatic joint's gravity force of its own link only, not of the links it carries"),
    Mutant("r3-load-side-unloaded", "calibrate/kinematics/gravity.py",
           "    return np.where(np.abs(torques) > UNLOADED, np.sign(torques), 0.0)", "    return np.sign(torques)",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py"),
           "an unloaded joint's play thrown to a side chosen by a rounded zero"),
    Mutant("r3-compliance-payload-key", "calibrate/arm/compliance.py",
           "    payload = entry.get(\"payload\")\n", "    payload = document.get(\"payload\")\n",
           ("tests/arm/test_compliance_document.py", "tests/arm/test_compliance.py", "tests/arm/test_compensate.py", "tests/arm/test_validate_truth.py"),
           "calibration.json's compliance read without its payload (the deflection of the arm alone)"),
    # --- readers ---------------------------------------------------------------------------------------------
    Mutant("r3-payload-centre-units", "calibrate/kinematics/gravity.py",
           "                                                                 f\"{where}: centre\") * to_m",
           "                                                                 f\"{where}: centre\")",
           ("tests/kinematics/test_gravity_cases.py", "tests/arm/test_compliance.py", "tests/arm/test_validate_truth.py", "tests/io/test_session.py"),
           "a DH table's [payload] centre read in the file's unit (mm as m)"),
    Mutant("r3-c3d-first-frame", "calibrate/io/c3d.py",
           "    first_frame = raw[\"first_frame\"] + 1\n", "    first_frame = raw[\"first_frame\"]\n",
           ("tests/io/test_capture.py", "tests/io/test_c3d_units.py", "tests/io/test_c3d_damage.py"),
           "a C3D's first frame number read 0-based (frame numbers one off in every message)"),
    Mutant("r3-c3d-analog-rate", "calibrate/io/c3d.py",
           "        rate = point_rate * max(1, analog_data.shape[2] // max(1, n_frames))", "        rate = point_rate",
           ("tests/io/test_capture.py", "tests/io/test_c3d_damage.py", "tests/io/test_c3d_units.py"),
           "analog channels without ANALOG:RATE assumed at the frame rate whatever their sample count",
           equivalent="the fallback it changes is never reached: ezc3d (1.7.2, the only C3D backend) reads no analog "
                      "sample of a file whose ANALOG:RATE is missing, 0 or below the point rate (1e-5, 1e-3 Hz), which "
                      "the reader then refuses ('the C3D library read 0 analog channels ...'), a negative rate is "
                      "refused by c3d_layout and 1.5e9-1e12 Hz by the memory limit (files of tests/c3d_bytes.py, "
                      "checked on this machine): no file reaches _read_analogs with a rate outside its range"),
    Mutant("r3-channel-empty-unit", "calibrate/io/session.py",
           "or (joint_units if kind == REVOLUTE else length_unit)", "or (\"rad\" if kind == REVOLUTE else length_unit)",
           ("tests/io/test_channel_units.py", "tests/io/test_session.py", "tests/io/test_c3d_units.py", "tests/io/test_session_declarations.py",
            "tests/arm/test_poses_session.py"),
           "a reading channel without a unit taken as rad under joint_units = 'deg'"),
    Mutant("r3-documents-recursion", "calibrate/documents.py",
           "    except (RecursionError, ValueError, MemoryError) as exc:", "    except (ValueError, MemoryError) as exc:",
           ("tests/io/test_documents.py", "tests/test_fuzz_documents.py"),
           "a document nested beyond the recursion limit crashes with a traceback"),
    # --- writers ---------------------------------------------------------------------------------------------
    Mutant("r3-dh-csv-std-units", "calibrate/arm/tables.py",
           "\"\" if deviation is None else fixed(deviation * scale, 6)]", "\"\" if deviation is None else fixed(deviation, 6)]",
           ("tests/arm/test_dh_csv_values.py", "tests/arm/test_outputs.py", "tests/io/test_files_outputs.py"), "dh.csv stds in m and rad under mm/deg"),
    Mutant("r3-dh-csv-diff-wrap", "calibrate/arm/tables.py",
           "        diff = (diff + math.pi) % (2 * math.pi) - math.pi\n", "        pass\n",
           ("tests/arm/test_dh_csv_values.py", "tests/arm/test_outputs.py", "tests/io/test_files_outputs.py"),
           "dh.csv angle differences not wrapped (179.9 vs -179.9 deg: 359.8 deg)"),
    Mutant("r3-json-line-std", "calibrate/arm/outputs.py",
           "    return {\"point_m\": np.sqrt(variances[:2]).tolist(), \"direction_rad\": np.sqrt(variances[2:]).tolist()}",
           "    return {\"point_m\": variances[:2].tolist(), \"direction_rad\": variances[2:].tolist()}",
           ("tests/arm/test_outputs.py", "tests/arm/test_validate.py", "tests/test_schemas.py"),
           "calibration.json's axis stds as variances"),
    Mutant("r3-json-circle-rms", "calibrate/arm/outputs.py",
           "entry[\"circle_rms_m\"] = float(np.sqrt(np.mean(used))) if used else fit.rms",
           "entry[\"circle_rms_m\"] = float(np.mean(used)) if used else fit.rms",
           ("tests/arm/test_outputs.py", "tests/arm/test_faults.py"), "calibration.json's circle RMS as the mean square"),
    Mutant("r3-joint-origins-turned", "calibrate/arm/exports.py",
           "rotation_angle(joint.nominal[:3, :3].T @ joint.origin[:3, :3])",
           "rotation_angle(joint.nominal[:3, :3] @ joint.origin[:3, :3])",
           ("tests/arm/test_outputs.py", "tests/arm/test_outputs_qa.py", "tests/arm/test_urdf_structure.py"),
           "joint_origins.csv's difference_deg of R_nominal R instead of R_nominal^T R"),
    Mutant("r3-ur-yaml-rpy-order", "calibrate/arm/exports.py",
           "        values = list(origin[:3, 3]) + list(rpy_from_matrix(origin[:3, :3]))",
           "        values = list(origin[:3, 3]) + list(rpy_from_matrix(origin[:3, :3]))[::-1]",
           ("tests/arm/test_outputs.py", "tests/arm/test_urdf_structure.py"),
           "calibration.yaml's roll, pitch, yaw written as yaw, pitch, roll"),
    Mutant("r3-glove-power-coefficients", "calibrate/hand/sensors.py",
           "Polynomial([-self.centre / self.half, 1.0 / self.half])", "Polynomial([self.centre / self.half, 1.0 / self.half])",
           ("tests/hand/test_hand.py", "tests/hand/test_sensor_curves.py", "tests/hand/test_hand_cli.py"),
           "hand.json's glove curve coefficients in the raw voltage shifted the wrong way"),
)
#: review 4 (issue 26, a fourth reviewer who read the library code, not the tests, to write them): 40 new semantic
#: mutants, none a variant of the entries above; run with ``--set r4``. calibrate/hand/track*.py is left out (it was
#: being moved when the set was written).
_ENDS = ("tests/arm/test_ends.py", "tests/arm/test_verdict_reasons.py", "tests/arm/test_faults.py")
_COMPLIANCE = ("tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py",
               "tests/arm/test_compliance_variance.py", "tests/kinematics/test_gravity_cases.py")
MUTANTS_R4 = (
    # --- verdicts (7) ---------------------------------------------------------------------------------------------
    Mutant("r4-ends-hint-sign", "calibrate/arm/ends.py",
           "        corrected = offset + error", "        corrected = offset - error", _ENDS,
           "the end check's home-corrected theta taken the wrong way: 'the evidence points to' the wrong reading"),
    Mutant("r4-ends-structured-and", "calibrate/arm/ends.py",
           "    if structured or std is None:", "    if structured and std is None:", _ENDS,
           "an end reading of unknown precision (or in a structured session) failed at 1 deg instead of 5 deg"),
    Mutant("r4-drift-sigma-3d", "calibrate/arm/drift.py",
           "        sigma = math.sqrt(float((residual[used] ** 2).sum()) / (3 * samples))",
           "        sigma = math.sqrt(float((residual[used] ** 2).sum()) / samples)",
           ("tests/arm/test_drift.py", "tests/arm/test_threshold_gaps.py", "tests/arm/test_faults.py"),
           "the drift test's noise per sample in 3D, not per coordinate (chi-square 3x small: drifts not named)"),
    Mutant("r4-knock-split-after-sign", "calibrate/arm/knocks.py",
           "rotations, shift, -following, mask[rows, m])", "rotations, shift, following, mask[rows, m])",
           ("tests/arm/test_rounds.py", "tests/arm/test_threshold_gaps.py", "tests/arm/test_faults.py",
            "tests/arm/test_prismatic_refine.py"),
           "a knock inside a sweep: the position after it taken with the next shift's sign wrong"),
    Mutant("r4-hand-ratio-sqrt", "calibrate/hand/verdict.py",
           "    return rms * math.sqrt(samples / dof) / noise", "    return rms * samples / dof / noise",
           ("tests/hand/test_hand_verdict.py", "tests/hand/test_hand_faults.py", "tests/hand/test_hand.py"),
           "the finger's noise ratio with its dof correction not square-rooted (ratios about 20 % small)"),
    Mutant("r4-verdict-tolerated-args", "calibrate/arm/verdict.py",
           "            tolerated = beyond(r.model_rms, r.sweep_fit_rms) <= tolerance",
           "            tolerated = beyond(r.sweep_fit_rms, r.model_rms) <= tolerance",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_threshold_gaps.py", "tests/arm/test_faults.py"),
           "the structure a sweep's fit leaves measured the wrong way round (0: every consistency suspect tolerated)"),
    Mutant("r4-verdict-deflecting-rms", "calibrate/arm/verdict.py",
           "            ratio = r.model_sigma / r.noise if r.noise",
           "            ratio = r.model_rms / r.noise if r.noise",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_variance.py", "tests/arm/test_verdict_reasons.py"),
           "a deflecting model's noise ratio from its 3D RMS over the per-coordinate noise (sqrt(3) large)"),
    # --- sigmas (7) -----------------------------------------------------------------------------------------------
    Mutant("r4-posed-rigid-difference", "calibrate/arm/posed.py",
           "np.sqrt(np.median(np.square(spreads)) / 2.0)", "np.sqrt(np.median(np.square(spreads)))",
           ("tests/arm/test_poses_session.py", "tests/arm/test_verdict_reasons.py", "tests/arm/test_threshold_gaps.py",
            "tests/arm/test_poses_realdata.py"),
           "the poses' marker noise from a distance's spread without the 2 of a difference (ratios 1.4x small)"),
    Mutant("r4-end-sigma-radii", "calibrate/arm/ends.py",
           "    return float(fit.sigma / math.sqrt(sum(r * r for r in radii)))",
           "    return float(fit.sigma / sum(radii))", _ENDS,
           "one frame's angle std over the sum of the radii, not the root sum of their squares"),
    Mutant("r4-end-start-rest-std", "calibrate/arm/ends.py",
           "math.hypot(best.std, rest_std)", "best.std", _ENDS,
           "the end estimate's std without the std of the start rest it was corrected by"),
    Mutant("r4-scale-bar-mean-std", "calibrate/arm/scale.py",
           "    return float(kept.mean()), std / math.sqrt(kept.size), int(kept.size), std",
           "    return float(kept.mean()), std, int(kept.size), std",
           ("tests/arm/test_scale_bar.py",), "a scale bar's mean length given the std of one frame (the factor's std sqrt(N) large)"),
    Mutant("r4-scale-std-absolute", "calibrate/arm/scale.py",
           "entry[key] = math.hypot(entry[key], share * getattr(row, key))", "entry[key] = math.hypot(entry[key], share)",
           ("tests/arm/test_scale_bar.py", "tests/arm/test_uncertainty.py"),
           "--no-refine a/d stds with the bar's relative std added as metres"),
    Mutant("r4-hand-rpy-std-frame", "calibrate/hand/outputs.py",
           "        turned = rotation_about(e, 1e-7) @ rotation", "        turned = rotation @ rotation_about(e, 1e-7)",
           ("tests/hand/test_hand_model.py", "tests/hand/test_hand.py", "tests/hand/test_hand_cli.py",
            "tests/hand/test_hand_variance.py"),
           "hand.json's finger-base rpy stds propagated for rotations about the base's own axes, not w's"),
    Mutant("r4-common-scale-dof", "calibrate/arm/scale.py",
           "    scatter = float(((measured - scale * nominal) ** 2).sum()) / (len(pairs) - 1)",
           "    scatter = float(((measured - scale * nominal) ** 2).sum()) / len(pairs)",
           ("tests/arm/test_scale_bar.py", "tests/arm/test_outputs.py"),
           "the lengths' common scale std without the dof its fit takes (13 % small over 4 lengths)"),
    # --- derivatives (6) ------------------------------------------------------------------------------------------
    Mutant("r4-shift-columns-first-group", "calibrate/arm/model.py",
           "            inside = groups >= first", "            inside = groups > first",
           ("tests/arm/test_session_model.py", "tests/arm/test_rounds.py", "tests/arm/test_faults.py",
            "tests/arm/test_moments.py"),
           "a knocked marker's shift columns zero in the first sweep it applies to"),
    Mutant("r4-tool-jacobian-x", "calibrate/arm/model.py",
           "    x = rotation @ np.array([c, s_, 0.0])\n    if key == \"a\":",
           "    x = rotation @ np.array([c, -s_, 0.0])\n    if key == \"a\":",
           ("tests/arm/test_tool_jacobian.py", "tests/arm/test_uncertainty.py", "tests/arm/test_outputs.py",
            "tests/arm/test_scale_bar.py"),
           "the tool Jacobian's a and alpha columns about x turned by -theta (the TCP std)"),
    Mutant("r4-ik-rodrigues-sense", "calibrate/ik/jacobian.py",
           "np.eye(3) + s * k + (1.0 - c) * (k @ k)", "np.eye(3) - s * k + (1.0 - c) * (k @ k)",
           ("tests/ik/test_jacobian.py", "tests/ik/test_clik.py", "tests/arm/test_compensate.py"),
           "the IK's joint rotations turned the wrong way (the Jacobian's later axes wrong)"),
    Mutant("r4-clik-gradient-range", "calibrate/ik/clik.py",
           "            qdot0 = -k0 * (q[idx] - centre[idx]) / span ** 2",
           "            qdot0 = -k0 * (q[idx] - centre[idx]) / span",
           ("tests/ik/test_clik.py", "tests/ik/test_section_4_6_3.py", "tests/arm/test_compensate.py"),
           "the secondary task's gradient of w over the joint range, not its square"),
    Mutant("r4-hand-length-columns", "calibrate/hand/finger.py",
           "            if marker_link >= link:", "            if marker_link > link:",
           ("tests/hand/test_hand.py", "tests/hand/test_hand_model.py", "tests/hand/test_hand_variance.py",
            "tests/hand/test_hand_bias.py"),
           "d marker / d a_link leaves out the markers on link `link` itself"),
    Mutant("r4-curvature-cross-terms", "calibrate/hand/curvature.py",
           "weight = c_tt[:, i, j] * (1.0 if i == j else 2.0)", "weight = c_tt[:, i, j]",
           ("tests/hand/test_hand_bias.py", "tests/hand/test_hand.py"),
           "the bias correction's angle-angle curvature with each cross term counted once"),
    # --- fits (5) -------------------------------------------------------------------------------------------------
    Mutant("r4-thesis-largest-mse", "calibrate/estimation/axis.py",
           "    best = min(whole or usable, key=lambda m: circles[labels[m]].mse)",
           "    best = max(whole or usable, key=lambda m: circles[labels[m]].mse)",
           ("tests/estimation/test_thesis_readings.py", "tests/arm/test_arm.py", "tests/arm/test_outputs.py"),
           "the thesis method's axis point from the marker of the largest circle residual (eq. 5.13: lowest)"),
    Mutant("r4-robust-chi2-mean", "calibrate/estimation/robust.py",
           "CHI2_3_MEDIAN = 2.365973884375338", "CHI2_3_MEDIAN = 3.0",
           ("tests/estimation/test_robust.py", "tests/estimation/test_swaps.py", "tests/arm/test_faults.py",
            "tests/arm/test_verdict_reasons.py"),
           "the robust sigma scaled by the chi-square(3) mean, not its median (11 % small: more outliers)"),
    Mutant("r4-prismatic-offsets-dropped", "calibrate/estimation/axis.py",
           " / counts[:, None] + offset[:, None] * direction", " / counts[:, None]",
           ("tests/arm/test_prismatic_refine.py", "tests/arm/test_ends.py", "tests/arm/test_home_positions.py",
            "tests/arm/test_arm.py"),
           "a prismatic sweep's marker centres without their offsets along the direction"),
    Mutant("r4-sensed-sign", "calibrate/estimation/axis.py",
           "    return relative if resultant[0] >= resultant[1] else -relative",
           "    return -relative if resultant[0] >= resultant[1] else relative",
           ("tests/estimation/test_thesis_readings.py", "tests/arm/test_realsweeps.py", "tests/arm/test_arm.py",
            "tests/arm/test_ends.py"),
           "the readings a sweep's angles are unwrapped onto taken with the wrong sense"),
    Mutant("r4-algebraic-zero-eta", "calibrate/estimation/circle.py",
           "    candidates = np.flatnonzero(finite & (values > -tolerance))",
           "    candidates = np.flatnonzero(finite & (values > tolerance))",
           ("tests/estimation/test_circle.py", "tests/estimation/test_bounds.py", "tests/arm/test_arm.py"),
           "the algebraic circle fits refuse the eigenvalue 0 of noise-free points (another solution taken)"),
    # --- non-geometric terms (5) ----------------------------------------------------------------------------------
    Mutant("r4-gravity-own-link", "calibrate/kinematics/gravity.py",
           "        arms = centres[:, j:] - frame[:, None, :3, 3]                        # (m, n - j, 3)\n"
           "        moment = np.cross(arms, forces[None, j:]).sum(axis=1)",
           "        arms = centres[:, j + 1:] - frame[:, None, :3, 3]                        # (m, n - j, 3)\n"
           "        moment = np.cross(arms, forces[None, j + 1:]).sum(axis=1)",
           _COMPLIANCE, "a revolute joint's gravity torque without its own link's weight"),
    Mutant("r4-compliance-wald-unsquared", "calibrate/arm/compliance.py",
           "(c[active] / std[active]) ** 2, 0.0)", "c[active] / std[active], 0.0)", _COMPLIANCE,
           "the compliance Wald statistic taken as c/sigma, not its square (kept only beyond 24 sigma)"),
    Mutant("r4-compliance-min-deflection", "calibrate/arm/compliance.py",
           "MIN_DEFLECTION = 2e-5", "MIN_DEFLECTION = 2e-4", _COMPLIANCE,
           "a compliance deflecting its joint by up to 0.01 deg dropped as too small"),
    Mutant("r4-dh-mass-centre-frame", "calibrate/kinematics/gravity.py",
           "    return pose[:3, :3] @ point + pose[:3, 3]", "    return pose[:3, :3].T @ (point - pose[:3, 3])",
           _COMPLIANCE + ("tests/arm/test_compliance_document.py",),
           "a DH table's centre of mass mapped from the row's end frame with the inverse transform"),
    Mutant("r4-coupling-readings-transposed", "calibrate/kinematics/coupling.py",
           "        return np.linalg.solve(self.matrix, (physical - self.offset).T).T",
           "        return np.linalg.solve(self.matrix.T, (physical - self.offset).T).T",
           ("tests/kinematics/test_robots.py", "tests/arm/test_compensate.py", "tests/arm/test_coupling_check.py"),
           "controller readings from physical values through the transposed coupling (compensate's output)"),
    # --- readers (5) ----------------------------------------------------------------------------------------------
    Mutant("r4-dh-tool-point-unit", "calibrate/kinematics/chain.py",
           "_bounded(v, to_m, False, f\"{path}: [tool] point\"", "_bounded(v, 1.0, False, f\"{path}: [tool] point\"",
           ("tests/kinematics/test_chain.py", "tests/kinematics/test_dh.py", "tests/kinematics/test_robots.py",
            "tests/arm/test_outputs_qa.py"),
           "a DH table's [tool] point left in the file's length unit (mm read as m)"),
    Mutant("r4-dh-base-rpy-order", "calibrate/kinematics/chain.py",
           "        base = transform(matrix_from_rpy(rpy), xyz)", "        base = transform(matrix_from_rpy(rpy[::-1]), xyz)",
           ("tests/kinematics/test_chain.py", "tests/kinematics/test_robots.py", "tests/kinematics/test_dh.py"),
           "a DH table's [base] rpy read as yaw, pitch, roll"),
    Mutant("r4-sweep-start-unit", "calibrate/io/session.py",
           "        start = declared[\"start\"] * scale if", "        start = declared[\"start\"] if",
           ("tests/io/test_session.py", "tests/io/test_session_declarations.py", "tests/arm/test_ends.py",
            "tests/arm/test_home_positions.py"),
           "a sweep's declared 'start' left in the session's unit (deg read as rad)"),
    Mutant("r4-c3d-event-minutes", "calibrate/io/c3d.py",
           "        time = 60.0 * times[0, i] + times[1, i]", "        time = times[0, i] + times[1, i]",
           ("tests/io/test_capture.py", "tests/io/test_c3d_units.py", "tests/io/test_c3d_damage.py"),
           "a C3D event's EVENT:TIMES minutes read as seconds"),
    Mutant("r4-coupling-offset-unit", "calibrate/kinematics/coupling.py",
           "    offset = np.array(offset_value, dtype=float) * scales", "    offset = np.array(offset_value, dtype=float)",
           ("tests/kinematics/test_robots.py", "tests/io/test_session_declarations.py", "tests/arm/test_coupling_check.py",
            "tests/arm/test_compensate.py"),
           "a [coupling] offset left in the file's unit (deg read as rad)"),
    # --- writers (5) ----------------------------------------------------------------------------------------------
    Mutant("r4-json-swap-first-frame", "calibrate/arm/outputs.py",
           "\"frames\": [first + 1, last + 1]", "\"frames\": [first, last + 1]",
           ("tests/arm/test_faults.py", "tests/arm/test_outputs.py", "tests/estimation/test_swaps.py", "tests/io/test_files.py"),
           "calibration.json's exchanged-label frames: the first one 0-based, the last 1-based"),
    Mutant("r4-json-arc-deg", "calibrate/arm/outputs.py",
           "            entry[\"arc_deg\"] = math.degrees(fit.arc)", "            entry[\"arc_deg\"] = fit.arc",
           ("tests/arm/test_outputs.py", "tests/arm/test_report.py", "tests/test_report_screens.py"),
           "calibration.json's arc_deg (and the report's arc) in rad"),
    Mutant("r4-program-dq-sign", "calibrate/arm/program_tables.py",
           "(result.q[:, i] - result.q_input[:, i]) / scale[i]", "(result.q_input[:, i] - result.q[:, i]) / scale[i]",
           ("tests/arm/test_compensate.py", "tests/arm/test_compliance.py"),
           "program_compensated.csv's dq columns the wrong sign (input minus corrected)"),
    Mutant("r4-report-half-play", "calibrate/arm/report.py",
           "abs(math.degrees(j['b_rad'])) * 1e3 / 2:.1f}", "abs(math.degrees(j['b_rad'])) * 1e3:.1f}",
           ("tests/arm/test_report.py", "tests/arm/test_compliance.py", "tests/test_report_screens.py"),
           "the report's backlash half-play column shows the whole play"),
    Mutant("r4-compensate-rms-mean", "calibrate/arm/compensate.py",
           "            return {\"rms\": float(np.sqrt((v ** 2).mean())) if v.size",
           "            return {\"rms\": float(v.mean()) if v.size",
           ("tests/arm/test_compensate.py", "tests/arm/test_compliance.py"),
           "compensate's summary 'rms' of the errors before and after as their mean"),
)
#: review 5 (issue 26, a fifth reviewer who read the library code, not the tests, to write them): 40 new semantic
#: mutants, none a variant of the entries above, weighted to the newest modules (calibrate/plan, calibrate/observe's
#: correction, the ROS bag reader, arm/placement.py) and to the sigmas and writers; run with ``--set r5``.
_PLAN = ("tests/plan/test_plan.py",)
_BAGS = ("tests/io/test_bag_time.py", "tests/io/test_bag.py", "tests/simulate/test_bag_session.py")
_TRACK = ("tests/observe/test_track.py", "tests/observe/test_track_cli.py")
_CORRECT = ("tests/observe/test_correct.py", "tests/observe/test_correct_cli.py")
MUTANTS_R5 = (
    # --- verdicts (6) ---------------------------------------------------------------------------------------------
    Mutant("r5-held-out-suspect", "calibrate/arm/validate.py",
           "HELD_OUT_SUSPECT = 20e-3", "HELD_OUT_SUSPECT = 200e-3",
           ("tests/arm/test_held_out_reasons.py", "tests/arm/test_poses_session.py", "tests/arm/test_outputs_qa.py",
            "tests/arm/test_report.py", "tests/arm/test_counts.py"),
           "held-out poses 20-200 mm from the calibrated model (swapped readings) are not suspect"),
    Mutant("r5-validate-tcp-rms", "calibrate/arm/validate.py",
           "    if tcp[\"max_m\"] > tolerance.length:", "    if tcp[\"rms_m\"] > tolerance.length:",
           ("tests/arm/test_validate.py", "tests/arm/test_validate_truth.py"),
           "validate --against fails on the TCP's RMS deviation, not its largest (a 1.5 mm worst pose passes at 1 mm)"),
    Mutant("r5-spec-suspect-passes", "calibrate/arm/spec.py",
           "PASS if status == \"ok\" else FAIL, status", "PASS if status != \"failed\" else FAIL, status",
           ("tests/arm/test_outputs_qa.py", "tests/arm/test_threshold_gaps.py", "tests/arm/test_verdict_reasons.py",
            "tests/test_report_screens.py"),
           "a tolerance spec's verdict criterion passes a suspect fit"),
    Mutant("r5-hand-possible", "calibrate/hand/verdict.py",
           "PLAUSIBLE, POSSIBLE = (0.008, 0.075), (0.005, 0.15)", "PLAUSIBLE, POSSIBLE = (0.008, 0.075), (0.0005, 1.5)",
           ("tests/hand/test_hand_verdict.py", "tests/hand/test_hand_faults.py"),
           "a 'phalanx' of 2 mm or 300 mm is only suspect, never 'cannot be a phalanx'"),
    Mutant("r5-correct-max-sigma", "calibrate/observe/correct.py",
           "return self.converged and self.sigma <= max_sigma and np.array_equal(touching, measured)",
           "return self.converged and np.array_equal(touching, measured)", _CORRECT,
           "correct accepts a correction of any size (a 100 mm hand move beyond max_sigma is 'corrected')"),
    Mutant("r5-track-limited", "calibrate/observe/track_outputs.py",
           "LIMITED_SUSPECT = 0.05", "LIMITED_SUSPECT = 0.5",
           ("tests/observe/test_track_status_limits.py", "tests/observe/test_track_cli.py"),
           "a finger held at a joint limit in 5-50 % of the frames is ok"),
    # --- sigmas (8) -----------------------------------------------------------------------------------------------
    Mutant("r5-plan-frames-ignored", "calibrate/plan/predict.py",
           "    info = sum(f / REFERENCE_FRAMES * i for f, i in zip(frames, infos) if f)",
           "    info = sum(i for f, i in zip(frames, infos) if f)", _PLAN,
           "the plan's prediction independent of each sweep's frames (stds of 40 frames per sweep whatever the budget)"),
    Mutant("r5-plan-sigma-unsquared", "calibrate/plan/predict.py",
           "    covariance = sigma ** 2 * np.linalg.inv(info)", "    covariance = sigma * np.linalg.inv(info)", _PLAN,
           "the plan's covariance scaled by the noise, not its square (0.5 mm noise: stds 45x large)"),
    Mutant("r5-plan-tool-weight-sum", "calibrate/plan/predict.py",
           "    return np.einsum(\"mij,mik->jk\", jacobian, jacobian) / len(working)",
           "    return np.einsum(\"mij,mik->jk\", jacobian, jacobian)", _PLAN,
           "the predicted TCP std summed over the working poses, not their mean (10x large for 100 poses)"),
    Mutant("r5-base-std-swapped", "calibrate/arm/pipeline.py",
           "            base_std = {\"rotation_rad\": spread[:3], \"translation_m\": spread[3:]}",
           "            base_std = {\"rotation_rad\": spread[3:], \"translation_m\": spread[:3]}",
           ("tests/arm/test_report.py", "tests/arm/test_outputs.py", "tests/arm/test_uncertainty.py"),
           "calibration.json's base stds: the rotation's given as the translation's and back"),
    Mutant("r5-tool-std-frame", "calibrate/arm/pipeline.py",
           "                tool_std = np.sqrt(np.maximum(np.diag(last[:3, :3].T @ local_cov @ last[:3, :3]), 0.0))",
           "                tool_std = np.sqrt(np.maximum(np.diag(local_cov), 0.0))",
           ("tests/arm/test_tool_std_frame.py", "tests/arm/test_report.py", "tests/arm/test_scale_bar.py",
            "tests/arm/test_uncertainty.py", "tests/arm/test_outputs.py"),
           "the tool point's std per axis of link n's frame, not of frame n (the last row's rotation left out)"),
    Mutant("r5-glove-variance-inverse-slope", "calibrate/observe/track.py",
           "        sensor_var = (glove_slope * voltage_noise[None]) ** 2 + SENSOR_FLOOR ** 2",
           "        sensor_var = (voltage_noise[None] / glove_slope) ** 2 + SENSOR_FLOOR ** 2",
           ("tests/observe/test_track_glove_units.py",) + _TRACK,
           "a glove angle's variance through the inverse of the curve's slope (dV/dtheta for dtheta/dV)"),
    Mutant("r5-crossval-sweeps", "calibrate/arm/crossval.py",
           "MAX_STOPS = 50", "MAX_STOPS = 50000",
           ("tests/arm/test_crossval_folds.py", "tests/arm/test_realsweeps.py", "tests/io/test_bag.py",
            "tests/simulate/test_bag_session.py"),
           "continuous sweeps with readings cross-validated (a fold of every tenth frame measures the noise)"),
    Mutant("r5-scale-covariance-share", "calibrate/arm/scale.py",
           "    covariance = refinement.covariance + share ** 2 * np.outer(direction, direction)",
           "    covariance = refinement.covariance + share * np.outer(direction, direction)",
           ("tests/arm/test_scale_bar.py",),
           "the scale bar's relative std added to the covariance as a variance (0.05 %: 45x too large)"),
    # --- derivatives (6) ------------------------------------------------------------------------------------------
    Mutant("r5-placement-unscaled", "calibrate/arm/placement.py",
           "    scaled = info / np.outer(scale, scale)", "    scaled = info",
           ("tests/arm/test_placement_scale.py",) + _PLAN + ("tests/arm/test_prismatic_refine.py", "tests/arm/test_arm.py"),
           "a prismatic placement's inflations from the information in its units (m and rad mixed), not unit-diagonal"),
    Mutant("r5-placement-order", "calibrate/arm/placement.py",
           "    for pair in reversed(candidates):", "    for pair in candidates:",
           _PLAN + ("tests/arm/test_prismatic_refine.py", "tests/arm/test_arm.py"),
           "a prismatic axis's placement candidates freed most natural convention first"),
    Mutant("r5-thesis-glove-jacobian", "calibrate/observe/track_filter.py",
           "        big_h[:, 9 + rows3, 1 + rows3] = has_sensor[k] / slope_all[k]",
           "        big_h[:, 9 + rows3, 1 + rows3] = has_sensor[k] * slope_all[k]",
           ("tests/observe/test_track_glove_units.py",) + _TRACK,
           "the thesis filter's d voltage / d angle as the curve's slope (rad/V), not its inverse"),
    Mutant("r5-fused-tilt-height", "calibrate/estimation/fused_model.py",
           "np.column_stack([zero, r, zero, h * r])", "np.column_stack([zero, r, zero, r])",
           ("tests/estimation/test_bounds.py", "tests/estimation/test_thesis_readings.py", "tests/arm/test_arm.py"),
           "the fused axis fit's tilt column without the marker's height along the axis"),
    Mutant("r5-compliance-step", "calibrate/arm/compliance.py",
           "    return 1e-4 / max(float(np.abs(regressor).max()), 1e-9)",
           "    return 1e-4 * max(float(np.abs(regressor).max()), 1e-9)",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py", "tests/arm/test_crossval_folds.py"),
           "the compliance terms' finite-difference step times the largest torque, not over it (deflections of rad)"),
    Mutant("r5-dorsum-lever-sign", "calibrate/observe/track_dorsum.py",
           "    lever = -rotation[:, None] @ _skew(shape)[None]", "    lever = rotation[:, None] @ _skew(shape)[None]",
           ("tests/observe/test_dorsum_covariance.py",) + _TRACK,
           "the dorsum pose's information with the rotation columns' lever reversed (its covariance wrong)"),
    # --- fits (6) -------------------------------------------------------------------------------------------------
    Mutant("r5-kabsch-reflection", "calibrate/kinematics/geometry.py",
           "    rotation = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T", "    rotation = vt.T @ u.T",
           ("tests/kinematics/test_chain.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_validate.py")
           + _CORRECT, "the rigid fit of point sets may return a reflection (three coplanar markers: a mirrored pose)"),
    Mutant("r5-median-even-upper", "calibrate/estimation/median.py",
           "        return high.copy() if same % 2 == 1 else (ordered[..., :same // 2].max(axis=-1) + high) / 2",
           "        return high.copy()",
           ("tests/estimation/test_median.py", "tests/estimation/test_rigid_labels.py", "tests/io/test_capture.py"),
           "the median of an even count of samples as the upper middle value"),
    Mutant("r5-bag-circle-design", "calibrate/io/bag_time.py",
           "    design = np.column_stack([2 * u, 2 * v, np.ones_like(u)])", "    design = np.column_stack([u, v, np.ones_like(u)])",
           _BAGS, "the latency's circle fit (Kasa) without the 2 of its linear terms: the centre twice as far"),
    Mutant("r5-bag-latency-parabola", "calibrate/io/bag_time.py",
           "            latency += float(0.5 * FINE_STEP * (c0 - c2) / curvature)",
           "            latency -= float(0.5 * FINE_STEP * (c0 - c2) / curvature)", _BAGS,
           "the latency's parabolic refinement stepping away from the vertex (up to a fine step off)"),
    Mutant("r5-bag-track-sense", "calibrate/io/bag_time.py",
           "        sign = 1.0 if np.corrcoef(value, q0[seen])[0, 1] >= 0 else -1.0", "        sign = 1.0", _BAGS,
           "a marker's angle about its circle compared with the reading whatever its sense of turning"),
    Mutant("r5-dorsum-weights-variance", "calibrate/observe/track_dorsum.py",
           "    w = np.where(ok[:, None], 1.0 / np.where(ok[:, None], variances, 1.0), 0.0)    # (F, 3)",
           "    w = np.where(ok[:, None], np.where(ok[:, None], variances, 1.0), 0.0)    # (F, 3)", _TRACK,
           "the dorsum's weighted rigid fit weighting each marker by its variance, not its inverse"),
    # --- non-geometric terms (4) ----------------------------------------------------------------------------------
    Mutant("r5-deflected-sign", "calibrate/arm/compliance.py",
           "        return q + self.deflection(q)", "        return q - self.deflection(q)",
           ("tests/arm/test_compliance.py", "tests/arm/test_compliance_deflection.py", "tests/arm/test_moments.py",
            "tests/arm/test_validate_truth.py"),
           "the joint values the arm takes under gravity deflected against the load"),
    Mutant("r5-gravity-centres-unrotated", "calibrate/kinematics/gravity.py",
           "    centres = np.einsum(\"mnij,nj->mni\", poses[:, 1:, :3, :3], masses.centres) + poses[:, 1:, :3, 3]",
           "    centres = masses.centres[None] + poses[:, 1:, :3, 3]",
           _COMPLIANCE + ("tests/arm/test_compliance_deflection.py",),
           "the links' centres of mass added to their frames' origins without the frames' rotation"),
    Mutant("r5-flange-payload-tool", "calibrate/kinematics/gravity.py",
           "    point = chain.tool[:3, :3] @ np.asarray(centre, dtype=float) + chain.tool[:3, 3]",
           "    point = np.asarray(centre, dtype=float)",
           ("tests/kinematics/test_flange_payload.py", "tests/arm/test_compliance.py", "tests/arm/test_validate_truth.py",
            "tests/kinematics/test_gravity_cases.py", "tests/arm/test_compliance_document.py"),
           "a session's [payload] centre (the tool frame's) taken in the last link's frame"),
    Mutant("r5-gravity-joint-origin", "calibrate/kinematics/gravity.py",
           "        frame = poses[:, j] @ joint.origin\n", "        frame = poses[:, j]\n",
           _COMPLIANCE + ("tests/arm/test_compliance_deflection.py",),
           "a joint's gravity torque about its parent link's frame, not the joint's own (its origin left out)"),
    # --- readers (5) ----------------------------------------------------------------------------------------------
    Mutant("r5-cell-field-of-view-mm", "calibrate/plan/cell.py",
           "        box = (low * 1e-3, high * 1e-3)", "        box = (low, high)", _PLAN,
           "cell.toml's field_of_view read in m, not mm (every marker seen)"),
    Mutant("r5-cell-seconds", "calibrate/plan/cell.py",
           "budget[\"seconds\"], low=0.01, high=1e5) * rate))", "budget[\"seconds\"], low=0.01, high=1e5)))",
           ("tests/plan/test_cell_budget.py",) + _PLAN,
           "cell.toml's budget in seconds taken as that many frames (rate_hz ignored)"),
    Mutant("r5-scene-volts", "calibrate/observe/scene.py",
           "    forces = forces * scale\n", "\n", _CORRECT,
           "scene.toml's forces in V not scaled by scale_n_per_v (volts read as newtons)"),
    Mutant("r5-bag-point-unit", "calibrate/io/bag_layout.py",
           "LENGTH_UNITS[unit], error)", "1.0, error)", _BAGS,
           "a bag's declared body-frame marker points left in the declaration's length_unit (mm read as m)"),
    Mutant("r5-bag-latency-sense", "calibrate/io/bag.py",
           "    q = readings_at(times - latency, stamps, readings)", "    q = readings_at(times + latency, stamps, readings)",
           _BAGS, "a bag's joint readings shifted by the latency the wrong way (twice the lag instead of none)"),
    # --- writers (5) ----------------------------------------------------------------------------------------------
    Mutant("r5-dh-csv-nominal-calibrated", "calibrate/arm/tables.py",
           "            line += [fixed(reference * scale, 6), fixed(value * scale, 6),",
           "            line += [fixed(value * scale, 6), fixed(reference * scale, 6),",
           ("tests/arm/test_dh_csv_values.py", "tests/arm/test_outputs.py", "tests/io/test_files_outputs.py"),
           "dh.csv's nominal and calibrated columns exchanged"),
    Mutant("r5-urdf-mount-inverted", "calibrate/arm/urdf.py",
           "                            origin=np.asarray(base, dtype=float)))",
           "                            origin=invert_transform(np.asarray(base, dtype=float))))",
           ("tests/arm/test_dh_urdf_world.py", "tests/arm/test_urdf_structure.py", "tests/arm/test_outputs.py",
            "tests/kinematics/test_urdf_chain.py", "tests/arm/test_validate.py"),
           "robot.urdf (DH-table nominal): the mount joint world -> base written inverted"),
    Mutant("r5-plan-marker-frame", "calibrate/plan/outputs.py",
           "\"position_mm\": (geo.from_link_dh(link, point) * 1e3).tolist()",
           "\"position_mm\": (geo.to_link_dh(link, point) * 1e3).tolist()",
           ("tests/plan/test_plan_json_frames_units.py",) + _PLAN,
           "plan.json's and markers.csv's marker positions mapped into the DH frame again, not back to the robot file's"),
    Mutant("r5-plan-d-std-deg", "calibrate/plan/outputs.py",
           "(row[key] * 1e3 if key in (\"a\", \"d\") else math.degrees(row[key]))",
           "(row[key] * 1e3 if key == \"a\" else math.degrees(row[key]))",
           ("tests/plan/test_plan_json_frames_units.py",) + _PLAN,
           "plan.json's predicted d std in degrees (of metres) under its mm unit"),
    Mutant("r5-correct-turn", "calibrate/observe/correct.py",
           "math.acos(max(-1.0, min(1.0, (np.trace(turn) - 1) / 2)))", "math.acos(max(-1.0, min(1.0, np.trace(turn) - 1)))",
           _CORRECT + ("tests/observe/test_correct_bench.py",),
           "correct.json's hand_turn_deg from (trace - 1), not (trace - 1) / 2"),
)
#: review 6 (issue 26, a sixth reviewer who read the library code, not the tests, to write them): 40 new semantic
#: mutants, none a variant of the entries above, weighted to code changed since 2026-12-23 (arm/compliance.py's
#: backlash, crossval's kept terms, the plan, correct, the hand's glove rows and own fits); run with ``--set r6``.
_PLAN6 = ("tests/plan/test_plan.py", "tests/plan/test_plan_json_frames_units.py")
_CORRECT6 = ("tests/observe/test_correct_cli.py", "tests/observe/test_correct.py")
_BACKLASH6 = ("tests/arm/test_compliance.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_compliance_selection.py")
MUTANTS_R6 = (
    # --- verdicts (6) ---------------------------------------------------------------------------------------------
    Mutant("r6-verdict-model-sigma-dof", "calibrate/arm/verdict.py",
           "    dof = 3 * samples - int((np.asarray(free_angles, dtype=bool) & used.any(axis=1)).sum())",
           "    dof = 3 * samples",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_threshold_gaps.py", "tests/arm/test_verdict.py"),
           "a sweep's model sigma without the dof of its fitted angles (ends sessions: consistency 0.8-0.95x small)"),
    Mutant("r6-verdict-gross-fit", "calibrate/arm/verdict.py",
           "GROSS_FIT_RMS = 10e-3", "GROSS_FIT_RMS = 100e-3",
           ("tests/arm/test_verdict_reasons.py", "tests/arm/test_realsweeps.py"),
           "a stop sweep whose own fit leaves 10-100 mm (a reading off by digits) is not failed naming it"),
    Mutant("r6-validate-position-along", "calibrate/arm/validate.py",
           "position = float(np.linalg.norm(offset - (offset @ dn) * dn)) if",
           "position = float(np.linalg.norm(offset)) if",
           ("tests/arm/test_validate.py", "tests/arm/test_validate_truth.py"),
           "validate --against: an axis' position error counted along the axis too (points differing along the line fail)"),
    Mutant("r6-own-fit-limit", "calibrate/hand/own_fits.py",
           "if ratio is not None and ratio > RATIO_FAILED:", "if ratio is not None and ratio > 2 * RATIO_FAILED:",
           ("tests/hand/test_own_fits.py", "tests/hand/test_hand_faults.py"),
           "fingers whose own fit leaves 3-6x the noise (swapped labels) run the long whole-hand fit, named later"),
    Mutant("r6-correct-status-no-force", "calibrate/observe/correct_report.py",
           'passed = summary["no_object_pose"] + summary["no_hand_pose"] + summary["no_force"]',
           'passed = summary["no_object_pose"] + summary["no_hand_pose"]', _CORRECT6,
           "correct's status ok with frames passed through for want of a force (and the count in its reason short)"),
    Mutant("r6-plan-weak-combination", "calibrate/plan/predict.py",
           "weak = (diagonal <= 0) | ((null ** 2).sum(axis=1) > 1e-3)", "weak = diagonal <= 0",
           ("tests/plan/test_plan.py", "tests/arm/test_placement_scale.py"),
           "a plan leaving a combination of parameters undetermined predicted as determined (huge or singular stds)"),
    # --- sigmas (8) -----------------------------------------------------------------------------------------------
    Mutant("r6-spreads-of-offset", "calibrate/arm/model.py",
           "    for (j, key), s in zip(free, np.sqrt(diagonal[6:k_rows])):",
           "    for (j, key), s in zip(free, np.sqrt(diagonal[5:k_rows - 1])):",
           ("tests/arm/test_uncertainty.py", "tests/arm/test_refine_variance.py", "tests/arm/test_session_model.py"),
           "the rows' stds read one column early (the first free parameter gets the base z translation's std)"),
    Mutant("r6-compliance-std-diagonal", "calibrate/arm/compliance.py",
           "            covariance = variance * np.linalg.inv(information)",
           "            covariance = variance * np.diag(1.0 / np.diag(information))",
           ("tests/arm/test_compliance_variance.py", "tests/arm/test_compliance.py", "tests/arm/test_compliance_selection.py"),
           "compliance and backlash stds from the information's diagonal (correlated c and b: stds too small, Wald too large)"),
    Mutant("r6-scale-factor-bar-std", "calibrate/arm/scale.py",
           "    factor_std = factor * math.hypot(bar.std / bar.length, pooled_std / pooled)",
           "    factor_std = factor * pooled_std / pooled", ("tests/arm/test_scale_bar.py",),
           "the scale factor's std without the declared bar length's std (a 0.05 mm certificate ignored)"),
    Mutant("r6-crossval-terms-one-joint", "calibrate/arm/crossval.py",
           "        np.add.at(moved.T, joints, (regressors * v).T)", "        moved[:, joints] += regressors * v",
           ("tests/arm/test_crossval_folds.py", "tests/arm/test_compliance.py", "tests/arm/test_poses_realdata.py"),
           "a fold's kept terms applied by fancy +=: a joint keeping both c and b gets only its backlash"),
    Mutant("r6-plan-readings-assumed", "calibrate/plan/predict.py",
           "    pinned = np.full(len(q), readings)", "    pinned = np.full(len(q), True)", _PLAN6,
           "the plan predicts every frame's angle as read, though the cell has no readings (stds too optimistic)"),
    Mutant("r6-compliance-drop-largest", "calibrate/arm/compliance.py",
           "        worst = int(np.argmin(score))", "        worst = int(np.argmax(score))", _BACKLASH6,
           "the backward selection tests the most significant term: once one passes, every candidate is kept"),
    Mutant("r6-fused-conditional-covariance", "calibrate/estimation/axis.py",
           "        covariance = variance * np.linalg.inv(schur)[:4, :4]",
           "        covariance = variance * np.linalg.inv(schur[:4, :4])",
           ("tests/estimation/test_bounds.py", "tests/arm/test_uncertainty.py", "tests/estimation/test_thesis_readings.py"),
           "the fused line's covariance conditional on the radii and phases (inverse of the block): --no-refine stds small"),
    Mutant("r6-posed-sigma-dof", "calibrate/arm/posed.py",
           "        dof = 3 * samples - free * samples / total_samples", "        dof = 3 * samples",
           ("tests/arm/test_poses_session.py", "tests/arm/test_threshold_gaps.py", "tests/arm/test_poses_realdata.py"),
           "a pose set's implied noise without its share of the fitted parameters (ratios small on few poses)"),
    # --- derivatives (6) ------------------------------------------------------------------------------------------
    Mutant("r6-curvature-pose-trace-sign", "calibrate/hand/curvature.py",
           "    return np.matmul(lever, rotation_covariance.transpose(0, 2, 1)) - trace[:, None, None] * lever",
           "    return np.matmul(lever, rotation_covariance.transpose(0, 2, 1)) + trace[:, None, None] * lever",
           ("tests/hand/test_hand_bias.py", "tests/hand/test_hand.py"),
           "the dorsum rotation's second derivative C v + tr(C) v (the bias correction's pose curvature)"),
    Mutant("r6-curvature-cross-pose-angle", "calibrate/hand/curvature.py",
           "                     + 2.0 * _axial(np.matmul(turned, c_tw)))",
           "                     + _axial(np.matmul(turned, c_tw)))",
           ("tests/hand/test_hand_bias.py", "tests/hand/test_hand.py"),
           "the omega-theta cross term of the curvature counted once (d2/domega dtheta + d2/dtheta domega)"),
    Mutant("r6-backlash-regressor-whole", "calibrate/arm/compliance.py",
           "    return np.hstack([torques, load_side(torques) / 2.0])", "    return np.hstack([torques, load_side(torques)])",
           _BACKLASH6, "the backlash's regressor the whole side, the deflection half of it (the play reported half, predicted a quarter)"),
    Mutant("r6-ik-axis-point-parent", "calibrate/ik/jacobian.py",
           "        points[:, i] = frame[:, :3, 3]", "        points[:, i] = current[:, :3, 3]",
           ("tests/ik/test_jacobian.py", "tests/ik/test_clik.py", "tests/arm/test_compensate.py"),
           "the IK Jacobian's joint axes through the parent link's origin, not the joint's (URDF origin offsets left out)"),
    Mutant("r6-tool-jacobian-row-frame", "calibrate/arm/model.py",
           "        columns.append(screw(poses[:, r + 1], rows[r], key, tip))",
           "        columns.append(screw(poses[:, r], rows[r], key, tip))",
           ("tests/arm/test_tool_jacobian.py", "tests/arm/test_uncertainty.py", "tests/plan/test_plan.py"),
           "the tool Jacobian's DH columns about the previous row's frame (the TCP std and the plan's criterion)"),
    Mutant("r6-glove-band-design-sign", "calibrate/hand/fit.py",
           "design = np.column_stack([powers, -directions[k] * slope]) if banded else powers",
           "design = np.column_stack([powers, directions[k] * slope]) if banded else powers",
           ("tests/hand/test_hand_faults.py", "tests/hand/test_hand.py", "tests/hand/test_sensor_curves.py"),
           "the glove rows' derivative by the hysteresis band's half-width with the wrong sign"),
    # --- fits (6) -------------------------------------------------------------------------------------------------
    Mutant("r6-outliers-floor", "calibrate/estimation/robust.py",
           "    return mask & (np.sqrt(squared) > max(threshold * sigma, FLOOR))",
           "    return mask & (np.sqrt(squared) > threshold * sigma)",
           ("tests/estimation/test_robust.py", "tests/estimation/test_swaps.py", "tests/arm/test_faults.py"),
           "outliers judged without the 0.1 um floor (noise-free data lose samples to rounding)"),
    Mutant("r6-glove-weight-inverted", "calibrate/hand/pipeline.py",
           "weight=marker_sigma / sigma_x)", "weight=sigma_x / marker_sigma)",
           ("tests/hand/test_hand.py", "tests/hand/test_hand_variance.py", "tests/hand/test_hand_bias.py"),
           "a joined glove sensor's rows weighted by sigma_x / sigma_marker (its inverse)"),
    Mutant("r6-thesis-whole-arc", "calibrate/estimation/axis.py",
           "if np.ptp(theta[mask[:, m] & np.isfinite(theta)]) >= 0.9 * span]",
           "if np.ptp(theta[mask[:, m] & np.isfinite(theta)]) >= 0.0 * span]",
           ("tests/estimation/test_thesis_readings.py", "tests/arm/test_arm.py", "tests/arm/test_outputs.py"),
           "eq. 5.13: a marker whose arc an occlusion cut short competes for the lowest circle residual"),
    Mutant("r6-swaps-no-handover", "calibrate/estimation/swaps.py",
           "HANDOVER_FRAMES = 3", "HANDOVER_FRAMES = 0", ("tests/estimation/test_swaps.py", "tests/arm/test_faults.py"),
           "no hand-over swap is recognised (an exchange back while one marker is occluded)"),
    Mutant("r6-spike-extrapolation", "calibrate/estimation/robust.py",
           "predictions = np.stack([(m1 + p1) / 2, (m2 + p2) / 2, 2 * m1 - m2, 2 * p1 - p2])",
           "predictions = np.stack([(m1 + p1) / 2, (m2 + p2) / 2, 2 * m2 - m1, 2 * p2 - p1])",
           ("tests/estimation/test_swaps.py", "tests/arm/test_faults.py", "tests/estimation/test_rigid_labels.py",
            "tests/arm/test_verdict_reasons.py"),
           "the spikes' one-sided stencils extrapolate to t -/+ 3, not t (samples beside a gap taken for spikes)"),
    Mutant("r6-band-still-frames", "calibrate/hand/pipeline.py",
           "unknown = (row.direction == 0) * (coefficients[-1]", "unknown = (row.direction != 0) * (coefficients[-1]",
           ("tests/hand/test_hand_faults.py", "tests/hand/test_hand.py"),
           "a hysteretic sensor's band uncertainty given to its moving frames, not its still ones"),
    # --- non-geometric terms (4) ----------------------------------------------------------------------------------
    Mutant("r6-backlash-sides-swapped", "calibrate/arm/compliance.py",
           "backlash_sides={j: (int((tau < -SIDE_TORQUE).sum()), int((tau > SIDE_TORQUE).sum()))",
           "backlash_sides={j: (int((tau > SIDE_TORQUE).sum()), int((tau < -SIDE_TORQUE).sum()))",
           ("tests/arm/test_compliance.py", "tests/arm/test_poses_realdata.py"),
           "a step against the load: the frames fixing it counted on the wrong side (TIAGo's '2 of 37 ... positive' wrong)"),
    Mutant("r6-backlash-one-frame", "calibrate/arm/compliance.py",
           "and (tau > SIDE_TORQUE).sum() >= 2 and", "and (tau > SIDE_TORQUE).sum() >= 1 and", _BACKLASH6,
           "a backlash candidate whose load is positive in one frame only (the step fits that frame exactly)"),
    Mutant("r6-document-negative-backlash", "calibrate/arm/compliance_entry.py",   # the check's home since fix31e
           "if (key == \"joints\" and not value > 0) or value == 0:",
           "if (key == \"joints\" and not value > 0) or not value > 0:",
           ("tests/arm/test_compliance_document.py", "tests/arm/test_compliance_entry.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_validate_truth.py"),
           "calibration.json with a negative backlash step (TIAGo's joint 7) refused by validate and compensate"),
    Mutant("r6-urdf-masses-branch-order", "calibrate/kinematics/urdf_chain.py",
           'placement = by_child[current]["origin"] @ placement', 'placement = placement @ by_child[current]["origin"]',
           ("tests/kinematics/test_gravity_cases.py", "tests/kinematics/test_urdf_chain.py", "tests/arm/test_compliance_document.py"),
           "a URDF link's inertial carried up a fixed branch with the joint origins composed in the wrong order"),
    # --- readers (5) ----------------------------------------------------------------------------------------------
    Mutant("r6-json-duplicate-keys", "calibrate/documents.py",
           "json.loads(t, object_pairs_hook=_unique_keys)", "json.loads(t)",
           ("tests/io/test_documents.py", "tests/test_fuzz_documents.py", "tests/test_inputs_review31.py",
            "tests/io/test_session_hardening.py"),
           "a JSON document naming a key twice read with the last (two verdicts: ok over failed)"),
    Mutant("r6-pose-spread-factor", "calibrate/io/pose_spread.py",
           "SPREAD_FACTOR = 5.0", "SPREAD_FACTOR = 50.0", ("tests/io/test_pose_spread.py", "tests/arm/test_ends.py"),
           "a pose set in a length unit 10x off (cm for mm) is not refused at load"),
    Mutant("r6-scene-quaternion", "calibrate/observe/scene.py",
           "poses[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w),",
           "poses[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + z * w),", _CORRECT6,
           "scene.toml's object pose quaternions with one off-diagonal sign wrong (no rotation: the mesh sheared)"),
    Mutant("r6-cell-link-index", "calibrate/plan/cell.py",
           "        out[link - 1] = points", "        out[link] = points",
           ("tests/plan/test_cell_budget.py",) + _PLAN6,
           "cell.toml's [[link]] candidates put on the next link (link n: a traceback)"),
    Mutant("r6-bag-quaternion-order", "calibrate/io/bag.py",
           "quaternions = np.array([(*_xyz(q), q.w) for q in", "quaternions = np.array([(q.w, *_xyz(q)) for q in",
           ("tests/io/test_bag.py", "tests/io/test_bag_time.py", "tests/simulate/test_bag_session.py"),
           "a bag's pose quaternions read scalar first (body-frame marker points turned wrong)"),
    # --- writers (5) ----------------------------------------------------------------------------------------------
    Mutant("r6-hysteresis-half-width", "calibrate/hand/pipeline.py",
           "return angle_coefficients, 2.0 * float(coefficients[-1]), 2.0 * float(std[-1])",
           "return angle_coefficients, float(coefficients[-1]), float(std[-1])",
           ("tests/hand/test_hand_faults.py", "tests/hand/test_hand_cli.py", "tests/observe/test_track_cli.py"),
           "hand.json's hysteresis_deg (and its warning) the band's half-width, not its width"),
    Mutant("r6-correct-distance-after", "calibrate/observe/correct_outputs.py",
           '"distance_after_mm": _mm(result.distance_after[k, f]),',
           '"distance_after_mm": _mm(result.distance_before[k, f]),',
           ("tests/observe/test_correct.py", "tests/observe/test_correct_cli.py", "tests/observe/test_correct_bench.py"),
           "correct.json's distance_after_mm copied from the distance before"),
    Mutant("r6-plan-naive-factor", "calibrate/plan/outputs.py",
           '"tcp_rms_std_mm": naive * 1e3, "factor": naive / tcp},', '"tcp_rms_std_mm": naive * 1e3, "factor": tcp / naive},',
           _PLAN6, "plan.json's factor over the naive plan inverted (a 3x better plan reads 0.33)"),
    Mutant("r6-hand-urdf-tip-marker", "calibrate/hand/urdf.py",
           "(names[4], [a4 + m[2, 0], m[2, 1], m[2, 2]])", "(names[4], [m[2, 0], m[2, 1], m[2, 2]])",
           ("tests/hand/test_hand_urdf.py", "tests/hand/test_hand_cli.py", "tests/observe/test_correct.py"),
           "hand.urdf's fingertip marker link placed at link4's origin, a4 short of DH frame 4"),
    Mutant("r6-json-backlash-std", "calibrate/arm/compliance.py",
           '"std": float(self.backlash_std[j]) if math.isfinite(self.backlash_std[j]) else None,',
           '"std": float(self.std[j]) if math.isfinite(self.std[j]) else None,',
           ("tests/arm/test_compliance.py", "tests/arm/test_poses_realdata.py", "tests/arm/test_report.py",
            "tests/test_schemas.py"),
           "calibration.json's backlash std copied from the joint's compliance std (null where c is not kept)"),
)
#: the tests written after review 6's first pass (the entries above are as committed before it, f689334): each
#: survivor's entry runs its new test file first
_R6_AFTER = {
    "r6-verdict-model-sigma-dof": "tests/arm/test_sweep_sigma_dof.py",
    "r6-correct-status-no-force": "tests/observe/test_correct_status.py",
    "r6-outliers-floor": "tests/estimation/test_robust_floor.py",
    "r6-thesis-whole-arc": "tests/estimation/test_thesis_cut_arc.py",
    "r6-swaps-no-handover": "tests/estimation/test_swap_handover.py",
    "r6-band-still-frames": "tests/hand/test_band_still_frames.py",
    "r6-compliance-std-diagonal": "tests/arm/test_compliance_toy.py",
    "r6-correct-distance-after": "tests/observe/test_correct_json_frames.py",
}
MUTANTS_R6 = tuple(replace(m, tests=(_R6_AFTER[m.name],) + m.tests) if m.name in _R6_AFTER else m for m in MUTANTS_R6)
ALL_MUTANTS = MUTANTS + MUTANTS_R3 + MUTANTS_R4 + MUTANTS_R5 + MUTANTS_R6
SETS = {"all": ALL_MUTANTS, "base": MUTANTS, "r3": MUTANTS_R3, "r4": MUTANTS_R4, "r5": MUTANTS_R5, "r6": MUTANTS_R6}


def _files() -> list[str]:
    out = subprocess.run(["git", "-C", str(REPO), "ls-files", "-co", "--exclude-standard", "-z"],
                         capture_output=True, check=True).stdout.decode()
    return [name for name in out.split("\0") if name and not name.startswith("bench/results")]


def scratch_copy(root: Path) -> Path:
    """The checkout's files under ``root``/repo, and ``root``/shared linking to the real ../shared."""
    copy = root / "repo"
    for name in _files():
        source = REPO / name
        if source.is_file():
            target = copy / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    shared = REPO.parent / "shared"
    if shared.exists():
        (root / "shared").symlink_to(shared)
    return copy


def _environment(copy: Path) -> dict:
    """The tests' environment: ``calibrate`` and ``calibrate_cli.cli`` (the CLI that subprocess tests run, which the
    editable install maps to the checkout's cli.py) both imported from the copy, or a loud stop."""
    shim = copy.parent / "shim" / "calibrate_cli"
    shim.mkdir(parents=True, exist_ok=True)
    # a package whose path is the copy's top, so calibrate_cli.cli is the copy's cli.py, found before the editable
    # install's finder (which sits after the path finder)
    (shim / "__init__.py").write_text(f"__path__ = [{str(copy)!r}]\n", encoding="utf-8")
    path = os.pathsep.join([str(copy), str(shim.parent), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path, PYTHONDONTWRITEBYTECODE="1", OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    code = "import calibrate, calibrate_cli.cli as c; print(calibrate.__file__); print(c.__file__)"
    found = subprocess.run([sys.executable, "-c", code], cwd=copy.parent, env=env,
                           capture_output=True, text=True, check=True).stdout.split("\n")
    for module, where in zip(("calibrate", "calibrate_cli.cli"), found):
        if not Path(where.strip()).resolve().is_relative_to(copy.resolve()):
            raise SystemExit(f"the scratch copy's tests would import {module} from {where.strip()}, not from the copy")
    return env


def _pytest(tests, copy: Path, env: dict, timeout: float):
    """(return code or None on a timeout, seconds, the first failing test or the last output line)."""
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "pytest", "-n", "0", "-x", "-q", "-p", "no:cacheprovider", *tests],
                              cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, time.perf_counter() - start, ""
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    failed = next((line for line in lines if line.startswith(("FAILED", "ERROR"))), lines[-1] if lines else "")
    return done.returncode, time.perf_counter() - start, failed


def run(mutant: Mutant, copy: Path, env: dict, timeout: float, baselines: dict) -> tuple[str, float, str]:
    """(killed / survived / timeout / stale / error / baseline fails, seconds, the first failing test or the last
    output line). A mutated Python file that does not compile is an error (the entry is wrong), not a kill. The entry's tests run first unmutated (once per set of test files, cached in ``baselines``): a
    failure there is no kill. A failing mutated run is run again and counts as killed only if it fails again (a
    test that fails once under load is a flake, not a kill)."""
    path = copy / mutant.file
    original = path.read_text(encoding="utf-8")
    if mutant.new == mutant.old:
        return "error", 0.0, "the entry's new text is its old text: no mutant"
    if original.count(mutant.old) != 1:
        return "stale", 0.0, f"old text occurs {original.count(mutant.old)} times in {mutant.file}"
    if path.suffix == ".py":
        try:                                # a mutant that is no Python is no defect a user would see: no kill
            compile(original.replace(mutant.old, mutant.new), str(path), "exec")
        except SyntaxError as exc:
            return "error", 0.0, f"the mutated {mutant.file} does not compile ({exc.msg}, line {exc.lineno})"
    if mutant.tests not in baselines:
        baselines[mutant.tests] = _pytest(mutant.tests, copy, env, timeout)
    code, seconds, detail = baselines[mutant.tests]
    if code != 0:
        return "baseline fails", seconds, detail or "timeout"
    path.write_text(original.replace(mutant.old, mutant.new), encoding="utf-8")
    try:
        code, seconds, failed = _pytest(mutant.tests, copy, env, timeout)
        if code in (1, 2, None):            # a test failed, the mutated code broke the collection, or a hang
            again, more, failed_again = _pytest(mutant.tests, copy, env, timeout)
            seconds += more
            if again not in (1, 2, None):
                return ("survived" if again == 0 else "error"), seconds, f"failed once only (flake): {failed}"
            code, failed = again, failed_again
    finally:
        path.write_text(original, encoding="utf-8")
    if code is None:
        return "timeout", seconds, ""
    if code == 0:
        return "survived", seconds, failed
    if code in (1, 2):
        return "killed", seconds, failed
    return "error", seconds, failed         # a usage error or no test collected: the entry's test files are wrong


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], metavar="NAME", help="run only this mutant (repeatable)")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--set", choices=sorted(SETS), default="all",
                        help="which list: base (rounds 1-2), r3 (review 3), r4 (review 4), r5 (review 5), r6 (review 6) or all "
                             "(default)")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant (default 900)")
    args = parser.parse_args(argv)
    names = {m.name for m in ALL_MUTANTS}
    if len(names) != len(ALL_MUTANTS):
        raise SystemExit("two mutants share a name")
    unknown = set(args.only) - names
    if unknown:
        raise SystemExit(f"no mutant named {', '.join(sorted(unknown))}")
    chosen = [m for m in (ALL_MUTANTS if args.only else SETS[args.set]) if not args.only or m.name in args.only]
    if args.list:
        for m in chosen:
            count = (REPO / m.file).read_text(encoding="utf-8").count(m.old)
            print(f"{m.name:28s} {'ok   ' if count == 1 else 'STALE'} {m.file:36s} {m.description}")
        return 0
    results = []
    with tempfile.TemporaryDirectory(prefix="mutants-") as root:
        copy = scratch_copy(Path(root))
        env = _environment(copy)
        baselines = {}
        for m in chosen:
            outcome, seconds, detail = run(m, copy, env, args.timeout, baselines)
            results.append((m, outcome))
            print(f"{m.name:28s} {outcome:9s} {seconds:6.1f} s  {detail[:110]}", flush=True)
    killed = sum(outcome in ("killed", "timeout") for _, outcome in results)
    judged = [(m, o) for m, o in results if o not in ("stale", "error", "baseline fails")]
    equivalent = [m for m, o in judged if o == "survived" and m.equivalent]
    print(f"\n{killed} killed of {len(judged)} ({100 * killed / max(len(judged), 1):.0f} %); "
          f"{len(equivalent)} survivors argued equivalent; "
          f"{sum(o == 'stale' for _, o in results)} stale, {sum(o == 'error' for _, o in results)} errors, "
          f"{sum(o == 'baseline fails' for _, o in results)} whose unmutated tests fail")
    for m, outcome in results:
        if outcome == "survived":
            print(f"  survived {m.name}: {m.description}" + (f"\n    equivalent: {m.equivalent}" if m.equivalent else ""))
        elif outcome in ("stale", "error", "baseline fails"):
            print(f"  {outcome} {m.name}")
    return 0 if all(o in ("killed", "timeout") or (o == "survived" and m.equivalent) for m, o in results) else 1


if __name__ == "__main__":
    sys.exit(main())
