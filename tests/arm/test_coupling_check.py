"""A declared coupling checked against the data (issue 27, item 6).

A FANUC jogged in joint mode moves physical J2 and J3 together when its J2 reading moves (J3 physical =
J3 + J2); ROS joint states are already physical. The simulator sweeps physical joints one at a time,
so its captures are the ROS case; the jogged case is built here from the simulator's truth, the sweep
of reading 2 turning both joints. Declared right, both calibrate to the clean error; declared wrong,
both fail naming the coupling (before: 407 mm at the tool with `suspect`).
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from calibrate.arm.pipeline import calibrate_arm
from calibrate.arm.verdict import judge
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.dh import dh_chain_rows
from calibrate.simulate.arm import ArmSimulationOptions, _observe, simulate_arm, smooth_profile, write_arm_session

ROBOT = "fanuc_lrmate200id"


def _tcp(sim, calibration) -> float:
    q = sim.true_chain.random_configurations(300, np.random.default_rng(9))      # physical joint values
    true = (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
    return float(np.sqrt(((calibration.tool_positions(q) - true) ** 2).sum(axis=1).mean()))


def _jogged(sim):
    """The sweep of reading 2 as a controller in joint mode makes it: physical J2 and J3 turn together."""
    name = sim.sweep_file(1)
    capture = sim.captures[name]
    q = np.tile(sim.home, (capture.n_frames, 1))
    turn = (sim.sweep_ends[1] - sim.home[1]) * smooth_profile(capture.n_frames)
    q[:, 1] += turn
    q[:, 2] += turn
    true = sim.true_marker_positions(q)
    observed = _observe(np.stack([true[label] for label in capture.labels], axis=1), sim.options,
                        np.random.default_rng(5))
    return replace(sim, captures=dict(sim.captures, **{name: replace(capture, positions=observed)}))


def _session(sim, folder, *, coupled_readings: bool, robot_coupling: bool):
    """The simulated session with the robot file's coupling (the identity [coupling] removed) or not; with
    ``coupled_readings`` its home and sweep-3 end as the controller's readings (J3 reading = J3 - J2)."""
    write_arm_session(sim, folder)
    text = (folder / "session.toml").read_text()
    if robot_coupling:
        text = text[:text.rindex("[coupling]")]
    if coupled_readings:
        home = [math.degrees(v) for v in sim.home]
        readings = home[:2] + [home[2] - home[1]] + home[3:]
        text = re.sub(r"home = \[.*\]", "home = [" + ", ".join(repr(v) for v in readings) + "]", text)
        end = math.degrees(sim.sweep_ends[2]) - home[1]
        text = re.sub(r'(joint = 3\ncapture = "joint3.c3d"\nend = )\S+', lambda m: m.group(1) + repr(end), text)
    (folder / "session.toml").write_text(text)
    return load_arm_session(folder)


@pytest.fixture(scope="module")
def simulation():
    return simulate_arm(load_model(ROBOT), np.random.default_rng(1), robot=ROBOT, seed=1,
                        options=ArmSimulationOptions(frames=300))


def test_a_fanuc_jogged_in_joint_mode_calibrates_with_its_coupling_and_ends_only(simulation, tmp_path):
    """Before, the frames of an ends-only coupled sweep held J3 at home: the right coupling failed (431 mm)."""
    clean = calibrate_arm(_session(simulation, tmp_path / "ros", coupled_readings=False, robot_coupling=False),
                          captures=simulation.captures)
    jogged = _jogged(simulation)
    calibration = calibrate_arm(_session(simulation, tmp_path / "jog", coupled_readings=True, robot_coupling=True),
                                captures=jogged.captures)
    assert calibration.verdict.status == "ok", calibration.verdict.reasons
    assert _tcp(simulation, calibration) < 1.5 * _tcp(simulation, clean) < 0.2e-3


@pytest.mark.parametrize("readings", [False, True])
def test_a_coupling_declared_over_physical_readings_fails_naming_it(tmp_path, readings):
    sim = simulate_arm(load_model(ROBOT), np.random.default_rng(2), robot=ROBOT, seed=2,
                       options=ArmSimulationOptions(frames=300, readings=readings))
    calibration = calibrate_arm(_session(sim, tmp_path, coupled_readings=False, robot_coupling=True),
                                captures=sim.captures)
    assert calibration.verdict.status == "failed"
    (reason,) = [r for r in calibration.verdict.reasons if "the declared coupling" in r]
    assert reason.startswith("sweep of joint 2 ") and "says joint 3 turns 12" in reason
    assert "already physical joint values" in reason


def test_a_theta_far_off_on_a_coupled_joint_fails_and_elsewhere_is_suspect():
    nominal = load_model(ROBOT)
    rows, _ = dh_chain_rows(nominal, np.zeros(6))
    off = list(rows)
    off[2] = replace(rows[2], theta=rows[2].theta + math.radians(10.0))
    status = [{} for _ in rows]
    coupled = judge([], rows=off, nominal_rows=rows, status=status, coupled=(2,))
    assert coupled.status == "failed" and "a coupling composes joint 3's physical value" in coupled.reasons[0]
    plain = judge([], rows=off, nominal_rows=rows, status=status)
    assert plain.status == "suspect" and "far beyond assembly tolerances" in plain.reasons[0]
    near = list(rows)
    near[2] = replace(rows[2], theta=rows[2].theta + math.radians(4.0))
    assert judge([], rows=near, nominal_rows=rows, status=status, coupled=(2,)).status == "ok"
