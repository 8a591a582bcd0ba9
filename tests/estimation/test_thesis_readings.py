"""The thesis fit with per-frame readings orients its axis by them, whichever way the PCA normal points.

The PCA normal's sign is arbitrary. The readings decide whole turns by unwrapping the angles about
it onto them; about a normal that points against the joint's sense the angles follow the readings'
negative, and unwrapped onto the readings themselves they gained a turn mid-sweep on arcs beyond
90 deg whose frames dwell at the ends: the fit kept the wrong normal and an arc of 360 deg less the
true one (UR5 seed 1: joints 1, 5 and 6 reversed, verdict failed).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.estimation.axis import REVOLUTE, fit_axis_thesis, pca_frame
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.geometry import rotation_about
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, smooth_profile, write_arm_session
from support import tcp_rms


def _sweep(degrees: float, frames: int = 300):
    """Three markers turned by a cosine profile (dwelling at the ends) about a tilted axis: (paths, angles, axis)."""
    axis = np.array([0.2, -0.3, 1.0]) / np.linalg.norm([0.2, -0.3, 1.0])
    point = np.array([0.4, 0.1, 0.3])
    markers = np.array([[0.12, 0.0, 0.05], [0.0, 0.09, 0.10], [-0.07, -0.05, 0.15]])
    angles = math.radians(degrees) * smooth_profile(frames)
    rotations = rotation_about(axis, angles)
    paths = point + np.einsum("tij,mj->tmi", rotations, markers)
    return paths, angles, axis


@pytest.mark.parametrize("degrees", [60.0, 138.0, 170.0])
@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_thesis_fit_follows_the_readings_sense(degrees, sense):
    # the same paths are joint +axis turned by +angles or joint -axis turned by -angles: the PCA
    # normal is one and the same, so one of the two senses has it pointing against the readings
    paths, angles, axis = _sweep(degrees)
    readings = sense * angles
    fit = fit_axis_thesis(2, REVOLUTE, paths, ("a", "b", "c"), float(readings[0]), float(readings[-1]),
                          readings=readings)
    assert fit.direction @ (sense * axis) > 0.999
    assert abs(math.degrees(fit.arc) - degrees) < 0.1
    blind = fit_axis_thesis(2, REVOLUTE, paths, ("a", "b", "c"), float(readings[0]), float(readings[-1]))
    assert fit.direction @ blind.direction > 0.999 and abs(fit.arc - blind.arc) < 1e-6


def test_both_senses_meet_a_normal_against_the_readings():
    """The parametrisation above covers the case: the normal points against one of the two senses."""
    paths, _, axis = _sweep(138.0)
    assert abs(pca_frame(paths)[:, 2] @ axis) > 0.999


def _session(tmp_path, robot, seed, readings):
    sim = simulate_arm(load_model(robot), np.random.default_rng(seed), robot=robot, seed=seed,
                       options=ArmSimulationOptions(frames=300, readings=readings))
    folder = tmp_path / ("readings" if readings else "blind")
    write_arm_session(sim, folder)
    return sim, load_arm_session(folder)


@pytest.mark.parametrize("robot", ["ur5", "panda", "kuka_kr6_r900"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_thesis_method_with_readings_fits_every_axis_in_its_sense(tmp_path, robot, seed):
    sim, session = _session(tmp_path, robot, seed, readings=True)
    calibration = calibrate_arm(session, ArmOptions(method="thesis"), captures=sim.captures)
    _, true_directions = sim.true_chain.axis_lines(sim.home)
    true_directions = true_directions @ sim.base[:3, :3].T            # chain root -> capture frame
    dots = [float(fit.direction @ truth) for fit, truth in zip(calibration.axes, true_directions)]
    assert min(dots) > 0.999, dots
    assert calibration.verdict.status != "failed", calibration.verdict.reasons
    # as accurate as without readings (measured: 0.19-0.85 mm with, 0.20-0.85 mm without; the ratio 0.94-1.0)
    blind_sim, blind_session = _session(tmp_path, robot, seed, readings=False)
    blind = calibrate_arm(blind_session, ArmOptions(method="thesis"), captures=blind_sim.captures)
    with_readings, without = tcp_rms(sim, calibration), tcp_rms(blind_sim, blind)
    assert with_readings < 2e-3
    assert with_readings < 1.25 * without + 5e-5, (with_readings, without)


def test_the_thesis_point_is_the_centre_of_the_marker_its_circle_fits_best():
    """Eq. 5.13: of the markers' circle centres the one of the lowest mean-square residual is the axis point. Two
    markers noise-free and one with in-plane radial noise of 2 mm (their plane stays the axis' normal plane): the
    point is a noise-free marker's centre, on the axis to 1e-9 m, and its MSE is the lowest."""
    paths, angles, axis = _sweep(120.0)
    point = np.array([0.4, 0.1, 0.3])
    radial = paths[:, 2] - point
    radial -= np.outer(radial @ axis, axis)
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    paths[:, 2] += np.random.default_rng(0).normal(0.0, 2e-3, len(paths))[:, None] * radial
    fit = fit_axis_thesis(2, REVOLUTE, paths, ("a", "b", "c"), 0.0, float(angles[-1]))
    off_axis = (fit.point - point) - ((fit.point - point) @ axis) * axis
    assert np.linalg.norm(off_axis) < 1e-9
    assert fit.circles["c"].mse > 1e-7 > max(fit.circles["a"].mse, fit.circles["b"].mse)
