"""A sweep's normal equations, assumption-test sums and predictions from moments (issue 14) equal the dense ones.

The dense columns are the reference here; ``tests/arm/test_session_model.py`` holds both against a
Jacobian built by finite differences of the predictions.
"""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.arm import moments
from calibrate.arm.assumptions import _Sums
from calibrate.arm.model import Extras, FrameSet, SessionModel
from calibrate.arm.moments import MomentBlock, basis, frame_pieces, sweep_runs
from calibrate.arm.normal import normal_equations
from calibrate.arm.residual import residual_of
from calibrate.kinematics.chain import chain_from_dh, load_model
from calibrate.kinematics.dh import ParallelThresholds, dh_chain_rows, fixed_parameters

DENSE = 10 ** 9          # min_run: no run is long enough, every frame from its dense columns


def _session(robot: str, home_deg, rng, *, frames=90, missing=0.1, links=(1, 2, 2, 3, 4, 5, 6, 6)):
    """Sweeps of ``frames`` frames of every joint (the first frame pinned), 4 static poses, both kinds of extras."""
    nominal = load_model(robot)
    home = np.array([np.radians(h) if j.kind == "revolute" else h for h, j in zip(home_deg, nominal.joints)])
    rows, _ = dh_chain_rows(nominal, home)
    n = len(rows)
    q = np.tile(home, (n * frames + 4, 1))
    moving = np.r_[np.repeat(np.arange(n), frames), [-1] * 4]
    groups = np.r_[np.repeat(np.arange(n), frames), [n] * 4]
    for j, joint in enumerate(nominal.joints):
        q[j * frames:(j + 1) * frames, j] += np.linspace(0.0, 0.3 if joint.kind == "prismatic" else 2.5, frames)
    q[n * frames:] += rng.uniform(-0.3, 0.3, (4, n))
    local = rng.uniform(-0.1, 0.1, (len(links), 3))
    pinned = (np.arange(len(q)) % frames == 0) & (moving >= 0)
    fs = FrameSet(observations=np.zeros((len(q), len(links), 3)), configurations=q, moving=moving, pinned=pinned,
                  groups=groups, group_names=tuple(f"g{g}" for g in range(n + 1)))
    _, directions = chain_from_dh(rows).axis_lines(home)
    model = SessionModel(rows, fixed_parameters(rows, directions, ParallelThresholds()), fs, list(links),
                         Extras(offsets=((2, 4),), shifts=((5, 3),)))
    theta = np.where(moving >= 0, q[np.arange(len(q)), np.maximum(moving, 0)], 0.0)
    p = model.parameters(rows, np.eye(4), local, theta)
    p = model.step(p, rng.normal(0, 1e-3, model.G), rng.normal(0, 1e-3, len(q)))     # extras away from 0
    residual = rng.normal(0.0, 1e-3, (len(q), len(links), 3))
    mask = rng.random((len(q), len(links))) >= missing
    return model, p, residual, mask


