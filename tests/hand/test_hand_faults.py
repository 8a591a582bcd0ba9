"""Real glove sessions' faults on a simulated hand with known truth: survived, or flagged with their names."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from support import hand_simulated

from calibrate.hand.pipeline import HandOptions, calibrate_hand

SHORT = dict(frames=600, cycles=3)


def _a_errors(sim, calibration):
    truth = {f.name: f.lengths for f in sim.hand.fingers}
    return np.array([fc.finger.lengths - truth[fc.spec.name] for fc in calibration.fingers])


def test_swapped_finger_markers_and_glove_hysteresis_are_found_and_cost_little():
    """m2 and m3 of the index exchanged for 40 frames, and 3 deg of hysteresis in every glove sensor: the
    swap is exchanged back and named, the joint fit models every sensor's band and names those it finds
    (about 3 deg), and a2-a4 stay within 2 times the clean session's error (without these checks:
    +500 mm and 5 mm; 1.5 times before issue 28, whose voltage-noise weights lean on the glove
    more: measured 0.54 against 0.28 mm, the band's still frames down-weighted, 0.70 without)."""
    clean_sim, session, kw = hand_simulated(seed=1, **SHORT)
    faulty_sim, _, faulty_kw = hand_simulated(seed=1, hysteresis=math.radians(3.0),
                                              marker_swaps=(("index", 1, 2, 300, 40),), **SHORT)
    clean = calibrate_hand(session, **kw)
    faulty = calibrate_hand(session, **faulty_kw)
    i2, i3 = faulty_sim.marker_labels["index"][1:]
    assert any(f"markers '{i2}' and '{i3}' had their labels exchanged in frames 301-340" in w for w in faulty.warnings)
    hysteretic = [w for w in faulty.warnings if "(hysteresis)" in w]
    assert len(hysteretic) >= 10 and all("deg higher extending than flexing" in w for w in hysteretic)
    bands = [band for fc in faulty.fingers for band in fc.hysteresis if band is not None]
    assert len(bands) == 15 and abs(np.median(bands) - math.radians(3.0)) < math.radians(0.5)
    assert faulty.verdict.status == "suspect"
    rms = lambda errors: float(np.sqrt(np.mean(errors ** 2)))  # noqa: E731
    assert rms(_a_errors(faulty_sim, faulty)) < 2.0 * rms(_a_errors(clean_sim, clean))
    assert not any("(hysteresis)" in w for w in clean.warnings)
    assert clean.verdict.status == "ok", clean.verdict.reasons


def test_finger_markers_in_the_wrong_order_fail_naming_the_finger():
    sim, session, kw = hand_simulated(seed=1, **SHORT)
    fingers = list(session.fingers)
    fingers[1] = replace(fingers[1], markers=fingers[1].markers[::-1])
    calibration = calibrate_hand(replace(session, fingers=tuple(fingers)), HandOptions(method="thesis"), **kw)
    assert calibration.verdict.status == "failed"
    assert any(reason.startswith(f"finger '{fingers[1].name}'") for reason in calibration.verdict.reasons)


def test_dorsum_labels_l_and_r_exchanged_fail_with_the_fingers_outside_the_hand():
    """l and r exchanged for the whole capture: the fit is as good and the angles the same, but every finger base
    comes out on the back of the hand's side of the dorsum plane (mirrored): failed, naming the labels; the clean
    session has every base inside the hand (both methods)."""
    sim, session, kw = hand_simulated(seed=1, **SHORT)
    l, r, _ = session.dorsum
    labels = list(sim.capture.labels)
    i, j = labels.index(l), labels.index(r)
    positions = sim.capture.positions.copy()
    positions[:, [i, j]] = positions[:, [j, i]]
    swapped = replace(sim.capture, positions=positions)
    for method in ("fused", "thesis"):
        clean = calibrate_hand(session, HandOptions(method=method), **kw)
        assert not any("back of the hand" in reason for reason in clean.verdict.reasons), (method, clean.verdict)
        assert all(fc.finger.base[2, 3] > 0.01 for fc in clean.fingers)
        bad = calibrate_hand(session, HandOptions(method=method), capture=swapped)
        assert bad.verdict.status == "failed", (method, bad.verdict)
        assert any("two of the dorsum labels l, r, u look exchanged, most often l and r" in reason
                   and "5 of the 5 fingers" in reason
                   for reason in bad.verdict.reasons)


