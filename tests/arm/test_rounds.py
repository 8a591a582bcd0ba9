"""The refinement's rounds (issue 27, item 2): its assumption tests run on the final outlier set, and a budget
that runs out first is a verdict reason, never silent.

A TCP marker knocked 3 mm in the middle of a sweep makes the outlier set creep for 8-16 rounds before the
knocked-marker test can run; the old loop stopped at 8 and skipped the tests without a word.
"""

from __future__ import annotations

import numpy as np
import pytest
from support import knocked_mid_sweep, simulated, tcp_rms

import calibrate.arm.refine as refine
from calibrate.arm.pipeline import calibrate_arm
from calibrate.arm.verdict import untested_notes


@pytest.fixture(scope="module")
def knocked(tmp_path_factory):
    sim, session = simulated(tmp_path_factory.mktemp("knock"), "ur5", seed=2, noise=0.5e-3, frames=300)
    return session, knocked_mid_sweep(sim, "TCP", 3, np.array([3e-3, 0.0, 0.0]))


def test_a_creeping_outlier_set_is_still_tested_and_the_knock_named(knocked, monkeypatch):
    session, sim = knocked
    monkeypatch.setattr(refine, "MAX_SPLITS", 0)          # the rounds alone, without the split at the knock
    calibration = calibrate_arm(session, captures=sim.captures)
    assert calibration.refinement.tested and calibration.refinement.rounds > 8      # the old budget fell short
    assert calibration.verdict.status == "suspect"
    assert any("marker 'TCP' moved" in reason for reason in calibration.verdict.reasons), calibration.verdict.reasons


def test_a_marker_knocked_mid_sweep_is_split_there_and_corrected(knocked, tmp_path):
    """The two shifts a mid-sweep knock leaves (at its sweep and the next) become one, at the frame of the knock
    (arm/knocks.py): measured 1.0-1.4 times clean on the UR5 and KR6, 1.5-3.8 on the Panda."""
    session, sim = knocked
    clean_sim, clean_session = simulated(tmp_path, "ur5", seed=2, noise=0.5e-3, frames=300)
    clean = calibrate_arm(clean_session, captures=clean_sim.captures)
    calibration = calibrate_arm(session, captures=sim.captures)
    (shift,) = calibration.refinement.shifts.items()
    (label, first), (value, std) = shift
    assert label == "TCP" and calibration.refinement.frames.group_names[first] == "sweep of joint 4 (joint4.c3d) from frame 150"
    assert np.abs(value - [3e-3, 0.0, 0.0]).max() < 5 * std.max() + 1e-5
    assert calibration.refinement_group_joint(first) == 4
    assert any("moved 2.9" in r or "moved 3.0" in r for r in calibration.verdict.reasons)
    assert tcp_rms(sim, calibration) < 1.5 * tcp_rms(clean_sim, clean)


def test_a_budget_that_runs_out_is_a_reason(knocked, monkeypatch):
    session, sim = knocked
    monkeypatch.setattr(refine, "MAX_ROUNDS", 2)
    calibration = calibrate_arm(session, captures=sim.captures)
    assert not calibration.refinement.tested and calibration.refinement.rounds == 2
    assert calibration.verdict.status == "suspect"
    assert any("stopped after 2 rounds" in reason and "were not tested" in reason
               for reason in calibration.verdict.reasons)


def test_the_untested_note_follows_the_flag():
    class Stub:
        tested, rounds = True, 3
    assert untested_notes(None) == [] and untested_notes(Stub()) == []
    Stub.tested = False
    (note,) = untested_notes(Stub())
    assert note.startswith("the session-wide refinement stopped after 3 rounds")


def test_the_change_point_of_a_knock_is_exact_without_noise_and_absent_without_one():
    from calibrate.arm.knocks import change_point, extras_after_split, split_group
    from calibrate.arm.model import Extras, FrameSet

    T = 120
    angles = np.linspace(0.0, 2.0, T)
    rotations = np.stack([np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]) for a in angles])
    before, after = np.array([1e-3, 0.0, 0.0]), np.array([0.0, 2e-3, 0.0])     # the compromise's two shifts
    residual = np.where(np.arange(T)[:, None] < 70, -np.einsum("tij,j->ti", rotations, before),
                        -np.einsum("tij,j->ti", rotations, after))
    at, gain = change_point(residual, rotations, before, after, np.ones(T, bool))
    assert at == 70 and gain == pytest.approx((residual ** 2).sum(), rel=1e-12)
    none, _ = change_point(residual[:15], rotations[:15], before, after, np.ones(15, bool))
    assert none == -1                                                               # too short to split
    frames = FrameSet(observations=np.zeros((30, 1, 3)), configurations=np.zeros((30, 1)), moving=np.zeros(30, int),
                      pinned=np.zeros(30, bool), groups=np.repeat([0, 1, 2], 10), group_names=("a", "b", "c"))
    split = split_group(frames, 1, 4)
    assert split.groups.tolist() == [0] * 10 + [1] * 4 + [2] * 6 + [3] * 10
    assert split.group_names == ("a", "b up to frame 3", "b from frame 4", "c")
    renumbered = extras_after_split(Extras(offsets=((2, 0),), shifts=((0, 1), (0, 2), (3, 2))), 0, 1)
    assert renumbered == Extras(offsets=(), shifts=((0, 2), (3, 3)))


