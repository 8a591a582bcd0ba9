"""Every reason of the arm verdict at both sides of its named threshold (issue 26).

Each test builds the smallest input that gives the reason (one sweep's figures, or a table off the nominal by
one parameter), asserts the status and the wording a user reads, and a case just inside the threshold that
gives no reason. Cases placed relative to an imported threshold move with it when the threshold is changed, so
each reason also has cases at fixed physical values (markers wobbling 2 mm over 0.1 mm of noise, a 22 mm offset):
those are what fail when a threshold is loosened tenfold (bench/mutants.py).
The end check's limits are in tests/arm/test_ends.py, the structure reasons in tests/arm/test_compliance.py,
the scale reading in tests/arm/test_verdict.py, the freed extras in tests/arm/test_rounds.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from calibrate.arm.verdict import (CONSISTENCY_FAILED, CONSISTENCY_SUSPECT, FRAME_MOVED_MARKERS, GROSS_MODEL_RMS,
                                   MARKER_REJECTED_FAILED, NOISE_FAILED, NOISE_SUSPECT, PLAUSIBLE_ANGLE,
                                   PLAUSIBLE_LENGTH, REJECTED_SUSPECT, WORST_MARKER, WRONG_ANGLE, WRONG_LENGTH,
                                   SweepResiduals, frame_moves, judge, untested_notes)
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.dh import ParallelThresholds, dh_chain_rows, parameter_status

NOISE = 0.1e-3      # m per coordinate


@pytest.fixture(scope="module")
def melfa():
    chain = load_model("melfa_rv2a")
    rows, _ = dh_chain_rows(chain, chain.home)
    _, directions = chain.axis_lines(chain.home)
    return rows, parameter_status(rows, directions, ParallelThresholds())


def _sweep(**figures) -> SweepResiduals:
    """One sweep whose figures are those of pure noise unless given (m)."""
    base = dict(joint=2, file="joint2.c3d", samples=1000, rejected=0, noise=NOISE, sweep_fit_rms=math.sqrt(3) * NOISE,
                model_rms=math.sqrt(3) * NOISE, expected_rms=math.sqrt(3) * NOISE, worst_marker=None,
                worst_marker_rms=None, readings="ends", end_error=None, sweep_fit_sigma=NOISE, model_sigma=NOISE)
    base.update(figures)
    return SweepResiduals(**base)


def _judge(melfa, *sweeps, rows=None, **keywords):
    nominal, status = melfa
    return judge(sweeps or [_sweep()], rows=rows or nominal, nominal_rows=nominal, status=status, **keywords)


def test_pure_noise_and_the_nominal_table_give_no_reason(melfa):
    verdict = _judge(melfa)
    assert verdict.status == "ok" and verdict.reasons == ()


def test_the_consistency_is_suspect_just_above_its_limit_and_quiet_just_below(melfa):
    def consistent(ratio, rms=0.5e-3):
        return _judge(melfa, _sweep(model_sigma=ratio * NOISE, model_rms=rms, sweep_fit_rms=math.sqrt(3) * NOISE))

    inside = consistent(0.98 * CONSISTENCY_SUSPECT)
    assert inside.status == "ok", inside.reasons
    outside = consistent(1.02 * CONSISTENCY_SUSPECT)
    assert outside.status == "suspect" and len(outside.reasons) == 1
    assert "sweep of joint 2 (joint2.c3d): the calibrated model leaves 0.500 mm RMS" in outside.reasons[0]
    assert f"(noise ratio {(1.02 * CONSISTENCY_SUSPECT * NOISE) / NOISE:.2f})" in outside.reasons[0]
    # the failed limit: millimetres beyond it are another robot, sub-millimetres a structure the model lacks
    gross = consistent(1.02 * CONSISTENCY_FAILED, rms=1.02 * GROSS_MODEL_RMS)
    assert gross.status == "failed" and "the sweeps do not describe one robot" in gross.reasons[0]
    assert consistent(1.02 * CONSISTENCY_FAILED, rms=0.98 * GROSS_MODEL_RMS).status == "suspect"
    below = consistent(0.98 * CONSISTENCY_FAILED, rms=1.02 * GROSS_MODEL_RMS)
    assert below.status == "suspect" and "describe one robot" not in below.reasons[0]
    # what a user sees, whatever the constants: a model twice the sweep fit's noise is suspect; a tracker CPA with
    # home mistyped by 1 deg (the model 5 mm RMS off, ten times its sweep fit's noise) is another session
    assert consistent(2.0).status == "suspect"
    assert "the sweeps do not describe one robot" in consistent(10.0, rms=5e-3).reasons[0]


def test_the_worst_marker_is_named_only_beyond_its_share(melfa):
    def worst(share):
        return _judge(melfa, _sweep(model_sigma=2 * NOISE, model_rms=0.4e-3, worst_marker="m3",
                                    worst_marker_rms=share * 0.4e-3)).reasons[0]

    assert "worst marker 'm3'" in worst(1.02 * WORST_MARKER)
    assert "worst marker" not in worst(0.98 * WORST_MARKER)


def test_the_rigid_rotation_noise_ratio_at_both_of_its_limits(melfa):
    def ratio(value):
        sigma = value * NOISE
        return _judge(melfa, _sweep(sweep_fit_sigma=sigma, sweep_fit_rms=math.sqrt(3) * sigma, model_sigma=sigma,
                                    model_rms=math.sqrt(3) * sigma))

    assert ratio(0.98 * NOISE_SUSPECT).status == "ok"
    suspect = ratio(1.02 * NOISE_SUSPECT)
    assert suspect.status == "suspect" and len(suspect.reasons) == 1
    assert f"its own rigid-rotation fit implies {1.02 * NOISE_SUSPECT * NOISE * 1e3:.3f} mm of noise" in suspect.reasons[0]
    assert f"(ratio {1.02 * NOISE_SUSPECT:.2f})" in suspect.reasons[0]
    assert ratio(0.98 * NOISE_FAILED).status == "suspect"
    failed = ratio(1.02 * NOISE_FAILED)
    assert failed.status == "failed" and "the markers do not turn rigidly about one axis" in failed.reasons[0]
    # whatever the constants: markers wobbling 0.5 mm on their links over 0.1 mm of noise are suspect, 2 mm failed
    assert ratio(5.0).status == "suspect" and ratio(20.0).status == "failed"


def test_samples_left_out_beyond_their_share_are_suspect(melfa):
    def left_out(share):
        rejected = round(share * 10000)
        return _judge(melfa, _sweep(samples=10000 - rejected, rejected=rejected))

    assert left_out(0.98 * REJECTED_SUSPECT).status == "ok"
    verdict = left_out(1.02 * REJECTED_SUSPECT)
    assert verdict.status == "suspect"
    assert verdict.reasons == (f"sweep of joint 2 (joint2.c3d): {round(1.02 * REJECTED_SUSPECT * 10000)} of 10000 "
                               f"samples ({100 * 1.02 * REJECTED_SUSPECT:.1f}%) left out as spikes or outliers",)


def test_a_marker_mostly_left_out_fails_naming_it_and_half_of_it_does_not(melfa):
    def marker(share):
        return _judge(melfa, marker_rejections=[("sweep of joint 3", "u2", round(share * 400), 400)])

    assert marker(0.98 * MARKER_REJECTED_FAILED).status == "ok"
    verdict = marker(1.02 * MARKER_REJECTED_FAILED)
    assert verdict.status == "failed"
    assert verdict.reasons[0].startswith(f"sweep of joint 3: {round(1.02 * MARKER_REJECTED_FAILED * 400)} of the 400 "
                                         "samples of marker 'u2' contradict the calibrated model")


def test_a_sweep_the_model_explains_nothing_of_fails(melfa):
    verdict = _judge(melfa, _sweep(samples=0, model_rms=float("nan"), model_sigma=None))
    assert verdict.status == "failed"
    assert verdict.reasons == ("sweep of joint 2 (joint2.c3d): the calibrated model explains none of its samples",)


@pytest.mark.parametrize("key,plausible,wrong", [("a", PLAUSIBLE_LENGTH, WRONG_LENGTH),
                                                 ("alpha", PLAUSIBLE_ANGLE, WRONG_ANGLE)])
def test_a_parameter_off_the_nominal_is_suspect_then_failed_at_its_limits(melfa, key, plausible, wrong):
    nominal, status = melfa
    j = next(j for j, s in enumerate(status) if s.get(key, "identified") == "identified")

    def off(delta):
        rows = list(nominal)
        rows[j] = replace(rows[j], **{key: getattr(rows[j], key) + delta})
        return _judge(melfa, rows=rows)

    assert off(0.98 * plausible).status == "ok"
    suspect = off(1.02 * plausible)
    assert suspect.status == "suspect" and len(suspect.reasons) == 1
    shown = f"{math.degrees(1.02 * plausible):+.2f} deg" if key == "alpha" else f"{1.02 * plausible * 1e3:+.1f} mm"
    assert suspect.reasons[0] == (f"row {j + 1} ({nominal[j].name}): {key} differs from the nominal by {shown}, far "
                                  "beyond assembly tolerances")
    assert off(-0.98 * wrong).status == "suspect"
    failed = off(-1.02 * wrong)
    assert failed.status == "failed" and "another robot, a wrong joint sense" in failed.reasons[0]


def test_a_coupled_joints_theta_off_the_nominal_fails_naming_the_coupling(melfa):
    nominal, status = melfa
    j = next(j for j, s in enumerate(status) if s.get("theta", "identified") == "identified")

    def off(delta):
        rows = list(nominal)
        rows[j] = replace(rows[j], theta=rows[j].theta + delta)
        return _judge(melfa, rows=rows, coupled=(j,))

    assert off(0.98 * PLAUSIBLE_ANGLE).status == "ok"
    verdict = off(1.02 * PLAUSIBLE_ANGLE)
    assert verdict.status == "failed" and "a coupling composes joint" in verdict.reasons[0]
    assert "declare [coupling] with the identity matrix" in verdict.reasons[0]


def test_the_end_reading_is_judged_through_the_verdict(melfa):
    """The end check's limits are tests/arm/test_ends.py's; here that the verdict passes a sweep's end error on."""
    from calibrate.arm.ends import FAILED_ANGLE

    verdict = _judge(melfa, _sweep(end_error=1.02 * FAILED_ANGLE, end_std=math.radians(0.001)))
    assert verdict.status == "failed" and "contradict the motion" in verdict.reasons[0]
    assert _judge(melfa, _sweep(end_error=math.radians(0.001), end_std=math.radians(0.001))).status == "ok"


