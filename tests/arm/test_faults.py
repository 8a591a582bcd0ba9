"""Real captures' faults on simulated arms with known truth: every one is survived (the TCP stays within
its clean session's error) or flagged with its names, and no output holds a non-finite number.

A faulty session is its clean twin with the faults added afterwards (:func:`with_faults`, or the
simulator's fault options, which draw no random numbers), so the two differ by the faults only.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from support import simulated, tcp_rms

from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.errors import FitError
from calibrate.simulate.arm import with_faults

GAPS = dict(dropout=0.05, bursts=1, burst_length=(20, 60))


def _pair(tmp_path, robot, seed, faults, method="fused", **options):
    sim, session = simulated(tmp_path / f"{robot}{seed}", robot, seed=seed, **options)
    faulty = with_faults(sim, np.random.default_rng(100 + seed), **faults)
    clean = calibrate_arm(session, ArmOptions(method=method), captures=sim.captures)
    bad = calibrate_arm(session, ArmOptions(method=method), captures=faulty.captures)
    return sim, faulty, clean, bad


def _assert_finite_outputs(calibration, folder):
    """Every number of every JSON output is finite (json.dumps would write NaN or Infinity otherwise)."""
    write_arm_outputs(calibration, folder)
    for name in ("calibration.json", "report.json"):
        text = (folder / name).read_text()
        assert "NaN" not in text and "Infinity" not in text, name
        json.loads(text, parse_constant=lambda token: pytest.fail(f"{name}: {token}"))


@pytest.mark.parametrize("method", ["fused", "thesis"])
def test_missing_samples_and_bursts_cost_what_the_lost_samples_cost(tmp_path, method):
    """Three robots other than the samples (7-axis Panda, 6-axis Kinova, the Stanford arm with its prismatic
    joint), 5 % of samples missing at random and one 20-60 frame burst per marker per sweep: the TCP RMS over
    seeds stays within 1.25 times the clean sessions' (the session bound grows by about 1.1 here)."""
    for robot in ("panda", "kinova", "stanford_arm"):
        clean, gappy = [], []
        for seed in ((0, 1) if method == "fused" else range(6)):   # the thesis estimator scatters more (and is fast)
            sim, faulty, a, b = _pair(tmp_path, robot, seed, GAPS, method, noise=0.5e-3, frames=300)
            clean.append(tcp_rms(sim, a, count=300))
            gappy.append(tcp_rms(faulty, b, count=300))
            assert b.verdict.status != "failed", (robot, seed, b.verdict.reasons)
        ratio = math.sqrt(np.mean(np.square(gappy)) / np.mean(np.square(clean)))
        assert ratio < 1.25, (robot, clean, gappy)


@pytest.mark.parametrize("method", ["fused", "thesis"])
def test_noise_free_with_gaps_is_still_exact(tmp_path, method):
    sim, faulty, _, calibration = _pair(tmp_path, "panda", 3, GAPS, method, noise=0.0, frames=150)
    assert tcp_rms(faulty, calibration, count=100) < 1e-9
    assert max(calibration.forward_rms) < 1e-9


def test_spikes_are_left_out_and_listed(tmp_path):
    sim, faulty, clean, bad = _pair(tmp_path, "ur5", 2, dict(spikes=0.005), noise=0.5e-3, frames=300)
    assert tcp_rms(faulty, bad) < 1.5 * tcp_rms(sim, clean)
    injected = sum(fault["count"] for fault in faulty.faults if fault["kind"] == "spikes")
    listed = sum(entry["spikes"] + entry["outliers"] for entry in bad.rejected)
    assert injected > 50 and 0.9 * injected <= listed <= injected + 10
    assert any("spike(s) left out" in w for w in bad.warnings)
    _assert_finite_outputs(bad, tmp_path / "out")


def test_label_swaps_are_swapped_back_and_named(tmp_path):
    sim, faulty, clean, bad = _pair(tmp_path, "ur5", 2, dict(swaps=1, swap_length=60), noise=0.5e-3, frames=300)
    assert tcp_rms(faulty, bad) < 1.5 * tcp_rms(sim, clean)
    for fault in faulty.faults:
        a, b = fault["markers"]
        first, last = fault["frames"]
        named = [w for w in bad.warnings if f"sweep of joint {fault['sweep']} " in w and f"'{a}'" in w and f"'{b}'" in w]
        assert named and f"frames {first + 1}-{last + 1}" in named[0], (fault, bad.warnings)


