"""The simulator: seeded, faithful to its truth, and its sessions read back within the noise."""

from __future__ import annotations

import json
import math

import numpy as np

from calibrate.io.c3d import read_c3d
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session


def _sim(seed=0, **options):
    return simulate_arm(load_model("melfa_rv2a"), np.random.default_rng(seed), robot="melfa_rv2a",
                        options=ArmSimulationOptions(**options), seed=seed)


def test_simulate_arm_same_seed_same_bytes(tmp_path):
    write_arm_session(_sim(5, frames=60, validation_poses=2, dropout=0.05), tmp_path / "a")
    write_arm_session(_sim(5, frames=60, validation_poses=2, dropout=0.05), tmp_path / "b")
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir())
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    write_arm_session(_sim(6, frames=60), tmp_path / "c")
    assert (tmp_path / "c" / "joint1.c3d").read_bytes() != (tmp_path / "a" / "joint1.c3d").read_bytes()


def test_simulate_arm_noise_free_markers_turn_about_the_true_axis():
    sim = _sim(1, noise=0.0)
    truth_points, truth_dirs = sim.true_chain.axis_lines(sim.home)
    for i in range(6):
        capture = sim.captures[sim.sweep_file(i)]
        point = sim.base[:3, :3] @ truth_points[i] + sim.base[:3, 3]
        direction = sim.base[:3, :3] @ truth_dirs[i]
        moving = [label for label, link in sim.marker_links.items() if link > i]
        assert moving, f"no marker moves in sweep {i + 1}"
        for label in moving:
            path = capture.marker(label) - point
            height = path @ direction
            radius = np.linalg.norm(path - height[:, None] * direction, axis=1)
            assert np.ptp(height) < 1e-12 and np.ptp(radius) < 1e-12
        still = [label for label, link in sim.marker_links.items() if link <= i]
        for label in still:
            assert np.ptp(capture.marker(label), axis=0).max() < 1e-12


def test_simulate_arm_markers_stay_off_every_axis_that_moves_them():
    sim = _sim(2)
    points, directions = sim.true_chain.axis_lines(sim.home)
    positions = sim.true_marker_positions(sim.home[None])
    for label, link in sim.marker_links.items():
        if label == "TCP":
            continue
        world = np.linalg.solve(sim.base, np.append(positions[label][0], 1.0))[:3]
        for k in range(link):
            offset = world - points[k]
            assert np.linalg.norm(offset - offset @ directions[k] * directions[k]) >= 0.03


def test_simulated_session_reads_back_within_the_noise(tmp_path):
    sigma = 1e-3
    sim = _sim(3, noise=sigma, frames=400)
    write_arm_session(sim, tmp_path)
    session = load_arm_session(tmp_path)
    residuals = []
    for sweep in session.sweeps:
        capture = read_c3d(sweep.capture)
        q = np.tile(session.home, (capture.n_frames, 1))
        q[:, sweep.joint] = sweep.start + (sweep.end - sweep.start) * (0.5 - 0.5 * np.cos(np.linspace(0, math.pi, capture.n_frames)))
        truth = sim.true_marker_positions(q)
        residuals.append(np.stack([capture.marker(label) - truth[label] for label in capture.labels]).ravel())
    residuals = np.concatenate(residuals)
    assert abs(residuals.mean()) < 5e-5
    assert 0.97 * sigma < residuals.std() < 1.03 * sigma


def test_simulate_arm_dropouts_occlusions_offset_and_readings():
    sim = _sim(4, noise=0.0, dropout=0.1, occlusion_bursts=2, frame_offset=(0.01, -0.02, 0.03), readings=True, frames=300)
    capture = sim.captures["joint2.c3d"]
    missing = np.isnan(capture.positions).any(axis=2).mean()
    assert 0.1 < missing < 0.45
    q = np.tile(sim.home, (300, 1))
    q[:, 1] = sim.home[1] + (sim.sweep_ends[1] - sim.home[1]) * (0.5 - 0.5 * np.cos(np.linspace(0, math.pi, 300)))
    truth = sim.true_marker_positions(q)["L3_A"]
    seen = ~np.isnan(capture.marker("L3_A")[:, 0])
    np.testing.assert_allclose(capture.marker("L3_A")[seen] - truth[seen], np.tile([0.01, -0.02, 0.03], (seen.sum(), 1)), atol=1e-12)
    np.testing.assert_allclose(capture.analog("q2").samples, np.degrees(q[:, 1]), atol=1e-12)
    assert capture.analog("q2").unit == "deg"


