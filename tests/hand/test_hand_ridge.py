"""Issue 28 on the ``cycles`` motion: every flexion joint of a finger moves in step, so a3 + a4 is
determined and a3 - a4 only weakly (a ridge). The joint fit's Gauss-Newton steps go up such a ridge
a small share of the way at a time: at 50 iterations the seed-0 session's little finger was still
1.7 mm (3 standard deviations) from the optimum, a3 -2.98 and a4 +3.25 mm off the truth (z about
4.5), and the session's a2-a4 erred by 1.16 mm RMS. With the line search and room to converge the
fit reaches its optimum; the verdict names the finger whose a3/a4 the session leaves loose, and a
fit that does not converge says so."""

from __future__ import annotations

import numpy as np
import pytest

import calibrate.hand.fit as hand_fit
from calibrate.hand.model import load_hand
from calibrate.hand.pipeline import HandOptions, calibrate_hand
from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand, truth_dict


def _cycles(seed: int, **options):
    sim = simulate_hand(load_hand(), np.random.default_rng(seed), HandSimulationOptions(**options), seed=seed)
    return sim, calibrate_hand(session_of(sim), HandOptions(), capture=sim.capture)


def _errors(sim, calibration):
    """a2-a4 errors and reported stds (mm) against the simulator's truth.json document."""
    truth = truth_dict(sim)["fingers"]
    error = np.array([fc.finger.lengths * 1e3 - np.array(truth[fc.spec.name]["dh"]["values"]) for fc in calibration.fingers])
    return error, np.array([fc.std["lengths"] * 1e3 for fc in calibration.fingers])


def test_cycles_sessions_converge_to_their_optimum_with_honest_stds():
    """Seeds 0-3 of the base scenario (1200 frames, 0.3 mm): every whole-hand fit converges (51, 8,
    15, 37 iterations; before, seeds 0 and 3 stopped at 50), the a2-a4 errors are 0.30 mm RMS
    (seed 0 alone 0.53; before 0.60, seed 0 1.16) and 1.03 of their stds (an RMS of 60 standard
    normal values is 1 +- 0.09; the bound is 1.5). Seed 0's little finger lies 2.2-2.3 stds off on
    its ridge (before 4.5), where the profile of the objective along a3 - a4 is the covariance's
    parabola (docs/hand.md); the verdict names it."""
    errors, stds = [], []
    for seed in range(4):
        sim, calibration = _cycles(seed)
        assert not any("before it converged" in w for w in calibration.warnings), calibration.warnings
        error, std = _errors(sim, calibration)
        errors.append(error)
        stds.append(std)
        if seed == 0:
            little = [fc.spec.name for fc in calibration.fingers].index("little")
            assert np.abs(error[little] / std[little]).max() < 3.0, (error[little], std[little])
            assert calibration.verdict.status == "suspect"
            assert any(r.startswith("finger 'little': a3 and a4 are told apart only to") for r in calibration.verdict.reasons)
    error, std = np.concatenate(errors), np.concatenate(stds)
    assert float(np.sqrt(np.mean(error ** 2))) < 0.4, error
    assert float(np.sqrt(np.mean((error / std) ** 2))) < 1.5, error / std


def test_a_whole_hand_fit_that_runs_out_of_iterations_says_so(monkeypatch):
    """Capped at 2 iterations, the fit has not converged: a warning and a suspect reason say so."""
    monkeypatch.setattr(hand_fit, "MAX_ITERATIONS", 2)
    _, calibration = _cycles(1, frames=600, cycles=3)
    said = [w for w in calibration.warnings if "the whole-hand fit stopped after 2 iterations before it converged" in w]
    assert len(said) == 1 and said[0] in calibration.verdict.reasons
    assert calibration.verdict.status == "suspect"


@pytest.mark.parametrize("scale", [1.0, 8.0])
def test_the_line_search_takes_a_longer_step_only_when_it_costs_less(scale):
    """On a quadratic valley (a least-squares line through three points, one global parameter and no
    per-frame ones) the Gauss-Newton step is exact and doubling it costs more: the fit's answer is
    the exact one; the step scaled down (an over-damped step) is lengthened back towards it."""
    from calibrate.estimation.schur import FrameBlocks, minimise

    x, y = np.array([0.0, 1.0, 2.0]), np.array([1.0, 3.0, 5.5])
    exact = np.linalg.lstsq(np.column_stack([x, np.ones(3)]), y, rcond=None)[0]

    def evaluate(state):
        r = (y - state[0] * x - state[1])[None]
        return float((r ** 2).sum()), r

    def linearise(state, residual):
        j = np.column_stack([x, np.ones(3)])
        return FrameBlocks(j.T @ j, np.zeros((1, 2, 0)), np.zeros((1, 0, 0)), j.T @ residual[0], np.zeros((1, 0)))

    search = hand_fit.LineSearch(evaluate, lambda state, dg, dl: state + dg / scale)
    state, cost, *_ = minimise(np.zeros(2), search.evaluate, linearise, search.apply, converged=lambda b, a, dg: a < 1e-30 or b - a < 1e-15,
                               max_iterations=40)
    assert np.allclose(state, exact, atol=1e-9)