def _relative(a, b):
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def test_sweep_runs_are_the_sweeps_whose_other_readings_stay(monkeypatch):
    model, *_ = _session("ur5", [20, -70, 80, -100, -90, 30], np.random.default_rng(1))
    fs = model.frames
    assert sweep_runs(fs, 64) == [(j * 90, (j + 1) * 90) for j in range(6)]       # the static poses are not one
    assert sweep_runs(fs, 90) == sweep_runs(fs, 64) and sweep_runs(fs, 91) == []  # at least min_frames
    still = np.r_[fs.moving[:-4], [-1] * 4]
    long_static = FrameSet(fs.observations, np.tile(fs.configurations[0], (len(still), 1)), np.where(
        np.arange(len(still)) < 90, -1, still), fs.pinned, fs.groups, fs.group_names)
    assert (0, 90) not in sweep_runs(long_static, 4)          # 90 frames of one static group, readings all the same
    q = fs.configurations.copy()
    q[100, 3] += 1e-9                                                            # another joint moves in sweep 1
    other = FrameSet(fs.observations, q, fs.moving, fs.pinned, fs.groups, fs.group_names)
    assert (90, 180) not in sweep_runs(other, 64) and len(sweep_runs(other, 64)) == 5
    parts, runs = frame_pieces(fs, 3, 64)
    assert [(s.start, s.stop, r) for s, r in parts][:2] == [(0, 90, 0), (90, 180, 1)]
    assert [(s.start, s.stop, r) for s, r in parts][-2:] == [(540, 543, None), (543, 544, None)]
    assert moments.threaded(parts)                                 # a dense piece (the static poses): threads
    assert not moments.threaded([p for p in parts if p[1] is not None])       # 540 frames of sweeps: too few
    monkeypatch.setattr(moments, "THREADED_FRAMES", 540)
    assert moments.threaded([p for p in parts if p[1] is not None])
    monkeypatch.setattr(moments, "RUN_PIECE_FRAMES", 50)           # a run's pieces: at most this, or block_frames
    parts, runs = frame_pieces(fs, 3, 64)
    assert [(s.start, s.stop, r) for s, r in parts][:3] == [(0, 50, 0), (50, 90, 0), (90, 140, 1)]
    assert {r for _, r in parts} == set(range(6)) | {None} and runs == sweep_runs(fs, 64)


@pytest.mark.parametrize("robot, home, missing", [
    ("ur5", [20, -70, 80, -100, -90, 30], 0.1),
    ("ur5", [20, -70, 80, -100, -90, 30], 0.0),                    # every sample there: the markers' sums first
    ("stanford_arm", [10, 60, 0.45, 20, 40, 10], 0.1),             # a prismatic joint: the basis (theta, 1)
])
def test_normal_equations_from_moments_equal_the_dense_columns(robot, home, missing):
    model, p, residual, mask = _session(robot, home, np.random.default_rng(7), missing=missing)
    out = {}
    blocks = []
    for name, min_run in (("dense", DENSE), ("moments", 1)):
        sums = _Sums(model, mask)

        def visit(block, sums=sums):
            blocks.append(block)
            sums.add(block)
        system = normal_equations(model, p, residual, mask, 40, visit=visit, min_run=min_run)
        recomputed = normal_equations(model, p, residual, mask, 40, coupling_bytes=0, min_run=min_run)
        out[name] = system, sums, recomputed
    (dense, dense_sums, _), (moments, moment_sums, recomputed) = out["dense"], out["moments"]
    for key in ("schur", "rhs", "d", "gt"):
        assert _relative(getattr(moments, key), getattr(dense, key)) < 1e-12, key
    assert np.abs(dense.schur).max() > 0 and np.abs(dense.b).max() > 0
    assert callable(moments.b) and not callable(dense.b)          # a sweep's coupling rows are never stored
    rows = np.stack([moments.b(e) for e in np.eye(model.G)], axis=1)       # (F, G), column by column
    assert _relative(rows, dense.b) < 1e-12
    for key in dense_sums.off:
        assert _relative(moment_sums.off[key], dense_sums.off[key]) < 1e-12, key
    for key in dense_sums.sh:
        assert _relative(moment_sums.sh[key], dense_sums.sh[key]) < 1e-12, key
    pieces = [block for block in blocks if isinstance(block, MomentBlock)]
    assert len(pieces) == 6 and all((block.forms is not None) == (missing == 0) for block in pieces)   # the forms' path
    dg = np.random.default_rng(2).normal(size=model.G)
    assert callable(recomputed.b)
    assert _relative(recomputed.b(dg), dense.b @ dg) < 1e-12
    assert _relative(recomputed.schur, dense.schur) < 1e-12


