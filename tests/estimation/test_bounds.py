"""The Cramér-Rao bounds and the fused fit's covariance, against Monte-Carlo and finite differences."""

from __future__ import annotations

import math

import numpy as np

from calibrate.estimation.axis import fit_axis_fused
from calibrate.estimation.bounds import line_bound
from calibrate.kinematics.geometry import rotation_about

AXIS_POINT = np.array([0.3, -0.2, 0.5])
AXIS = np.array([0.2, -0.1, 1.0]) / np.linalg.norm([0.2, -0.1, 1.0])
#: two markers on the moving link at home, m
MARKERS = AXIS_POINT + np.array([[0.12, 0.03, 0.02], [-0.05, 0.09, 0.06]])


def _sweep(angles, rng=None, sigma=0.0):
    """Marker paths (T, 2, 3) turning about AXIS through AXIS_POINT by ``angles``."""
    rotations = rotation_about(AXIS, angles)                              # (T, 3, 3)
    paths = np.einsum("tij,mj->tmi", rotations, MARKERS - AXIS_POINT) + AXIS_POINT
    return paths if rng is None else paths + rng.normal(0.0, sigma, paths.shape)


def _line_parameters(fit, point, basis):
    """The fit's line as (offsets along basis at ``point``'s height, tilts towards basis), the bound's parameters."""
    direction = fit.direction if fit.direction @ AXIS > 0 else -fit.direction
    on_line = fit.point + ((point - fit.point) @ direction) * direction
    tilt = direction / (direction @ AXIS) - AXIS
    return np.array([(on_line - point) @ basis[0], (on_line - point) @ basis[1], tilt @ basis[0], tilt @ basis[1]])


def _in_bound_coordinates(fit, basis):
    """A fit's reported covariance (in its own basis (u, +-w), direction +-AXIS) in the bound's coordinates."""
    u, w = fit.basis
    change = np.array([[u @ basis[0], w @ basis[0]], [u @ basis[1], w @ basis[1]]])
    full = np.zeros((4, 4))
    full[:2, :2], full[2:, 2:] = change, change * (1.0 if fit.direction @ AXIS > 0 else -1.0)
    return full @ fit.covariance @ full.T


def test_fused_fit_reaches_the_line_bound_and_reports_its_covariance_with_the_right_signs():
    """200 noisy sweeps (two markers, 60 frames, 100 deg, 1 mm). Each is fitted twice: with the readings'
    sense and with the opposite one (the axis comes out reversed), so on every trial one of the two fits
    reverses its internal direction (v -> -v, basis (u, w) -> (u, -w)). The fits' scatter matches the
    bound, and both reported covariances, offset-tilt correlations and their signs included, match it."""
    sigma, T, trials = 1e-3, 60, 200
    angles = np.radians(np.linspace(0.0, 100.0, T))
    mask = np.ones((T, 2), dtype=bool)
    centre, bound, basis = line_bound(AXIS_POINT, AXIS, MARKERS, angles, mask, sigma)
    # judged 0.3 m along the axis from the markers, where offsets and tilts are strongly correlated
    height = 0.3
    point = centre + height * AXIS
    move = np.eye(4)
    move[0, 2] = move[1, 3] = height
    bound = move @ bound @ move.T
    rng = np.random.default_rng(11)
    estimates, reported = [], {1.0: [], -1.0: []}
    for _ in range(trials):
        paths = _sweep(angles, rng, sigma)
        for sense in (1.0, -1.0):
            fit = fit_axis_fused(0, "revolute", paths, ("a", "b"), 0.0, sense * float(angles[-1]))
            assert fit.direction @ AXIS * sense > 0          # oriented by the readings' sense
            reported[sense].append(move @ _in_bound_coordinates(fit, basis) @ move.T)
        estimates.append(_line_parameters(fit, point, basis))
    scatter = np.cov(np.array(estimates).T)

    def correlation(c):
        return c / np.sqrt(np.outer(np.diag(c), np.diag(c)))

    strong = np.abs(correlation(bound)) > 0.3
    assert strong[:2, 2:].any()                               # the case has offset-tilt correlations to get wrong
    # an efficient estimator at the bound (a variance from 200 trials has about 10 % error)
    np.testing.assert_allclose(np.diag(scatter) / np.diag(bound), 1.0, atol=0.3)
    np.testing.assert_allclose(correlation(scatter)[strong], correlation(bound)[strong], atol=0.12)
    for sense, covariances in reported.items():
        mean = np.mean(covariances, axis=0)
        np.testing.assert_allclose(np.diag(mean) / np.diag(bound), 1.0, atol=0.15, err_msg=str(sense))
        np.testing.assert_allclose(correlation(mean)[strong], correlation(bound)[strong], atol=0.05, err_msg=str(sense))


