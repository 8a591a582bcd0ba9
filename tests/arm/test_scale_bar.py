"""The captures' scale (issue 27, item 5): a declared scale bar fixes it, the summary measures it.

A capture system 0.5 % off in scale costs 8 mm at the tool on a UR5 and leaves every residual as
clean as the true one (the review: `ok` on every robot). The truth here is the simulator's; the
capture system's error is the captures multiplied by 1.005 after the fact, the bar two static
markers 500 mm apart with the same noise.
"""

from __future__ import annotations

import json
import math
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


def with_bar(sim, scale, per_capture=None, noise=0.5e-3, length=0.5):
    """The captures as a capture system off in ``scale`` records them, a bar of ``length`` (m) lying in each."""
    rng = np.random.default_rng(7)
    a = np.array([0.6, -0.4, 0.0])
    captures = {}
    for name, capture in sorted(sim.captures.items()):
        factor = (per_capture or {}).get(name, scale)
        bar = np.stack([np.tile(a, (capture.n_frames, 1)), np.tile(a + [length, 0.0, 0.0], (capture.n_frames, 1))],
                       axis=1)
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


def test_the_bars_std_is_in_the_lengths_and_the_tool_points_stds(sessions, tmp_path):
    """Review: a 58 mm bar left a2 seven of its stated stds off (the bar's sigma was in no parameter's). Here a
    58 mm bar declared 58.1 ± 0.05 mm (its length off by two of its stated sigmas, 0.17 %): every length comes out
    0.17 % long, and the stds say so; the angles' stay those of the session without the bar."""
    from calibrate.simulate.arm import true_dh_table

    sim, plain, _ = sessions
    folder = tmp_path / "short"
    short = with_bar(sim, 1.0, length=0.058)
    write_arm_session(short, folder)
    entry = BAR.replace("length_mm = 500.0", "length_mm = 58.1").replace("std_mm = 0.01", "std_mm = 0.05")
    (folder / "session.toml").write_text((folder / "session.toml").read_text() + entry)
    barred = calibrate_arm(load_arm_session(folder), captures=short.captures)
    unbarred = calibrate_arm(plain, captures=sim.captures)
    share = barred.scale_bar.factor_std / barred.scale_bar.factor
    assert 8e-4 < share < 1.1e-3                                       # the declared 8.6e-4 and the reading's
    truth = true_dh_table(sim).rows
    a2, std = barred.rows[1].a, barred.std[1]["a"]
    assert std > 10 * unbarred.std[1]["a"] and std == pytest.approx(math.hypot(unbarred.std[1]["a"], share * a2),
                                                                    rel=0.05)
    assert 1.0 < abs(a2 - truth[1].a) / std < 3.0                     # off by the bar's two sigmas, and said
    assert barred.std[1]["alpha"] == pytest.approx(unbarred.std[1]["alpha"], rel=0.05)    # an angle does not scale
    q = sim.true_chain.random_configurations(30, np.random.default_rng(4))
    error = barred.tool_positions(q) - (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
    covariance = barred.tool_covariance(q)
    distance = np.sqrt(np.einsum("mi,mij,mj->m", error, np.linalg.inv(covariance), error))
    assert np.linalg.norm(error, axis=1).min() > 1e-3 and distance.max() < 3.5     # mm off, within its stated std
    assert np.linalg.norm(barred.tool_std) > 2 * np.linalg.norm(unbarred.tool_std)    # the tool point on its link


def test_the_bar_screens_glitches_by_their_median_deviation():
    """A reflection taken for BAR2 in 15 of 300 frames (30 mm off) is left out of the bar's length: the length is
    that of the 285 others, where their plain mean would be 1.5 mm long."""
    from calibrate.arm.scale import bar_length

    rng = np.random.default_rng(11)
    a = np.tile([0.6, -0.4, 0.0], (300, 1)) + rng.normal(0.0, 0.5e-3, (300, 3))
    b = np.tile([1.1, -0.4, 0.0], (300, 1)) + rng.normal(0.0, 0.5e-3, (300, 3))
    b[100:115, 0] += 0.03
    capture = Capture(labels=("A", "B"), positions=np.stack([a, b], axis=1), rate=100.0)
    mean, std, frames, spread = bar_length(capture, ("A", "B"))
    assert frames == 285 and abs(mean - 0.5) < 3 * std and spread < 1e-3
    assert np.linalg.norm(a - b, axis=1).mean() - 0.5 > 20 * std       # what the screening removes


def test_the_declared_std_of_the_bar_is_in_its_factors():
    """A noise-free bar: the factor's std is the declared length's alone (0.05 mm on 500 mm: 1e-4); a noisy one
    adds the reading's, in quadrature."""
    frames = 200
    ends = np.stack([np.zeros((frames, 3)), np.tile([0.5, 0.0, 0.0], (frames, 1))], axis=1)
    exact = Capture(labels=("A", "B"), positions=ends, rate=100.0)
    loose = measure_scale(ScaleBar(markers=("A", "B"), length=0.5, std=5e-5), {"c.c3d": exact})
    assert loose.factor == pytest.approx(1.0, abs=1e-12) and loose.factor_std == pytest.approx(1e-4, rel=1e-6)
    noisy = Capture(labels=("A", "B"), positions=ends + np.random.default_rng(2).normal(0.0, 5e-4, ends.shape),
                    rate=100.0)
    reading = measure_scale(ScaleBar(markers=("A", "B"), length=0.5, std=5e-5), {"c.c3d": noisy})
    measured = reading.measured_std / reading.measured
    assert 1e-5 < measured < 1e-4
    assert reading.factor_std == pytest.approx(reading.factor * math.hypot(1e-4, measured), rel=1e-9)


def test_closed_form_stds_take_the_bars_share_of_each_length():
    from calibrate.arm.scale import with_scale_std

    rows, _ = dh_chain_rows(load_model("ur5"), np.zeros(6))
    std = [{"a": 1e-4, "alpha": 1e-3, "d": 2e-4, "theta": 1e-3, "beta": None} for _ in rows]
    reading = replace(measure_scale(ScaleBar(markers=("A", "B"), length=0.5, std=5e-4),
                                    {"c.c3d": Capture(labels=("A", "B"), positions=np.stack(
                                        [np.zeros((20, 3)), np.tile([0.5, 0.0, 0.0], (20, 1))], axis=1), rate=100.0)}))
    out = with_scale_std(std, rows, reading)
    assert out[1]["a"] == pytest.approx(math.hypot(1e-4, 1e-3 * rows[1].a), rel=1e-9)
    assert out[0]["d"] == pytest.approx(math.hypot(2e-4, 1e-3 * rows[0].d), rel=1e-9)
    assert out[1]["alpha"] == 1e-3 and out[1]["beta"] is None and with_scale_std(std, rows, None) is std


def test_the_common_scales_std_is_its_spread_over_seeded_lengths():
    """common_scale's std against the truth of its model: lengths s n + e with independent errors e of sigma give
    s with variance sigma^2 / (n . n); the mean of its squared std over 2000 seeded tables is that to 5 % (about
    1.4 % standard error), and |s - 1| / std is within 1 in 1 - 0.363 of the tables (Student's t, 5 dof)."""
    nominal = load_model("ur5")
    rows, _ = dh_chain_rows(nominal, nominal.home)
    status = [{key: "identified" for key in ("a", "alpha", "d", "theta", "beta")} for _ in rows]
    lengths = np.array([abs(getattr(row, key)) for row in rows for key in ("a", "d") if abs(getattr(row, key)) >= 0.05])
    sigma, rng = 1e-3, np.random.default_rng(11)
    variances, inside = [], 0
    for _ in range(2000):
        errors = iter(rng.normal(0.0, sigma, 2 * len(rows)))
        measured = [replace(row, a=row.a + next(errors) * np.sign(row.a), d=row.d + next(errors) * np.sign(row.d))
                    for row in rows]
        found = common_scale(measured, rows, status)
        assert found["lengths"] == len(lengths) == 6
        variances.append(found["std"] ** 2)
        inside += abs(found["to_nominal"] - 1.0) <= found["std"]
    assert abs(np.mean(variances) / (sigma ** 2 / (lengths @ lengths)) - 1.0) < 0.05
    assert abs(inside / 2000 - 0.637) < 0.035
