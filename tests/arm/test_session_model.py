"""The session model's link poses by the sweeps' structure (issue 14) equal the general chain's."""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.arm.model import FrameSet, SessionModel
from calibrate.kinematics.chain import chain_from_dh, load_model
from calibrate.kinematics.dh import dh_chain_rows


def test_link_poses_of_sweeps_and_static_poses_equal_the_chain():
    rng = np.random.default_rng(3)
    nominal = load_model("ur5")
    home = np.radians([20.0, -70.0, 80.0, -100.0, -90.0, 30.0])
    rows, tool = dh_chain_rows(nominal, home)
    configurations, moving, groups = [], [], []
    for joint in range(6):                       # one sweep per joint, then 15 static poses
        q = np.tile(home, (40, 1))
        q[:, joint] += np.linspace(0.0, 2.5, 40)
        if joint == 2:
            q[:, 4] += 0.01                      # another joint off home during this sweep (an offset)
        configurations.append(q)
        moving += [joint] * 40
        groups += [joint] * 40
    configurations.append(rng.uniform(-3, 3, (15, 6)))
    moving += [-1] * 15
    groups += [6] * 15
    q = np.concatenate(configurations)
    frames = FrameSet(observations=np.zeros((len(q), 1, 3)), configurations=q, moving=np.array(moving),
                      pinned=np.zeros(len(q), dtype=bool), groups=np.array(groups), group_names=tuple("abcdefg"))
    model = SessionModel(rows, set(), frames, [6])
    chain = chain_from_dh(rows, tool_point=tool)
    np.testing.assert_allclose(model.link_poses(chain, q, slice(None)), chain.link_poses(q), atol=1e-12)
    some = np.r_[5:70, 200:250]                  # a block across groups, by index
    np.testing.assert_allclose(model.link_poses(chain, q[some], some), chain.link_poses(q[some]), atol=1e-12)


def _small_session(rng, follow=False):
    """A UR5 session model with sweeps, static poses, pinned frames, missing samples and both kinds of extras;
    with ``follow``, joint 3 follows joint 2's angle in its sweep at a ratio of 1 (the FANUC J3 = J3 + J2)."""
    from calibrate.arm.model import Extras
    from calibrate.kinematics.dh import ParallelThresholds, fixed_parameters

    nominal = load_model("ur5")
    home = np.radians([20.0, -70.0, 80.0, -100.0, -90.0, 30.0])
    rows, _ = dh_chain_rows(nominal, home)
    T = 6
    q = np.tile(home, (6 * T + 4, 1))
    moving = np.r_[np.repeat(np.arange(6), T), [-1] * 4]
    groups = np.r_[np.repeat(np.arange(6), T), [6] * 4]
    for j in range(6):
        q[j * T:(j + 1) * T, j] += np.linspace(0.0, 1.0, T)
    q[6 * T:] += rng.uniform(-0.5, 0.5, (4, 6))
    links = [1, 2, 2, 3, 4, 5, 6, 6]
    local = rng.uniform(-0.1, 0.1, (len(links), 3))
    pinned = (np.arange(len(q)) % T == 0) & (moving >= 0)
    ratios = None
    if follow:
        ratios = np.zeros_like(q)
        ratios[T:2 * T, 2] = 1.0
        q[T:2 * T, 2] += np.linspace(0.0, 1.0, T)
    frames = FrameSet(observations=np.zeros((len(q), len(links), 3)), configurations=q, moving=moving, pinned=pinned,
                      groups=groups, group_names=tuple("abcdefg"), follow=ratios)
    _, directions = chain_from_dh(rows).axis_lines(home)
    fixed = fixed_parameters(rows, directions, ParallelThresholds())
    model = SessionModel(rows, fixed, frames, links, Extras(offsets=((2, 4),), shifts=((5, 3),)))
    theta = np.where(moving >= 0, q[np.arange(len(q)), np.maximum(moving, 0)], 0.0)
    p = model.parameters(rows, np.eye(4), local, theta)
    p = model.step(p, rng.normal(0, 1e-3, model.G), np.zeros(len(q)))          # extras away from 0
    residual = rng.normal(0.0, 1e-3, (len(q), len(links), 3))
    mask = rng.random((len(q), len(links))) > 0.1
    return model, p, residual, mask


