"""The end check: how far a sweep's markers turned against how far its readings say (issue 27).

Without per-frame readings nothing but a sweep's ``end`` reading says how far its joint moved: the
first frame is pinned at ``start`` (the ``home`` reading unless declared) and every other frame's
angle is fitted to the markers. A ``home`` reading mistyped by ``e`` shifts the joint's theta (or
d) by ``-e`` and fits every other sweep exactly as well as the true one (it looks like an encoder
offset): the model is then wrong by ``e`` at that joint everywhere, millimetres at the tool for a
fraction of a degree. The one redundancy is the sweep's arc, ``end - start`` against the markers'
turn, so the check is made at the estimator's own precision, not at a round number: the angle at
the end is a polynomial in time (a constant, a line or a quadratic) fitted over the sweep's final dwell (the
last frames it explains within the noise: at rest, or coming to rest) and evaluated at the last frame, with
the fit's standard deviation, widened for the serial correlation of the noise the dwell's residuals show.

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
#: the final dwell: the last frames a polynomial in time explains within this many sigmas of chi-square, at most
#: this share of the sweep's frames, at least this many
DWELL_SIGMAS, DWELL_SHARE, DWELL_MIN = 3.0, 0.2, 6
#: ... and without the next two powers of time beyond this chi-square of 2 degrees of freedom (p = 0.05): a trend
#: the polynomial misses, which its value at the end would carry
TREND_CHI2 = 6.0
#: the polynomials tried: at rest (a constant), drifting to rest (a line), coming to rest at a steady deceleration
ORDERS = (0, 1, 2)
#: ... orders below 2 over this many frames or more: over fewer, a deceleration that ends on the last frame passes
#: for a rest (its lack of fit below the noise) and pulls a constant's value by up to twice its std
REST_MIN = 12
#: the rest after a sweep's first frame that measures the reference's error: a constant over this many frames or more
START_REST_MIN = 24
#: the serial correlation is measured over at least this many frames (a quadratic leaves 3 fewer degrees of freedom)
RHO_MIN = 12
#: ... unless its quadratic leaves less than this share of the noise's variance (noise-free data)
QUIET = 0.01
#: the window and the order are chosen by the data, so the fit's std understates the estimate's: by 1.05-1.39
#: over seeded trials of rests and decelerations (tests/arm/test_ends.py); the std reported is the fit's times this
SELECTION = 1.4
#: the serial correlation of the angles is measured over the dwell's residuals up to this lag-1 coefficient
MAX_RHO = 0.995
#: theta (or d) off the nominal beyond this share of the home-corrected one (and beyond the floor) points to one reading
HINT_RATIO = 3.0


@dataclass(frozen=True)
class EndEstimate:
    """The angle (rad, or travel m) at a sweep's end, averaged over its final dwell."""

    value: float
    std: float | None        #: of ``value``; None when the single frame's is unknown
    frames: int              #: frames averaged
    start_frames: int = 0    #: frames of the rest after the first frame that measured the reference's error (0: none)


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


def _design(times: np.ndarray, order: int) -> np.ndarray:
    scale = max(float(np.abs(times).max()), 1.0)
    return np.stack([(times / scale) ** k for k in range(order + 1)], axis=1)


def _polynomial_end(times: np.ndarray, values: np.ndarray, sigma: float, order: int
                    ) -> tuple[float, np.ndarray, float, float]:
    """A polynomial of ``order`` in ``times`` fitted to ``values``: (its value at time 0, the weights that give
    it from ``values``, chi-square, and the chi-square the next two powers of time would remove: a trend the
    polynomial misses, which its value at the end would carry)."""
    wider = _design(times, order + 2)
    design = wider[:, :order + 1]
    weights = np.linalg.pinv(design)[0]                   # the value at time 0 is the constant term
    fitted = design @ np.linalg.lstsq(design, values, rcond=None)[0]
    chi2 = float(((values - fitted) ** 2).sum()) / sigma ** 2
    richer = wider @ np.linalg.lstsq(wider, values, rcond=None)[0]
    return float(weights @ values), weights, chi2, chi2 - float(((values - richer) ** 2).sum()) / sigma ** 2


