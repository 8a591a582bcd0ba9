"""A hand session's labels judged on each finger's own fit, before the fit of the whole hand.

Markers of two fingers swapped in hand.toml (index m2 on the middle finger, middle m2 on the index) made the fit
of the whole hand iterate 20 s, at the cost of three times a good session, for a verdict that was always
`failed`. Each finger's own fit in the dorsum frame (seconds) already shows it: its markers leave several times
what the marker noise allows, where every good session, simulated or real, leaves 1.1-1.5 times (noise 0.3-3 mm,
occlusions, marker slips, abduction, dorsum gaps). A finger beyond :data:`~.verdict.RATIO_FAILED`, the verdict's
own limit on the same ratio, fails the calibration by name and the long fit is not run. It is not refused: the
same figure comes from a marker that moved on its phalanx mid-session (a 5 mm slip with 20 deg of abduction leaves
13 times the noise), a fault of the capture, not of the declaration, whose outputs and report show where.

Two labels exchanged within one finger (its markers 1 and 2) leave less: 1.7-2.0 times the noise on the sample,
a `suspect` finger whose lengths are 20-30 mm wrong with stds of 0.2 mm. A finger whose own fit leaves more than
:data:`~.verdict.RATIO_SUSPECT` is therefore fitted again in the five other orders of its markers
(:func:`order_failures`); an order that fits within the suspect limit and at most :data:`ORDER_GAIN` of the declared
order's ratio fails the calibration, naming it. Markers 2 and 3 exchanged fit as well (1.31 against 1.25 on the
sample's thumb: with the joints moving in step the model absorbs it) but give a distal phalanx of 1 mm, which the
verdict fails only after the whole fit (122 s at load 8): a finger whose own fit gives a length no phalanx has
(outside :data:`~.verdict.POSSIBLE`) is refitted too, and an order that fits better with every length plausible
fails it (better, not as well: at 1 mm of noise a short session's own fit of the right order may give a 4-5 mm
phalanx, and other orders with plausible lengths then fit worse, 1.24-1.42 against 1.15-1.27). The right
order of a good finger fits best (a marker that slipped leaves every order worse), so the check costs nothing on
good sessions and a few seconds on a suspect one.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..errors import FitError
from .finger import fit_finger
from .verdict import RATIO_FAILED, RATIO_SUSPECT, finger_ratio, plausible_length, possible_length

#: another order of a finger's markers that leaves at most this share of the declared order's ratio (and at most
#: RATIO_SUSPECT) is taken for labels exchanged within the finger
ORDER_GAIN = 0.8


def own_fit_failures(session, fits, paths_w, noise: float) -> list[str]:
    """Failing reasons, one per finger whose own fit (``fits``, one :class:`~.finger.FingerFit` per finger of
    ``session``, over ``paths_w`` (F, 3, 3) in the dorsum frame, m) leaves more than :data:`RATIO_FAILED` times the
    marker ``noise`` (m), naming hand.toml's key; empty when every finger's markers fit their finger."""
    reasons = []
    for spec, fit, paths in zip(session.fingers, fits, paths_w):
        ratio = own_ratio(fit, paths, noise)
        if ratio is not None and ratio > RATIO_FAILED:
            labels = ", ".join(f"'{label}'" for label in spec.markers)
            reasons.append(f"finger '{spec.name}': its own fit leaves {fit.rms * 1e3:.2f} mm RMS, {ratio:.1f} times what "
                           f"the marker noise ({noise * 1e3:.2f} mm) allows (at most {RATIO_FAILED:g}): are two fingers' "
                           f"labels swapped in {session.path.name} (fingers.{spec.name}.markers: {labels}, from the "
                           "knuckle out), or did a marker move on its phalanx? The fit of the whole hand was not run")
    return reasons


def own_ratio(fit, paths, noise: float) -> float | None:
    """A finger's own fit's residual over the marker ``noise`` (:func:`~.verdict.finger_ratio`)."""
    seen = np.isfinite(paths).all(axis=2) & fit.used[:, None]
    return finger_ratio(fit.rms, int(seen.sum()), int(fit.used.sum()), noise)


def _possible(fit) -> bool:
    return all(possible_length(length) for length in fit.finger.lengths)


def _plausible(fit) -> bool:
    return all(plausible_length(length) for length in fit.finger.lengths)


def order_failures(session, fits, paths_w, noise: float, *, circle: str = "hyper") -> list[str]:
    """Failing reasons, one per finger whose own fit is suspect (beyond RATIO_SUSPECT, within RATIO_FAILED) or gives a
    length no phalanx has (outside POSSIBLE) and whose markers fit markedly better in another order (see the module
    docstring), naming hand.toml's key and the order."""
    reasons = []
    for spec, fit, paths in zip(session.fingers, fits, paths_w):
        declared = own_ratio(fit, paths, noise)
        impossible = not _possible(fit)
        if declared is None or declared > RATIO_FAILED or not (declared > RATIO_SUSPECT or impossible):
            continue
        best = None
        for order in itertools.permutations(range(len(spec.markers))):
            if order == tuple(range(len(spec.markers))):
                continue
            labels = tuple(spec.markers[i] for i in order)
            try:
                other = fit_finger(paths[:, list(order)], name=spec.name, labels=labels, circle=circle)
            except (FitError, ValueError, np.linalg.LinAlgError, ArithmeticError):
                continue
            ratio = own_ratio(other, paths[:, list(order)], noise)
            if ratio is not None and _possible(other) and (best is None or ratio < best[0]):
                best = (ratio, labels, other)
        if best is None or best[0] > RATIO_SUSPECT:
            continue
        lengths = ", ".join(f"a{k + 2} = {v * 1e3:.1f}" for k, v in enumerate(fit.finger.lengths))
        if best[0] <= ORDER_GAIN * declared:
            why = f"against {declared:.2f} times in the declared order"
        elif impossible and _plausible(best[2]) and best[0] < declared:   # m2 and m3 exchanged: a phalanx of 1 mm
            why = f"with lengths a hand has, against {lengths} mm (no phalanx) in the declared order"
        else:
            continue
        shown = ", ".join(f"'{label}'" for label in best[1])
        declared_labels = ", ".join(f"'{label}'" for label in spec.markers)
        reasons.append(f"finger '{spec.name}': its markers fit {best[0]:.2f} times the marker noise in the order "
                       f"{shown} {why} {declared_labels}: are labels exchanged within the finger in "
                       f"{session.path.name} (fingers.{spec.name}.markers, from the knuckle out)? The fit of the whole "
                       "hand was not run")
    return reasons