def test_one_sweep_fitted_in_either_sense_reports_one_line_covariance():
    """The same paths with the readings' sense reversed: the fit reverses its direction and basis, and its covariance
    in a common basis (offset-tilt terms at 0.3 m from the markers, where they are large, included) is the same to
    rounding: a wrong sign map of the reversed parameters changes those terms (and the DH stds of --no-refine)."""
    angles = np.radians(np.linspace(0.0, 100.0, 60))
    paths = _sweep(angles, np.random.default_rng(2), 1e-3)
    _, _, basis = line_bound(AXIS_POINT, AXIS, MARKERS, angles, np.ones((60, 2), bool), 1e-3)
    move = np.eye(4)
    move[0, 2] = move[1, 3] = 0.3
    covariances = []
    for sense in (1.0, -1.0):
        fit = fit_axis_fused(0, "revolute", paths, ("a", "b"), 0.0, sense * float(angles[-1]))
        assert fit.direction @ AXIS * sense > 0
        covariances.append(move @ _in_bound_coordinates(fit, basis) @ move.T)
    forward, reverse = covariances
    assert np.abs(forward[:2, 2:]).max() > 0.3 * np.sqrt(np.diag(forward)[:2].max() * np.diag(forward)[2:].max())
    np.testing.assert_allclose(reverse, forward, rtol=1e-6, atol=1e-9 * np.abs(forward).max())


def test_line_bound_shrinks_as_the_square_root_of_the_samples():
    angles = np.radians(np.linspace(0.0, 90.0, 100))
    _, few, _ = line_bound(AXIS_POINT, AXIS, MARKERS, angles, np.ones((100, 2), bool), 1e-3)
    _, many, _ = line_bound(AXIS_POINT, AXIS, MARKERS, np.repeat(angles, 4), np.ones((400, 2), bool), 1e-3)
    np.testing.assert_allclose(np.diag(many), np.diag(few) / 4, rtol=1e-6)


def test_session_information_is_the_finite_difference_gauss_newton_matrix():
    """information() from the analytic Jacobian equals J^T J built from predictions by finite differences."""
    from calibrate.arm.model import FrameSet, SessionModel
    from calibrate.arm.refine import information
    from calibrate.kinematics.chain import DHRow, chain_from_dh
    from calibrate.kinematics.dh import ParallelThresholds, fixed_parameters
    from calibrate.kinematics.geometry import transform

    rows = (DHRow("j1", "revolute", 0.1, math.radians(85), 0.3, 0.1),
            DHRow("j2", "revolute", 0.4, math.radians(3), 0.0, 0.2, beta=0.01, convention="Hayati"),
            DHRow("j3", "revolute", 0.0, 0.0, 0.1, 0.0))
    base = transform(rotation_about([0.1, 0.2, 1.0], 0.4), [0.5, -0.2, 0.1])
    home = np.array([0.2, -0.3, 0.4])
    T = 12
    q = np.tile(home, (3 * T, 1))
    moving = np.repeat([0, 1, 2], T)
    for j in range(3):
        q[j * T:(j + 1) * T, j] = home[j] + np.linspace(0, 1.2, T)
    local = np.array([[0.05, 0.02, 0.01], [0.1, -0.03, 0.02], [0.02, 0.06, 0.05], [0.0, 0.04, 0.1]])
    links = [1, 2, 3, 3]
    frames = FrameSet(observations=np.zeros((3 * T, 4, 3)), configurations=q, moving=moving,
                      pinned=np.arange(3 * T) % T == 0, groups=moving.copy(), group_names=("a", "b", "c"))
    _, directions = chain_from_dh(rows).axis_lines(home)
    fixed = fixed_parameters(rows, directions, ParallelThresholds())
    theta = q[np.arange(3 * T), moving]
    analytic = information(rows, base, fixed, frames, links, local, theta)

    model = SessionModel(rows, fixed, frames, links)
    p = model.parameters(rows, base, local, theta)
    free_frames = ~frames.pinned
    n_global = model.G

    def predict(vector):
        dg, dtheta = vector[:n_global], np.zeros(3 * T)
        dtheta[free_frames] = vector[n_global:]
        return model.predict(model.step(p, dg, dtheta), slice(None)).ravel()

    size = n_global + int(free_frames.sum())
    step = 1e-7
    jacobian = np.column_stack([(predict(step * e) - predict(-step * e)) / (2 * step) for e in np.eye(size)])
    full = jacobian.T @ jacobian
    g, l_ = full[:n_global, :n_global], full[n_global:, n_global:]
    b = full[:n_global, n_global:]
    reduced = g - b @ np.linalg.solve(l_, b.T)
    np.testing.assert_allclose(analytic, reduced, rtol=1e-5, atol=1e-7 * np.abs(reduced).max())