@pytest.mark.parametrize("robot, home", [("ur5", [20, -70, 80, -100, -90, 30]), ("stanford_arm", [10, 60, 0.45, 20, 40, 10])])
def test_predictions_of_sweeps_from_their_coefficients_equal_the_chain(robot, home):
    model, p, _, mask = _session(robot, home, np.random.default_rng(3))
    observed = model.predict(p, slice(None)) + np.random.default_rng(4).normal(0, 1e-3, mask.shape + (3,))
    observed[~mask] = np.nan
    fs = model.frames
    model.frames = FrameSet(observed, fs.configurations, fs.moving, fs.pinned, fs.groups, fs.group_names)
    by_runs, cost = residual_of(model, p, 40, mask, min_run=1)
    by_chain, chain_cost = residual_of(model, p, 40, mask, min_run=DENSE)
    np.testing.assert_allclose(by_runs, by_chain, rtol=0, atol=1e-13)
    assert abs(cost - chain_cost) < 1e-12 * chain_cost and np.all(by_runs[~mask] == 0.0)


def test_basis_of_both_kinds():
    theta = np.array([0.0, 0.5, -2.0])
    np.testing.assert_array_equal(basis("revolute", theta), np.c_[np.cos(theta), np.sin(theta), np.ones(3)])
    np.testing.assert_array_equal(basis("prismatic", theta), np.c_[theta, np.ones(3)])


def test_a_calibration_with_the_defaults_takes_the_sweeps_from_their_moments(tmp_path, monkeypatch):
    """With the default settings a session of sweeps is assembled and evaluated from the moments only (the
    speed of issue 14 depends on it; the numbers would be the same the slow way). The test for joint
    compliance is left out: its deflected frames move every joint a little, which no sweep's moments hold."""
    from support import simulated

    from calibrate import parallel
    from calibrate.arm import normal, residual
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm

    def no_pool(count):
        raise AssertionError("a session of 480 sweep frames started threads")
    monkeypatch.setattr(parallel, "_pool", no_pool)

    calls = {"moments": 0, "dense": 0, "predictions": 0, "chain": 0}

    def counting(name, function):
        def wrapped(*args, **kwargs):
            calls[name] += 1
            return function(*args, **kwargs)
        return wrapped

    monkeypatch.setattr(normal, "moment_block", counting("moments", normal.moment_block))
    monkeypatch.setattr(normal, "_share", counting("dense", normal._share))
    monkeypatch.setattr(residual, "predictions", counting("predictions", residual.predictions))
    monkeypatch.setattr(SessionModel, "_predicted", counting("chain", SessionModel._predicted))
    sim, session = simulated(tmp_path, "ur5", seed=4, noise=0.3e-3, frames=80)    # the default run length: 64
    calibration = calibrate_arm(session, ArmOptions(compliance=False), captures=sim.captures)
    assert calibration.refinement is not None and calibration.refinement.converged
    assert calls["moments"] >= 12 and calls["predictions"] >= 18 and calls["dense"] == 0
    assert calls["chain"] <= 2 * calls["predictions"] / 6      # the chain only for the sweeps' sample frames


def test_the_dense_blocks_rows_are_kept_when_they_fit_and_a_sweeps_recomputed(monkeypatch):
    """With sweeps and static poses, the back-substitution takes the poses' stored rows (no pass over their
    columns) unless they would not fit in coupling_bytes; a sweep's rows always come from its coefficients."""
    from calibrate.arm import normal

    model, p, residual, mask = _session("ur5", [20, -70, 80, -100, -90, 30], np.random.default_rng(9))
    dg = np.random.default_rng(3).normal(size=model.G)
    kept = normal_equations(model, p, residual, mask, 40)
    again = normal_equations(model, p, residual, mask, 40, coupling_bytes=0)
    expected = again.b(dg)
    calls = []
    monkeypatch.setattr(normal, "coupling_times", lambda *args, **kwargs: calls.append(1) or np.zeros(model.frames.n_frames))
    kept.b(dg)
    assert calls == []
    monkeypatch.undo()
    np.testing.assert_allclose(kept.b(dg), expected, rtol=1e-12, atol=1e-15 * np.abs(expected).max())
    monkeypatch.setattr(normal, "coupling_times", lambda *args, **kwargs: calls.append(1) or np.zeros(model.frames.n_frames))
    again.b(dg)
    assert calls == [1]
