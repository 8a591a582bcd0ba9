"""The compliance selection on a linear toy refit: the kept terms, their stds and the backlash's sides against
numbers computed here (issue 26, mutants r6-compliance-std-diagonal, r6-backlash-sides-swapped).

The toy "refinement" of a deflected frame set leaves, per joint, the deflected reading less the reading the arm
really took (times a 1 m lever), plus seeded noise that does not depend on the terms: the model is linear, so
least squares gives the terms' covariance in closed form, sigma^2 (X^T X)^-1, X the kept terms' regressors. A
joint keeping both a compliance c tau and a backlash b side / 2 has correlated regressors (tau and its sign):
stds from the information's diagonal alone would be those of each term with the other known, about half.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from calibrate.arm.compliance import SIDE_TORQUE, identify_compliance, implausible_deflections
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.gravity import chain_masses, gravity_torques, load_side

NOISE = 2e-6          # m, on a 1 m lever: the residual's noise per coordinate
JOINT = 1             # 0-based: the UR10's shoulder carries both terms


@dataclass(frozen=True)
class _Frames:
    configurations: np.ndarray
    observations: np.ndarray
    pinned: np.ndarray
    moving: np.ndarray
    groups: np.ndarray


def _identify(seed: int, c: float, b: float, frames: int = 240):
    rng = np.random.default_rng(seed)
    nominal = load_model("ur10")
    masses = chain_masses(nominal)
    q = nominal.random_configurations(frames, rng)
    q[:, JOINT] = rng.uniform(-2.4, 0.2, frames)        # the shoulder mostly on one side: the sides unequal
    torques = gravity_torques(nominal, masses, q)
    taken = q.copy()
    taken[:, JOINT] += c * torques[:, JOINT] + b * load_side(torques[:, JOINT]) / 2.0
    noise = NOISE * rng.standard_normal((frames, nominal.n_joints, 3))
    fs = _Frames(configurations=q, observations=np.zeros((frames, nominal.n_joints, 3)),
                 pinned=np.ones(frames, dtype=bool), moving=np.full(frames, -1), groups=np.zeros(frames, dtype=int))

    def refit(deflected, start, held):
        residual = noise.copy()
        residual[:, :, 0] += deflected.configurations - taken
        used = ~held
        return SimpleNamespace(residual=residual, used=used, covariance=None, correlation_factor=1.0,
                               samples=int(used.sum()), rejected=held)

    compliance, _ = identify_compliance(refit, fs, nominal, masses)
    return compliance, torques[:, JOINT]


def _closed_form_std(tau):
    design = np.column_stack([tau, load_side(tau) / 2.0])
    return NOISE * np.sqrt(np.diag(np.linalg.inv(design.T @ design)))


def test_a_joints_compliance_and_backlash_are_kept_with_their_least_squares_stds():
    c, b = 2e-5, math.radians(0.2)
    compliance, tau = _identify(1, c, b)
    assert compliance.kept == (JOINT,) and compliance.kept_backlash == (JOINT,)
    expected = _closed_form_std(tau)
    correlation = np.corrcoef(tau, load_side(tau))[0, 1]
    assert abs(correlation) > 0.6                       # the two regressors share most of their direction
    # the reported stds use the residual's own variance over 4320 samples: within 5 % of sigma's
    assert abs(compliance.std[JOINT] / expected[0] - 1.0) < 0.05
    assert abs(compliance.backlash_std[JOINT] / expected[1] - 1.0) < 0.05
    assert abs(compliance.values[JOINT] - c) < 4 * expected[0]
    assert abs(compliance.backlash[JOINT] - b) < 4 * expected[1]


@pytest.mark.parametrize("seed", [2, 3])
def test_a_step_against_the_load_names_the_frames_on_the_rarer_side(seed):
    compliance, tau = _identify(seed, 0.0, math.radians(-0.5))
    assert compliance.kept_backlash == (JOINT,) and compliance.backlash[JOINT] < 0
    below, above = int((tau < -SIDE_TORQUE).sum()), int((tau > SIDE_TORQUE).sum())
    assert below != above and compliance.backlash_sides[JOINT] == (below, above)
    rarer, side = (above, "positive") if above <= below else (below, "negative")
    notes = implausible_deflections(compliance)
    assert any(f"fixed by the {rarer} of {below + above} frames whose modelled load is {side}" in n for n in notes)
