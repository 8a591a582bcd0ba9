"""Static poses in a plan (issue 25): their information adds to the sweeps', and the prediction of sweeps plus
poses is what calibrate arm reaches on simulated sessions of them.

The truth is the simulator's perturbed robot (``sim.true_chain`` at ``sim.base``); the prediction is made at the
nominal, so the comparison also measures how far the bound at the nominal stands for the truth's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.arm.model import free_parameters, tool_jacobian
from calibrate.kinematics.chain import load_model
from calibrate.plan import optimise
from calibrate.plan.cell import Cell, sphere
from calibrate.plan.predict import Plan, geometry, pose_information, predict

SIGMA = 0.5e-3


def _ur5_plan(frames=240, poses=30, seed=5):
    """The naive UR5 plan of a cell of ``frames`` (3 markers per link spread among 12 on a 150 mm sphere), with
    ``poses`` random configurations within the limits as static poses; (geo, plan, working)."""
    nominal = load_model("ur5")
    home = nominal.home if nominal.home is not None else nominal.limits.mean(axis=1)
    working = nominal.random_configurations(30, np.random.default_rng(99))
    cell = Cell(noise=SIGMA, readings=False, markers_per_link=3, max_sweep=math.radians(170), home=home,
                ranges=nominal.limits, frames=frames, rate=100.0, field_of_view=None,
                candidates=tuple(sphere(12, 0.15) for _ in range(6)), working=working)
    geo = geometry(nominal, cell.home, cell.ranges)
    search = optimise.search_for(geo, [np.array([geo.to_link_dh(k + 1, p) for p in c]) for k, c in enumerate(cell.candidates)],
                                 cell)
    plan = optimise.plan_of(search, optimise.naive_choice(search))
    q = nominal.random_configurations(poses, np.random.default_rng(seed))
    return geo, Plan(ends=plan.ends, frames=plan.frames, markers=plan.markers, starts=plan.starts,
                     poses=tuple(map(tuple, q))), working


def test_a_static_pose_of_the_tool_marker_alone_is_its_jacobian_squared():
    """One pose, the TCP marker only: its information (base, free rows, the marker) is J^T J of the tool point's
    Jacobian (model.tool_jacobian, another code path than the normal equations), to 1e-9 relative."""
    geo, _, _ = _ur5_plan()
    q = load_model("ur5").random_configurations(3, np.random.default_rng(1))
    free = free_parameters(geo.chain.dh, geo.fixed)
    for pose in q:
        info = pose_information(geo, pose[None], [geo.n], np.array([geo.chain.tool[:3, 3]]))
        jacobian = tool_jacobian(geo.chain.dh, free, np.eye(4), geo.chain.dh_tool, pose[None])[0]
        expected = jacobian.T @ jacobian
        assert info.shape == (6 + len(free) + 3,) * 2
        assert np.abs(info - expected).max() < 1e-9 * np.abs(expected).max()
    # and information adds over poses
    three = pose_information(geo, q, [geo.n], np.array([geo.chain.tool[:3, 3]]))
    each = sum(pose_information(geo, pose[None], [geo.n], np.array([geo.chain.tool[:3, 3]])) for pose in q)
    assert np.abs(three - each).max() < 1e-9 * np.abs(three).max()


def test_poses_lower_the_prediction_and_a_pose_twice_is_twice_its_information():
    geo, plan, working = _ur5_plan()
    alone = predict(geo, Plan(plan.ends, plan.frames, plan.markers, plan.starts), SIGMA, working)
    both = predict(geo, plan, SIGMA, working)
    assert both.tcp_rms_std < 0.8 * alone.tcp_rms_std          # 30 poses spread over the workspace matter
    doubled = predict(geo, Plan(plan.ends, plan.frames, plan.markers, plan.starts, poses=plan.poses * 2), SIGMA, working)
    assert alone.tcp_rms_std > both.tcp_rms_std > doubled.tcp_rms_std


def test_sweeps_and_poses_reach_the_predicted_tcp_std_over_ten_seeds(tmp_path):
    """Sessions simulated with the plan's sweeps, markers and static poses (perturbed truth), calibrated by
    calibrate arm: the RMS TCP error at the working poses over 10 seeds within 20 % of the predicted std
    (bench/plan.py --poses runs it on four robots)."""
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, with_static_poses, write_arm_session

    geo, plan, working = _ur5_plan()
    predicted = predict(geo, plan, SIGMA, working).tcp_rms_std
    nominal = load_model("ur5")
    options = ArmSimulationOptions(noise=SIGMA, markers=plan.markers, sweep_frames=plan.frames, sweep_starts=plan.starts,
                                   tcp_marker=True)
    squares = []
    for seed in range(10):
        sim = simulate_arm(nominal, np.random.default_rng(seed), robot="ur5", options=options, home=geo.home,
                           sweep_ends=np.array(plan.ends), seed=seed)
        sim = with_static_poses(sim, np.array(plan.poses), np.random.default_rng([seed, 2]))
        write_arm_session(sim, tmp_path / str(seed))
        session = load_arm_session(tmp_path / str(seed))
        assert len(session.poses) == 1 and len(session.poses[0].poses) == len(plan.poses)
        calibration = calibrate_arm(session, ArmOptions(), captures=sim.captures)
        assert calibration.poses is not None
        true_tcp = (sim.base @ sim.true_chain.tool_pose(working))[:, :3, 3]
        squares.append(((calibration.tool_positions(working) - true_tcp) ** 2).sum(axis=1).mean())
    achieved = math.sqrt(np.mean(squares))
    print(f"predicted {predicted * 1e3:.4f} mm, achieved {achieved * 1e3:.4f} mm, ratio {achieved / predicted:.3f}")
    assert achieved / predicted == pytest.approx(1.0, abs=0.2), (achieved, predicted)


def test_a_plan_with_poses_is_a_session_skeleton_simulated_and_calibrated(tmp_path):
    """calibrate plan with [budget] poses: session.toml's [[poses]] gives their readings and every marker's link,
    plan.json the prediction with and without them; calibrate simulate arm --plan captures them (poses.c3d) and
    calibrate arm on that session fits sweeps and poses together."""
    import json
    import tomllib

    from click.testing import CliRunner

    from calibrate.io.session import load_arm_session
    from cli import main

    (tmp_path / "cell.toml").write_text("noise_mm = 0.5\n[budget]\nframes = 240\nposes = 8\n[poses]\ncandidates = 40\n"
                                        "[working]\ncount = 20\n", encoding="utf-8")
    runner = CliRunner()
    result = runner.invoke(main, ["plan", "ur5", "--cell", str(tmp_path / "cell.toml"), "-o", str(tmp_path / "plan")])
    assert result.exit_code == 0, result.output
    assert "static poses: 8 of 40 candidates" in result.output
    document = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert document["poses"]["count"] == 8 and len(document["poses"]["readings"]) == 8
    predicted = document["predicted"]
    assert predicted["tcp_rms_std_mm"] < predicted["without_poses_tcp_rms_std_mm"]
    skeleton = tomllib.loads((tmp_path / "plan" / "session.toml").read_text())
    (poses,) = skeleton["poses"]
    assert poses["capture"] == "poses.c3d" and poses["readings"] == document["poses"]["readings"]
    labels = sorted(label for group in poses["markers"].values() for label in group)
    assert labels == sorted([m["label"] for m in document["markers"]] + ["TCP"])
    result = runner.invoke(main, ["simulate", "arm", "ur5", "--plan", str(tmp_path / "plan"), "-o", str(tmp_path / "sim"),
                                  "--seed", "3", "--quiet"])
    assert result.exit_code == 0, result.output
    session = load_arm_session(tmp_path / "sim")
    assert np.allclose(np.degrees(session.poses[0].poses), document["poses"]["readings"], atol=1e-8)
    result = runner.invoke(main, ["arm", str(tmp_path / "sim"), "-o", str(tmp_path / "cal"), "--quiet"])
    assert result.exit_code == 0, result.output
    calibration = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert calibration["poses"]["residuals"][0]["poses"] == 8
