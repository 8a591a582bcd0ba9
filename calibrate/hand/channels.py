"""Which glove channel follows which joint: two channels of one finger declared for each other's joints.

In a flexion session the joints of a finger flex together, so a sensor exchanged with its
neighbour still correlates with the joint it is declared for, and its curve fits with a loop that
looks like hysteresis: the calibration then holds the wrong curve for both joints. Each channel is
scored against each joint of its finger by the RMS residual of a cubic in its (standardised)
voltage fitted to that joint's angles (from the markers); the declared assignment is compared
with the best permutation over the joints that have a sensor. When they differ and, over the
channels the permutation moves, the declared residuals' sum of squares is more than
:data:`EXCHANGE_RATIO` times the permutation's, the channels look exchanged.
"""

from __future__ import annotations

import math
from itertools import permutations

import numpy as np

#: declared over best-permutation sum of squared residuals beyond which channels look exchanged
EXCHANGE_RATIO = 4.0
#: frames with both a voltage and an angle needed to score a channel against a joint
MIN_FRAMES = 20


def _residual_rms(voltages: np.ndarray, angles: np.ndarray) -> float:
    ok = np.isfinite(voltages) & np.isfinite(angles)
    if ok.sum() < MIN_FRAMES:
        return math.nan
    v = voltages[ok]
    spread = v.std()
    if not spread > 0:
        return math.nan
    design = np.vander((v - v.mean()) / spread, 4)
    residual = angles[ok] - design @ np.linalg.lstsq(design, angles[ok], rcond=None)[0]
    return float(np.sqrt(np.mean(residual ** 2)))


def exchanged_channels(finger: str, sensors, volts: dict, angles: np.ndarray) -> list[str]:
    """Reasons (failed) for channels of ``finger`` that follow another of its joints far better than their own.

    Parameters
    ----------
    sensors : sequence of str or None
        The channel of joints 2, 3, 4 (None: no sensor).
    volts : dict
        Joint index 0..2 -> the channel's voltage per frame.
    angles : ndarray, shape (F, 4)
        The finger's angles per frame (rad, NaN where unknown), from its markers.
    """
    joints = [j for j, channel in enumerate(sensors) if channel is not None]
    if len(joints) < 2:
        return []
    rms = {(c, j): _residual_rms(volts[c], angles[:, j + 1]) for c in joints for j in joints}
    if not all(math.isfinite(value) for value in rms.values()):
        return []
    cost = lambda order: sum(rms[(c, j)] ** 2 for c, j in zip(joints, order))  # noqa: E731
    best = min(permutations(joints), key=cost)
    moved = [(c, j) for c, j in zip(joints, best) if c != j]
    if not moved:
        return []
    declared = sum(rms[(c, c)] ** 2 for c, _ in moved)
    alternative = sum(rms[(c, j)] ** 2 for c, j in moved)
    if declared <= EXCHANGE_RATIO * alternative:
        return []
    parts = [f"'{sensors[c]}' follows joint {j + 2} ({math.degrees(rms[(c, j)]):.1f} deg RMS) better than its declared "
             f"joint {c + 2} ({math.degrees(rms[(c, c)]):.1f} deg)" for c, j in moved]
    return [f"finger '{finger}': the glove channels look exchanged: " + "; ".join(parts) +
            ": give each joint its own channel in hand.toml's sensors"]