def test_every_fault_at_once_and_a_swap_ending_inside_an_occlusion(tmp_path):
    """Gaps, bursts, spikes and swaps together (UR5, seed 5; the last review's session): a swap of the TCP marker
    ended while it was occluded and its partner's burst began at once, so no sample showed the swap end; the
    swap was read as lasting to the end of the capture and the session refused ("the markers turned 18.2 deg").
    Now the swap is exchanged back over exactly its frames and the TCP error stays within 1.5 times the clean
    session's."""
    sim, session = simulated(tmp_path, "ur5", seed=5)
    faulty = with_faults(sim, np.random.default_rng(5), dropout=0.05, bursts=1, spikes=0.005, swaps=1)
    clean = calibrate_arm(session, captures=sim.captures)
    bad = calibrate_arm(session, captures=faulty.captures)
    assert bad.verdict.status != "failed", bad.verdict.reasons
    assert tcp_rms(faulty, bad) < 1.5 * tcp_rms(sim, clean)
    swap = next(f for f in faulty.faults if f["kind"] == "swap" and f["sweep"] == 4)
    first, last = swap["frames"]
    assert any("sweep of joint 4 " in w and f"frames {first + 1}-{last + 1}" in w for w in bad.warnings), bad.warnings


@pytest.mark.parametrize("robot", ["ur3", "xarm7", "kuka_kr6_r900"])
def test_swaps_with_occlusions_on_other_robots_keep_the_calibration(tmp_path, robot):
    """3 % missing, a burst per marker, spikes and a swap per sweep (most swaps begin or end while a marker is
    occluded, as optical systems swap labels): the default's verdict never fails and it keeps its clean accuracy
    within 1.6 times in every session; the thesis method (no robust fit: it loses more with the missing samples
    alone) within 3 times in the sessions it does not fail, and it fails only where an exchange is named as
    unresolved. Before the rigid-distance search: UR3, xArm7, KUKA with the default's TCP as good but the
    verdict failed (markers 'contradicting the model'), the thesis method 5-30 mm off."""
    errors = {"fused": [], "thesis": []}
    for seed in (11, 12):
        sim, session = simulated(tmp_path / f"{robot}{seed}", robot, seed=seed, noise=0.3e-3, frames=300)
        faulty = with_faults(sim, np.random.default_rng(seed), dropout=0.03, bursts=1, spikes=0.003, swaps=1)
        for method in errors:
            clean = calibrate_arm(session, ArmOptions(method=method), captures=sim.captures)
            bad = calibrate_arm(session, ArmOptions(method=method), captures=faulty.captures)
            unresolved = [r for r in bad.verdict.reasons if "no second exchange was seen" in r]
            if method == "thesis" and bad.verdict.status == "failed":
                # a swap that ended while both markers were occluded cannot be told; it is named, not repaired,
                # and the seed's method (no robust fit) fails on it (xArm7, seed 11, joint 6)
                assert unresolved, (robot, seed, bad.verdict.reasons)
                continue
            assert bad.verdict.status != "failed", (robot, seed, method, bad.verdict.reasons)
            errors[method].append((tcp_rms(sim, clean, count=300), tcp_rms(sim, bad, count=300)))
    # the default judged every session, the thesis method at least one (no vacuous pass over empty lists)
    assert len(errors["fused"]) == 2 and errors["thesis"], (robot, errors)
    assert all(bad < 1.6 * clean for clean, bad in errors["fused"]), errors
    assert all(bad < 3.0 * clean for clean, bad in errors["thesis"]), errors       # measured: at most 2.3 times


def test_a_joint_off_home_during_another_sweep_is_estimated_and_named(tmp_path):
    offset = math.radians(0.2)
    sim, session = simulated(tmp_path / "clean", "ur5", seed=2, noise=0.5e-3, frames=300)
    off, _ = simulated(tmp_path / "off", "ur5", seed=2, noise=0.5e-3, frames=300, off_home=((3, 1, offset),))
    clean = calibrate_arm(session, captures=sim.captures)
    calibration = calibrate_arm(session, captures=off.captures)
    assert calibration.verdict.status == "suspect"
    assert any("joint 2 sat +0.2" in reason and "sweep of joint 4" in reason for reason in calibration.verdict.reasons)
    ((group, joint), (value, std)), = calibration.refinement.offsets.items()
    assert (calibration.refinement_group_joint(group), joint) == (4, 1) and abs(value - offset) < 5 * std
    assert tcp_rms(off, calibration) < 1.5 * tcp_rms(sim, clean)
    _assert_finite_outputs(calibration, tmp_path / "out")


