"""Every reason of the hand verdict at both sides of its named threshold (issue 26).

One finger's figures at a time: its implied-over-consecutive-sample noise ratio (``RATIO_SUSPECT``,
``RATIO_FAILED``) and its phalanx lengths against the adult (``PLAUSIBLE``) and the possible (``POSSIBLE``)
ranges, the a3/a4 ridge (``LENGTH_INTERVAL``); the dorsum depths are in tests/hand/test_hand_faults.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.hand.verdict import (LENGTH_INTERVAL, PLAUSIBLE, POSSIBLE, RATIO_FAILED, RATIO_SUSPECT, finger_ratio,
                                    judge_hand)

NOISE, SAMPLES, FRAMES = 0.3e-3, 3000, 500
LENGTHS = np.array([0.045, 0.025, 0.02])


def _rms(ratio):
    """The residual RMS that gives this ratio for SAMPLES samples in FRAMES frames of four angles."""
    return ratio * NOISE / math.sqrt(SAMPLES / (3 * SAMPLES - 4 * FRAMES))


def _judge(ratio=1.0, lengths=LENGTHS):
    return judge_hand([("index", _rms(ratio), SAMPLES, FRAMES, np.asarray(lengths))], NOISE)


def test_the_ratio_counts_four_angles_per_frame():
    assert finger_ratio(_rms(1.7), SAMPLES, FRAMES, NOISE) == pytest.approx(1.7, rel=1e-12)
    assert finger_ratio(1e-3, 10, 10, NOISE) is None                    # no degrees of freedom left


def test_the_noise_ratio_is_suspect_then_failed_just_beyond_its_limits():
    assert _judge(0.98 * RATIO_SUSPECT).status == "ok"
    suspect = _judge(1.02 * RATIO_SUSPECT)
    assert suspect.status == "suspect"
    assert suspect.reasons == (f"finger 'index': its markers leave {_rms(1.02 * RATIO_SUSPECT) * 1e3:.2f} mm RMS, "
                               f"{1.02 * RATIO_SUSPECT:.1f} times what the marker noise (0.30 mm) allows",)
    assert _judge(0.98 * RATIO_FAILED).status == "suspect"
    failed = _judge(1.02 * RATIO_FAILED)
    assert failed.status == "failed" and "are m1, m2, m3 in order from the knuckle" in failed.reasons[0]
    # whatever the constants: twice the noise is suspect, five times failed
    assert _judge(2.0).status == "suspect" and _judge(5.0).status == "failed"


@pytest.mark.parametrize("k", [0, 1, 2])
def test_a_phalanx_outside_the_adult_range_is_suspect_and_outside_the_possible_failed(k):
    def with_length(length):
        lengths = LENGTHS.copy()
        lengths[k] = length
        return _judge(lengths=lengths)

    for inside in (1.02 * PLAUSIBLE[0], 0.98 * PLAUSIBLE[1]):
        assert with_length(inside).status == "ok"
    for outside in (0.98 * PLAUSIBLE[0], 1.02 * PLAUSIBLE[1]):
        verdict = with_length(outside)
        assert verdict.status == "suspect"
        assert verdict.reasons == (f"finger 'index': a{k + 2} = {outside * 1e3:.1f} mm is outside the range of adult "
                                   "phalanges (8-75 mm)",)
    for impossible in (0.98 * POSSIBLE[0], 1.02 * POSSIBLE[1]):
        verdict = with_length(impossible)
        assert verdict.status == "failed" and f"a{k + 2} = {impossible * 1e3:.1f} mm cannot be a phalanx" in verdict.reasons[0]
    assert with_length(1.02 * POSSIBLE[0]).status == "suspect"
    # whatever the constants: a 6 mm or a 100 mm phalanx is no adult's, a 3 mm or a 20 cm one no phalanx at all
    assert with_length(0.006).status == with_length(0.1).status == "suspect"
    assert with_length(0.003).status == with_length(0.2).status == "failed"


def test_extra_reasons_are_suspect_and_failed_ones_fail():
    assert _judge().status == "ok"
    assert judge_hand([], NOISE, extra=["a glove channel saturates"]).reasons == ("a glove channel saturates",)
    assert judge_hand([], NOISE, failed=["the dorsum slipped"]).status == "failed"


@pytest.mark.parametrize("which", [0, 1])
def test_a_finger_whose_a3_or_a4_the_session_leaves_loose_is_suspect_naming_it(which):
    """A 95 % interval of a3 or a4 just wider than LENGTH_INTERVAL either side is suspect, just narrower is not."""
    def ridge(std):
        stds = [0.1e-3, 0.1e-3]
        stds[which] = std
        return judge_hand([("little", _rms(1.0), SAMPLES, FRAMES, LENGTHS)], NOISE, ridges=[("little", *stds, -0.99)])

    assert ridge(0.98 * LENGTH_INTERVAL / 1.96).status == "ok"
    loose = ridge(1.02 * LENGTH_INTERVAL / 1.96)
    shown = [f"{s * 1e3:.2f}" for s in ([1.02 * LENGTH_INTERVAL / 1.96, 0.1e-3] if which == 0 else [0.1e-3, 1.02 * LENGTH_INTERVAL / 1.96])]
    assert loose.status == "suspect"
    assert loose.reasons == (f"finger 'little': a3 and a4 are told apart only to ± {shown[0]} and ± {shown[1]} mm (one "
                             "standard deviation, correlation -0.99): the session leaves them loose (joints that flex in "
                             "step do); a longer session, or one that flexes them out of step, separates them",)
    # whatever the constant: a3 known to +-0.1 mm is determined, to +-2 mm it is not
    assert ridge(0.1e-3).status == "ok" and ridge(2e-3).status == "suspect"
