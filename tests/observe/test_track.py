"""calibrate track: the filters' maths on simulated trials with known truth, and refusals of bad inputs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calibrate.errors import SessionError
from calibrate.hand.finger import marker_model
from calibrate.hand.model import load_hand
from calibrate.observe.track import TrackOptions, track_trial
from calibrate.observe.track_dorsum import rigid_fit
from calibrate.observe.track_filter import (
    FingerKinematics,
    _project_limits,
    iou_transition,
    joint_blocks,
    linear_filter,
    rts_smoother,
    thesis_filter,
)
from calibrate.io.capture import Capture
from calibrate.kinematics.geometry import rotation_about, transform
from calibrate.simulate.hand import HandSimulationOptions, simulate_hand
from calibrate.simulate.trial import TrialOptions, hand_truth_of, simulate_trial, true_track_model


@pytest.fixture(scope="module")
def person():
    """A simulated glove user (the default hand, glove sensors with a polynomial characteristic) and its true model."""
    sim = simulate_hand(load_hand(), np.random.default_rng(11), HandSimulationOptions(frames=300, characteristic="polynomial"))
    truth = hand_truth_of(sim)
    return truth, true_track_model(truth)


def _rms_deg(track, trial, frames=slice(None)) -> np.ndarray:
    err = np.stack([f.angles[frames] - trial.angles[f.name][frames] for f in track.fingers])
    return np.degrees(np.sqrt(np.nanmean(err ** 2, axis=(0, 1))))


def test_finger_kinematics_matches_the_chain_of_table_3_1():
    """Markers and derivatives from the planar bilinear form equal the DH chain's (marker_model) at random angles."""
    rng = np.random.default_rng(0)
    fingers = load_hand().fingers
    lengths = np.stack([f.lengths for f in fingers])
    markers = np.stack([f.markers for f in fingers]) + rng.normal(0, 2e-3, (5, 3, 3))
    markers[:, 2, :2] = 0.0
    theta = rng.uniform(-0.5, 1.8, (5, 4))
    points, jac, _ = FingerKinematics(lengths, markers)(theta)
    slip_points, slip_jac, slip = FingerKinematics(lengths, markers, slip=True)(
        theta, np.stack([markers[:, 0, 0], markers[:, 1, 0], markers[:, 0, 1], markers[:, 1, 1]], axis=1))
    for b, f in enumerate(fingers):
        exact, exact_jac, _ = marker_model(np.eye(4), f.lengths, markers[b], theta[b:b + 1], True)
        assert np.abs(points[b] - exact[0].ravel()).max() < 1e-15
        assert np.abs(jac[b] - exact_jac[0].reshape(9, 4)).max() < 1e-15
        assert np.abs(slip_points[b] - points[b]).max() < 1e-15 and np.abs(slip_jac[b] - jac[b]).max() < 1e-15
        for q, (m, c) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):   # d/d (l1, l2, h1, h2) by differences
            moved = markers[b].copy()
            moved[m, c] += 1e-7
            shifted, _, _ = marker_model(np.eye(4), f.lengths, moved, theta[b:b + 1], False)
            assert np.abs((shifted[0].ravel() - exact[0].ravel()) / 1e-7 - slip[b][:, q]).max() < 1e-6