def test_a_knocked_marker_is_found_named_and_given_its_own_position(tmp_path):
    shift = np.array([0.002, 0.0, 0.0])
    sim, session = simulated(tmp_path / "clean", "ur5", seed=2, noise=0.5e-3, frames=300)
    knocked, _ = simulated(tmp_path / "k", "ur5", seed=2, noise=0.5e-3, frames=300, knocks=(("L5_A", 3, shift),))
    clean = calibrate_arm(session, captures=sim.captures)
    calibration = calibrate_arm(session, captures=knocked.captures)
    assert calibration.verdict.status == "suspect"
    assert any("marker 'L5_A' moved 2.0" in reason and "sweep of joint 3" in reason and "sweep of joint 4" in reason
               for reason in calibration.verdict.reasons), calibration.verdict.reasons
    ((label, first), (value, std)), = calibration.refinement.shifts.items()
    assert label == "L5_A" and calibration.refinement_group_joint(first) == 4
    assert np.abs(value - shift).max() < 5 * std.max() + 1e-5
    assert tcp_rms(knocked, calibration) < 1.5 * tcp_rms(sim, clean)


@pytest.mark.parametrize("method", ["fused", "thesis"])
def test_a_wrong_end_sign_fails_naming_the_joint(tmp_path, method):
    sim, session = simulated(tmp_path, "ur5", seed=2, noise=0.5e-3, frames=300)
    sweeps = list(session.sweeps)
    sweeps[1] = replace(sweeps[1], end=sweeps[1].start - (sweeps[1].end - sweeps[1].start))
    calibration = calibrate_arm(replace(session, sweeps=tuple(sweeps)), ArmOptions(method=method), captures=sim.captures)
    assert calibration.verdict.status == "failed"
    assert any(reason.startswith("joint 2: the fitted axis points opposite to the nominal's")
               for reason in calibration.verdict.reasons)


def test_a_capture_copied_under_two_names_is_refused(tmp_path):
    sim, session = simulated(tmp_path, "ur5", seed=2, noise=0.5e-3, frames=100)
    captures = dict(sim.captures, **{"joint2.c3d": sim.captures["joint1.c3d"]})
    with pytest.raises(FitError, match=r"sweep of joint 2 \(joint2.c3d\) holds the same marker data as the sweep of "
                                       r"joint 1 \(joint1.c3d\)"):
        calibrate_arm(session, captures=captures)


def test_a_marker_table_that_contradicts_the_data_fails_naming_the_marker(tmp_path):
    sim, session = simulated(tmp_path, "ur5", seed=2, noise=0.5e-3, frames=200)
    calibration = calibrate_arm(replace(session, markers={1: ("TCP",)}), captures=sim.captures)
    assert calibration.verdict.status == "failed"
    assert any("samples of marker 'TCP' contradict the calibrated model" in r for r in calibration.verdict.reasons)
    _assert_finite_outputs(calibration, tmp_path / "out")


def test_a_clean_session_is_ok_and_its_residuals_agree(tmp_path):
    sim, session = simulated(tmp_path, "melfa_rv2a", seed=4, noise=0.5e-3, frames=300)
    calibration = calibrate_arm(session, captures=sim.captures)
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    for row in calibration.residuals:
        assert 0.95 < row.consistency < 1.1 and 0.85 < row.noise_ratio < 1.15
        assert row.model_rms == pytest.approx(math.sqrt(3) * 0.5e-3, rel=0.1)
    assert not calibration.rejected and not calibration.swaps


