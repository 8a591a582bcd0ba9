"""The captures' scale (issue 27, item 5): a declared scale bar fixes it, the summary measures it.

A capture system 0.5 % off in scale costs 8 mm at the tool on a UR5 and leaves every residual as
clean as the true one (the review: `ok` on every robot). The truth here is the simulator's; the
capture system's error is the captures multiplied by 1.005 after the fact, the bar two static
markers 500 mm apart with the same noise.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner
from support import simulated, tcp_rms

from calibrate.arm.outputs import summary_lines
from calibrate.arm.pipeline import calibrate_arm
from calibrate.arm.scale import common_scale, measure_scale
from calibrate.errors import SessionError
from calibrate.io.capture import Capture
from calibrate.io.session import ScaleBar, load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.dh import dh_chain_rows
from calibrate.simulate.arm import write_arm_session
from cli import main

BAR = '\n[scale_bar]\nmarkers = ["BAR1", "BAR2"]\nlength_mm = 500.0\nstd_mm = 0.01\n'


def with_bar(sim, scale, per_capture=None, noise=0.5e-3):
    """The captures as a capture system off in ``scale`` records them, a 500 mm bar lying in each."""
    rng = np.random.default_rng(7)
    a = np.array([0.6, -0.4, 0.0])
    captures = {}
    for name, capture in sorted(sim.captures.items()):
        factor = (per_capture or {}).get(name, scale)
        bar = np.stack([np.tile(a, (capture.n_frames, 1)), np.tile(a + [0.5, 0.0, 0.0], (capture.n_frames, 1))], axis=1)
        positions = np.concatenate([capture.positions, bar + rng.normal(0.0, noise, bar.shape)], axis=1)
        captures[name] = replace(capture, labels=capture.labels + ("BAR1", "BAR2"), positions=positions * factor)
    return replace(sim, captures=captures)


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ur5")
    sim, plain = simulated(folder, "ur5", seed=1, noise=0.5e-3, frames=300)
    (folder / "session.toml").write_text((folder / "session.toml").read_text() + BAR)
    return sim, plain, load_arm_session(folder)


def test_a_scale_bar_fixes_a_capture_system_off_by_half_a_percent(sessions):
    sim, plain, barred = sessions
    clean = calibrate_arm(plain, captures=sim.captures)
    off = with_bar(sim, 1.005)
    blind = calibrate_arm(plain, captures=off.captures)
    assert tcp_rms(sim, blind) > 20 * tcp_rms(sim, clean)              # the fault is real, and residuals cannot see it
    (line,) = [line for line in summary_lines(blind) if line.startswith("lengths / nominal:")]
    assert "declare a [scale_bar]" in line                               # ... so the summary measures the scale
    fixed = calibrate_arm(barred, captures=off.captures)
    assert fixed.verdict.status == "ok", fixed.verdict.reasons
    assert tcp_rms(sim, fixed) < 1.5 * tcp_rms(sim, clean)
    reading = fixed.scale_bar
    assert abs(reading.factor - 1 / 1.005) < 4 * reading.factor_std and reading.consistent
    assert any("read the scale bar 0.49" in w or "read the scale bar 0.50" in w for w in fixed.warnings), fixed.warnings
    assert any(line.startswith("scale bar BAR1-BAR2: 500.000") for line in summary_lines(fixed))


def test_captures_whose_bar_lengths_disagree_fail_naming_them(sessions):
    sim, _, barred = sessions
    calibration = calibrate_arm(barred, captures=with_bar(sim, 1.005, {"joint3.c3d": 1.0}).captures)
    assert calibration.verdict.status == "failed"
    assert calibration.verdict.reasons[0].startswith("the scale bar BAR1-BAR2 measured different lengths")
    assert "joint3.c3d 500.0" in calibration.verdict.reasons[0]
    # the same bar at the same scale everywhere is one factor, whatever the scale
    assert calibrate_arm(barred, captures=with_bar(sim, 1.0).captures).scale_bar.consistent


def test_the_bar_reading_is_exact_without_noise_and_the_common_scale_too():
    frames = 50
    a, b = np.zeros((frames, 3)), np.tile([0.3, 0.4, 0.0], (frames, 1))           # 0.5 m apart
    capture = Capture(labels=("A", "B"), positions=np.stack([a, b], axis=1) * 1.01, rate=100.0)
    reading = measure_scale(ScaleBar(markers=("A", "B"), length=0.5, std=1e-5), {"c.c3d": capture})
    assert reading.factor == pytest.approx(1 / 1.01, abs=1e-12) and reading.measured == pytest.approx(0.505, abs=1e-12)
    nominal = load_model("ur10")
    rows, _ = dh_chain_rows(nominal, np.zeros(6))
    scaled = [replace(row, a=1.01 * row.a, d=1.01 * row.d) for row in rows]
    found = common_scale(scaled, rows, [{} for _ in rows])
    assert found["to_nominal"] == pytest.approx(1.01, abs=1e-12) and found["std"] < 1e-12 and found["lengths"] >= 3
    with pytest.raises(SessionError, match="markers 'A' and 'C' are not both seen"):
        measure_scale(ScaleBar(markers=("A", "C"), length=0.5, std=1e-5), {"c.c3d": capture})


def test_captures_are_one_scale_within_the_spread_limit_and_two_beyond_it():
    """Noise-free bars (their sigmas alone would call any difference significant): captures whose lengths differ by
    less than SCALE_SPREAD of the bar are one scale, beyond it not; whatever the constant, 0.2 % (1 mm over the
    500 mm bar, 8 mm at a UR5's tool) is two scales and 0.02 % one."""
    from calibrate.arm.scale import SCALE_SPREAD

    def reading(share):
        captures = {}
        for name, length in (("a.c3d", 0.5), ("b.c3d", 0.5 * (1 + share))):
            ends = np.stack([np.zeros((30, 3)), np.tile([length, 0.0, 0.0], (30, 1))], axis=1)
            captures[name] = Capture(labels=("A", "B"), positions=ends, rate=100.0)
        return measure_scale(ScaleBar(markers=("A", "B"), length=0.5, std=1e-5), captures)

    assert reading(0.98 * SCALE_SPREAD).consistent and not reading(1.02 * SCALE_SPREAD).consistent
    assert reading(2e-4).consistent and not reading(2e-3).consistent


@pytest.mark.parametrize("entry, message", [
    ('markers = ["BAR1"]\nlength_mm = 500.0\nstd_mm = 0.01', "expected the labels of two different markers"),
    ('markers = ["BAR1", "BAR1"]\nlength_mm = 500.0\nstd_mm = 0.01', "expected the labels of two different markers"),
    ('markers = ["BAR1", "BAR2"]\nlength_mm = 0.5\nstd_mm = 0.001', r"scale_bar: length_mm: expected the distance"),
    ('markers = ["BAR1", "BAR2"]\nlength_mm = 500.0\nstd_mm = 0.0', "scale_bar: std_mm: expected a positive"),
    ('markers = ["BAR1", "BAR2"]\nlength_mm = 500.0', r"scale_bar: std_mm: missing \(required\)"),
    ('markers = ["BAR1", "BAR2"]\nlength = 500.0\nstd_mm = 0.01', "scale_bar: length: unknown key"),
    ('markers = ["BAR1", "BAR2"]\nlength_mm = 500.0\nstd_mm = 0.01\ncapture = "bar.c3d"', "bar.c3d"),
])
def test_a_wrong_scale_bar_entry_is_refused_naming_the_key(tmp_path, entry, message):
    sim, _ = simulated(tmp_path, "ur5", seed=1, frames=20)
    (tmp_path / "session.toml").write_text((tmp_path / "session.toml").read_text() + "\n[scale_bar]\n" + entry + "\n")
    with pytest.raises(SessionError, match=message):
        load_arm_session(tmp_path)


def test_calibrate_arm_with_a_scale_bar_end_to_end(sessions, tmp_path):
    sim, _, _ = sessions
    folder = tmp_path / "session"
    write_arm_session(with_bar(sim, 1.005), folder)
    (folder / "session.toml").write_text((folder / "session.toml").read_text() + BAR)
    result = CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert "scale bar BAR1-BAR2: 500.000" in result.output and "lengths / nominal:" in result.output
    document = json.loads((tmp_path / "out" / "calibration.json").read_text())
    scale = document["length_scale"]
    assert abs(scale["scale_bar"]["factor"] - 1 / 1.005) < 4 * scale["scale_bar"]["factor_std"]
    assert abs(scale["nominal"]["to_nominal"] - 1.0) < 3 * scale["nominal"]["std"]


def test_a_bar_whose_length_varies_from_frame_to_frame_is_refused(sessions):
    """Review: two markers on two links declared as a bar in a capture of their own went unnoticed (factor 0.94)."""
    sim, _, barred = sessions
    captures = {}
    for name, capture in with_bar(sim, 1.0).captures.items():
        positions = capture.positions.copy()
        positions[:, -1, 0] += 0.003 * np.sin(np.linspace(0.0, 6.0, capture.n_frames))    # BAR2 swings 3 mm
        captures[name] = replace(capture, positions=positions)
    calibration = calibrate_arm(barred, captures=captures)
    assert calibration.verdict.status == "failed"
    assert any("they are not on one rigid bar" in r for r in calibration.verdict.reasons)
    assert calibration.scale_bar.spread > 0.002


def test_a_loosely_known_bar_is_said(sessions, tmp_path):
    sim, _, _ = sessions
    folder = tmp_path / "loose"
    write_arm_session(with_bar(sim, 1.0), folder)
    (folder / "session.toml").write_text((folder / "session.toml").read_text() + BAR.replace("std_mm = 0.01", "std_mm = 1.0"))
    calibration = calibrate_arm(load_arm_session(folder), captures=with_bar(sim, 1.0).captures)
    assert any("fixes the scale only to" in w for w in calibration.warnings)
    tight = calibrate_arm(sessions[2], captures=with_bar(sim, 1.0).captures)
    assert not any("fixes the scale only to" in w for w in tight.warnings)