def test_linear_filter_and_smoother_equal_the_batch_solution():
    """On a linear problem the filter's last state and the smoother's states are the batch least-squares solution."""
    rng = np.random.default_rng(1)
    n = 25
    transition2, noise2 = iou_transition(0.2, 1 / 60)
    transition, noise = joint_blocks(transition2, noise2, np.full((1, 4), 5.0))
    a = rng.normal(size=(n, 1, 6, 4))
    info = a.transpose(0, 1, 3, 2) @ a * 1e3
    info[7:12] = 0.0                                                    # five frames without measurements
    target = rng.normal(size=(n, 1, 4))
    eta = (info @ target[..., None])[..., 0]
    x0, p0 = np.zeros((1, 8)), np.diag([0.1] * 4 + [1.0] * 4)[None]
    wide = np.array([-10.0] * 4), np.array([10.0] * 4)
    run = linear_filter(info, eta, np.zeros((n, 1)), np.zeros((n, 1)), np.zeros(1, dtype=int), x0, p0, transition, noise,
                        lower=wide[0], upper=wide[1])
    smoothed, _ = rts_smoother(run, transition, lower=wide[0], upper=wide[1])
    # batch: minimise |x_0|^2_P0^-1 + sum |x_k+1 - F x_k|^2_Q^-1 + sum (x_k' L_k x_k - 2 eta_k' x_k)
    size = 8 * n
    normal, rhs = np.zeros((size, size)), np.zeros(size)
    normal[:8, :8] += np.linalg.inv(p0[0])
    qi = np.linalg.inv(noise[0])
    for k in range(n):
        normal[8 * k:8 * k + 4, 8 * k:8 * k + 4] += info[k, 0]
        rhs[8 * k:8 * k + 4] += eta[k, 0]
        if k + 1 < n:
            block = np.zeros((8, size))
            block[:, 8 * k:8 * k + 8], block[:, 8 * k + 8:8 * k + 16] = -transition, np.eye(8)
            normal += block.T @ qi @ block
    batch = np.linalg.solve(normal, rhs).reshape(n, 8)
    assert np.abs(smoothed[:, 0] - batch).max() < 1e-9
    assert np.abs(run["x"][-1, 0] - batch[-1]).max() < 1e-9


def test_project_limits_conditions_the_other_states():
    p = np.diag([1.0, 1.0, 1.0, 1.0, 4.0, 1.0, 1.0, 1.0])
    p[0, 4] = p[4, 0] = 1.0                                             # theta1 and its rate correlated
    z = np.concatenate([p, np.array([0.9, 0.1, 0.2, 0.3, 0.5, 0.0, 0.0, 0.0])[:, None]], axis=1)[None]
    out, active = _project_limits(z, np.array([-0.6, -0.5, -0.5, -0.5]), np.array([0.6, 2.1, 2.1, 2.1]))
    assert active[0].tolist() == [True, False, False, False]
    assert out[0, 0, 8] == pytest.approx(0.6) and out[0, 4, 8] == pytest.approx(0.5 - 0.3)
    assert np.array_equal(out[0, :, :8], p) and out[0, 1:4, 8].tolist() == [0.1, 0.2, 0.3]


def test_project_limits_with_a_zero_variance_moves_that_state_alone():
    """A collapsed (zero) variance has no correlation to condition on: no division by it, the angle alone moves."""
    p = np.diag([0.0, 1.0, 1.0, 1.0, 4.0, 1.0, 1.0, 1.0])
    z = np.concatenate([p, np.array([0.9, 0.1, 0.2, 0.3, 0.5, 0.0, 0.0, 0.0])[:, None]], axis=1)[None]
    with np.errstate(all="raise"):
        out, active = _project_limits(z, np.array([-0.6, -0.5, -0.5, -0.5]), np.array([0.6, 2.1, 2.1, 2.1]))
    assert active[0].tolist() == [True, False, False, False]
    assert out[0, :, 8].tolist() == [0.6, 0.1, 0.2, 0.3, 0.5, 0.0, 0.0, 0.0]


def test_rigid_fit_recovers_a_pose_exactly():
    shape = load_hand().dorsum
    pose = transform(rotation_about([1.0, 2.0, 0.5], 2.0), [0.3, -0.2, 1.1])
    points = (shape @ pose[:3, :3].T + pose[:3, 3])[None]
    fitted, covariance = rigid_fit(shape, points, np.full((1, 3), 1e-8))
    assert np.abs(fitted[0] - pose).max() < 1e-12 and np.all(np.linalg.eigvalsh(covariance[0]) > 0)