@pytest.mark.parametrize("follow", [False, True])
def test_normal_equations_by_blocks_equal_the_finite_difference_system(follow):
    """Schur complement, gradient and step of normal_equations (small blocks, missing samples, pinned frames,
    extras; coupling rows kept or recomputed; sweeps from dense columns or from moments; a joint following
    another's angle through a coupling) equal those of the full Jacobian built from predictions by
    finite differences."""
    from calibrate.arm.normal import normal_equations

    model, p, residual, mask = _small_session(np.random.default_rng(5), follow)
    F, G = model.frames.n_frames, model.G
    free = ~model.frames.pinned & (model.frames.moving >= 0)

    def predict(vector):
        dtheta = np.zeros(F)
        dtheta[free] = vector[G:]
        return model.predict(model.step(p, vector[:G], dtheta), slice(None))

    size = G + int(free.sum())
    step = 1e-6
    jacobian = np.stack([(predict(step * e) - predict(-step * e)) / (2 * step) for e in np.eye(size)], axis=-1)
    jacobian = jacobian[mask]                                                   # (samples, 3, size)
    full = np.einsum("sci,scj->ij", jacobian, jacobian)
    gradient = np.einsum("sci,sc->i", jacobian, residual[mask])
    a, b, l_ = full[:G, :G], full[:G, G:], full[G:, G:]
    schur = a - b @ np.linalg.solve(l_, b.T)
    rhs = gradient[:G] - b @ np.linalg.solve(l_, gradient[G:])
    for block_frames, coupling_bytes, min_run in ((5, 2 ** 30, 10 ** 9), (4096, 2 ** 30, 10 ** 9), (5, 0, 10 ** 9),
                                                  (4, 2 ** 30, 1), (4, 0, 1)):
        # 0: coupling rows recomputed; min_run 1: the sweeps from their moments, 10**9: from their dense columns
        system = normal_equations(model, p, residual, mask, block_frames, coupling_bytes=coupling_bytes,
                                  min_run=min_run)
        assert callable(system.b) == (coupling_bytes == 0 or min_run == 1)     # a sweep's rows: always recomputed
        np.testing.assert_allclose(system.schur, schur, rtol=1e-6, atol=1e-7 * np.abs(schur).max())
        np.testing.assert_allclose(system.rhs, rhs, rtol=1e-6, atol=1e-7 * np.abs(rhs).max())
        np.testing.assert_array_equal(system.free, free)
        dg, dtheta = system.step(0.0)
        exact = np.linalg.solve(full, gradient)
        np.testing.assert_allclose(dg, exact[:G], rtol=1e-4, atol=1e-6 * np.abs(exact[:G]).max())
        np.testing.assert_allclose(dtheta[free], exact[G:], rtol=1e-4, atol=1e-6 * np.abs(exact[G:]).max())
        np.testing.assert_array_equal(dtheta[~free], 0.0)


def test_joint_columns_from_the_theta_columns_equal_the_joint_columns():
    """joint_columns reuses a free theta's dense column beyond the joint's link; with that theta fixed it
    computes the whole column: both equal joint_column (d prediction / d reading by the axis)."""
    from calibrate.arm.model import SessionModel as Model

    model, p, _, _ = _small_session(np.random.default_rng(8))
    for fixed in (set(), {(1, "theta"), (3, "theta")}):
        other = Model(model.rows, set(fixed) | {key for key in [(j, k) for j in range(6) for k in ("a", "alpha", "d",
                      "theta", "beta")] if key not in model.free}, model.frames, model.links, model.extras)
        q = other.parameters(model.rows, p.base, p.points, p.theta)
        c = other.columns(q, slice(3, 30))
        columns = other.joint_columns(c)
        assert ((1, "theta") in other.free) == (not fixed)
        for joint in range(6):
            expected = other.joint_column(c.poses, c.chain, joint, c.predicted).transpose(1, 0, 2)
            np.testing.assert_allclose(columns[joint], expected, rtol=0, atol=1e-14)
            assert np.abs(expected).max() > 0.01


def test_the_start_evaluation_is_reused_by_the_first_round_only(tmp_path, monkeypatch):
    """refine_arm hands its start's residuals to the first solve (one pass fewer); a later round (the outlier
    set changed) must evaluate its own start. The same calibration with and without the reuse, bit for bit."""
    from support import simulated

    import calibrate.arm.refine as refine
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm

    options = ArmOptions(compliance=False)        # the rounds of refine_arm, not the compliance refits
    sim, session = simulated(tmp_path, "ur3", seed=4, frames=400, dropout=0.02, spikes=0.002, off_home=((2, 0, 0.01),))
    rounds = []
    solve = refine.solve

    def counted(*args, **kwargs):
        rounds.append(kwargs.get("start") is not None)
        return solve(*args, **kwargs)

    monkeypatch.setattr(refine, "solve", counted)
    reused = calibrate_arm(session, captures=sim.captures, options=options)
    assert len(rounds) >= 2 and rounds[0] and not any(rounds[1:])       # several rounds: the case that matters
    monkeypatch.setattr(refine, "solve", lambda *args, **kwargs: solve(*args, **{**kwargs, "start": None}))
    fresh = calibrate_arm(session, captures=sim.captures, options=options)
    assert [r.a for r in reused.rows] == [r.a for r in fresh.rows] and [r.d for r in reused.rows] == [r.d for r in fresh.rows]
    assert np.array_equal(reused.refinement.rejected, fresh.refinement.rejected)


def test_solve_lets_go_of_the_start_residuals_it_was_given():
    """refine.solve takes the start's (residual, cost) out of the list it is given: the first residual is not
    held while the solver moves on (at 1e7 samples that is 240 MB). The same result as without it."""
    from calibrate.arm.refine import solve
    from calibrate.arm.residual import residual_of

    model, p, _, mask = _small_session(np.random.default_rng(6))
    fs = model.frames
    observed = model.predict(p, slice(None)) + np.random.default_rng(1).normal(0, 1e-3, mask.shape + (3,))
    model = model.with_frames(FrameSet(observed, fs.configurations, fs.moving, fs.pinned, fs.groups, fs.group_names))
    start = [residual_of(model, p, 2048, mask)]
    given = solve(model, p, mask, max_iterations=3, start=start)
    assert start == []
    alone = solve(model, p, mask, max_iterations=3)
    assert given[1] == alone[1] and np.array_equal(given[0].values, alone[0].values)
