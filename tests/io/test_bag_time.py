"""The two recorders' clocks: readings at the marker frames, the latency between them, the still windows.

The truth is built here: a joint turning with a known profile, markers on a circle about a known axis
(no robot model), stamped a known lag later; the estimate must find the lag, the windows the dwells.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.io.bag_time import estimate_latency, readings_at, robust_spread, still_windows


def _profile(t, start=0.5, move=2.0, amplitude=2.5):
    u = np.clip((t - start) / move, 0.0, 1.0)
    return amplitude * (0.5 - 0.5 * np.cos(math.pi * u))


def _circle(q, radius, height, phase=0.0, centre=(0.3, -0.1, 0.5)):
    """Points on a circle about a tilted axis through ``centre``, shape (len(q), 3)."""
    axis = np.array([0.2, -0.3, 1.0]) / np.linalg.norm([0.2, -0.3, 1.0])
    u = np.cross(axis, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angle = q + phase
    return np.asarray(centre) + height * axis + radius * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v)


def _session(lag, noise, rng, joint_rate=100.0, marker_rate=120.0, duration=3.0):
    stamps = np.arange(0.0, duration, 1.0 / joint_rate)
    readings = np.column_stack([_profile(stamps), np.full(stamps.size, 0.3)])     # joint 2 still
    frames = np.arange(0.0, duration, 1.0 / marker_rate) + lag                   # stamped lag later
    q = _profile(frames - lag)
    positions = np.stack([_circle(q, r, h, p) for r, h, p in ((0.4, 0.1, 0.0), (0.25, -0.05, 1.0), (0.6, 0.2, 2.0))],
                         axis=1)
    positions = positions + rng.normal(0.0, noise, positions.shape)
    return frames, positions, stamps, readings


def test_readings_at_interpolates_inside_and_is_nan_outside():
    stamps = np.array([0.0, 1.0, 2.0])
    readings = np.array([[0.0, 10.0], [1.0, 20.0], [4.0, 20.0]])
    out = readings_at([0.5, 1.5, -0.1, 2.1], stamps, readings)
    assert np.allclose(out[:2], [[0.5, 15.0], [2.5, 20.0]], atol=1e-12)
    assert np.isnan(out[2:]).all()


def test_estimate_latency_noise_free_finds_the_lag():
    for lag in (0.015, -0.032, 0.0):
        frames, positions, stamps, readings = _session(lag, 0.0, np.random.default_rng(0))
        fit = estimate_latency([(frames, positions, stamps, readings)], bracket=(-0.1, 0.1), still_speed=[0.01, 0.01],
                               revolute=[True, True])
        assert abs(fit.latency - lag) < 2e-5, (lag, fit.latency)
        assert fit.joints == (0,) and not fit.at_edge and fit.frames > 100


def test_estimate_latency_with_1mm_noise_within_half_a_millisecond_over_seeds():
    errors = []
    for seed in range(5):
        frames, positions, stamps, readings = _session(0.015, 1e-3, np.random.default_rng(seed))
        fit = estimate_latency([(frames, positions, stamps, readings)], bracket=(-0.1, 0.1), still_speed=[0.01, 0.01],
                               revolute=[True, True])
        errors.append(fit.latency - 0.015)
    assert np.max(np.abs(errors)) < 5e-4, errors


def test_estimate_latency_with_a_missing_marker_sample_and_a_prismatic_joint():
    rng = np.random.default_rng(3)
    stamps = np.arange(0.0, 3.0, 0.01)
    readings = _profile(stamps, amplitude=0.4)[:, None]                         # a slide of 0.4 m
    frames = np.arange(0.0, 3.0, 1 / 120) + 0.02
    direction = np.array([0.6, 0.0, 0.8])
    positions = (np.array([0.1, 0.2, 0.3]) + _profile(frames - 0.02, amplitude=0.4)[:, None] * direction)[:, None, :]
    positions = positions + rng.normal(0.0, 2e-4, positions.shape)
    positions[100:110] = np.nan
    fit = estimate_latency([(frames, positions, stamps, readings)], bracket=(-0.05, 0.05), still_speed=[1e-3],
                           revolute=[False])
    assert abs(fit.latency - 0.02) < 5e-4


def test_estimate_latency_none_without_one_joint_moving_alone_and_edge_flagged():
    stamps = np.arange(0.0, 3.0, 0.01)
    still = np.zeros((stamps.size, 2))
    frames = np.arange(0.0, 3.0, 1 / 120)
    positions = np.zeros((frames.size, 1, 3))
    assert estimate_latency([(frames, positions, stamps, still)], bracket=(-0.1, 0.1), still_speed=[0.01, 0.01],
                            revolute=[True, True]) is None
    both = np.column_stack([_profile(stamps), _profile(stamps)])               # two joints at once: not used
    assert estimate_latency([(frames, positions, stamps, both)], bracket=(-0.1, 0.1), still_speed=[0.01, 0.01],
                            revolute=[True, True]) is None
    frames, positions, stamps, readings = _session(0.08, 0.0, np.random.default_rng(0))
    fit = estimate_latency([(frames, positions, stamps, readings)], bracket=(-0.05, 0.05), still_speed=[0.01, 0.01],
                           revolute=[True, True])
    assert fit.at_edge


def test_still_windows_are_the_dwells_at_least_as_long_as_asked():
    stamps = np.arange(0.0, 10.0, 0.01)
    q = np.zeros_like(stamps)
    for start, end, target in ((1.5, 2.0, 0.5), (4.0, 4.6, 1.0), (6.0, 7.0, 0.2)):   # moves; dwells between
        u = np.clip((stamps - start) / (end - start), 0.0, 1.0)
        previous = q.copy()
        q = np.where(stamps >= start, previous[np.searchsorted(stamps, start)] + (target - previous[
            np.searchsorted(stamps, start)]) * (0.5 - 0.5 * np.cos(math.pi * u)), q)
    readings = np.column_stack([q, -q])
    windows = still_windows(stamps, readings, still_speed=[1e-3, 1e-3], duration=1.0)
    spans = [(stamps[a], stamps[b]) for a, b in windows]
    assert len(spans) == 4                      # 0-1.5, 2-4, 4.6-6 and 7-10 s; none shorter than 1 s
    for (a, b), (lo, hi) in zip(spans, ((0.0, 1.5), (2.0, 4.0), (4.6, 6.0), (7.0, 9.99))):
        assert lo - 1e-9 <= a < lo + 0.05 and hi - 0.05 < b <= hi + 1e-9, (a, b)
    assert still_windows(stamps, readings, still_speed=[1e-3, 1e-3], duration=1.9) == [windows[1], windows[3]]


def test_robust_spread_is_the_standard_deviation_and_ignores_a_stray_sample():
    rng = np.random.default_rng(4)
    samples = rng.normal(0.0, 2e-3, (4000, 2, 3))
    samples[0] = 5.0
    spread = robust_spread(samples)
    assert np.allclose(spread, 2e-3, rtol=0.06)


def test_estimate_latency_between_the_fine_grid_points_is_the_parabolas_vertex():
    """Lags 0.02-0.07 ms off the 0.1 ms fine grid: only the parabola through the three best points finds them (the
    nearest grid point is that far off; a vertex stepped the wrong way twice as far)."""
    for lag in (0.01504, -0.03207, 0.00006):
        frames, positions, stamps, readings = _session(lag, 0.0, np.random.default_rng(0))
        fit = estimate_latency([(frames, positions, stamps, readings)], bracket=(-0.1, 0.1), still_speed=[0.01, 0.01],
                               revolute=[True, True])
        assert abs(fit.latency - lag) < 1e-5, (lag, fit.latency)
