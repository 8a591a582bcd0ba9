"""correct's status from its summary: every kind of frame passed through makes it suspect (issue 26, mutant
r6-correct-status-no-force). The summaries are written by hand, one reason at a time."""

from __future__ import annotations

import pytest

from calibrate.observe.correct_report import correct_status


def _summary(**counts):
    base = {"frames": 100, "judged": 100, "not_solved": 0, "no_object_pose": 0, "no_hand_pose": 0, "no_force": 0}
    return base | counts


def test_every_judged_frame_consistent_is_ok():
    assert correct_status(_summary()) == ("ok", [])


@pytest.mark.parametrize("key", ["no_force", "no_object_pose", "no_hand_pose"])
def test_frames_passed_through_for_any_missing_input_are_suspect_and_counted(key):
    status, reasons = correct_status(_summary(judged=97, **{key: 3}))
    assert status == "suspect"
    assert len(reasons) == 1 and reasons[0].startswith("3 frames passed through unchanged")
    shown = {"no_force": "3 without every force", "no_object_pose": "3 without an object pose",
             "no_hand_pose": "3 without a hand pose"}[key]
    assert shown in reasons[0]


def test_frames_left_inconsistent_are_suspect():
    status, reasons = correct_status(_summary(not_solved=2))
    assert status == "suspect" and reasons[0].startswith("2 inconsistent frames left as measured")


def test_no_judged_frame_is_not_judged():
    assert correct_status(_summary(judged=0, no_force=100))[0] == "not judged"
