"""Cross-validated tool-point error of a session of stops or static poses (issue 29): the number a tracker user asks for.

An in-sample residual flatters a model with many parameters and few configurations (a tracker's 36
stops, a static-pose set's 37 postures): it is what the fit made small. Here the configurations are
split into ``K`` folds (``K = min(10, configurations)``; with at most 10, leave-one-out); each fold
is left out in turn, the session-wide least squares refitted on the rest from the calibrated
solution (the outliers as the calibration left them, no assumption tests, joint compliance kept at
its identified values) and the left-out configurations' tool marker predicted from their readings.
The RMS of those 3D errors is the cross-validated TCP error, beside the in-sample one over the same
samples. Only sessions whose every frame is pinned to its readings qualify (a sweep frame's angle
without a reading is fitted from its own markers, so it cannot be predicted), and only stops and
poses: the frames of a continuous sweep are not independent configurations (leaving every tenth
out measures the noise, not the model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

#: at most this many folds (leave-one-out below it)
MAX_FOLDS = 10
#: a sweep of more frames than this is continuous (its frames are not independent configurations): no cross-validation
MAX_STOPS = 50


@dataclass(frozen=True)
class CrossValidation:
    """The cross-validated TCP error of a session (m), with how it was measured."""

    marker: str
    configurations: int
    folds: int
    rms: float                 #: RMS 3D error of the tool marker at the left-out configurations, m
    maximum: float
    in_sample_rms: float       #: the same samples' RMS residual in the fit over all of them, m

    @property
    def method(self) -> str:
        return "leave-one-out" if self.folds == self.configurations else f"{self.folds}-fold"

    def to_dict(self) -> dict:
        return {"method": self.method, "marker": self.marker, "configurations": self.configurations,
                "folds": self.folds, "tcp_rms_m": self.rms, "tcp_max_m": self.maximum,
                "in_sample_tcp_rms_m": self.in_sample_rms}


def cross_validate(refit, frames, rejected: np.ndarray, marker: int, label: str, in_sample: np.ndarray):
    """The :class:`CrossValidation` of ``frames`` (a :class:`~calibrate.arm.model.FrameSet`, every frame pinned),
    or None when it does not qualify (a frame not pinned, fewer than 3 configurations with the marker).

    ``refit(rejected)`` runs the least squares with the samples ``rejected`` (F, M) left out and returns its
    refinement; ``marker`` is the tool marker's column, ``in_sample`` the calibrated model's residual (F, M, 3).
    """
    pinned = frames.pinned | (frames.moving < 0)
    if not pinned.all():
        return None
    swept = frames.groups[frames.moving >= 0]
    if swept.size and np.bincount(swept - swept.min()).max() > MAX_STOPS:
        return None                 # a continuous sweep: neighbouring frames are no independent configurations
    seen = np.isfinite(frames.observations[:, marker]).all(axis=1) & ~rejected[:, marker]
    candidates = np.flatnonzero(seen)
    if candidates.size < 3:
        return None
    folds = min(MAX_FOLDS, candidates.size)
    errors = np.full(frames.n_frames, np.nan)
    for k in range(folds):
        held = candidates[k::folds]
        left_out = rejected.copy()
        left_out[held, :] = True                       # the whole configuration, every marker of it
        refinement = refit(left_out)
        errors[held] = np.linalg.norm(refinement.residual[held, marker], axis=1)
    errors = errors[candidates]
    if not np.isfinite(errors).all():
        return None
    inside = np.linalg.norm(in_sample[candidates, marker], axis=1)
    return CrossValidation(marker=label, configurations=int(candidates.size), folds=folds,
                           rms=float(math.sqrt(np.mean(errors ** 2))), maximum=float(errors.max()),
                           in_sample_rms=float(math.sqrt(np.mean(inside ** 2))))


def cross_validation_lines(cv) -> list[str]:
    if cv is None:
        return []
    return [f"cross-validated TCP ({cv.method} over {cv.configurations} stops or poses, marker '{cv.marker}'): RMS "
            f"{cv.rms * 1e3:.3f} mm, max {cv.maximum * 1e3:.3f} mm; in-sample {cv.in_sample_rms * 1e3:.3f} mm"]


def cross_validated(inputs, refinement, compliance, tcp):
    """The cross-validated TCP error of a session of stops or poses (:mod:`calibrate.arm.crossval`), or None."""
    from .refine import refine_arm

    if refinement is None or not tcp or tcp not in refinement.labels:
        return None
    frames = inputs["frames"]
    if compliance is not None:
        frames = replace(frames, configurations=compliance.deflected(frames.configurations))

    def refit(left_out):
        return refine_arm(refinement.rows, refinement.base, inputs["fixed"], frames, inputs["marker_links"],
                          dict(refinement.local), rejected=left_out, robust=False, assumptions=False)

    return cross_validate(refit, frames, refinement.rejected, refinement.labels.index(tcp), tcp, refinement.residual)
