"""calibrate hand, the maths: exact recovery without noise, accuracy with noise, errors and warnings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import hand_simulated

from calibrate.errors import FitError, SessionError
from calibrate.hand.pipeline import HandOptions, calibrate_hand
from calibrate.io.capture import AnalogChannel, Capture

THESIS = HandOptions(method="thesis")


def _worst(sim, cal) -> dict:
    """Largest errors over the fingers of a calibration."""
    out = {"a": 0.0, "base": 0.0, "markers": 0.0, "angles": 0.0}
    for fc in cal.fingers:
        truth = sim.hand.finger(fc.spec.name)
        out["a"] = max(out["a"], np.abs(fc.finger.lengths - truth.lengths).max())
        out["base"] = max(out["base"], np.abs(fc.finger.base - truth.base).max())
        out["markers"] = max(out["markers"], np.abs(fc.finger.markers - truth.markers).max())
        ok = np.isfinite(fc.angles)
        out["angles"] = max(out["angles"], np.abs(fc.angles[ok] - sim.angles[fc.spec.name][ok]).max())
    return out


@pytest.fixture(scope="module")
def exact():
    return hand_simulated(seed=4, noise=0.0, sensor_noise=0.0, characteristic="polynomial")


@pytest.mark.parametrize("options", [HandOptions(), THESIS], ids=["default", "thesis"])
def test_noise_free_session_is_recovered_exactly(exact, options):
    sim, session, kw = exact
    cal = calibrate_hand(session, options, **kw)
    worst = _worst(sim, cal)
    assert worst["a"] < 1e-9 and worst["base"] < 1e-9 and worst["markers"] < 1e-9 and worst["angles"] < 1e-9
    assert not cal.warnings
    for fc in cal.fingers:
        for joined, curve, truth in zip(fc.fused_sensors, fc.sensors, sim.sensors[fc.spec.name]):
            # the simulated cubic, picked by the cross-validation; a sensor in the joint fit has the largest degree
            assert curve.degree == (options.max_degree if joined else 3)
            grid = np.linspace(*curve.voltage_range, 50)
            if joined:   # the joint fit models the voltage (degree 7 in the angle): the cubic through its inverse
                assert np.abs(curve.angle(grid) - truth.angle(grid)).max() < 3e-6
                assert curve.monotonic and curve.residual_rms < 1e-6
                continue
            coefficients = np.zeros(len(curve.coefficients))
            coefficients[:4] = truth.coefficients   # the simulated cubic (higher powers 0)
            assert np.allclose(curve.power_coefficients(), coefficients, rtol=0, atol=1e-9)
            assert np.abs(curve.angle(grid) - truth.angle(grid)).max() < 1e-9
            assert curve.monotonic and curve.residual_rms < 1e-9


def test_noise_free_geometry_is_exact_with_a_non_polynomial_sensor_characteristic():
    # the glove sensors join the fit only as much as their curves' misfit allows: without marker noise, not at all
    sim, session, kw = hand_simulated(seed=2, noise=0.0, sensor_noise=0.0, characteristic="exponential", frames=600,
                                      cycles=3)
    worst = _worst(sim, calibrate_hand(session, **kw))
    assert worst["a"] < 1e-9 and worst["base"] < 1e-9 and worst["markers"] < 1e-9 and worst["angles"] < 1e-9


def test_noise_free_abduction_and_occlusions_are_exact_for_the_default_only():
    sim, session, kw = hand_simulated(seed=5, noise=0.0, sensor_noise=0.0, abduction=math.radians(4), occlusions=3,
                                      frames=600, cycles=3)
    cal = calibrate_hand(session, **kw)
    worst = _worst(sim, cal)
    assert worst["a"] < 1e-9 and worst["base"] < 1e-9 and worst["markers"] < 1e-9
    assert worst["angles"] < 1e-9  # theta1 included: abduction is estimated per frame
    # frames with two of three markers are used: more frames than the complete ones
    complete = np.isfinite(np.stack([sim.capture.marker(x) for x in sim.marker_labels["index"]], 1)).all(axis=(1, 2))
    assert cal.fingers[1].frames_used > complete.sum()
    thesis = calibrate_hand(session, THESIS, **kw)
    assert _worst(sim, thesis)["a"] > 1e-5  # the seed's model assumes no abduction
    assert any("moved in abduction during the session" in w for w in cal.warnings)
    assert any("leave the flexion plane" in w and "abduction" in w for w in thesis.warnings)


@pytest.fixture(scope="module")
def noisy_sessions():
    out = []
    for seed in range(2):
        sim, session, kw = hand_simulated(seed=seed, noise=0.3e-3, frames=800, cycles=4)
        out.append((sim, calibrate_hand(session, **kw), calibrate_hand(session, THESIS, **kw)))
    return out


def test_default_errors_on_a2_a4_are_at_most_a_third_of_the_thesis_method(noisy_sessions):
    default, thesis = [], []
    for sim, cal, cal_thesis in noisy_sessions:
        for fc, ft in zip(cal.fingers, cal_thesis.fingers):
            truth = sim.hand.finger(fc.spec.name).lengths
            default += list(fc.finger.lengths - truth)
            thesis += list(ft.finger.lengths - truth)
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))
    assert rms(default) <= rms(thesis) / 3
    assert rms(default) < 1.5e-3


def test_noisy_angles_curves_and_uncertainties(noisy_sessions):
    fused, rik, curves, z = [], [], [], []
    for sim, cal, _ in noisy_sessions:
        for fc in cal.fingers:
            q = sim.angles[fc.spec.name][:, 1:]
            for angles, store in ((fc.angles[:, 1:], fused), (fc.rik_angles[:, 1:], rik)):
                ok = np.isfinite(angles)
                store.append(np.degrees(angles[ok] - q[ok]))
            assert all(fc.fused_sensors)
            for curve, truth in zip(fc.sensors, sim.sensors[fc.spec.name]):
                grid = np.linspace(*np.percentile(curve.voltages, [5, 95]), 50)
                curves.append(np.degrees(curve.angle(grid) - truth.angle(grid)))
                assert curve.monotonic
            z += list((fc.finger.lengths - sim.hand.finger(fc.spec.name).lengths) / fc.std["lengths"])
    rms = lambda values: float(np.sqrt(np.mean(np.square(np.concatenate(values)))))
    # markers and glove together track theta2-theta4 within 1 deg RMS; the markers alone cannot (one marker per
    # phalanx: theta3 and theta4 of a frame are uncertain by several degrees, at their per-frame bound)
    assert rms(fused) < 1.0
    assert 1.5 < rms(rik) < 5.0
    assert rms(curves) < 1.0
    assert 0.6 < np.sqrt(np.mean(np.square(z))) < 1.6   # the standard deviations of a2-a4 are honest


def test_uncertainties_are_honest_at_low_noise():
    z = []
    for seed in range(3):
        sim, session, kw = hand_simulated(seed=seed, noise=0.05e-3, frames=500, cycles=3)
        cal = calibrate_hand(session, **kw)
        for fc in cal.fingers:
            z += list((fc.finger.lengths - sim.hand.finger(fc.spec.name).lengths) / fc.std["lengths"])
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 1.6


# ---------------------------------------------------------------------------------------------
# errors and warnings


def _with(capture: Capture, *, positions=None, analogs=None) -> Capture:
    return Capture(labels=capture.labels, positions=capture.positions if positions is None else positions,
                   rate=capture.rate, analogs=capture.analogs if analogs is None else analogs)


@pytest.fixture(scope="module")
def quiet():
    return hand_simulated(seed=7, noise=0.1e-3, frames=600, cycles=3)


def test_a_missing_label_is_named(quiet):
    _, session, kw = quiet
    from dataclasses import replace

    broken = replace(session, dorsum=("L", "R", "W"))
    with pytest.raises(SessionError, match=r"dorsum: no marker 'W' in the capture"):
        calibrate_hand(broken, **kw)
    fingers = list(session.fingers)
    fingers[2] = replace(fingers[2], sensors=("V_M2", "V_X", "V_M4"))
    with pytest.raises(SessionError, match=r"finger 'medium': no analog channel 'V_X' for joint 3"):
        calibrate_hand(replace(session, fingers=tuple(fingers)), **kw)


def test_dorsum_gaps_warn_and_a_lost_dorsum_is_refused(quiet):
    sim, session, kw = quiet
    positions = sim.capture.positions.copy()
    positions[100:130, 2] = np.nan
    cal = calibrate_hand(session, capture=_with(sim.capture, positions=positions))
    assert any("dorsum marker 'U' (u) is missing in 30 of 600 frames (101-130)" in w for w in cal.warnings)
    assert all(np.isnan(fc.angles[100:130]).all() for fc in cal.fingers)
    positions[:, 2] = np.nan
    with pytest.raises(FitError, match=r"dorsum marker 'U' \(u\) is missing in every frame"):
        calibrate_hand(session, capture=_with(sim.capture, positions=positions))
    positions = sim.capture.positions.copy()
    positions[::2, 1] = np.nan
    positions[1::4, 0] = np.nan
    with pytest.raises(FitError, match=r"seen together in only 25% of the frames"):
        calibrate_hand(session, capture=_with(sim.capture, positions=positions))


def test_a_finger_that_never_flexes_is_refused_by_name():
    _, session, kw = hand_simulated(seed=8, noise=0.3e-3, frames=300, cycles=2, still_fingers=("ring",))
    for options in (HandOptions(), THESIS):
        with pytest.raises(FitError, match=r"finger 'ring' never flexes: its fingertip marker 'Ri3' moves only"):
            calibrate_hand(session, options, **kw)


def test_a_finger_whose_markers_are_never_seen_is_refused_for_that_not_for_standing_still():
    sim, session, kw = hand_simulated(seed=8, noise=0.3e-3, frames=300, cycles=2)
    positions = sim.capture.positions.copy()
    positions[:, [sim.capture.labels.index(label) for label in ("Ri1", "Ri2", "Ri3")]] = np.nan
    with pytest.raises(FitError, match=r"finger 'ring': its fingertip marker 'Ri3' is seen \(with the dorsum\) in "
                                       r"none of the 300 frames"):
        calibrate_hand(session, capture=_with(sim.capture, positions=positions))


def test_constant_sensor_is_refused_and_non_monotonic_one_warned():
    _, session, kw = hand_simulated(seed=9, noise=0.1e-3, frames=600, cycles=3,
                                    sensor_overrides={("index", 3): "constant", ("ring", 4): "nonmonotonic"})
    with pytest.raises(FitError, match=r"finger 'index': sensor 'V_I3' \(joint 3\) is constant at"):
        calibrate_hand(session, **kw)
    from dataclasses import replace

    fingers = list(session.fingers)
    fingers[1] = replace(fingers[1], sensors=("V_I2", None, "V_I4"))  # the dead sensor left out: ""
    cal = calibrate_hand(replace(session, fingers=tuple(fingers)), **kw)
    assert cal.fingers[1].sensors[1] is None
    warning = [w for w in cal.warnings if "not monotonic" in w]
    assert len(warning) == 1 and "finger 'ring': sensor 'V_Ri4' (joint 4)" in warning[0]
    assert not cal.fingers[3].sensors[2].monotonic and cal.fingers[3].sensors[2].turning_voltages


def test_a_session_starting_flexed_is_warned(quiet):
    sim, session, kw = quiet
    start = 150  # mid-flexion
    capture = Capture(labels=sim.capture.labels, positions=sim.capture.positions[start:], rate=sim.capture.rate,
                      analogs=tuple(AnalogChannel(name=a.name, unit=a.unit, rate=a.rate, samples=a.samples[start:])
                                    for a in sim.capture.analogs))
    cal = calibrate_hand(session, capture=capture)
    assert any("does not look extended in its first frame" in w or "beyond its first frame" in w for w in cal.warnings)


def test_short_flexion_and_occlusions_are_warned():
    sim, session, kw = hand_simulated(seed=10, noise=0.1e-3, frames=600, cycles=3, occlusions=12)
    cal = calibrate_hand(session, **kw)
    assert any("markers occluded in" in w and "finger 'index'" in w for w in cal.warnings)
    from dataclasses import replace

    from calibrate.hand.model import load_hand
    from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand

    hand = load_hand()
    flexion = dict(hand.flexion, ring=np.radians([80.0, 95.0, 20.0]))
    sim = simulate_hand(replace(hand, flexion=flexion), np.random.default_rng(11),
                        HandSimulationOptions(noise=0.1e-3, frames=600, cycles=3))
    cal = calibrate_hand(session_of(sim), capture=sim.capture)
    short = [w for w in cal.warnings if "flexes over only" in w]
    assert len(short) == 1 and "finger 'ring': joint 4 flexes over only" in short[0]


def test_marker_noise_too_high_for_one_marker_per_phalanx_is_warned():
    _, session, kw = hand_simulated(seed=0, noise=1e-3, frames=300, cycles=2)
    cal = calibrate_hand(session, **kw)
    weak = [w for w in cal.warnings if "the markers alone fix theta3 and theta4 of a frame only to" in w]
    assert len(weak) == 1 and "index" in weak[0]
    _, session, kw = hand_simulated(seed=0, noise=0.3e-3, frames=300, cycles=2)
    assert not [w for w in calibrate_hand(session, **kw).warnings if "fix theta3" in w]