def test_the_failed_reasons_come_first_and_the_notes_are_kept(melfa):
    verdict = _judge(melfa, _sweep(samples=9000, rejected=1000), failed_notes=["the capture frame moved"],
                     extras_notes=["joint 2 sat off home"], sense_notes=["joint 4 turns the other way"])
    assert verdict.status == "failed"
    assert verdict.reasons[0] == "the capture frame moved" and "left out as spikes" in verdict.reasons[1]
    assert verdict.reasons[-2:] == ("joint 2 sat off home", "joint 4 turns the other way")


class _Refinement:
    def __init__(self, shifts, tested=True, rounds=3):
        self.shifts, self.tested, self.rounds = shifts, tested, rounds


def test_markers_shifted_together_on_two_links_are_a_moved_frame_and_fewer_are_not():
    groups = ["sweep of joint 1", "sweep of joint 2", "sweep of joint 3"]
    links = {"a": 1, "b": 1, "c": 2, "d": 2}
    together = {(label, 2): (None, None) for label in "abcd"[:FRAME_MOVED_MARKERS]}
    notes = frame_moves(_Refinement(together), groups, links)
    assert len(notes) == 1 and notes[0].startswith(f"{FRAME_MOVED_MARKERS} markers on 2 links moved together between "
                                                   "the sweep of joint 2 and the sweep of joint 3")
    fewer = {(label, 2): (None, None) for label in "abcd"[:FRAME_MOVED_MARKERS - 1]}
    assert frame_moves(_Refinement(fewer), groups, links) == []
    one_link = {(label, 2): (None, None) for label in "ab"} | {("e", 2): (None, None)}
    assert frame_moves(_Refinement(one_link), groups, {"a": 1, "b": 1, "e": 1}) == []


def test_an_exhausted_refinement_is_a_reason_and_a_tested_one_is_not():
    assert untested_notes(_Refinement({}, tested=True)) == []
    notes = untested_notes(_Refinement({}, tested=False, rounds=7))
    assert len(notes) == 1 and notes[0].startswith("the session-wide refinement stopped after 7 rounds")