def _lags(size: int) -> np.ndarray:
    """|i - j| for frames i, j of a window of ``size`` frames: an AR(1) correlation matrix is ``rho ** _lags(size)``."""
    return np.abs(np.subtract.outer(np.arange(size), np.arange(size)))


def _ar1(rho: float, size: int) -> np.ndarray:
    """The correlation matrix of a stationary AR(1) series of lag-1 coefficient ``rho``, (size, size)."""
    return rho ** _lags(size)


def serial_correlation(residuals: np.ndarray, design: np.ndarray) -> float:
    """The lag-1 coefficient ``rho`` of an AR(1) noise that gives the residuals of a least-squares fit of
    ``design`` (frames, k) their lag-1 autocorrelation, in [0, ``MAX_RHO``].

    The residuals' own autocorrelation understates the noise's: the fit takes up the slow part of a correlated
    noise (a quadratic over 48 frames of AR(1) noise of rho 0.97 leaves residuals of autocorrelation near 0.8).
    So rho is the one whose expected residual autocorrelation, through the fit's residual projection M,
    ``tr(M S M R) / tr(M R)`` (S the lag-1 pairs, R the AR(1) correlation), equals the one seen (moment matching).
    """
    size = len(residuals)
    if size < design.shape[1] + 3:
        return 0.0
    seen = float(residuals[1:] @ residuals[:-1]) / max(float(residuals @ residuals), 1e-300)
    projection = np.eye(size) - design @ np.linalg.pinv(design)
    pairs = np.eye(size, k=1)
    paired = projection @ ((pairs + pairs.T) / 2.0) @ projection        # tr(M S M R) = sum(M S M * R): R symmetric
    lags = _lags(size)                                     # once: ``expected`` is evaluated 30 times

    def expected(rho: float) -> float:
        correlation = rho ** lags
        return float((paired * correlation).sum()) / max(float((projection * correlation).sum()), 1e-300)

    low, high = 0.0, MAX_RHO
    if seen <= expected(low):
        return 0.0
    if seen >= expected(high):
        return high
    for _ in range(30):                                    # expected() increases with rho: bisection
        middle = (low + high) / 2.0
        low, high = (middle, high) if expected(middle) < seen else (low, middle)
    return (low + high) / 2.0


def _dwell(angles: np.ndarray, index: np.ndarray, at: int, sigma: float, cap: int) -> tuple[float, float, int, int]:
    """The angle at frame ``at`` from the frames ``index`` (ascending, the nearest to ``at`` last) of ``angles``:
    (value, std, frames, order) of the best polynomial over the nearest frames (see :func:`final_dwell`); frames 0
    when none explains them."""
    candidates, longest = [], 0          # (value, weights, frames, order) the lack of fit accepts
    length = DWELL_MIN
    while length <= min(cap, index.size):
        taken = index[-length:]
        times, values = (taken - at).astype(float), angles[taken]
        explained = False
        for order in ORDERS:
            if order < 2 and length < REST_MIN:
                continue
            value, weights, chi2, trend = _polynomial_end(times, values, sigma, order)
            dof = length - order - 1
            if chi2 <= dof + DWELL_SIGMAS * math.sqrt(2.0 * dof) and trend <= TREND_CHI2:
                candidates.append((value, weights, length, order))
                explained = True
        if explained:
            longest = length
        elif length >= REST_MIN:    # a shorter window's lack of fit, at 3 degrees of freedom, is too often chance
            break
        length *= 2
    if not candidates:
        return math.nan, math.inf, 0, -1
    measured = index[-min(max(longest, RHO_MIN), index.size):]
    design = _design((measured - at).astype(float), 2)
    values = angles[measured]
    residual = values - design @ np.linalg.lstsq(design, values, rcond=None)[0]
    # residuals far below the noise (a noise-free test: the polynomial's own misfit, or rounding) are no noise to
    # measure a correlation of; AR(1) noise up to a lag-1 of 0.99 leaves more over 12 frames or more
    noisy = float(residual @ residual) > QUIET * sigma ** 2 * residual.size
    rho = serial_correlation(residual, design) if noisy else 0.0
    best = (math.nan, math.inf, 0, -1)
    for value, weights, frames, order in candidates:
        spread = SELECTION * sigma * math.sqrt(max(float(weights @ _ar1(rho, frames) @ weights), 0.0))
        if spread < best[1]:
            best = (value, spread, frames, order)
    return best


