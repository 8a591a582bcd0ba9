"""The end check: how far a sweep's markers turned against how far its readings say (issue 27).

Without per-frame readings nothing but a sweep's ``end`` reading says how far its joint moved: the
first frame is pinned at ``start`` (the ``home`` reading unless declared) and every other frame's
angle is fitted to the markers. A ``home`` reading mistyped by ``e`` shifts the joint's theta (or
d) by ``-e`` and fits every other sweep exactly as well as the true one (it looks like an encoder
offset): the model is then wrong by ``e`` at that joint everywhere, millimetres at the tool for a
fraction of a degree. The one redundancy is the sweep's arc, ``end - start`` against the markers'
turn, so the check is made at the estimator's own precision, not at a round number: the angle at
the end is a quadratic in time fitted over the sweep's final dwell (the last frames it explains within the
noise: at rest, or coming to rest) and evaluated at the last frame, with the fit's standard deviation.

A wrong ``end`` reading changes nothing else (the angles are fitted); a wrong ``home`` changes
theta. The data cannot in general tell the two apart; the nominal can hint at it: when theta as
calibrated is far from the nominal and the corrected one near it, the home reading is the likelier
culprit, and the reason says so with both values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..estimation.axis import REVOLUTE

#: the end differs from the reading beyond max(floor, SUSPECT_SIGMAS sigma): suspect (rad, m). The floor is the
#: angle a joint's own gravity deflection can change over a sweep of a stiff arm (0.05 deg), a travel of 0.05 mm
FLOOR_ANGLE, FLOOR_TRAVEL, SUSPECT_SIGMAS = math.radians(0.05), 5e-5, 5.0
#: ... beyond max(floor, FAILED_SIGMAS sigma): failed. A model that explains the sweeps (no structure beyond it)
#: has no reason to miss its own end by a degree; one that does not (an unmodelled compliance bends the joint by
#: a changing torque over the sweep) keeps the wide floor of the rigid check
FAILED_ANGLE, FAILED_TRAVEL, FAILED_SIGMAS = math.radians(1.0), 1e-3, 10.0
STRUCTURED_FAILED_ANGLE, STRUCTURED_FAILED_TRAVEL = math.radians(5.0), 5e-3
#: an end angle of unknown precision (the thesis method's sweep fit has no noise estimate): suspect and failed beyond
UNKNOWN_SUSPECT_ANGLE, UNKNOWN_SUSPECT_TRAVEL = math.radians(1.0), 1e-3
#: the final dwell: the last frames a quadratic in time explains within this many sigmas of chi-square, at most
#: this share of the sweep's frames, at least this many
DWELL_SIGMAS, DWELL_SHARE, DWELL_MIN = 3.0, 0.2, 6
#: ... and without a cubic term beyond this many of its sigmas (the quadratic's value at the end would carry it)
CUBIC_SIGMAS = 2.0
#: the window is chosen by the data, so the fit's std understates the estimate's: by 1.05-1.39 over seeded
#: trials of rests and decelerations (tests/arm/test_ends.py); the std reported is the fit's times this
SELECTION = 1.4
#: theta (or d) off the nominal beyond this share of the home-corrected one (and beyond the floor) points to one reading
HINT_RATIO = 3.0


@dataclass(frozen=True)
class EndEstimate:
    """The angle (rad, or travel m) at a sweep's end, averaged over its final dwell."""

    value: float
    std: float | None        #: of ``value``; None when the single frame's is unknown
    frames: int              #: frames averaged


def end_sigma(fit) -> float | None:
    """Standard deviation of one frame's angle about a revolute axis (rad): the fit's noise per coordinate over
    the root sum of the squared radii of its markers (all seen); for a prismatic joint, the noise over the root
    of the markers' count; None without them."""
    if fit.sigma is None:
        return None
    if fit.kind != REVOLUTE:
        count = len(fit.markers or ())
        return float(fit.sigma / math.sqrt(count)) if count else None
    radii = [r for r in (fit.radii or {}).values() if r and math.isfinite(r)]
    if not radii:
        return None
    return float(fit.sigma / math.sqrt(sum(r * r for r in radii)))


def _quadratic_end(times: np.ndarray, values: np.ndarray, sigma: float) -> tuple[float, float, float, float]:
    """A quadratic in ``times`` fitted to ``values``: (its value at time 0, that value's std, chi-square, and the
    significance of a cubic term in sigmas: a trend the quadratic misses, which its value at the end would carry)."""
    design = np.stack([np.ones_like(times), times, times ** 2, times ** 3], axis=1)
    scale = max(float(np.abs(times).max()), 1.0)
    design = design / np.array([1.0, scale, scale ** 2, scale ** 3])
    quadratic = design[:, :3]
    coefficients, *_ = np.linalg.lstsq(quadratic, values, rcond=None)
    chi2 = float(((values - quadratic @ coefficients) ** 2).sum()) / sigma ** 2
    spread = math.sqrt(max(float(np.linalg.inv(quadratic.T @ quadratic)[0, 0]), 0.0)) * sigma
    cubic, *_ = np.linalg.lstsq(design, values, rcond=None)
    cubic_std = math.sqrt(max(float(np.linalg.inv(design.T @ design)[3, 3]), 1e-300)) * sigma
    return float(coefficients[0]), spread, chi2, abs(float(cubic[3])) / cubic_std