def test_noise_free_trial_without_occlusion_is_exact(person):
    truth, model = person
    trial = simulate_trial(truth, np.random.default_rng(2), TrialOptions(duration=3.0, noise=0.0, sensor_noise=0.0))
    for smooth in (False, True):
        result = track_trial(model, trial.capture, TrackOptions(marker_noise=0.0, smooth=smooth))
        err = np.stack([f.angles - trial.angles[f.name] for f in result.fingers])
        assert np.isfinite(err).all() and np.abs(err).max() < 1e-6


def test_default_is_no_worse_than_the_thesis_and_better_under_occlusion(person):
    """The seed's three cases, seeded 6 s trials, RMS per joint pooled over the trials of a case.

    Under full occlusion abduction is unobserved (no glove sensor): both filters hold it, and in a
    single trial either can be closer; pooled over three trials the default is better, inside the
    gaps too."""
    truth, model = person
    for case, seeds in (("none", (3,)), ("m1m3", (3,)), ("all", (3, 4, 5))):
        whole, gaps = {"thesis": [], "default": []}, {"thesis": [], "default": []}
        for seed in seeds:
            trial = simulate_trial(truth, np.random.default_rng(seed), TrialOptions(duration=6.0, occlusion=case))
            inside = trial.occluded["index"].all(axis=1)
            for method in whole:
                result = track_trial(model, trial.capture, TrackOptions(method=method))
                err = np.stack([f.angles - trial.angles[f.name] for f in result.fingers])
                whole[method].append(err)
                gaps[method].append(err[:, inside])
        rms = {k: np.degrees(np.sqrt(np.nanmean(np.concatenate(v, axis=1) ** 2, axis=(0, 1)))) for k, v in whole.items()}
        assert np.all(rms["default"] <= rms["thesis"]), (case, rms)
        assert np.all(rms["default"][1:] < 0.25 * rms["thesis"][1:3].min()), (case, rms)   # flexion: no lag
        if case == "all":
            rms = {k: np.degrees(np.sqrt(np.nanmean(np.concatenate(v, axis=1) ** 2, axis=(0, 1)))) for k, v in gaps.items()}
            assert np.all(rms["default"] < rms["thesis"]), rms


def test_innovations_and_standard_deviations_are_honest(person):
    """True model, m1 and m3 occluded periodically: normalised innovations near 1, 1-std coverage near 68 %."""
    truth, model = person
    trial = simulate_trial(truth, np.random.default_rng(4), TrialOptions(duration=10.0, occlusion="m1m3"))
    result = track_trial(model, trial.capture, TrackOptions())
    for f in result.fingers:
        assert 0.8 <= f.nis_markers <= 1.25, (f.name, f.nis_markers)
        assert 0.6 <= f.nis_sensors <= 1.25, (f.name, f.nis_sensors)
    pooled = sum(f.nis_markers * f.dof_markers + f.nis_sensors * f.dof_sensors for f in result.fingers) / sum(
        f.dof_markers + f.dof_sensors for f in result.fingers)
    assert 0.8 <= pooled <= 1.25
    z = np.concatenate([((f.angles - trial.angles[f.name]) / f.std).ravel() for f in result.fingers])
    assert 0.6 <= np.mean(np.abs(z) <= 1) <= 0.78
    assert 0.9 <= np.mean(np.abs(z) <= 2) <= 0.99


def test_frames_without_the_dorsum_are_predicted_and_flagged(person):
    truth, model = person
    trial = simulate_trial(truth, np.random.default_rng(5), TrialOptions(duration=4.0))
    positions = trial.capture.positions.copy()
    positions[100:130, :3] = np.nan                                      # the three dorsum markers, 0.5 s
    capture = replace(trial.capture, positions=positions)
    result = track_trial(model, capture, TrackOptions())
    assert result.dorsum_predicted[100:130].all() and not result.dorsum_predicted[:100].any()
    assert np.isfinite(result.dorsum_poses[100:130]).all()
    assert any("dorsum is not fully seen in 30 of 240 frames" in w for w in result.warnings)
    for f in result.fingers:
        assert np.isfinite(f.angles[100:130]).all()
        assert f.std[115, 0] > 2 * f.std[90, 0]                            # the unseen hand widens abduction's std
    assert _rms_deg(result, trial, slice(100, 130)).max() < 5.0


