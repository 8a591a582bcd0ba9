"""track_status at fixed physical cases (issue 26, review 3): the predicted-frame count and the NIS band's low side.

The documents are built by hand (the fields track_status reads), so each case's truth is counted here, not taken
from the tracker: a predicted range [a, b] is b - a + 1 frames; a NIS far below 1 means 2-std bands far too wide.
"""

from __future__ import annotations

from calibrate.observe.track_outputs import track_status

FRAMES = 100


def _document(*, predicted=(), nis=1.0, limited=0):
    finger = {"angles": {"values": [[0.1, 0.2, 0.3, 0.4]] * FRAMES},
              "innovations": {"markers": {"nis": nis}, "glove": {"nis": None}},
              "glove": {"voltages_out_of_range": 0}, "limited_frames": limited}
    return {"time": {"values": [k / 60 for k in range(FRAMES)]}, "fingers": ["index"], "index": finger,
            "dorsum": {"predicted": [list(r) for r in predicted]}, "warnings": []}


def test_a_clean_document_is_ok():
    assert track_status(_document()) == ("ok", [])


def test_predicted_ranges_count_both_ends():
    """[0, 5] and [40, 40] are 7 of 100 frames (7 %, above the 5 % suspect limit): the message says 7."""
    status, reasons = track_status(_document(predicted=[(0, 5), (40, 40)]))
    assert status == "suspect"
    assert any("predicted" in r and "in 7 of 100 frames" in r for r in reasons), reasons


def test_six_single_frame_gaps_are_six_predicted_frames():
    """Six one-frame gaps: 6 % of the frames predicted, suspect (counted exclusive of the end they would be 0)."""
    status, reasons = track_status(_document(predicted=[(k, k) for k in (3, 20, 37, 54, 71, 88)]))
    assert status == "suspect" and any("in 6 of 100 frames" in r for r in reasons), reasons


def test_bands_far_too_wide_are_suspect_and_said_so():
    """A NIS of 0.1 (innovations a third of what the filter expects): the 2-std bands are too wide."""
    status, reasons = track_status(_document(nis=0.1))
    assert status == "suspect" and len(reasons) == 1
    assert "NIS 0.10" in reasons[0] and "too wide" in reasons[0]


def test_bands_too_narrow_are_named_as_such():
    status, reasons = track_status(_document(nis=3.0))
    assert status == "suspect" and "too narrow" in reasons[0]


def test_a_finger_held_at_a_joint_limit_in_more_than_5_percent_of_the_frames_is_suspect():
    """6 of 100 frames at a limit (6 %): suspect, naming the finger and the count; 5 of 100 (the limit itself): ok."""
    status, reasons = track_status(_document(limited=6))
    assert status == "suspect" and reasons == ["finger 'index': held at a joint limit in 6 of 100 frames"]
    assert track_status(_document(limited=5)) == ("ok", [])
