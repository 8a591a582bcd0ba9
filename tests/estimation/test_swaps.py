"""Label swaps found from continuity alone (calibrate.estimation.swaps), with markers missing at the events."""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.estimation.swaps import Swap, find_swaps

NOISE = 0.3e-3


def _paths(rng, frames=400):
    """A marker turning on a 0.2 m circle (about 1 mm per frame) and one standing 0.3 m away, with noise."""
    angle = np.linspace(0.0, 2.0, frames)
    moving = np.c_[0.2 * np.cos(angle), 0.2 * np.sin(angle), np.zeros(frames)]
    still = np.tile([0.5, 0.0, 0.1], (frames, 1))
    return np.stack([moving, still], axis=1) + rng.normal(0.0, NOISE, (frames, 2, 3))


def _swapped(positions, first, last):
    out = positions.copy()
    out[first:last + 1] = out[first:last + 1, ::-1]
    return out


@pytest.mark.parametrize("gaps", [
    (),                                            # both seen at both events
    ((0, 150, 160), (1, 160, 200)),                # the real-capture case: one occluded across the end, the other just after
    ((1, 95, 100),),                               # one missing at the start event
    ((0, 158, 230), (1, 161, 170)),                # both missing around the end, a long gap
])
def test_a_swap_is_found_whole_when_markers_are_missing_at_its_events(gaps):
    rng = np.random.default_rng(0)
    positions = _swapped(_paths(rng), 100, 159)
    for marker, first, stop in gaps:
        positions[first:stop, marker] = np.nan
    assert find_swaps(positions, NOISE) == [Swap(0, 1, 100, 159)]


def test_occlusions_and_spikes_alone_are_no_swap():
    """Gaps of both markers (a moving marker reappears where its motion took it) and a spike: no event."""
    rng = np.random.default_rng(1)
    positions = _paths(rng)
    positions[120:180, 0] = np.nan
    positions[150:175, 1] = np.nan
    positions[300, 0] += [0.05, 0.0, 0.0]
    assert find_swaps(positions, NOISE) == []


@pytest.mark.parametrize("gap", [5, 10, 30])
def test_a_swap_ending_while_one_marker_is_occluded_is_closed_by_the_hand_over(gap):
    """Marker 1 occluded from frame 158 for ``gap`` frames: the exchange back at 160 shows only marker 0 jumping to
    where marker 1 was last seen; before, the swap was taken to run to the end of the capture."""
    positions = _swapped(_paths(np.random.default_rng(2)), 100, 159)
    positions[158:158 + gap, 1] = np.nan
    assert find_swaps(positions, NOISE) == [Swap(0, 1, 100, 159)]


def test_an_exchange_never_seen_back_is_reported_open_and_not_repaired():
    from calibrate.estimation.swaps import repair_swaps

    positions = _swapped(_paths(np.random.default_rng(3)), 300, 399)
    swaps = find_swaps(positions, NOISE)
    assert swaps == [Swap(0, 1, 300, 399, closed=False)]
    repaired, _ = repair_swaps(positions, NOISE)
    assert np.array_equal(repaired, positions, equal_nan=True)


def test_a_swap_is_exchanged_back_before_spikes_are_judged():
    """Cleaning (calibrate.estimation.cleaning.clean): a spike recorded under the swapped label belongs to the other
    marker; judged on the paths as recorded, the spike would stay in that marker's path and a good sample of the
    first marker would be left out in its place."""
    from calibrate.estimation.cleaning import clean

    positions = _swapped(_paths(np.random.default_rng(4)), 100, 159)
    positions[130, 0] += [0.05, 0.0, 0.0]          # recorded as 'm', physically the still marker 's' (swapped)
    positions[300, 0] += [0.05, 0.0, 0.0]          # after the swap: 'm' itself
    repaired, note = clean(positions, ("m", "s"))
    assert note.swaps == (("m", "s", 100, 159),)
    assert {label: frames.tolist() for label, frames in sorted(note.spikes.items())} == {"m": [300], "s": [130]}
    left_out = ~np.isfinite(repaired).all(axis=2)
    assert np.flatnonzero(left_out[:, 0]).tolist() == [300] and np.flatnonzero(left_out[:, 1]).tolist() == [130]