def test_thesis_switches_on_occlusion_as_written():
    """A still finger, noise-free, no glove; m1 and m3 hidden for frames 20-39: the switching feeds
    them h(x_(k-1)) (rows without innovation), m1's slip states stay put (V x 0.1), and the angles,
    held by m2 and the pseudo-measurements, drift only at the rate the filter had (it converges
    slowly: its V is small and its marker noise 3 mm)."""
    finger = load_hand().finger("index")
    lengths, markers = finger.lengths[None], finger.markers[None]
    kinematics = FingerKinematics(lengths, markers, slip=True)
    theta = np.array([[0.05, 0.6, 0.5, 0.3]])
    slip = np.array([[markers[0, 0, 0], markers[0, 1, 0], markers[0, 0, 1], markers[0, 1, 1]]])
    points = kinematics(theta, slip)[0].copy()
    observed = np.repeat(points[None], 60, axis=0)                        # (F, 1, 9)
    observed[20:40, 0, 0:3] = observed[20:40, 0, 6:9] = np.nan
    none = np.full((60, 1, 3), np.nan)
    x0 = np.concatenate([theta + 0.01, np.zeros((1, 4)), slip], axis=1)
    p0 = np.diag([1e-2] * 4 + [1.0] * 4 + [4e-6] * 4)[None]
    out = thesis_filter(kinematics, observed, none, (none, none), np.zeros(1, dtype=int), x0, p0, 1 / 60)
    assert out["occluded"][20:40, 0].tolist() == [[True, False, True]] * 20
    assert np.all(out["innovation"][20:40, 0, 0:3] == 0) and np.all(out["innovation"][20:40, 0, 6:9] == 0)
    assert np.all(out["innovation"][20:40, 0, 3:6] != 0)                  # m2 still measured
    l1h1 = out["x"][:, 0, [8, 10]]
    assert np.abs(l1h1[39] - l1h1[19]).max() < 0.1 * np.abs(l1h1[19] - l1h1[0]).max() + 1e-9
    assert np.abs(out["x"][20:40, 0, :4] - theta).max() < 0.01


def _drop_analog(capture: Capture, name: str) -> Capture:
    return replace(capture, analogs=tuple(a for a in capture.analogs if a.name != name))


def test_bad_inputs_are_refused_naming_what_is_missing(person):
    truth, model = person
    trial = simulate_trial(truth, np.random.default_rng(7), TrialOptions(duration=2.0))
    labels = tuple("X9" if label == "I2" else label for label in trial.capture.labels)
    with pytest.raises(SessionError, match=r"lacks calibrated markers.*finger 'index' m2 'I2'"):
        track_trial(model, replace(trial.capture, labels=labels, original_labels=labels))
    with pytest.raises(SessionError, match=r"lacks calibrated glove channels.*finger 'ring' joint 3 'V_Ri3'"):
        track_trial(model, _drop_analog(trial.capture, "V_Ri3"))
    other = replace(model, dorsum_shape=model.dorsum_shape * 1.15)   # another person's (or glove's) calibration
    with pytest.raises(SessionError, match=r"dorsum markers 'L' and 'R' are 70.0 mm apart in the trial but 80.5 mm"):
        track_trial(other, trial.capture)
    with pytest.raises(ValueError, match="smoothing applies to the default method"):
        track_trial(model, trial.capture, TrackOptions(method="thesis", smooth=True))
    with pytest.raises(ValueError, match="unknown method 'kalman'"):
        track_trial(model, trial.capture, TrackOptions(method="kalman"))


