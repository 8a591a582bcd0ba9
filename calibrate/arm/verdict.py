"""How far to trust an arm calibration: per-sweep residuals and the verdict, with its reasons.

Per sweep, three residual figures, each meaning one thing (all 3D RMS over the samples used, m):

- ``sweep_fit_rms``: the sweep's own rigid-rotation fit (its own line, radii and angles): what a
  rigid joint explains of that capture alone.
- ``model_rms``: the calibrated model of the whole session (shared DH rows, base, marker
  positions, home) at each frame's angle: what the calibration explains.
- ``expected_rms``: sqrt(3) times the noise estimated from consecutive samples (per coordinate):
  what noise alone leaves; None for stepwise captures.

Their ratios judge the session, each as a ratio of per-coordinate noise levels (sums of squares
over degrees of freedom: a fit with a free angle per frame and few markers leaves less than the
noise). ``consistency`` (the model's over the sweep fit's) is about 1 when the sweeps agree with
one robot and one home; a joint off its home reading, a knocked marker, labels exchanged, a wrong
sweep order or a wrong marker-to-link table raise it. ``noise_ratio`` (the sweep fit's over the
consecutive-sample noise) is about 1 when a single rigid rotation explains the sweep; noise that
the capture software smoothed makes the consecutive-sample estimate low, so its limits are wide. With
per-frame readings the model's angles are the readings, so ``model_rms`` also judges them;
without, the angle over the sweep's final dwell is compared with its ``end`` reading (:mod:`.ends`).

The verdict is ``ok``, ``suspect`` or ``failed`` with every reason that applies; the thresholds
are module constants, chosen from simulated sessions (clean ones stay below the suspect limits
with a wide margin; see ``tests/arm/test_faults.py``; the scale reading: ``tests/arm/test_verdict.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..estimation.verdict import Verdict, verdict_from
from .ends import end_notes

#: model_rms / sweep_fit_rms above which a sweep is suspect, failed
CONSISTENCY_SUSPECT, CONSISTENCY_FAILED = 1.25, 3.0
#: sweep fit noise / consecutive-sample noise above which a sweep is suspect, failed
NOISE_SUSPECT, NOISE_FAILED = 3.0, 8.0
#: a sweep the calibrated model misses by more than this RMS (m) beyond the consistency limit is another robot or
#: a wrong session (a tracker CPA with home mistyped by 1 deg: 5 mm); below it, a structure the model lacks (joint
#: compliance, backlash, a coupling ratio: a heavy arm's rigid fit leaves 0.85 mm)
GROSS_MODEL_RMS = 2e-3
#: a sweep whose own fit leaves more than this RMS (m) with no consecutive samples to measure the noise by (a
#: tracker's stops) is failed naming it: no marker noise or structure of an arm reaches it (real stops: 0.02-0.08
#: mm), while one reading a digit off (5000 mm for 200) does, and the model then blames the other sweeps
GROSS_FIT_RMS = 10e-3
#: a marker whose model RMS exceeds this many times the sweep's model RMS is named
WORST_MARKER = 2.0
#: share of a sweep's samples rejected as outliers above which it is suspect
REJECTED_SUSPECT = 0.02
#: share of one marker's samples in a sweep rejected above which the model contradicts that marker
MARKER_REJECTED_FAILED = 0.5
#: residual noise levels below this (m) are rounding, not evidence: their ratios are not judged
FLOOR = 1e-6
#: calibrated minus nominal beyond which a parameter is implausible for an assembled robot (m, rad)
PLAUSIBLE_LENGTH, PLAUSIBLE_ANGLE = 0.02, math.radians(5.0)
#: ... and beyond which it is another robot or a wrong session
WRONG_LENGTH, WRONG_ANGLE = 0.1, math.radians(45.0)
#: the common scale of the calibrated lengths to the nominal's: judged over this many lengths of at least
#: SCALE_LENGTH; suspect when it is off 1 by SCALE_SUSPECT and explains SCALE_EXPLAINED of the deviations' power
SCALE_COUNT, SCALE_LENGTH, SCALE_SUSPECT, SCALE_EXPLAINED = 4, 0.05, 0.005, 0.95


@dataclass(frozen=True)
class SweepResiduals:
    """The residual figures of one sweep (m; see the module docstring)."""

    joint: int                   #: 1-based
    file: str
    samples: int                 #: samples used by the calibrated model
    rejected: int                #: samples left out (spikes and outliers)
    noise: float | None          #: per-coordinate noise from consecutive samples, m
    sweep_fit_rms: float
    model_rms: float
    expected_rms: float | None
    worst_marker: str | None
    worst_marker_rms: float | None
    readings: str                #: "per frame" (the model's angles are the readings) or "ends"
    end_error: float | None      #: angle (or travel) at the last frame minus the end reading, rad or m
    sweep_fit_sigma: float | None = None   #: per-coordinate noise the sweep fit implies, m
    model_sigma: float | None = None       #: per-coordinate noise the calibrated model implies, m
    end_std: float | None = None           #: standard deviation of ``end_error`` (rad or m), when known
    end_frames: int | None = None          #: frames of the final dwell averaged into ``end_error``

    @property
    def consistency(self) -> float | None:
        if self.model_sigma is None or not self.sweep_fit_sigma:
            return None
        return self.model_sigma / self.sweep_fit_sigma

    @property
    def noise_ratio(self) -> float | None:
        if self.sweep_fit_sigma is None or not self.noise:
            return None
        return self.sweep_fit_sigma / self.noise

    def to_dict(self) -> dict:
        return {"joint": self.joint, "file": self.file, "samples": self.samples, "rejected": self.rejected,
                "noise_m": self.noise, "sweep_fit_rms_m": self.sweep_fit_rms, "model_rms_m": self.model_rms,
                "expected_rms_m": self.expected_rms, "consistency": self.consistency, "noise_ratio": self.noise_ratio,
                "worst_marker": self.worst_marker, "worst_marker_rms_m": self.worst_marker_rms,
                "readings": self.readings, "end_error": self.end_error, "sweep_fit_sigma_m": self.sweep_fit_sigma,
                "model_sigma_m": self.model_sigma, "end_std": self.end_std, "end_frames": self.end_frames}


def sweep_residuals(joint: int, file: str, residual: np.ndarray, used: np.ndarray, labels, *, rejected: int,
                    noise: float, sweep_fit_rms: float, sweep_fit_sigma: float | None, free_angles: np.ndarray,
                    readings: str, end_error: float | None, end_std: float | None = None,
                    end_frames: int | None = None) -> SweepResiduals:
    """The figures of one sweep from the calibrated model's residuals (T, M, 3) over the ``used`` samples (T, M).

    ``free_angles`` (T,) marks the frames whose angle the model fitted (one degree of freedom each).
    """
    squared = (residual ** 2).sum(axis=2)
    samples = int(used.sum())
    model_rms = float(np.sqrt(squared[used].mean())) if samples else float("nan")
    dof = 3 * samples - int((np.asarray(free_angles, dtype=bool) & used.any(axis=1)).sum())
    model_sigma = float(np.sqrt(squared[used].sum() / dof)) if samples and dof > 0 else None
    worst, worst_rms = None, None
    if samples:
        per_marker = np.array([np.sqrt(squared[used[:, m], m].mean()) if used[:, m].any() else 0.0
                               for m in range(used.shape[1])])
        k = int(np.argmax(per_marker))
        worst, worst_rms = labels[k], float(per_marker[k])
    return SweepResiduals(joint=joint, file=file, samples=samples, rejected=rejected,
                          noise=noise if noise > 0 else None, sweep_fit_rms=float(sweep_fit_rms), model_rms=model_rms,
                          expected_rms=math.sqrt(3.0) * noise if noise > 0 else None, worst_marker=worst,
                          worst_marker_rms=worst_rms, readings=readings, end_error=end_error,
                          sweep_fit_sigma=sweep_fit_sigma, model_sigma=model_sigma, end_std=end_std,
                          end_frames=end_frames)


#: a sweep whose model RMS exceeds its noise's (sqrt(3) x the consecutive samples' noise) by this factor shows
#: structure beyond the model: reported as a measured quantity, not a verdict
BEYOND_MODEL = 1.2


def beyond(rms: float, yardstick: float) -> float:
    """The part of an RMS (m) that a yardstick RMS (noise, or a fit's) does not explain: sqrt(rms^2 - yardstick^2), >= 0."""
    return math.sqrt(max(rms ** 2 - yardstick ** 2, 0.0))


def beyond_model(residuals) -> dict | None:
    """What the calibrated model leaves beyond the noise: None when every sweep is within ``BEYOND_MODEL``.

    Per sweep ``sqrt(max(model_rms^2 - expected_rms^2, 0))``, the part of its residual RMS no noise at
    the consecutive samples' level explains (a session of stops, whose noise consecutive samples do not
    show: beyond the sweep's own fit); the session's over all samples, and the largest sweep's.
    """
    def yardstick(r):       # a stop session's noise cannot be measured from consecutive samples: its own fit's
        return r.expected_rms or (r.sweep_fit_rms if r.sweep_fit_rms and math.isfinite(r.sweep_fit_rms) else None)

    parts = [(r, beyond(r.model_rms, yardstick(r))) for r in residuals
             if yardstick(r) and r.samples and math.isfinite(r.model_rms)]
    if not parts or all(r.model_rms <= BEYOND_MODEL * yardstick(r) for r, _ in parts):
        return None
    total = sum(r.samples for r, _ in parts)
    worst, size = max(parts, key=lambda part: part[1])
    return {"rms_m": math.sqrt(sum(r.samples * e ** 2 for r, e in parts) / total),
            "largest_joint": worst.joint, "largest_file": worst.file, "largest_rms_m": size}


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def judge(residuals, *, rows, nominal_rows, status, extras_notes=(), sense_notes=(),
          marker_rejections=(), failed_notes=(), deflecting: bool = False, tolerance: float = 0.0,
          coupled=()) -> Verdict:
    """The verdict of a calibration from its per-sweep figures, its table against the nominal and its notes.

    Parameters
    ----------
    residuals : sequence of SweepResiduals
    rows, nominal_rows : sequence of DHRow
        The calibrated and the nominal table (row by row in one gauge).
    status : list of dict
        Per row and parameter, "identified", "convention" or "gauge"; only identified ones are judged.
    extras_notes : sequence of str
        Assumptions the data broke (an offset joint, a knocked marker), already worded.
    sense_notes : sequence of str
        Joints whose fitted sense is opposite to the nominal's, already worded.
    marker_rejections : sequence of (str, str, int, int)
        (sweep name, marker, samples left out, samples seen) for every marker with some left out.
    failed_notes : sequence of str
        Findings of the pipeline that fail the calibration, already worded (e.g. the capture frame moved).
    tolerance : float
        m: a sweep's structure beyond its own fit (or its fit's beyond the noise) of at most this RMS is
        no reason for ``suspect`` (the summary still measures it: "effects beyond the model"); 0, the
        default, judges every structure the noise shows. ``failed`` is never tolerated away.
    coupled : sequence of int
        Joints (0-based) whose physical value a declared coupling composes of other readings: their theta
        off the nominal beyond the plausible is ``failed``, naming the coupling (readings already physical
        under a coupling shift it by the coupled readings at home: 22 deg on a FANUC at J2 = 22.5 deg).
    deflecting : bool
        The calibrated model includes joint compliance: the markers do not turn rigidly about one axis by
        the model's own account, so the noise ratio is the model's (with the deflection) over the
        consecutive samples', not the sweep's rigid-rotation fit's.
    """
    failed, suspect = list(failed_notes), []
    failed += [f"sweep of joint {r.joint} ({r.file}): its own fit leaves {r.sweep_fit_rms * 1e3:.3f} mm RMS over "
               f"{r.samples} samples, beyond any marker noise ({GROSS_FIT_RMS * 1e3:g} mm): a reading or a marker "
               "position of this sweep is implausible (a reading off by digits?), and the other sweeps' residuals "
               "follow from it" for r in residuals
               if r.noise_ratio is None and math.isfinite(r.sweep_fit_rms) and r.sweep_fit_rms > GROSS_FIT_RMS]
    structured = any(r.consistency is not None and r.model_sigma > FLOOR and r.consistency > CONSISTENCY_SUSPECT
                     for r in residuals) or (not deflecting and beyond_model(residuals) is not None)
    for name, label, left_out, seen in marker_rejections:
        if seen and left_out > MARKER_REJECTED_FAILED * seen:
            failed.append(f"{name}: {left_out} of the {seen} samples of marker '{label}' contradict the calibrated "
                          "model: is it on the link the assignment or the [markers] table says, and is its label right?")
    for k, r in enumerate(residuals):
        name = f"sweep of joint {r.joint} ({r.file})"
        if not r.samples or not math.isfinite(r.model_rms):
            failed.append(f"{name}: the calibrated model explains none of its samples")
            continue
        if r.consistency is not None and r.model_sigma > FLOOR:
            text = (f"{name}: the calibrated model leaves {r.model_rms * 1e3:.3f} mm RMS where the sweep's own fit leaves "
                    f"{r.sweep_fit_rms * 1e3:.3f} mm (noise ratio {r.consistency:.2f})")
            if r.worst_marker and r.worst_marker_rms and r.worst_marker_rms > WORST_MARKER * r.model_rms:
                text += f"; worst marker '{r.worst_marker}' {r.worst_marker_rms * 1e3:.3f} mm"
            tolerated = beyond(r.model_rms, r.sweep_fit_rms) <= tolerance
            if r.consistency > CONSISTENCY_FAILED and r.model_rms > GROSS_MODEL_RMS:
                failed.append(text + ": the sweeps do not describe one robot (sweep order, marker labels, links?)")
            elif r.consistency > CONSISTENCY_FAILED and not tolerated:   # millimetres: a structure, not a wrong session
                suspect.append(text + ": a structure the model does not include (joint compliance, backlash, a "
                               "coupling ratio, a bending link?), not noise")
            elif r.consistency > CONSISTENCY_SUSPECT and not tolerated:
                suspect.append(text)
        if deflecting:
            ratio = r.model_sigma / r.noise if r.noise and r.model_sigma is not None and r.model_sigma > FLOOR else 0.0
            excess = beyond(r.model_rms, r.expected_rms or 0.0)
            if ratio > NOISE_FAILED or (ratio > NOISE_SUSPECT and excess > tolerance):
                text = (f"{name}: the calibrated model with its joint compliance implies {r.model_sigma * 1e3:.3f} mm "
                        f"of noise per coordinate where consecutive samples show {r.noise * 1e3:.3f} mm "
                        f"(ratio {ratio:.2f})")
                (failed if ratio > NOISE_FAILED else suspect).append(
                    text + (": the markers do not follow the arm, deflected or not" if ratio > NOISE_FAILED else ""))
        elif r.noise_ratio is not None and r.sweep_fit_sigma > FLOOR:
            text = (f"{name}: its own rigid-rotation fit implies {r.sweep_fit_sigma * 1e3:.3f} mm of noise per "
                    f"coordinate where consecutive samples show {r.noise * 1e3:.3f} mm (ratio {r.noise_ratio:.2f})")
            excess = beyond(r.sweep_fit_rms, r.expected_rms or 0.0)
            if r.noise_ratio > NOISE_FAILED:
                failed.append(text + ": the markers do not turn rigidly about one axis")
            elif r.noise_ratio > NOISE_SUSPECT and excess > tolerance:
                suspect.append(text)
        if r.rejected and r.rejected > REJECTED_SUSPECT * (r.samples + r.rejected):
            suspect.append(f"{name}: {r.rejected} of {r.samples + r.rejected} samples "
                           f"({100 * r.rejected / (r.samples + r.rejected):.1f}%) left out as spikes or outliers")
        if r.end_error is not None:
            joint = r.joint - 1
            revolute = rows[joint].kind == "revolute"
            key = "theta" if revolute else "d"
            offset = None
            if status[joint].get(key, "identified") == "identified":
                delta = getattr(rows[joint], key) - getattr(nominal_rows[joint], key)
                offset = _wrap(delta) if revolute else delta
            broke, doubt = end_notes(name, r.joint, r.end_error, r.end_std, revolute, offset=offset,
                                     structured=structured)
            failed += broke
            suspect += doubt
    for j, (row, ref) in enumerate(zip(rows, nominal_rows)):
        for key in ("a", "d", "alpha", "theta", "beta"):
            if status[j].get(key, "identified") != "identified":
                continue
            delta = getattr(row, key) - getattr(ref, key)
            angle = key in ("alpha", "theta", "beta")
            delta = _wrap(delta) if angle else delta
            shown = f"{math.degrees(delta):+.2f} deg" if angle else f"{delta * 1e3:+.1f} mm"
            if abs(delta) > (WRONG_ANGLE if angle else WRONG_LENGTH):
                failed.append(f"row {j + 1} ({row.name}): {key} differs from the nominal by {shown}: another robot, "
                              "a wrong joint sense ('end' sign), a wrong sweep file or marker labels?")
            elif key == "theta" and j in coupled and abs(delta) > PLAUSIBLE_ANGLE:
                failed.append(f"row {j + 1} ({row.name}): theta differs from the nominal by {shown}, and a coupling "
                              f"composes joint {j + 1}'s physical value of other readings: are the readings already "
                              "physical joint values (ROS joint states)? then declare [coupling] with the identity "
                              "matrix; else check the coupling and 'home'")
            elif abs(delta) > (PLAUSIBLE_ANGLE if angle else PLAUSIBLE_LENGTH):
                suspect.append(f"row {j + 1} ({row.name}): {key} differs from the nominal by {shown}, far beyond "
                               "assembly tolerances")
    return verdict_from(failed, suspect + scale_notes(rows, nominal_rows, status) + list(extras_notes)
                        + list(sense_notes))


def scale_notes(rows, nominal_rows, status) -> list[str]:
    """A capture system off in scale (a wrong wand length, a mis-scaled tracker) scales every marker path, so a
    marker-only calibration fits a robot scaled as a whole, as well as the true one: nothing in the residuals
    shows it. Assembly errors do not scale: they are millimetres of either sign, unrelated to the lengths. So
    when the identified lengths of at least ``SCALE_COUNT`` rows (nominal at least ``SCALE_LENGTH``) are
    ``s`` times the nominal's, with ``|s - 1|`` beyond ``SCALE_SUSPECT`` and the common scale explaining
    ``SCALE_EXPLAINED`` of the squared deviations, the calibration is suspect with that reading."""
    pairs = [(getattr(row, key), getattr(ref, key)) for j, (row, ref) in enumerate(zip(rows, nominal_rows))
             for key in ("a", "d") if status[j].get(key, "identified") == "identified"
             and abs(getattr(ref, key)) >= SCALE_LENGTH]
    if len(pairs) < SCALE_COUNT:
        return []
    measured, nominal = np.array(pairs).T
    scale = float(measured @ nominal / (nominal @ nominal))
    before = float(((measured - nominal) ** 2).sum())
    after = float(((measured - scale * nominal) ** 2).sum())
    if not (math.isfinite(scale) and abs(scale - 1.0) > SCALE_SUSPECT and before > 0
            and after <= (1.0 - SCALE_EXPLAINED) * before):
        return []
    return [f"the {len(pairs)} identified lengths of {SCALE_LENGTH * 1e3:.0f} mm or more are {100 * abs(scale - 1):.2f} % "
            f"{'longer' if scale > 1 else 'shorter'} than the nominal's in common (scale {scale:.4f}; it explains "
            f"{100 * (1 - after / before):.0f} % of their deviations): "
            "a capture system off in scale is likelier than a robot built to scale; check the capture system's "
            "calibration (wand length) or measure a known length"]


#: this many markers on at least two links shifted at the same change of sweep: the capture frame moved
FRAME_MOVED_MARKERS = 3


#: a freed offset or shift within this many of its standard deviations of 0 in the final fit is no reason: it was
#: freed in an early round, beside a fault or a structure the later rounds took apart
EXTRA_SIGNIFICANT = 3.0


def freed_extras_notes(refinement, labels_of_group) -> list[str]:
    """The per-group offsets and marker shifts the refinement freed, worded for the verdict (suspect); those the
    final fit puts within ``EXTRA_SIGNIFICANT`` standard deviations of 0 are left out (the model keeps them)."""
    notes = []
    if refinement is None:
        return notes
    for (group, joint), (value, std) in refinement.offsets.items():
        if math.isfinite(std) and abs(value) <= EXTRA_SIGNIFICANT * std:
            continue
        kind = refinement.rows[joint].kind
        if not math.isfinite(std):
            shown = (f"{math.degrees(value):+.3f} deg" if kind == "revolute" else f"{value * 1e3:+.3f} mm") + \
                " (its std not determined)"
        else:
            shown = f"{math.degrees(value):+.3f} ± {math.degrees(std):.3f} deg" if kind == "revolute" else \
                f"{value * 1e3:+.3f} ± {std * 1e3:.3f} mm"
        notes.append(f"joint {joint + 1} sat {shown} off its home reading during the {labels_of_group[group]}; "
                     "estimated as an offset of that sweep (check that every sweep starts from home)")
    for (label, first), (shift, std) in refinement.shifts.items():
        spread = float(np.linalg.norm(std))
        if math.isfinite(spread) and float(np.linalg.norm(shift)) <= EXTRA_SIGNIFICANT * spread:
            continue
        notes.append(f"marker '{label}' moved {np.linalg.norm(shift) * 1e3:.2f} mm on its link between the "
                     f"{labels_of_group[first - 1]} and the {labels_of_group[first]} (knocked or re-attached?); "
                     "it was given its own position from then on")
    return notes


def untested_notes(refinement) -> list[str]:
    """An exhausted refinement is a verdict reason, never silent: its shared-home and fixed-marker tests did
    not run on the model and outliers it returns, so a joint off home or a knocked marker may be in them."""
    if refinement is None or refinement.tested:
        return []
    return [f"the session-wide refinement stopped after {refinement.rounds} rounds with its outliers or extras still "
            "changing: the shared-home and fixed-marker assumptions were not tested on its final samples (a joint "
            "off its home reading or a knocked marker may remain in the model); look at the rejected samples"]


def frame_moves(refinement, labels_of_group, links) -> list[str]:
    """A camera bumped between sweeps shifts every marker at once; the knocked-marker extras then absorb it
    marker by marker, and the result is wrong by the bump. Several markers on several links shifted at the
    same change of sweep fail the calibration with that diagnosis."""
    if refinement is None:
        return []
    by_change: dict[int, list[str]] = {}
    for label, first in refinement.shifts:
        by_change.setdefault(first, []).append(label)
    notes = []
    for first, labels in sorted(by_change.items()):
        if len(labels) >= FRAME_MOVED_MARKERS and len({links.get(label) for label in labels}) >= 2:
            notes.append(f"{len(labels)} markers on {len({links.get(label) for label in labels})} links moved together "
                         f"between the {labels_of_group[first - 1]} and the {labels_of_group[first]} "
                         f"({', '.join(sorted(labels))}): the capture frame (a camera) moved between the sweeps, or "
                         "the robot's mount did; the sweeps no longer share one frame: capture them again")
    return notes