def final_dwell(angles: np.ndarray, informed: np.ndarray, sigma: float | None) -> EndEstimate | None:
    """The angle at a sweep's last ``informed`` frame from its final dwell, measured from its first one's rest.

    The dwell is a run of last frames (``DWELL_MIN`` doubling, within the last ``DWELL_SHARE`` of the sweep)
    over which a polynomial in time of order 0, 1 or 2 (``ORDERS``; orders below 2 over ``REST_MIN`` frames
    or more) explains the angles within the noise (chi-square within ``DWELL_SIGMAS`` of its degrees of
    freedom, and the next two powers of time removing no more than ``TREND_CHI2``): the robot at rest,
    drifting to rest, or coming to rest at a steady deceleration. The search ends at the first window of
    ``REST_MIN`` frames or more that no order explains (over fewer, a lack of fit is too often chance). The
    polynomial at the last frame is the estimate, the candidate of the smallest standard deviation is taken:
    the fit's under AR(1) noise of the lag-1 coefficient the dwell's residuals show (:func:`serial_correlation`
    over the longest window explained, at least ``RHO_MIN`` frames, of the quadratic; white noise: about 0),
    times ``SELECTION`` for the window and order the data chose. A window chosen by each frame's value would
    keep the frames that happen to agree with the last one and pull the estimate towards it; one chosen by the
    fit's lack of fit does not. With no such run, or where it is no better, the last frame alone (its std
    ``sigma``, right under correlated noise too).

    The first informed frame is the sweep's reference (pinned at the start reading, or the closed form's zero);
    where the arm rested after it (a constant over ``START_REST_MIN`` frames or more explains the next frames),
    the rest's angle at the first frame less the reference's value is the reference's own error (the model's
    offset of that joint, or the first frame's noise), common to both ends: it is taken off the end and its std
    added (``start_frames`` says how many frames). A wrong ``start`` still shows in full: the free
    angles of the rest follow the pinned one. None when no frame is informed; the last frame without a standard
    deviation when ``sigma`` is unknown.
    """
    angles = np.asarray(angles, dtype=float)
    index = np.flatnonzero(np.asarray(informed, dtype=bool) & np.isfinite(angles))
    if not index.size:
        return None
    last = index[-1]
    if not sigma or not math.isfinite(sigma):
        return EndEstimate(float(angles[last]), None, 1)
    cap = max(int(DWELL_SHARE * len(angles)), DWELL_MIN)
    value, spread, frames, _ = _dwell(angles, index, last, sigma, cap)
    best = EndEstimate(value, spread, frames) if spread < sigma else EndEstimate(float(angles[last]), float(sigma), 1)
    after = index[1:][index[1:] - index[0] <= cap]                 # the frames after the reference, nearest last
    if after.size >= START_REST_MIN:
        size = len(angles) - 1
        rest, rest_std, rest_frames, order = _dwell(angles[::-1], (size - after)[::-1], size - int(index[0]), sigma, cap)
        # at rest, and for long enough that a start accelerating from rest cannot pass for it (a line would also
        # fit one, and a constant its first 12 frames of a wrist joint's noise)
        if rest_frames >= START_REST_MIN and order == 0:
            offset = rest - float(angles[index[0]])
            return EndEstimate(best.value - offset, math.hypot(best.std, rest_std), best.frames, rest_frames)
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