def test_two_glove_channels_of_a_finger_exchanged_fail_naming_both():
    """V_I2 and V_I3 exchanged for the whole capture: each still correlates with its declared joint (the joints
    flex together) and looked like a hysteresis band (suspect); now failed naming both channels and the joints
    they follow. The clean session and one with 3 deg of hysteresis in every sensor are not flagged."""
    sim, session, kw = hand_simulated(seed=2, **SHORT)
    capture = sim.capture
    index = {a.name: k for k, a in enumerate(capture.analogs)}
    analogs = list(capture.analogs)
    i, j = index["V_I2"], index["V_I3"]
    analogs[i] = replace(analogs[i], samples=capture.analogs[j].samples)
    analogs[j] = replace(analogs[j], samples=capture.analogs[i].samples)
    bad = calibrate_hand(session, capture=replace(capture, analogs=tuple(analogs)))
    assert bad.verdict.status == "failed"
    reasons = [r for r in bad.verdict.reasons if "glove channels look exchanged" in r]
    assert len(reasons) == 1 and reasons[0].startswith("finger 'index'")
    assert "'V_I2' follows joint 3" in reasons[0] and "'V_I3' follows joint 2" in reasons[0]
    for options in ({}, {"hysteresis": math.radians(3.0)}):
        _, clean_session, clean_kw = hand_simulated(seed=2, **SHORT, **options)
        clean = calibrate_hand(clean_session, **clean_kw)
        assert not any("exchanged" in r for r in clean.verdict.reasons), (options, clean.verdict.reasons)


def test_a_dorsum_marker_that_slips_mid_capture_fails_naming_the_pair():
    """Dorsum marker u moved 5 mm on the hand (in the dorsum frame) at frame 301 of 600: a2-a4 came out up to 5 mm
    wrong with the verdict ok; now failed, naming the markers and the frame. The clean session is not flagged."""
    sim, session, kw = hand_simulated(seed=0, **SHORT)
    capture = sim.capture
    labels = list(capture.labels)
    positions = capture.positions.copy()
    u = labels.index(session.dorsum[2])
    positions[300:, u] += np.einsum("fij,j->fi", sim.dorsum_poses[300:, :3, :3], [0.004, -0.003, 0.0])
    bad = calibrate_hand(session, capture=replace(capture, positions=positions))
    assert bad.verdict.status == "failed"
    reasons = [r for r in bad.verdict.reasons if "moved on the hand" in r]
    assert len(reasons) == 1 and f"'{session.dorsum[2]}'" in reasons[0] and "at frame 301" in reasons[0], reasons
    clean = calibrate_hand(session, **kw)
    assert not any("moved on the hand" in r for r in clean.verdict.reasons)


def test_a_swap_that_ends_while_a_marker_is_occluded_is_swapped_back_over_its_frames():
    """m2 and m3 of the index exchanged in frames 301-400, m3 occluded in frames 399-408 (the exchange back unseen
    by m3): swapped back over exactly those frames, verdict ok; before, the labels were exchanged to the end."""
    sim, session, kw = hand_simulated(seed=3, frames=1200, cycles=5, marker_swaps=(("index", 1, 2, 300, 100),))
    positions = sim.capture.positions.copy()
    i2, i3 = sim.marker_labels["index"][1:]
    positions[398:408, list(sim.capture.labels).index(i3)] = np.nan
    calibration = calibrate_hand(session, capture=replace(sim.capture, positions=positions))
    assert any(f"markers '{i2}' and '{i3}' had their labels exchanged in frames 301-400" in w for w in calibration.warnings)
    assert calibration.verdict.status == "ok", calibration.verdict.reasons


def test_some_finger_bases_outside_the_hand_are_suspect_all_of_them_failed():
    from calibrate.hand.verdict import judge_hand

    fingers = [(name, 0.3e-3, 1000, 400, np.array([0.045, 0.025, 0.02])) for name in ("a", "b", "c", "d")]
    one = judge_hand(fingers, 0.3e-3, depths=[0.02, -0.004, 0.02, 0.02])
    assert one.status == "suspect" and any("1 of the 4 fingers" in r and "'b' 4 mm" in r and "that finger's" in r
                                           for r in one.reasons)
    two = judge_hand(fingers, 0.3e-3, depths=[0.02, -0.004, -0.003, 0.02])
    assert two.status == "suspect" and any("those fingers'" in r for r in two.reasons)
    every = judge_hand(fingers, 0.3e-3, depths=[-0.02] * 4)
    assert every.status == "failed"
    assert judge_hand(fingers, 0.3e-3, depths=[0.02] * 4).status == "ok"
