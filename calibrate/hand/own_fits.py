"""A hand session's labels checked on each finger's own fit, before the fit of the whole hand.

Markers of two fingers swapped in hand.toml (index m2 on the middle finger, middle m2 on the index) made the fit
of the whole hand iterate 20 s, at the cost of three times a good session, for a verdict that was always
`failed`. Each finger's own fit in the dorsum frame (seconds) already shows it: its markers leave several times
what the marker noise allows, where every good session, simulated or real, leaves 1.1-1.5 times (noise 0.3-3 mm,
occlusions, marker slips, abduction, dorsum gaps). A finger beyond :data:`~.verdict.RATIO_FAILED`, the verdict's
own limit on the same ratio, is refused as the input mistake it is, naming hand.toml's key.
"""

from __future__ import annotations

import numpy as np

from ..io.declaration import fail
from .verdict import RATIO_FAILED, finger_ratio


def check_own_fits(session, fits, paths_w, noise: float) -> None:
    """Refuse (a :class:`~calibrate.errors.SessionError` naming hand.toml and ``fingers.<name>.markers``) the first
    finger whose own fit (``fits``, one :class:`~.finger.FingerFit` per finger of ``session``, over ``paths_w``
    (F, 3, 3) in the dorsum frame, m) leaves more than :data:`RATIO_FAILED` times the marker ``noise`` (m)."""
    for spec, fit, paths in zip(session.fingers, fits, paths_w):
        seen = np.isfinite(paths).all(axis=2) & fit.used[:, None]
        ratio = finger_ratio(fit.rms, int(seen.sum()), int(fit.used.sum()), noise)
        if ratio is not None and ratio > RATIO_FAILED:
            labels = ", ".join(f"'{label}'" for label in spec.markers)
            raise fail(session.path, f"fingers.{spec.name}.markers",
                       f"the finger's own fit leaves {fit.rms * 1e3:.2f} mm RMS, {ratio:.1f} times what the marker "
                       f"noise ({noise * 1e3:.2f} mm) allows (at most {RATIO_FAILED:g}); expected {labels} to be this "
                       "finger's markers from the knuckle out: are two fingers' labels swapped?")