def test_an_extra_the_final_fit_puts_at_zero_is_no_reason():
    """The Sawyer log freed nine offsets over 25 rounds; four ended within 3 sigma of 0 (0.004 +- 0.014 deg)."""
    from calibrate.arm.verdict import EXTRA_SIGNIFICANT, freed_extras_notes

    class Stub:
        rows = [type("Row", (), {"kind": "revolute"})()] * 3
        offsets = {(0, 1): (1.01 * EXTRA_SIGNIFICANT * 1e-4, 1e-4), (1, 2): (0.99 * EXTRA_SIGNIFICANT * 1e-4, 1e-4)}
        shifts = {("A", 1): (np.array([3.1e-4, 0.0, 0.0]), np.array([1e-4, 0.0, 0.0])),
                  ("B", 1): (np.array([2.9e-4, 0.0, 0.0]), np.array([1e-4, 0.0, 0.0]))}
    notes = freed_extras_notes(Stub(), {0: "sweep a", 1: "sweep b", 2: "sweep c"})
    assert len(notes) == 2
    assert notes[0].startswith("joint 2 sat") and "during the sweep a" in notes[0]
    assert notes[1].startswith("marker 'A' moved 0.31 mm")


def test_a_marker_knocked_in_the_first_sweep_is_located_with_one_shift(tmp_path):
    """No shift before the first sweep: the part before the knock gets a position of its own (review finding:
    20x clean, blamed on the change of sweep). Measured 1.3-2.8x clean on UR5, UR10, KR6, Panda (seeds 1-2)."""
    sim, session = simulated(tmp_path, "ur5", seed=1, noise=0.5e-3, frames=300)
    clean = calibrate_arm(session, captures=sim.captures)
    knocked = knocked_mid_sweep(sim, "TCP", 0, np.array([3e-3, 0.0, 0.0]))
    calibration = calibrate_arm(session, captures=knocked.captures)
    names = calibration.refinement.frames.group_names
    assert names[:2] == ("sweep of joint 1 (joint1.c3d) up to frame 149", "sweep of joint 1 (joint1.c3d) from frame 150")
    assert any("marker 'TCP' moved 2.9" in r or "marker 'TCP' moved 3.0" in r for r in calibration.verdict.reasons)
    assert tcp_rms(knocked, calibration) < 1.5 * tcp_rms(sim, clean)


def test_the_change_point_with_one_side_free_is_exact_without_noise():
    from calibrate.arm.knocks import change_point_free

    T = 100
    known = np.array([0.0, 2e-3, 0.0])
    offsets = np.where(np.arange(T)[:, None] < 40, np.array([1e-3, 0.0, 0.0]), known)
    at, gain = change_point_free(offsets, np.ones(T, bool), known, True)
    assert at == 40 and gain == pytest.approx((offsets ** 2).sum(), rel=1e-12)
    reverse = np.where(np.arange(T)[:, None] < 40, -known, np.array([0.0, 0.0, 1e-3]))
    at, gain = change_point_free(reverse, np.ones(T, bool), -known, False)
    assert at == 40 and gain == pytest.approx((reverse ** 2).sum(), rel=1e-12)


def test_an_outlier_set_has_settled_when_it_moves_by_one_percent_or_one_sample():
    from calibrate.arm.refine import SETTLED, settled

    found = np.zeros(100_000, bool)
    found[:1000] = True
    for moved, expected in ((int(SETTLED * 1000), True), (int(SETTLED * 1000) + 2, False)):
        judged = found.copy()
        judged[1000:1000 + moved] = True
        assert settled(judged, found) is expected, moved
    one = np.zeros(10, bool)
    flipped = one.copy()
    flipped[3] = True
    assert settled(flipped, one) and not settled(np.r_[True, True, np.zeros(8, bool)], one)
