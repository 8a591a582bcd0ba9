"""A glove angle's noise is the voltage noise through the curve's slope (rad/V), whatever the voltage's unit.

The same trial tracked twice: as recorded, and with every glove channel and its calibrated curve in a unit ten
times smaller (centre, half-range, range and noise times 10, the curve's coefficients unchanged: the same
angle at the same physical reading, a slope ten times smaller). The angles' noise, and so the tracked angles,
their standard deviations and the glove's NIS, do not depend on that unit. The default glove's slopes lie
near 1 rad/V (0.6-1.2), where a variance taken through the slope's inverse differs little from the right one;
the unit change makes it differ 10^4-fold. The thesis filter takes the voltages themselves as its glove
measurements, with eq. 3.48's variances in V^2: with those variances in the smaller unit too (times 100) it
tracks the same, which holds only when its measurement Jacobian d voltage / d angle is the inverse of the
curve's slope.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from calibrate.hand.model import load_hand
from calibrate.observe import track_filter
from calibrate.observe.track import TrackOptions, track_trial
from calibrate.simulate.hand import HandSimulationOptions, simulate_hand
from calibrate.simulate.trial import TrialOptions, hand_truth_of, simulate_trial, true_track_model

SCALE = 10.0


def _rescaled(model, capture):
    channels = set()
    fingers = []
    for finger in model.fingers:
        sensors = tuple(None if c is None else replace(
            c, centre=c.centre * SCALE, half=c.half * SCALE, voltage_noise=c.voltage_noise * SCALE,
            voltage_range=tuple(v * SCALE for v in c.voltage_range)) for c in finger.sensors)
        channels |= {c.channel for c in finger.sensors if c is not None}
        fingers.append(replace(finger, sensors=sensors))
    analogs = tuple(replace(a, samples=a.samples * SCALE) if a.name in channels else a for a in capture.analogs)
    assert sum(a.name in channels for a in capture.analogs) >= 10
    return replace(model, fingers=tuple(fingers)), replace(capture, analogs=analogs)


def _trial():
    sim = simulate_hand(load_hand(), np.random.default_rng(11), HandSimulationOptions(frames=300, characteristic="polynomial"))
    truth = hand_truth_of(sim)
    return true_track_model(truth), simulate_trial(truth, np.random.default_rng(4),
                                                   TrialOptions(duration=3.0, occlusion="m1m3"))


def _same(plain, other, nis=True):
    for a, b in zip(plain.fingers, other.fingers):
        assert np.isfinite(a.angles).any(), a.name
        assert np.allclose(a.angles, b.angles, rtol=0, atol=1e-9, equal_nan=True), a.name
        assert np.allclose(a.std, b.std, rtol=1e-6, atol=1e-12, equal_nan=True), a.name
        if nis:
            assert np.isfinite(a.nis_sensors) and a.dof_sensors > 0, a.name
            assert abs(a.nis_sensors - b.nis_sensors) < 1e-6 * a.nis_sensors, (a.name, a.nis_sensors, b.nis_sensors)


def test_tracked_angles_and_stds_do_not_depend_on_the_gloves_voltage_unit():
    model, trial = _trial()
    plain = track_trial(model, trial.capture, TrackOptions())
    other = track_trial(*_rescaled(model, trial.capture), TrackOptions())
    _same(plain, other)


def test_the_thesis_filter_does_not_depend_on_the_voltage_unit_either(monkeypatch):
    model, trial = _trial()
    options = TrackOptions(method="thesis")
    plain = track_trial(model, trial.capture, options)
    monkeypatch.setattr(track_filter, "THESIS_VOLTAGE_VARIANCE", track_filter.THESIS_VOLTAGE_VARIANCE * SCALE ** 2)
    other = track_trial(*_rescaled(model, trial.capture), options)
    _same(plain, other, nis=False)