def final_dwell(angles: np.ndarray, informed: np.ndarray, sigma: float | None) -> EndEstimate | None:
    """The angle at a sweep's last ``informed`` frame from its final dwell.

    The dwell is the longest run of last frames (``DWELL_MIN`` doubling, within the last ``DWELL_SHARE`` of the
    sweep) over which a quadratic in time explains the angles within the noise (chi-square within
    ``DWELL_SIGMAS`` of its degrees of freedom): the robot at rest, or coming to rest at a steady
    deceleration. The quadratic at the last frame is the estimate, its standard deviation the fit's (times
    ``SELECTION``, for the window the data chose). A
    window chosen by each frame's value would keep the frames that happen to agree with the last one and
    pull the estimate towards it; a window chosen by the fit's lack of fit does not. With no such run, or
    where it is no better, the last frame alone. None when no frame is informed; the last frame without a
    standard deviation when ``sigma`` is unknown.
    """
    angles = np.asarray(angles, dtype=float)
    index = np.flatnonzero(np.asarray(informed, dtype=bool) & np.isfinite(angles))
    if not index.size:
        return None
    last = index[-1]
    if not sigma or not math.isfinite(sigma):
        return EndEstimate(float(angles[last]), None, 1)
    best = EndEstimate(float(angles[last]), float(sigma), 1)
    cap = max(int(DWELL_SHARE * len(angles)), DWELL_MIN)
    length = DWELL_MIN
    while length <= min(cap, index.size):
        taken = index[-length:]
        value, spread, chi2, trend = _quadratic_end((taken - last).astype(float), angles[taken], sigma)
        dof = length - 3
        if chi2 > dof + DWELL_SIGMAS * math.sqrt(2.0 * dof) or trend > CUBIC_SIGMAS:
            break
        if SELECTION * spread < best.std:
            best = EndEstimate(value, SELECTION * spread, length)
        length *= 2
    return best


def _shown(value: float, revolute: bool, digits: int = 3) -> str:
    return f"{math.degrees(value):+.{digits}f} deg" if revolute else f"{value * 1e3:+.{digits}f} mm"


def end_notes(name: str, joint: int, error: float, std: float | None, revolute: bool, *, offset: float | None = None,
              structured: bool = False) -> tuple[list[str], list[str]]:
    """(failed, suspect) reasons of one sweep's end check.

    ``error`` is the dwell's angle (or travel) minus the end reading, ``std`` its standard deviation;
    ``offset`` the calibrated theta (or d) of the joint minus the nominal's, when identified; ``structured``
    says the model leaves structure in the sweeps (its failed floor is then the wide one). Without ``std`` the
    precision is unknown and the limits are the wide ones of a rigid check at a round number.
    """
    sigma = std or 0.0
    if std is None:
        floor = UNKNOWN_SUSPECT_ANGLE if revolute else UNKNOWN_SUSPECT_TRAVEL
    else:
        floor = FLOOR_ANGLE if revolute else FLOOR_TRAVEL
    limit = max(floor, SUSPECT_SIGMAS * sigma)
    if structured or std is None:
        hard = STRUCTURED_FAILED_ANGLE if revolute else STRUCTURED_FAILED_TRAVEL
    else:
        hard = FAILED_ANGLE if revolute else FAILED_TRAVEL
    failed_limit = max(hard, FAILED_SIGMAS * sigma)
    if abs(error) <= limit:
        return [], []
    key = "theta" if revolute else "d"
    measured = f"{_shown(error, revolute)}" + (f" ± {_shown(sigma, revolute)[1:]}" if sigma else "")
    text = (f"{name}: the joint's motion at the end of the sweep differs from its 'end' reading by {measured} "
            f"(limit {_shown(limit, revolute)[1:]}): a 'home' (or 'start') reading off by {_shown(error, revolute)} "
            f"shifts {key}{joint} by {_shown(-error, revolute)} and fits every other sweep as well, leaving the model "
            f"wrong at joint {joint}; a wrong 'end' changes nothing else")
    if offset is not None:
        corrected = offset + error
        text += (f"; {key}{joint} as calibrated is {_shown(offset, revolute, 2)} from the nominal, "
                 f"{_shown(corrected, revolute, 2)} with 'home' corrected")
        if abs(offset) > HINT_RATIO * abs(corrected) and abs(offset) > limit:
            text += ": the evidence points to 'home'"
        elif abs(corrected) > HINT_RATIO * abs(offset) and abs(corrected) > limit:
            text += ": the evidence points to 'end'"
        else:
            text += ": the data cannot tell which"
    if not revolute:        # a travel the markers measure scales with the capture system; an angle does not
        text += "; or the capture system is off in scale (a [scale_bar] would say)"
    if structured and abs(error) <= failed_limit:
        text += ("; the model leaves structure in the sweeps, and a joint that deflects under a changing load "
                 "(compliance the model lacks) also moves its end")
    elif abs(error) <= failed_limit:
        text += "; or the joint gives under a load that changed over the sweep (a compliance the model does not hold)"
    if abs(error) > failed_limit:
        return [text + ": the declared readings contradict the motion; check 'home', 'start' and 'end'"], []
    return [], [text + "; check both readings"]
