"""Markers of two fingers swapped in hand.toml fail the calibration on each finger's own fit, before the fit of the
whole hand (issue 31).

samples/hand with index m2 and middle m2 exchanged took 20 s idle (40-74 s at load 10, three times a good
session) to end `failed`; each finger's own fit, seconds in, already leaves several times the marker noise. It is
a failing reason, not a refusal: a marker that moved on its phalanx mid-session shows the same, and its outputs
and report are what the user needs to see where."""

from __future__ import annotations

import json
import shutil

import pytest
from click.testing import CliRunner
from conftest import REPO

from calibrate.hand.pipeline import calibrate_hand
from calibrate.io.session import load_hand_session
from cli import main


def _swapped(tmp_path, a: str, b: str):
    folder = tmp_path / f"{a}_{b}"
    shutil.copytree(REPO / "samples" / "hand", folder)
    text = (folder / "hand.toml").read_text()
    assert f'"{a}"' in text and f'"{b}"' in text
    (folder / "hand.toml").write_text(text.replace(f'"{a}"', '"@"').replace(f'"{b}"', f'"{a}"').replace('"@"', f'"{b}"'))
    return folder


class _Reached(Exception):
    """The fit of the whole hand was reached: the own-fit check let the session through."""


def _never(*args, **kwargs):
    raise _Reached


def test_markers_of_two_fingers_swapped_fail_naming_the_finger_and_the_outputs_are_written(tmp_path, monkeypatch):
    import calibrate.hand.pipeline as pipeline

    monkeypatch.setattr(pipeline, "fit_hand", _never)           # the long fit is not run
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["hand", str(_swapped(tmp_path, "I2", "M2")), "-o", str(out)])
    assert result.exit_code == 3, result.output
    assert "Traceback" not in result.output
    document = json.loads((out / "hand.json").read_text())
    reasons = document["verdict"]["reasons"]
    assert document["verdict"]["status"] == "failed"
    assert any(r.startswith("finger 'medium': its own fit leaves ") and "times what the marker noise (0.30 mm) allows "
               "(at most 3): are two fingers' labels swapped in hand.toml (fingers.medium.markers: 'M1', 'I2', 'M3'"
               in r for r in reasons), reasons


@pytest.mark.parametrize("a, b, finger", [("Ri2", "Li2", "ring"), ("T2", "I2", "thumb")])
def test_other_swaps_across_fingers_fail_without_the_fit_of_the_whole_hand(tmp_path, monkeypatch, a, b, finger):
    import calibrate.hand.pipeline as pipeline

    monkeypatch.setattr(pipeline, "fit_hand", _never)
    calibration = calibrate_hand(load_hand_session(_swapped(tmp_path, a, b)))
    assert calibration.verdict.status == "failed"
    assert any(r.startswith(f"finger '{finger}': its own fit leaves") for r in calibration.verdict.reasons)


@pytest.mark.parametrize("seed, options", [
    (4, dict(frames=600, cycles=3, motion="partial", noise=1.0e-3, occlusions=5)),
    (6, dict(motion="cycles", slip=2e-3, abduction=0.17)),
    (13, dict(frames=600, cycles=3, motion="together", noise=3.0e-3)),
    (15, dict(frames=600, cycles=2, dorsum_gaps=50, characteristic="nonmonotonic", marker_swaps=(("index", 1, 2, 300, 40),))),
])
def test_good_sessions_noisy_occluded_slipping_pass_the_own_fit_check(monkeypatch, seed, options):
    """Marker noise up to 3 mm, occlusions, slips, abduction, dorsum gaps and a swap the cleaning undoes leave each
    finger's own fit 1.1-1.5 times the noise (measured), well inside the limit of 3."""
    import calibrate.hand.pipeline as pipeline
    from support import hand_simulated

    def reached(*args, **kwargs):
        raise _Reached

    _, session, kw = hand_simulated(seed=seed, **options)
    monkeypatch.setattr(pipeline, "fit_hand", reached)
    with pytest.raises(_Reached):
        calibrate_hand(session, **kw)


def test_markers_1_and_2_exchanged_within_a_finger_fail_naming_the_order_that_fits(tmp_path, monkeypatch):
    """I1 and I2 exchanged in samples/hand: the finger's own fit leaves 2.0 times the noise, within the limit of 3, and
    the calibration used to end `suspect` (exit 0) with a2 24 mm, a3 56 mm for 45 and 26 (stds 0.1-0.2 mm). The
    finger fitted in its other orders shows the right one."""
    import calibrate.hand.pipeline as pipeline

    monkeypatch.setattr(pipeline, "fit_hand", _never)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["hand", str(_swapped(tmp_path, "I1", "I2")), "-o", str(out)])
    assert result.exit_code == 3, result.output
    reasons = json.loads((out / "hand.json").read_text())["verdict"]["reasons"]
    assert any(r.startswith("finger 'index': its markers fit ") and "times the marker noise in the order 'I1', 'I2', "
               "'I3' against " in r and "in the declared order 'I2', 'I1', 'I3': are labels exchanged within the finger"
               in r for r in reasons), reasons
    assert not any("finger 'index'" not in r and "exchanged within" in r for r in reasons)


def test_markers_2_and_3_exchanged_within_a_finger_fail_before_the_whole_fit(tmp_path, monkeypatch):
    """I2 and I3 exchanged: the finger's own fit is as good (1.3 times the noise) but gives a distal phalanx of 0.9 mm;
    the verdict failed it only after the whole fit (122 s at load 8). The right order's lengths are a hand's."""
    import calibrate.hand.pipeline as pipeline

    monkeypatch.setattr(pipeline, "fit_hand", _never)
    calibration = calibrate_hand(load_hand_session(_swapped(tmp_path, "I2", "I3")))
    assert calibration.verdict.status == "failed"
    assert any(r.startswith("finger 'index': its markers fit ") and "in the order 'I1', 'I2', 'I3' with lengths a hand "
               "has, against a2 = " in r and "(no phalanx) in the declared order 'I1', 'I3', 'I2'" in r
               for r in calibration.verdict.reasons), calibration.verdict.reasons
