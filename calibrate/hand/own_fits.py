"""A hand session's labels judged on each finger's own fit, before the fit of the whole hand.

Markers of two fingers swapped in hand.toml (index m2 on the middle finger, middle m2 on the index) made the fit
of the whole hand iterate 20 s, at the cost of three times a good session, for a verdict that was always
`failed`. Each finger's own fit in the dorsum frame (seconds) already shows it: its markers leave several times
what the marker noise allows, where every good session, simulated or real, leaves 1.1-1.5 times (noise 0.3-3 mm,
occlusions, marker slips, abduction, dorsum gaps). A finger beyond :data:`~.verdict.RATIO_FAILED`, the verdict's
own limit on the same ratio, fails the calibration by name and the long fit is not run. It is not refused: the
same figure comes from a marker that moved on its phalanx mid-session (a 5 mm slip with 20 deg of abduction leaves
13 times the noise), a fault of the capture, not of the declaration, whose outputs and report show where.
"""

from __future__ import annotations

import numpy as np

from .verdict import RATIO_FAILED, finger_ratio


def own_fit_failures(session, fits, paths_w, noise: float) -> list[str]:
    """Failing reasons, one per finger whose own fit (``fits``, one :class:`~.finger.FingerFit` per finger of
    ``session``, over ``paths_w`` (F, 3, 3) in the dorsum frame, m) leaves more than :data:`RATIO_FAILED` times the
    marker ``noise`` (m), naming hand.toml's key; empty when every finger's markers fit their finger."""
    reasons = []
    for spec, fit, paths in zip(session.fingers, fits, paths_w):
        seen = np.isfinite(paths).all(axis=2) & fit.used[:, None]
        ratio = finger_ratio(fit.rms, int(seen.sum()), int(fit.used.sum()), noise)
        if ratio is not None and ratio > RATIO_FAILED:
            labels = ", ".join(f"'{label}'" for label in spec.markers)
            reasons.append(f"finger '{spec.name}': its own fit leaves {fit.rms * 1e3:.2f} mm RMS, {ratio:.1f} times what "
                           f"the marker noise ({noise * 1e3:.2f} mm) allows (at most {RATIO_FAILED:g}): are two fingers' "
                           f"labels swapped in {session.path.name} (fingers.{spec.name}.markers: {labels}, from the "
                           "knuckle out), or did a marker move on its phalanx? The fit of the whole hand was not run")
    return reasons