def test_truth_json_holds_the_true_robot(tmp_path):
    sim = _sim(7, frames=40)
    write_arm_session(sim, tmp_path)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["format"] == 1 and truth["seed"] == 7
    np.testing.assert_allclose(truth["base"], sim.base)
    assert set(truth["markers"]) == set(sim.marker_links)
    assert truth["markers"]["L4_B"]["link"] == 4
    np.testing.assert_allclose(truth["joints"][2]["origin"], sim.true_chain.joints[2].origin)
    # the perturbation is of the requested size: not zero, a few mm at most
    offsets = [np.linalg.norm(np.array(t["origin"])[:3, 3] - j.origin[:3, 3]) for t, j in zip(truth["joints"], sim.nominal.joints)]
    assert 0 < max(offsets) < 0.02


def test_truth_json_carries_the_true_dh_table_in_the_nominal_gauge(tmp_path):
    from calibrate.kinematics.chain import DHRow, chain_from_dh

    sim = _sim(8, frames=40)
    write_arm_session(sim, tmp_path)
    table = json.loads((tmp_path / "truth.json").read_text())["dh"]
    rows = [DHRow(j["name"], j["type"], j["a"], j["alpha"], j["d"], j["theta"], j["beta"], convention=j["convention"])
            for j in table["joints"]]
    chain = chain_from_dh(rows, tool_point=table["tool_point"])
    q = sim.true_chain.random_configurations(50, np.random.default_rng(0))
    expected = (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
    np.testing.assert_allclose((np.array(table["base"]) @ chain.tool_pose(q))[:, :3, 3], expected, atol=1e-12)
    assert rows[-1].a == sim.nominal.dh[-1].a  # the last row is the nominal's gauge


def test_simulate_arm_dwell_rests_at_both_ends_of_each_sweep_and_the_default_has_none():
    """An operator rests at home before a sweep and at its end after it: the markers stand still there (noise-free
    to 1e-12), the readings say the same, and the motion between is the cosine profile over the frames left."""
    frames, dwell = 200, 0.3                       # 30 frames at 100 Hz at each end
    sim = _sim(2, noise=0.0, frames=frames, dwell=dwell, readings=True)
    plain = _sim(2, noise=0.0, frames=frames)
    rest = 30
    for i in (1, 4):
        capture = sim.captures[sim.sweep_file(i)]
        q = sim.sweep_readings(i)
        assert q.shape == (frames, 6)
        np.testing.assert_allclose(q[:rest + 1, i], sim.home[i], atol=1e-15)
        np.testing.assert_allclose(q[-rest - 1:, i], sim.sweep_ends[i], atol=1e-15)
        assert np.all(np.abs(np.diff(q[rest:-rest, i])) > 0)                # moving strictly between the dwells
        np.testing.assert_allclose(capture.analog(f"q{i + 1}").samples, np.degrees(q[:, i]), atol=1e-12)
        label = next(label for label, link in sim.marker_links.items() if link > i)
        path = capture.marker(label)
        assert np.ptp(path[:rest + 1], axis=0).max() < 1e-12 and np.ptp(path[-rest - 1:], axis=0).max() < 1e-12
        assert np.ptp(path[rest + 1:-rest - 1], axis=0).max() > 1e-2
        # without a dwell the sweep moves from its second frame to its second last
        still = plain.sweep_readings(i)[:, i]
        assert still[1] != still[0] and still[-2] != still[-1]
        np.testing.assert_allclose(still, sim.home[i] + (sim.sweep_ends[i] - sim.home[i])
                                   * (0.5 - 0.5 * np.cos(np.linspace(0, math.pi, frames))), atol=1e-15)


def test_a_dwell_that_leaves_a_sweep_no_motion_is_refused_naming_the_option(tmp_path):
    import pytest
    from click.testing import CliRunner

    from cli import main

    with pytest.raises(ValueError, match=r"dwell: 1 s is 100 frames at 100 Hz at each end of a 200-frame sweep"):
        _sim(1, frames=200, dwell=1.0)
    result = CliRunner().invoke(main, ["simulate", "arm", "ur5", "-o", str(tmp_path / "s"), "--frames", "200",
                                       "--dwell-s", "0.96"])
    assert result.exit_code == 2 and "--dwell-s" in result.output and "leaving 8 frames of motion" in result.output
    ok = CliRunner().invoke(main, ["simulate", "arm", "ur5", "-o", str(tmp_path / "t"), "--frames", "100",
                                   "--dwell-s", "0.2", "--quiet"])
    assert ok.exit_code == 0, ok.output
    capture = read_c3d(tmp_path / "t" / "joint2.c3d")
    moving = np.linalg.norm(np.diff(capture.marker("TCP"), axis=0), axis=1)
    assert moving[:19].max() < 5e-3 and moving[30:70].min() > 5e-3     # still (noise only) for 20 frames, then moving
