"""Cramér-Rao bounds of simulated arm sessions, where the truth is known (for ``bench/accuracy.py``).

The per-sweep bound: during sweep j every marker on the moving links turns rigidly about one
line by one angle per frame, with Gaussian noise of standard deviation sigma per coordinate; the
Fisher information of that model at the true parameters (:func:`calibrate.estimation.bounds.line_bound`)
bounds each line, and first-order propagation through the closed-form DH extraction bounds the
DH parameters and the tool point (with the tool point in the last frame held at its true value:
the bound on the TCP covers the kinematic part only, so it is a lower bound of a lower bound).

Estimators that use information the per-sweep model does not have (the session-wide refinement
uses the shared home configuration) can go below these bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..estimation.bounds import line_bound
from ..kinematics.chain import chain_from_dh
from ..kinematics.dh import dh_chain_rows, dh_from_axes, line_jacobian, row_angle_mask, rows_vector


@dataclass(frozen=True, eq=False)
class SessionBound:
    """Cramér-Rao bounds for one simulated session (standard deviations, SI units)."""

    line_covariances: tuple          #: per joint (4, 4): point offsets along the basis, tilts
    bases: tuple                     #: per joint (2, 3): the basis of the covariance
    points: np.ndarray               #: (n, 3) true line points (closest to the markers)
    directions: np.ndarray           #: (n, 3)
    direction_std: np.ndarray        #: (n,) rad, total tilt
    position_std: np.ndarray         #: (n,) m, at the line point
    row_std: list                    #: per row {"a", "alpha", "d", "theta", "beta"}
    tcp_rms_std: float               #: m, RMS over the configurations of sqrt(trace(cov))


def session_bound(sim, sigma: float, configurations: np.ndarray) -> SessionBound:
    """Bounds for a simulated session (noise sigma per coordinate) at its true parameters.

    Parameters
    ----------
    sim : calibrate.simulate.SimulatedArm
    sigma : float
        Noise standard deviation per coordinate, m.
    configurations : ndarray, shape (m, n)
        Readings at which the TCP bound is evaluated.
    """
    n = sim.true_chain.n_joints
    points, directions, covariances, bases = [], [], [], []
    for j in range(n):
        q = sim.sweep_readings(j)
        labels = [label for label, link in sim.marker_links.items() if link > j]
        capture = sim.captures[sim.sweep_file(j)]
        true_paths = sim.true_marker_positions(q)
        labels = [label for label in labels if np.ptp(true_paths[label], axis=0).max() > 1e-9]  # not on the axis
        mask = np.stack([np.isfinite(capture.marker(label)).all(axis=1) for label in labels], axis=1)
        axis_points, axis_directions = sim.true_chain.axis_lines(sim.home)
        v = sim.base[:3, :3] @ axis_directions[j]
        p_axis = sim.base[:3, :3] @ axis_points[j] + sim.base[:3, 3]
        home_positions = sim.true_marker_positions(sim.home[None])
        positions = np.stack([home_positions[label][0] for label in labels])
        point, covariance, basis = line_bound(p_axis, v, positions, q[:, j] - q[0, j], mask, sigma)
        points.append(point)
        directions.append(v)
        covariances.append(covariance)
        bases.append(basis)
    points, directions = np.array(points), np.array(directions)
    reference, _ = dh_chain_rows(sim.nominal, sim.home)
    kinds = [j.kind for j in sim.nominal.joints]

    truth = dh_from_axes(points, directions, kinds, sim.home, reference=reference)
    tool_point = np.linalg.solve(truth.frames[-1], (sim.base @ sim.true_chain.tool_pose(sim.home)[0])[:, 3])[:3]
    m = len(configurations)

    def rows_and_tcp(line_points, line_directions):
        result = dh_from_axes(line_points, line_directions, kinds, sim.home, reference=reference)
        tcp = (result.base @ chain_from_dh(result.rows, tool_point=tool_point).tool_pose(configurations))[:, :3, 3]
        return np.concatenate([rows_vector(result.rows), tcp.ravel()])

    angles = np.concatenate([row_angle_mask(n), np.zeros(3 * m, dtype=bool)])
    jacobian = line_jacobian(points, directions, bases, rows_and_tcp, angles=angles)
    rows_jacobian, tcp_jacobian = jacobian[:5 * n], jacobian[5 * n:].reshape(m, 3, -1)
    from scipy.linalg import block_diag

    lines = block_diag(*covariances)
    row_variance = np.einsum("ij,jk,ik->i", rows_jacobian, lines, rows_jacobian).reshape(n, 5)
    tcp_variance = np.einsum("mij,jk,mik->m", tcp_jacobian, lines, tcp_jacobian)
    row_std = [dict(zip(("a", "alpha", "d", "theta", "beta"), np.sqrt(np.maximum(v, 0.0)).tolist())) for v in row_variance]
    return SessionBound(line_covariances=tuple(covariances), bases=tuple(bases), points=points, directions=directions,
                        direction_std=np.array([math.sqrt(c[2, 2] + c[3, 3]) for c in covariances]),
                        position_std=np.array([math.sqrt(c[0, 0] + c[1, 1]) for c in covariances]),
                        row_std=row_std, tcp_rms_std=float(np.sqrt(tcp_variance.mean())))


@dataclass(frozen=True, eq=False)
class ModelBound:
    """Cramér-Rao bounds of the session model (the refinement's), standard deviations in SI units."""

    row_std: list                    #: per row {"a", "alpha", "d", "theta", "beta"}: None where not identified
    tcp_rms_std: float               #: m, RMS over the configurations of sqrt(trace(cov))


def session_model_bound(sim, sigma: float, configurations: np.ndarray, captures: dict | None = None,
                        *, readings: bool = False, sweep_configurations: dict | None = None) -> ModelBound:
    """The Cramér-Rao bound of the session model at the truth: what the refinement could reach at best.

    The Fisher information of the model the refinement fits (shared home, every marker fixed on its
    link, one free angle per frame pinned at each sweep's first frame, or at every frame with
    ``readings``; :func:`calibrate.arm.refine.information`), with the samples each capture of
    ``captures`` (default the simulation's own) shows, noise ``sigma`` per coordinate, propagated to
    the identified DH parameters and to the TCP over ``configurations``. The true table is the
    simulator's construction; the TCP is the marker ``TCP`` on the last link.
    ``sweep_configurations`` (joint -> (T, n) physical joint values) replaces the simulator's
    smooth sweeps from home: stops anywhere, coupled joints, every stop's readings known (pinned).
    """
    from ..arm.model import FrameSet, free_parameters, tool_jacobian
    from ..arm.refine import information
    from ..kinematics.dh import ParallelThresholds, fixed_parameters

    captures = sim.captures if captures is None else captures
    chain = sim.true_chain
    rows = chain.dh
    _, directions = chain.axis_lines(sim.home)
    fixed = fixed_parameters(rows, directions, ParallelThresholds())
    labels = list(sim.marker_links)
    observations, configurations_, moving, pinned, groups = [], [], [], [], []
    for j in range(chain.n_joints):
        capture = captures[sim.sweep_file(j)]
        if sweep_configurations is not None:
            q = np.asarray(sweep_configurations[j], dtype=float)
        else:
            q = sim.sweep_readings(j)
        observations.append(np.stack([capture.marker(label) for label in labels], axis=1))
        configurations_.append(q)
        moving.append(np.full(capture.n_frames, j))
        pin = np.full(capture.n_frames, readings or sweep_configurations is not None)
        pin[0] = True
        pinned.append(pin)
        groups.append(np.full(capture.n_frames, j))
    frames = FrameSet(observations=np.concatenate(observations), configurations=np.concatenate(configurations_),
                      moving=np.concatenate(moving), pinned=np.concatenate(pinned), groups=np.concatenate(groups),
                      group_names=tuple(sim.sweep_file(j) for j in range(chain.n_joints)))
    local = np.array([sim.marker_points[label] for label in labels])
    theta = frames.configurations[np.arange(frames.n_frames), frames.moving]
    links = [sim.marker_links[label] for label in labels]
    fixed = _determined(rows, directions, sim.base, fixed, frames, links, local, theta)
    info = information(rows, sim.base, fixed, frames, links, local, theta)
    covariance = sigma ** 2 * np.linalg.inv(info)
    free = free_parameters(rows, fixed)
    k = 6 + len(free)
    row_std = [{key: None for key in ("a", "alpha", "d", "theta", "beta")} for _ in rows]
    for (j, key), variance in zip(free, np.diag(covariance)[6:k]):
        row_std[j][key] = float(np.sqrt(max(variance, 0.0)))
    tcp_rms = float("nan")
    if "TCP" in labels:
        m = labels.index("TCP")
        index = np.r_[np.arange(k), np.arange(k + 3 * m, k + 3 * m + 3)]
        jacobian = tool_jacobian(rows, free, sim.base, chain.dh_tool, configurations)
        tcp = jacobian @ covariance[np.ix_(index, index)] @ np.swapaxes(jacobian, 1, 2)
        tcp_rms = float(np.sqrt(np.einsum("mii->m", tcp).mean()))
    return ModelBound(row_std=row_std, tcp_rms_std=tcp_rms)


def deflected_session_bound(sim, sigma: float, configurations: np.ndarray, captures: dict,
                            sweep_configurations: dict, terms) -> float:
    """The Cramér-Rao bound of the TCP RMS over ``configurations`` for a session of stops whose every frame is
    pinned to its readings, with joint compliance and backlash parameters beside the session model (issue 29).

    ``terms``: ("c", joint) and ("b", joint) pairs (0-based joints) freed beside the base, the identified
    rows and the markers, at the simulation's true values (``sim.options.compliance``, ``backlash``;
    the deflection model of :class:`calibrate.arm.compliance.Compliance`). The information is built by
    central differences of every predicted sample (no angle to eliminate: every frame is pinned), and
    the TCP (the marker ``TCP``) is propagated through the deflected chain at ``configurations``.
    Returns the bound's TCP RMS, m; :func:`session_model_bound` with no terms gives the same.
    """
    from ..arm.model import FrameSet, SessionModel
    from ..kinematics.dh import ParallelThresholds, fixed_parameters
    from ..kinematics.gravity import gravity_torques, load_side

    chain = sim.true_chain
    rows, n = chain.dh, chain.n_joints
    _, directions = chain.axis_lines(sim.home)
    fixed = fixed_parameters(rows, directions, ParallelThresholds())
    labels = list(sim.marker_links)
    links = [sim.marker_links[label] for label in labels]
    observed = np.concatenate([np.stack([captures[sim.sweep_file(j)].marker(label) for label in labels], axis=1)
                               for j in range(n)])
    physical = np.concatenate([np.asarray(sweep_configurations[j], dtype=float) for j in range(n)])
    moving = np.concatenate([np.full(len(sweep_configurations[j]), j) for j in range(n)])
    mask = np.isfinite(observed).all(axis=2)
    local = np.array([sim.marker_points[label] for label in labels])
    truth = {("c", j): (sim.options.compliance or (0.0,) * n)[j] for j in range(n)}
    truth.update({("b", j): (sim.options.backlash or (0.0,) * n)[j] for j in range(n)})

    def deflection(q, values):
        if sim.masses is None:
            return np.zeros_like(q)
        torques = gravity_torques(sim.nominal, sim.masses, q)
        out = np.zeros_like(q)
        for (term, j), value in values.items():
            out[:, j] += value * (torques[:, j] if term == "c" else load_side(torques[:, j]) / 2.0)
        return out

    def model_at(values):
        q = physical + deflection(physical, values)
        frames = FrameSet(observations=observed, configurations=q, moving=moving, pinned=np.ones(len(q), dtype=bool),
                          groups=moving.copy(), group_names=tuple(sim.sweep_file(j) for j in range(n)))
        model = SessionModel(rows, fixed, frames, links)
        return model, model.parameters(rows, sim.base, local, q[np.arange(len(q)), moving])

    def outputs(dg, dk):
        values = dict(present)
        for i, key in enumerate(terms):
            values[key] = truth[key] + dk[i]
        model, p = model_at(values)
        p = model.step(p, dg, np.zeros_like(p.theta))
        predicted = model.predict(p, slice(None))[mask].ravel()
        tcp = p.points[labels.index("TCP")]
        qd = configurations + deflection(configurations, values)
        poses = p.base @ model.chain(p).link_poses(qd)[:, -1]
        return predicted, (poses[:, :3, :3] @ tcp + poses[:, :3, 3]).ravel()

    if terms and sim.masses is None:
        raise ValueError("deflection terms need a simulation with masses (compliance or backlash)")
    present = {key: value for key, value in truth.items() if value}
    model, p0 = model_at(present)
    fixed = _determined(rows, directions, sim.base, fixed, model.frames, links, local, p0.theta)
    model, _ = model_at(present)
    size = model.G + len(terms)
    steps = np.r_[np.full(model.G, 1e-6), [1e-5 / max(float(np.abs(gravity_torques(sim.nominal, sim.masses, physical)
                                                                      [:, j]).max()), 1e-9) if term == "c" else 1e-5
                                         for term, j in terms]]
    columns, tool_columns = [], []
    for i in range(size):
        delta = np.zeros(size)
        delta[i] = steps[i]
        plus, minus = outputs(delta[:model.G], delta[model.G:]), outputs(-delta[:model.G], -delta[model.G:])
        columns.append((plus[0] - minus[0]) / (2 * steps[i]))
        tool_columns.append((plus[1] - minus[1]) / (2 * steps[i]))
    jacobian, tool = np.array(columns).T, np.array(tool_columns).T
    covariance = sigma ** 2 * np.linalg.pinv(jacobian.T @ jacobian)
    per_point = np.einsum("ij,jk,ik->i", tool, covariance, tool).reshape(-1, 3).sum(axis=1)
    return float(np.sqrt(per_point.mean()))


def _determined(rows, directions, base, fixed, frames, links, local, theta):
    """``fixed`` less the prismatic placement parameters the frames determine, as the refinement frees them
    (:func:`calibrate.arm.placement.determined_placement`): the bound is of the model it fits."""
    from ..arm.placement import determined_placement
    from ..kinematics.dh import ParallelThresholds, placement_parameters

    placement = placement_parameters(rows, directions, ParallelThresholds())
    if not placement:
        return fixed
    return determined_placement(rows, base, fixed, frames, links, local, theta, placement)