def test_a_marker_the_fused_fit_leaves_out_entirely_is_written_as_not_determined(tmp_path):
    """xArm7 seed 11: a swap of L7_A/L7_B that ends inside an occlusion is named, not repaired, and the robust
    fused fit of joint 6 leaves out every sample of both markers. Before: their circles' MSE was the mean of
    nothing (NaN), the writer refused calibration.json ('axes[5].circle_rms_m is nan') and nothing was written."""
    sim, session = simulated(tmp_path / "x", "xarm7", seed=11, noise=0.3e-3, frames=300)
    faulty = with_faults(sim, np.random.default_rng(11), dropout=0.03, bursts=1, spikes=0.003, swaps=1)
    bad = calibrate_arm(session, captures=faulty.captures)
    left_out = [label for label, circle in bad.axes[5].circles.items() if circle.n_used == 0]
    assert left_out, "the scenario no longer leaves a marker out entirely: pick another"
    out = write_arm_outputs(bad, tmp_path / "out")
    document = json.loads((out / "calibration.json").read_text())
    assert math.isfinite(document["axes"][5]["circle_rms_m"])
    markers = next(p for p in document["plots"] if p["joint"] == 6)["markers"]
    assert all(markers[label]["mse_m2"] is None for label in left_out)
    assert any("no second exchange was seen" in reason for reason in bad.verdict.reasons)
    assert all(any(f"left out every sample of marker '{label}'" in w for w in bad.warnings) for label in left_out)


def test_an_arc_refused_after_an_unrepaired_exchange_names_the_exchange(tmp_path):
    """Panda, two overlapping swaps of L7_B in the last sweep (with L5_B, then L5_A): the exchanges are not all
    repaired and the fitted arc contradicts the readings. The refusal used to blame only 'end', 'home' and
    joint_units; it names the unrepaired exchanges first."""
    from calibrate.io.session import load_arm_session
    from calibrate.kinematics.chain import load_model
    from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session

    sim = simulate_arm(load_model("panda"), np.random.default_rng(1), robot="panda",
                       options=ArmSimulationOptions(noise=0.5e-3, frames=500), seed=1)
    faulty = with_faults(sim, np.random.default_rng(101), swaps=2, swap_length=60)
    assert any(f["kind"] == "swap" and f["sweep"] == 7 for f in faulty.faults)
    session = load_arm_session(write_arm_session(faulty, tmp_path / "s"))
    with pytest.raises(FitError, match=r"sweep of joint 7 .*the labels of markers .*'L7_B'.* were exchanged and not "
                                       r"exchanged back \(not repaired\), which can explain it.*else check 'end'"):
        calibrate_arm(session, captures=faulty.captures)


def test_single_frame_spikes_are_reported_as_spikes_and_only_they(tmp_path):
    """Three single-frame jumps of 20 noise sigmas in one marker of the first sweep: the rejected table lists
    exactly those three as that marker's spikes (not as outliers of a fit), and no other sample as a spike."""
    noise = 2e-4
    sim, session = simulated(tmp_path, "melfa_rv2a", seed=3, noise=noise)
    name = sim.sweep_file(0)
    capture = sim.captures[name]
    label = capture.labels[0]
    positions = capture.positions.copy()
    frames = positions.shape[0]
    spiked = [frames // 4, frames // 2, 3 * frames // 4]
    direction = np.array([1.0, -1.0, 1.0]) / math.sqrt(3.0)
    for f in spiked:
        positions[f, 0] += 20 * noise * direction
    captures = dict(sim.captures, **{name: replace(capture, positions=positions)})
    calibration = calibrate_arm(session, captures=captures)
    rows = [row for row in calibration.rejected if row["spikes"]]
    assert [(row["file"], row["marker"], row["spikes"]) for row in rows] == [(name, label, len(spiked))], rows


def test_calibration_json_gives_an_exchange_by_its_first_and_last_frame_one_based(tmp_path):
    """calibration.json's swaps: frames [first, last] 1-based, as the warnings say them and as a C3D viewer
    counts (the simulator's exchange of frames f0..f1, 0-based, is frames f0 + 1..f1 + 1)."""
    from calibrate.arm.outputs import calibration_dict

    sim, session = simulated(tmp_path / "ur5", "ur5", seed=2, noise=0.5e-3, frames=300)
    faulty = with_faults(sim, np.random.default_rng(102), swaps=1, swap_length=60)
    calibration = calibrate_arm(session, ArmOptions(), captures=faulty.captures)
    listed = calibration_dict(calibration)["swaps"]
    injected = [fault for fault in faulty.faults if fault["kind"] == "swap"]
    assert injected and len(listed) == len(injected)
    for fault in injected:
        first, last = fault["frames"]
        entry = next(e for e in listed if e["joint"] == fault["sweep"])
        assert entry["frames"] == [first + 1, last + 1] and sorted(entry["markers"]) == sorted(fault["markers"])
