"""Cross-validated tool-point error of a session of stops or static poses (issue 29): the number a tracker user asks for.

An in-sample residual flatters a model with many parameters and few configurations (a tracker's 36
stops, a static-pose set's 37 postures): it is what the fit made small. Here the configurations are
split into ``K`` folds (``K = min(10, configurations)``; with at most 10, leave-one-out); each fold
is left out in turn, the session-wide least squares refitted on the rest from the calibrated
solution (the outliers as the calibration left them, no assumption tests; the joint compliances and
backlashes the calibration kept are refitted too, by Gauss-Newton over their values, so that the
left-out configurations take no part in any number that predicts them: kept at their values fitted
on every configuration, the TIAGo's 10-fold error read 1.83 mm instead of 2.26 mm) and the left-out
configurations' tool marker predicted from their readings.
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


#: Gauss-Newton steps over the kept non-geometric terms in each fold at most, and the relative change that ends them
TERM_STEPS, TERM_SETTLED = 6, 1e-4


def kept_terms(compliance, configurations):
    """The kept compliance and backlash terms as (regressors (F, T), values (T,), joints (T,)): joint j moves by
    ``regressors[:, t] * values[t]`` for each term t of it (``c tau`` or ``b side / 2``, as
    :func:`~calibrate.arm.compliance.term_regressors` has them)."""
    from ..kinematics.gravity import gravity_torques
    from .compliance import term_regressors

    n = compliance.nominal.n_joints
    columns = list(compliance.kept) + [n + j for j in compliance.kept_backlash]
    backlash = np.zeros(n) if compliance.backlash is None else compliance.backlash
    regressors = term_regressors(gravity_torques(compliance.nominal, compliance.masses, configurations))
    return regressors[:, columns], np.r_[compliance.values, backlash][columns], np.array(columns, int) % n


def refit_terms(refit, frames, regressors, values, joints):
    """``refit(frames)``'s refinement with the kept terms' ``values`` refitted beside it (Gauss-Newton, one refit
    per term for the finite differences, :func:`~calibrate.arm.compliance.difference_step`): the refinement at
    the values found."""
    from .compliance import difference_step

    n_terms = values.size

    def run(v):
        moved = frames.configurations.copy()
        np.add.at(moved.T, joints, (regressors * v).T)
        refinement = refit(replace(frames, configurations=moved))
        return refinement, refinement.residual[refinement.used].ravel()

    refinement, r0 = run(values)
    steps = np.array([difference_step(regressors[:, t]) for t in range(n_terms)])
    for _ in range(TERM_STEPS):
        jacobian = np.empty((r0.size, n_terms))
        for t in range(n_terms):
            _, r = run(values + steps[t] * np.eye(n_terms)[t])
            jacobian[:, t] = (r - r0) / steps[t]
        delta = np.linalg.lstsq(jacobian, -r0, rcond=None)[0]
        trial, r1 = run(values + delta)
        if not r1 @ r1 < r0 @ r0:
            break
        values, refinement, r0 = values + delta, trial, r1
        if np.all(np.abs(delta) <= TERM_SETTLED * np.maximum(np.abs(values), steps)):
            break
    return refinement


def cross_validated(inputs, refinement, compliance, tcp):
    """The cross-validated TCP error of a session of stops or poses (:mod:`calibrate.arm.crossval`), or None."""
    from .refine import refine_arm

    if refinement is None or not tcp or tcp not in refinement.labels:
        return None
    frames = inputs["frames"]
    terms = None             # (a compliance that kept no term deflects nothing)
    if compliance is not None and (compliance.kept or compliance.kept_backlash):
        terms = kept_terms(compliance, frames.configurations)

    def fit(left_out, fold_frames):
        return refine_arm(refinement.rows, refinement.base, inputs["fixed"], fold_frames, inputs["marker_links"],
                          dict(refinement.local), rejected=left_out, robust=False, assumptions=False)

    def refit(left_out):
        if terms is None:
            return fit(left_out, frames)
        return refit_terms(lambda moved: fit(left_out, moved), frames, *terms)

    return cross_validate(refit, frames, refinement.rejected, refinement.labels.index(tcp), tcp, refinement.residual)
