"""The per-sweep residual figures of a calibrated arm model (:class:`calibrate.arm.verdict.SweepResiduals`).

For each sweep: the samples the model used and left out, its RMS against the sweep's own rigid fit
(the yardstick: the fused fit of the sweep's moving markers, for the thesis method too), the noise
the consecutive samples show and, without per-frame readings, the end check's angle over the final
dwell (:mod:`calibrate.arm.ends`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FitError
from ..estimation.axis import PRISMATIC, AxisFit, fit_axis_fused
from ..estimation.median import median
from .ends import end_sigma, final_dwell
from .sweeps import frame_readings, reading_yardstick, sweep_start
from .verdict import sweep_residuals


#: a closed-form sweep's angles are measured from its first frame about the sweep's own fitted axis: one frame's
#: noise twice (sqrt 2) and the axis fit's; measured 1.74 times one frame's over 96 Stanford-arm sweeps
CLOSED_FORM_END = 2.0


def residual_table(session, ordered, captures, notes, fits, refinement, spans, model, angles, compliance=None):
    """Per sweep (in joint order) the residual figures of the calibrated model (:class:`SweepResiduals`) and the forward check.

    A sweep's fitted angles are the joint's as deflected (its own compliance is not separable from a free
    angle), its first frame the start reading deflected by the model: the end check compares the end's fitted
    angle with the end reading plus the model's deflection there.

    The forward check is the model's RMS over the samples it explains; for a sweep whose every sample
    was left out (the verdict then fails it), over every sample it predicts, so no NaN reaches a file.
    """
    table, forward = [], []
    for s in ordered:
        if refinement is not None:
            span = spans[s.joint]
            labels, residual, used = list(refinement.labels), refinement.residual[span], refinement.used[span]
            rejected = int(refinement.rejected[span].sum())
            end = final_dwell(refinement.angles[span], used.any(axis=1), end_sigma(fits[s.joint]))
            free = ~refinement.pinned[span]
        else:
            labels, residual, used = model[s.joint]
            fit = fits[s.joint]
            rejected = int(fit.rejected.sum()) if fit.rejected is not None else 0
            sigma = end_sigma(fits[s.joint])
            end = final_dwell(sweep_start(session, s, captures[s.joint]) + angles[s.joint],
                              np.isfinite(angles[s.joint]), None if sigma is None else CLOSED_FORM_END * sigma)
            free = np.ones(len(used), dtype=bool)
        capture = captures[s.joint]
        readings = frame_readings(session, s, capture) is not None
        thesis = fits[s.joint].method != "fused" and fits[s.joint].markers
        reference = _yardstick(s, fits[s.joint], captures) if thesis else fits[s.joint]
        fit_rms, fit_sigma = reference.rms, reference.sigma
        if not fits[s.joint].markers:     # a coupled sweep with no circle: judged against the other sweeps' noise
            others = [fits[o.joint] for o in ordered if fits[o.joint].markers and fits[o.joint].sigma is not None]
            fit_rms = median([f.rms for f in others]) if others else fit_rms
            fit_sigma = median([f.sigma for f in others]) if others else None
        if readings and fits[s.joint].kind == PRISMATIC:   # the model follows the readings: so does its yardstick
            fit_rms, fit_sigma = reading_yardstick(fits[s.joint], capture, frame_readings(session, s, capture))
        rejected += sum(len(frames) for frames in notes[s.joint].spikes.values())
        table.append(sweep_residuals(s.joint + 1, s.capture.name, residual, used, labels, rejected=rejected,
                                     noise=0.0 if getattr(capture, "stops", False) else notes[s.joint].noise,
                                     sweep_fit_rms=fit_rms, sweep_fit_sigma=fit_sigma, free_angles=free,
                                     readings="per frame" if readings else "ends",
                                     end_error=None if readings or end is None else end.value - s.end - _end_deflection(
                                         session, s, compliance),
                                     end_std=None if readings or end is None else end.std,
                                     end_frames=None if readings or end is None else end.frames))
        model_rms = table[-1].model_rms
        if not math.isfinite(model_rms):     # every sample left out: what the model leaves at every sample it predicts
            predicted = np.abs(np.asarray(residual)).sum(axis=2) > 0      # residuals are 0 where a sample is missing
            model_rms = float(np.sqrt((np.asarray(residual)[predicted] ** 2).sum(axis=1).mean())) if predicted.any() else 0.0
        forward.append(model_rms)
    return table, tuple(forward)


def _end_deflection(session, sweep, compliance) -> float:
    """The calibrated deflection (rad or m) of a sweep's joint at its end configuration; 0 for a rigid model."""
    if compliance is None:
        return 0.0
    q = np.array(session.home, dtype=float)
    q[sweep.joint] = sweep.end
    return float(compliance.deflection(q)[0, sweep.joint])


def _yardstick(sweep, fit: AxisFit, captures) -> AxisFit:
    """A fused fit of the sweep's moving markers: the verdict's measure of what one rigid rotation explains."""
    capture = captures[sweep.joint]
    paths = np.stack([capture.marker(label) for label in fit.markers], axis=1)
    try:
        return fit_axis_fused(sweep.joint, fit.kind, paths, fit.markers, sweep.start, sweep.end)
    except FitError:
        return fit