def test_a_finger_whose_markers_and_glove_are_never_seen_is_left_empty(person):
    truth, model = person
    trial = simulate_trial(truth, np.random.default_rng(8), TrialOptions(duration=2.0))
    positions = trial.capture.positions.copy()
    positions[:, [trial.capture.labels.index(label) for label in ("Li1", "Li2")]] = np.nan
    dead = tuple(replace(a, samples=np.full_like(a.samples, np.nan)) if a.name.startswith("V_Li") else a
                 for a in trial.capture.analogs)
    result = track_trial(model, replace(trial.capture, positions=positions, analogs=dead), TrackOptions())
    little = result.fingers[4]
    assert little.start == -1 and np.isnan(little.angles).all() and np.isnan(little.std).all()
    assert any("finger 'little': no frame shows its markers Li1 and Li2" in w for w in result.warnings)
    assert math.isfinite(result.fingers[0].nis_markers)


def test_a_trial_that_begins_inside_an_occlusion_has_angles_in_every_frame(person):
    """Issue 28: m1 and m3 of every finger hidden for 250 ms every second from t = 0 (the first
    15 frames occluded). Every frame gets angles and standard deviations, started from the glove
    and the calibration; the first frames' flexion angles are as good as the glove's, and their
    stds say so (no tighter than the glove's own noise, errors within 4 of them)."""
    truth, model = person
    trial = simulate_trial(truth, np.random.default_rng(5), TrialOptions(duration=4.0))
    t = trial.capture.times
    hidden = (t % 1.0) < 0.25
    assert hidden[:15].all() and not hidden[15]
    positions = trial.capture.positions.copy()
    for f in range(5):
        positions[np.ix_(hidden, [3 + 3 * f, 5 + 3 * f])] = np.nan
    capture = replace(trial.capture, positions=positions)
    for method in ("default", "thesis"):
        result = track_trial(model, capture, TrackOptions(method=method))
        for f, finger in enumerate(result.fingers):
            assert finger.start == 0, (method, finger.name)
            assert np.isfinite(finger.angles).all() and np.isfinite(finger.std).all(), (method, finger.name)
            if method == "default":
                error = finger.angles[:15, 1:] - trial.angles[finger.name][:15, 1:]
                assert np.abs(error).max() < math.radians(3.0), (finger.name, np.degrees(np.abs(error).max()))
                assert (np.abs(error) < 4 * finger.std[:15, 1:]).all(), finger.name


def test_the_default_method_undoes_the_gloves_hysteresis_band():
    """A glove whose sensors lag by a 6 deg band (the simulator's: angle -+ 3 deg flexing / extending):
    with the calibrated band the default filter's flexion angles are closer to the truth, inside full
    occlusions too (where only the glove sees the joints), than with the band ignored; the thesis
    method uses the curves as the seed did (no band), so the band changes nothing there."""
    sim = simulate_hand(load_hand(), np.random.default_rng(11),
                        HandSimulationOptions(frames=300, characteristic="polynomial", hysteresis=math.radians(6)))
    truth = hand_truth_of(sim)
    banded = true_track_model(truth)
    assert banded.fingers[1].sensors[0].hysteresis == pytest.approx(math.radians(6))
    flat = replace(banded, fingers=tuple(replace(f, sensors=tuple(replace(c, hysteresis=0.0) for c in f.sensors))
                                         for f in banded.fingers))
    trial = simulate_trial(truth, np.random.default_rng(3), TrialOptions(duration=6.0, occlusion="all"))
    gaps = trial.occluded["index"].all(axis=1)
    rms = {}
    for name, model in (("banded", banded), ("flat", flat)):
        result = track_trial(model, trial.capture, TrackOptions())
        rms[name] = (_rms_deg(result, trial), _rms_deg(result, trial, gaps))
    for whole_or_gaps in (0, 1):
        assert np.all(rms["banded"][whole_or_gaps][1:] < 0.95 * rms["flat"][whole_or_gaps][1:]), rms
    thesis = [track_trial(model, trial.capture, TrackOptions(method="thesis")) for model in (banded, flat)]
    assert all(np.array_equal(a.angles, b.angles, equal_nan=True) for a, b in zip(thesis[0].fingers, thesis[1].fingers))
