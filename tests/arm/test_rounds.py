"""The refinement's rounds (issue 27, item 2): its assumption tests run on the final outlier set, and a budget
that runs out first is a verdict reason, never silent.

A TCP marker knocked 3 mm in the middle of a sweep makes the outlier set creep for 8-16 rounds before the
knocked-marker test can run; the old loop stopped at 8 and skipped the tests without a word.
"""

from __future__ import annotations

import numpy as np
import pytest
from support import knocked_mid_sweep, simulated

import calibrate.arm.refine as refine
from calibrate.arm.pipeline import calibrate_arm
from calibrate.arm.verdict import untested_notes


@pytest.fixture(scope="module")
def knocked(tmp_path_factory):
    sim, session = simulated(tmp_path_factory.mktemp("knock"), "ur5", seed=2, noise=0.5e-3, frames=300)
    return session, knocked_mid_sweep(sim, "TCP", 3, np.array([3e-3, 0.0, 0.0]))


def test_a_creeping_outlier_set_is_still_tested_and_the_knock_named(knocked):
    session, sim = knocked
    calibration = calibrate_arm(session, captures=sim.captures)
    assert calibration.refinement.tested and calibration.refinement.rounds > 8      # the old budget fell short
    assert calibration.verdict.status == "suspect"
    assert any("marker 'TCP' moved" in reason for reason in calibration.verdict.reasons), calibration.verdict.reasons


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