def test_fused_normal_equations_by_blocks_of_frames_equal_the_whole_sweep():
    """The fused fit's normal equations taken 7 frames at a time (missing samples too) equal the one-block ones."""
    from calibrate.estimation.axis import _seed
    from calibrate.estimation.fused_model import normal_equations

    rng = np.random.default_rng(4)
    paths = _sweep(np.radians(np.linspace(0.0, 120.0, 50)), rng, 1e-3)
    mask = rng.random(paths.shape[:2]) > 0.1
    mask[:, 0] |= ~mask.any(axis=1)                                   # every frame shows a marker
    observed = np.where(mask[..., None], paths, 0.0)
    state = _seed(observed, mask, AXIS)
    residual = np.where(mask[..., None], rng.normal(0.0, 1e-3, paths.shape), 0.0)
    whole, blocks = normal_equations(state, mask, residual), normal_equations(state, mask, residual, block_frames=7)
    for name in ("schur", "rhs", "b", "d", "gt"):
        np.testing.assert_allclose(getattr(blocks, name), getattr(whole, name), rtol=1e-12,
                                   atol=1e-12 * np.abs(getattr(whole, name)).max(), err_msg=name)


def test_fused_normal_equations_are_the_finite_difference_gauss_newton_system():
    """The fused fit's normal equations (assembled from cos, sin and the residual's components in the
    line's frame) equal J^T J and J^T e of a Jacobian by finite differences of the model through the
    fit's own update (moved), with missing samples, the angles eliminated as the solver does; the
    residuals in the line's frame are the capture frame's turned into it."""
    from calibrate.estimation.axis import _seed
    from calibrate.estimation.fused_model import local_normal_equations, moved, normal_equations, residuals

    rng = np.random.default_rng(5)
    paths = np.concatenate([_sweep(np.radians(np.linspace(0.0, 80.0, 9)), rng, 2e-3)] * 2, axis=1)  # 4 markers
    paths[:, 2:] += [0.01, -0.03, 0.04]
    mask = rng.random(paths.shape[:2]) > 0.25
    mask[:, 0] = True
    observed = np.where(mask[..., None], paths, 0.0)
    tilted = AXIS + [0.05, 0.0, 0.0]                                  # a seed off the optimum
    state = _seed(observed, mask, tilted / np.linalg.norm(tilted))
    weight = mask.astype(float)
    T, M = mask.shape
    G = 4 + 3 * M - 1

    def capture_residual(state):
        return np.einsum("ktm,kc->tmc", residuals(state, observed, weight), state.frame)

    def predicted(vector):
        return (observed - capture_residual(moved(state, vector[:G], vector[G:])))[mask].ravel()

    step = 1e-6
    jacobian = np.column_stack([(predicted(step * e) - predicted(-step * e)) / (2 * step) for e in np.eye(G + T)])
    residual = capture_residual(state)
    psi = state.theta[:, None] + state.phase
    positions = (state.point + state.height[:, None] * state.v
                 + state.radius[:, None] * (np.cos(psi)[..., None] * state.u + np.sin(psi)[..., None] * state.w))
    np.testing.assert_allclose(residual, np.where(mask[..., None], observed - positions, 0.0), rtol=0, atol=1e-15)
    e = residual[mask].ravel()
    full, gradient = jacobian.T @ jacobian, jacobian.T @ e
    a, b, d = full[:G, :G], full[:G, G:], np.diag(full[G:, G:])
    np.testing.assert_allclose(full[G:, G:], np.diag(d), atol=1e-9 * d.max())    # one angle per frame
    scale = np.abs(full).max()
    for system in (normal_equations(state, mask, residual), local_normal_equations(state, weight, residuals(state, observed, weight))):
        np.testing.assert_allclose(system.d, d, rtol=1e-6, atol=1e-9 * scale)
        np.testing.assert_allclose(np.asarray(system.b), b.T, rtol=1e-6, atol=1e-9 * scale)
        np.testing.assert_allclose(system.b(np.arange(G) / G), b.T @ (np.arange(G) / G), rtol=1e-6, atol=1e-9 * scale)
        np.testing.assert_allclose(system.gt, gradient[G:], rtol=1e-6, atol=1e-9 * np.abs(gradient).max())
        np.testing.assert_allclose(system.schur, a - (b / d) @ b.T, rtol=1e-6, atol=1e-9 * scale)
        np.testing.assert_allclose(system.rhs, gradient[:G] - b @ (gradient[G:] / d), rtol=1e-6,
                                   atol=1e-9 * np.abs(gradient).max())


