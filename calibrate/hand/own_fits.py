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
order's ratio fails the calibration, naming it. The right order of a good finger fits best (a marker that slipped
leaves every order worse), so the check costs nothing on good sessions and a few seconds on a suspect one.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..errors import FitError
from .finger import fit_finger
from .verdict import RATIO_FAILED, RATIO_SUSPECT, finger_ratio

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


def order_failures(session, fits, paths_w, noise: float, *, circle: str = "hyper") -> list[str]:
    """Failing reasons, one per finger whose own fit is suspect (beyond RATIO_SUSPECT, within RATIO_FAILED) and whose
    markers fit markedly better in another order (see the module docstring), naming hand.toml's key and the order."""
    reasons = []
    for spec, fit, paths in zip(session.fingers, fits, paths_w):
        declared = own_ratio(fit, paths, noise)
        if declared is None or not RATIO_SUSPECT < declared <= RATIO_FAILED:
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
            if ratio is not None and (best is None or ratio < best[0]):
                best = (ratio, labels)
        if best is not None and best[0] <= RATIO_SUSPECT and best[0] <= ORDER_GAIN * declared:
            shown = ", ".join(f"'{label}'" for label in best[1])
            declared_labels = ", ".join(f"'{label}'" for label in spec.markers)
            reasons.append(f"finger '{spec.name}': its markers fit {best[0]:.2f} times the marker noise in the order "
                           f"{shown} against {declared:.2f} times in the declared order {declared_labels}: are labels "
                           f"exchanged within the finger in {session.path.name} (fingers.{spec.name}.markers, from the "
                           "knuckle out)?")
    return reasons
