"""Markers' home positions from every sweep (calibrate.arm.sweeps.home_positions): each sample turned back to home."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from calibrate.arm.sweeps import home_positions
from calibrate.kinematics.geometry import rotation_about


def _capture(paths: dict):
    return SimpleNamespace(labels=list(paths), marker=lambda label: paths[label].copy())


def test_each_sample_is_turned_back_by_its_angle_and_samples_without_one_are_left_out():
    """A: on the moving link, its samples turned back (frames without an angle and rejected samples left out);
    B: on the moving link but seen only where no angle is known: its samples as they are; C: on a link before
    the joint: its samples' mean. The truth is built with one rotation matrix per sample."""
    rng = np.random.default_rng(2)
    T, offset = 60, 0.1
    axis, point = np.array([0.3, -0.2, 0.93]), np.array([0.1, 0.4, -0.2])
    unit = axis / np.linalg.norm(axis)
    angles = np.linspace(0.0, 2.0, T)
    angles[:10] = np.nan                                                 # no angle in the first frames
    homes = {"A": np.array([0.5, 0.1, 0.3]), "B": np.array([-0.2, 0.6, 0.1]), "C": np.array([0.0, 0.2, 0.7])}
    turn = rotation_about(unit, np.nan_to_num(angles) + offset)           # (T, 3, 3)
    paths = {label: np.einsum("tij,j->ti", turn, home - point) + point for label, home in homes.items()}
    paths["B"][10:] = np.nan                                             # B: seen only without angles
    paths["C"] = homes["C"] + rng.normal(0, 1e-3, (T, 3))                # C does not move in this sweep
    paths["A"][25] = np.nan
    paths["A"][30] += 0.05                                               # a sample the fit rejected
    rejected = np.zeros((T, 2), dtype=bool)
    rejected[30, 0] = True
    fit = SimpleNamespace(kind="revolute", direction=axis, point=point, markers=("A", "B"), rejected=rejected)
    out = home_positions({"A": 2, "B": 2, "C": 1}, {1: _capture(paths)}, {1: fit}, {1: angles}, {1: offset})
    np.testing.assert_allclose(out["A"], homes["A"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(out["B"], paths["B"][:10].mean(axis=0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out["C"], paths["C"].mean(axis=0), rtol=0, atol=1e-15)


def test_a_prismatic_sweep_moves_its_samples_back_along_the_axis_and_sweeps_add_up():
    T = 40
    axis = np.array([0.0, 0.6, 0.8])
    travel = np.linspace(0.0, 0.3, T)
    home = np.array([0.2, 0.1, 0.4])
    first = {"A": home + travel[:, None] * axis}
    second = {"A": home + np.random.default_rng(5).normal(0, 1e-3, (T // 2, 3))}      # a later joint's sweep
    fit = SimpleNamespace(kind="prismatic", direction=axis, point=np.zeros(3), markers=("A",), rejected=None)
    still = SimpleNamespace(kind="revolute", direction=np.array([0.0, 0.0, 1.0]), point=np.zeros(3), markers=(),
                            rejected=None)
    out = home_positions({"A": 3}, {1: _capture(first), 3: _capture(second)}, {1: fit, 3: still},
                         {1: travel, 3: np.zeros(T // 2)})
    expected = (T * home + second["A"].sum(axis=0)) / (T + T // 2)       # every sample of both sweeps, one mean
    np.testing.assert_allclose(out["A"], expected, rtol=0, atol=1e-15)