def test_the_reported_covariance_is_the_lines_at_the_reported_point():
    """Two markers 0.4 m apart along the axis, the near one seen in the first 40 % of the frames: the fit's internal
    point (the markers' mean height) and the point it reports (on the axis at the samples' centroid) are about
    0.09 m apart, and a tilt moves the line between them. Over 200 noisy sweeps the reported covariance must be
    the scatter of the line's offsets at the reported point (and their correlations with the tilts); left at
    the internal point its offset variances and offset-tilt correlations are wrong."""
    sigma, T, trials = 1e-3, 60, 200
    angles = np.radians(np.linspace(0.0, 100.0, T))
    markers = AXIS_POINT + np.array([[0.12, 0.03, 0.0], [-0.05, 0.09, 0.0]]) + np.outer([0.0, 0.4], AXIS)
    mask = np.ones((T, 2), dtype=bool)
    mask[24:, 0] = False
    rotations = rotation_about(AXIS, angles)
    clean = np.einsum("tij,mj->tmi", rotations, markers - AXIS_POINT) + AXIS_POINT
    centroid = clean[mask].mean(axis=0)
    point = AXIS_POINT + ((centroid - AXIS_POINT) @ AXIS) * AXIS
    _, _, basis = line_bound(AXIS_POINT, AXIS, markers, angles, mask, sigma)
    rng = np.random.default_rng(5)
    estimates, reported = [], []
    for _ in range(trials):
        paths = clean + rng.normal(0.0, sigma, clean.shape)
        paths[~mask] = np.nan
        fit = fit_axis_fused(0, "revolute", paths, ("a", "b"), 0.0, float(angles[-1]), robust=False)
        assert fit.rms < 2 * sigma and fit.direction @ AXIS > 0.999
        assert abs((fit.point - point) @ AXIS) < 2e-3
        estimates.append(_line_parameters(fit, point, basis))
        reported.append(_in_bound_coordinates(fit, basis))
    scatter, mean = np.cov(np.array(estimates).T), np.mean(reported, axis=0)

    def correlation(c):
        return c / np.sqrt(np.outer(np.diag(c), np.diag(c)))

    np.testing.assert_allclose(np.diag(mean) / np.diag(scatter), 1.0, atol=0.3)
    np.testing.assert_allclose(correlation(mean)[:2, 2:], correlation(scatter)[:2, 2:], atol=0.15)
