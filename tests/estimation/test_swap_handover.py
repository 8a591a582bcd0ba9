"""A swap whose exchange back happens while one marker is occluded for good is closed there and repaired
(issue 26, mutant r6-swaps-no-handover).

Two markers of one link turn on circles; the capture exchanges their labels at frame 50 and exchanges them back
at frame 140, the frame marker b is hidden from, to the end of the capture. Only the hand-over shows the exchange
back (a jumps to where b was last seen, b is missing): without it the swap is open to the end, left unrepaired,
and label a carries b's path for 90 frames. The paths and the exchange are written here; the truth is known.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.estimation.swaps import Swap, repair_swaps


def _paths(rng, frames: int = 200, noise: float = 1e-4):
    theta = np.linspace(0.0, math.radians(60.0), frames)
    truth = np.empty((frames, 2, 3))
    for m, (radius, height) in enumerate([(0.30, 0.05), (0.18, 0.12)]):
        truth[:, m] = np.stack([radius * np.cos(theta + m), radius * np.sin(theta + m), np.full(frames, height)], axis=1)
    observed = truth + noise * rng.standard_normal(truth.shape)
    observed[50:140] = observed[50:140, ::-1]      # labels exchanged ...
    observed[140:, 1] = np.nan                     # ... and back at frame 140, while b is hidden to the end
    return truth, observed, noise


def test_a_hand_over_to_an_occluded_marker_closes_and_repairs_the_swap():
    truth, observed, noise = _paths(np.random.default_rng(5))
    repaired, swaps = repair_swaps(observed, noise)
    assert swaps == [Swap(0, 1, 50, 139, closed=True)]
    seen = np.isfinite(repaired).all(axis=2)
    assert np.abs(repaired[seen] - truth[seen]).max() < 1e-3         # every sample on its own marker's path
