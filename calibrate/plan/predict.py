"""The predicted accuracy of a calibration plan, from the Cramér-Rao bound of the session model (issue 25).

A plan is one sweep per joint (from home to an end, a number of frames, the cosine profile of
:func:`calibrate.simulate.arm.sweep_profile`) and a set of markers on the links (plus the marker ``TCP`` at
the tool point). Its prediction is the bound of :func:`calibrate.simulate.bounds.session_model_bound` at the
nominal robot: the Fisher information of the model the refinement fits (shared home, markers fixed on their
links, one free angle per frame pinned at each sweep's first frame, or at every frame when the joints'
readings are recorded), inverted, propagated to the identified DH parameters and to the tool point at the
user's working poses.

The information is additive over frames (every frame's angle is eliminated on its own), so it is computed
once per sweep at :data:`REFERENCE_FRAMES` frames of the same profile and scaled by the sweep's frames:
``I = sum_j (N_j / N0) I_j``. A plan's static poses (every joint read, each marker measured once) have no free
angle: their information, their markers' J^T J, adds to the sweeps' (:func:`pose_information`). Marker samples outside the field of view (a box in the robot's base frame)
carry no information. All in SI units; the robot's base frame is the capture frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm.model import FrameSet, free_parameters, tool_jacobian
from ..arm.refine import information
from ..kinematics.chain import REVOLUTE, chain_from_dh
from ..kinematics.dh import ParallelThresholds, dh_chain_rows, fixed_parameters, placement_parameters

#: frames of the profile each sweep's information is computed at (then scaled to the sweep's frames)
REFERENCE_FRAMES = 40
#: a unit-diagonal information whose eigenvalue is below this is singular (as calibrate.arm.placement's)
RANK_TOLERANCE = 1e-12
KEYS = ("a", "alpha", "d", "theta", "beta")


@dataclass(frozen=True, eq=False)
class Geometry:
    """The nominal robot a plan is predicted on, as the DH chain the calibration identifies.

    ``to_dh[k]`` maps a point of the robot file's link k frame to the DH chain's link k frame
    (both rigid on the link: one constant transform per link)."""

    nominal: object                  #: the robot file's SerialChain
    chain: object                    #: the DH chain (its link frames are the DH frames)
    home: np.ndarray                 #: (n,) SI
    limits: np.ndarray               #: (n, 2) the cell's joint ranges, SI
    to_dh: np.ndarray                #: (n + 1, 4, 4)
    fixed: frozenset                 #: (row, key) pairs the calibration keeps (gauge, conventions)
    base_box: tuple | None = None    #: ((3,), (3,)) field of view in the base frame, m; None: everything seen

    @property
    def n(self) -> int:
        return self.chain.n_joints

    def to_link_dh(self, link: int, point) -> np.ndarray:
        """A point of the robot file's link frame in the DH link frame."""
        return self.to_dh[link, :3, :3] @ np.asarray(point, dtype=float) + self.to_dh[link, :3, 3]

    def from_link_dh(self, link: int, point) -> np.ndarray:
        """A point of the DH link frame in the robot file's link frame."""
        return self.to_dh[link, :3, :3].T @ (np.asarray(point, dtype=float) - self.to_dh[link, :3, 3])


def geometry(nominal, home: np.ndarray, limits: np.ndarray, base_box=None) -> Geometry:
    """The prediction's robot: the nominal's DH chain at ``home``, with the cell's ``limits`` (n, 2), SI."""
    home = np.asarray(home, dtype=float)
    rows, tool_point = dh_chain_rows(nominal, home)
    chain = chain_from_dh(rows, tool_point=tool_point, home=nominal.home)
    a, b = nominal.link_poses(home[None])[0], chain.link_poses(home[None])[0]
    to_dh = np.linalg.inv(b) @ a           # a point x of the robot's link k frame is to_dh[k] @ x in the DH one
    _, directions = chain.axis_lines(home)
    fixed = set(fixed_parameters(rows, directions, ParallelThresholds()))
    return Geometry(nominal=nominal, chain=chain, home=home, limits=np.asarray(limits, dtype=float), to_dh=to_dh,
                    fixed=frozenset(fixed), base_box=base_box)


def plan_frame_set(geo: Geometry, plan: "Plan", links, local, readings: bool = False,
                   count: int = REFERENCE_FRAMES) -> FrameSet:
    """Every sweep ``plan`` makes, ``count`` frames each, and its static poses, as one :class:`FrameSet` (a group per
    sweep, one for the poses)."""
    sets = [_frame_set(geo, sweep_configurations(geo, j, plan.ends[j], count, plan.start(geo, j)), j, links, local,
                       readings)
            for j in range(geo.n) if plan.frames[j]]
    if plan.poses:
        sets.append(pose_frame_set(geo, np.array(plan.poses, dtype=float), links, local))
    return FrameSet(observations=np.concatenate([s.observations for s in sets]),
                    configurations=np.concatenate([s.configurations for s in sets]),
                    moving=np.concatenate([s.moving for s in sets]), pinned=np.concatenate([s.pinned for s in sets]),
                    groups=np.concatenate([np.full(len(s.moving), g) for g, s in enumerate(sets)]),
                    group_names=tuple(s.group_names[0] for s in sets))


def with_placement(geo: Geometry, plan: "Plan", readings: bool = False) -> Geometry:
    """``geo`` with a prismatic axis's placement parameters freed where ``plan``'s sweeps determine them, as the
    refinement frees them (:func:`calibrate.arm.placement.determined_placement`); unchanged without one."""
    from dataclasses import replace

    from ..arm.placement import determined_placement

    _, directions = geo.chain.axis_lines(geo.home)
    placement = placement_parameters(geo.chain.dh, directions, ParallelThresholds())
    if not placement:
        return geo
    labels, links, local = plan.labelled(geo)
    frames = plan_frame_set(geo, plan, links, local, readings)
    theta = frames.configurations[np.arange(frames.n_frames), frames.moving]
    fixed = determined_placement(geo.chain.dh, np.eye(4), set(geo.fixed), frames, links, local, theta, placement)
    return replace(geo, fixed=frozenset(fixed))


@dataclass(frozen=True)
class Plan:
    """Sweeps, markers and static poses. ``ends`` (n,) SI, the reading at each sweep's last frame, ``starts`` at its
    first (empty: home's); ``frames`` (n,) per sweep (0: not swept); ``markers`` label -> (link 1..n, point in the
    DH link frame, m); ``poses`` the readings (n,) SI of each static pose (every joint known, every marker
    measured once)."""

    ends: tuple
    frames: tuple
    markers: tuple                   #: ((label, link, (x, y, z)), ...) without TCP
    starts: tuple = ()
    poses: tuple = ()                #: ((q1, ..., qn), ...) SI

    def start(self, geo: "Geometry", joint: int) -> float:
        return float(self.starts[joint]) if self.starts else float(geo.home[joint])

    def labelled(self, geo: Geometry):
        labels = [m[0] for m in self.markers] + ["TCP"]
        links = [m[1] for m in self.markers] + [geo.n]
        local = np.array([m[2] for m in self.markers] + [list(geo.chain.tool[:3, 3])], dtype=float)
        return labels, links, local


def sweep_configurations(geo: Geometry, joint: int, end: float, frames: int, start: float | None = None) -> np.ndarray:
    """(frames, n) readings of a sweep from ``start`` (default home's) to ``end`` with the simulator's cosine
    profile, the other joints at home."""
    start = geo.home[joint] if start is None else start
    t = np.linspace(0.0, 1.0, frames)
    q = np.tile(geo.home, (frames, 1))
    q[:, joint] = start + (end - start) * (0.5 - 0.5 * np.cos(math.pi * t))
    return q


def _observed(geo: Geometry, q: np.ndarray, links, local) -> np.ndarray:
    """(F, M, 3) the markers at readings ``q`` in the base frame, NaN outside the field of view."""
    poses = geo.chain.link_poses(q)
    observed = np.stack([poses[:, k, :3, :3] @ p + poses[:, k, :3, 3] for k, p in zip(links, local)], axis=1)
    if geo.base_box is not None:
        low, high = geo.base_box
        observed[~((observed >= low) & (observed <= high)).all(axis=2)] = np.nan
    return observed


def pose_frame_set(geo: Geometry, q: np.ndarray, links, local) -> FrameSet:
    """Static poses at readings ``q`` (P, n): every joint pinned to its reading (``moving = -1``), one group."""
    return FrameSet(observations=_observed(geo, q, links, local), configurations=np.asarray(q, dtype=float),
                    moving=np.full(len(q), -1), pinned=np.ones(len(q), dtype=bool), groups=np.zeros(len(q), dtype=int),
                    group_names=("static poses",))


def pose_information(geo: Geometry, q: np.ndarray, links, local) -> np.ndarray:
    """The information (unit noise, G x G, as :func:`sweep_information`'s) of static poses at readings ``q`` (P, n):
    a pose's angles are known, so it adds its markers' Jacobian's J^T J, nothing eliminated."""
    frames = pose_frame_set(geo, q, links, local)
    if not np.isfinite(frames.observations).all(axis=2).any():
        size = 6 + len(free_parameters(geo.chain.dh, geo.fixed)) + 3 * len(links)
        return np.zeros((size, size))
    return information(geo.chain.dh, np.eye(4), set(geo.fixed), frames, links, local, np.zeros(len(q)))


def _frame_set(geo: Geometry, q: np.ndarray, joint: int, links, local, readings: bool) -> FrameSet:
    observed = _observed(geo, q, links, local)
    pinned = np.full(len(q), readings)
    pinned[0] = True
    return FrameSet(observations=observed, configurations=q, moving=np.full(len(q), joint), pinned=pinned,
                    groups=np.zeros(len(q), dtype=int), group_names=(f"sweep of joint {joint + 1}",))


def sweep_information(geo: Geometry, joint: int, end: float, links, local, readings: bool = False,
                      start: float | None = None) -> np.ndarray:
    """The information (unit noise, G x G: base 6, free rows, 3 per marker) of a :data:`REFERENCE_FRAMES` sweep."""
    q = sweep_configurations(geo, joint, end, REFERENCE_FRAMES, start)
    frames = _frame_set(geo, q, joint, links, local, readings)
    if not np.isfinite(frames.observations[1:]).all(axis=2).any():
        size = 6 + len(free_parameters(geo.chain.dh, geo.fixed)) + 3 * len(links)
        return np.zeros((size, size))
    return information(geo.chain.dh, np.eye(4), set(geo.fixed), frames, links, local, q[:, joint])


@dataclass(frozen=True, eq=False)
class Prediction:
    """What a plan predicts: standard deviations, SI (None where the calibration keeps a parameter)."""

    row_std: list                    #: per row {"a", "alpha", "d", "theta", "beta"}
    tcp_rms_std: float               #: m, RMS over the working poses of sqrt(trace(cov))
    undetermined: tuple              #: names of parameters the plan leaves undetermined (empty: all determined)
    parameters: tuple                #: the names of the information's columns


def parameter_names(geo: Geometry, labels) -> list[str]:
    names = ["base rx", "base ry", "base rz", "base x", "base y", "base z"]
    names += [f"{key}{j + 1}" for j, key in free_parameters(geo.chain.dh, geo.fixed)]
    return names + [f"marker {label} {axis}" for label in labels for axis in "xyz"]


def tool_weight(geo: Geometry, working: np.ndarray) -> np.ndarray:
    """The mean over the working poses of J^T J, J the tool point's Jacobian (base, free rows, TCP marker): the
    TCP's mean squared error is ``trace(W @ C)`` for a covariance C of those parameters (computed once a plan)."""
    free = free_parameters(geo.chain.dh, geo.fixed)
    jacobian = tool_jacobian(geo.chain.dh, free, np.eye(4), geo.chain.dh_tool, working)
    return np.einsum("mij,mik->jk", jacobian, jacobian) / len(working)


def sweeps_information(infos, frames) -> np.ndarray:
    """The sweeps' information: per-sweep informations at :data:`REFERENCE_FRAMES` scaled to ``frames`` (n,)."""
    info = sum(f / REFERENCE_FRAMES * i for f, i in zip(frames, infos) if f)
    return info


def combine(geo: Geometry, infos, frames, labels, sigma: float, weight: np.ndarray, extra=None) -> Prediction:
    """The prediction from per-sweep informations at :data:`REFERENCE_FRAMES` scaled to ``frames`` (n,), plus
    ``extra`` (the static poses' information, or None); ``weight`` is :func:`tool_weight` at the working poses."""
    info = sweeps_information(infos, frames)
    if extra is not None:
        info = info + extra
    names = parameter_names(geo, labels)
    free = free_parameters(geo.chain.dh, geo.fixed)
    diagonal = np.diag(info)
    scale = np.sqrt(np.where(diagonal > 0, diagonal, 1.0))
    values, vectors = np.linalg.eigh(info / np.outer(scale, scale))
    null = vectors[:, values < RANK_TOLERANCE * max(values.max(), 1.0)]
    weak = (diagonal <= 0) | ((null ** 2).sum(axis=1) > 1e-3)
    if weak.any():
        return Prediction(row_std=[], tcp_rms_std=math.inf, parameters=tuple(names),
                          undetermined=tuple(name for name, w in zip(names, weak) if w))
    covariance = sigma ** 2 * np.linalg.inv(info)
    k = 6 + len(free)
    row_std = [{key: None for key in KEYS} for _ in geo.chain.dh]
    for (j, key), variance in zip(free, np.diag(covariance)[6:k]):
        row_std[j][key] = float(math.sqrt(max(variance, 0.0)))
    m = labels.index("TCP")
    index = np.r_[np.arange(k), np.arange(k + 3 * m, k + 3 * m + 3)]
    tcp = float(np.einsum("ij,ji->", weight, covariance[np.ix_(index, index)]))
    return Prediction(row_std=row_std, tcp_rms_std=math.sqrt(max(tcp, 0.0)), undetermined=(), parameters=tuple(names))


def predict(geo: Geometry, plan: Plan, sigma: float, working: np.ndarray, readings: bool = False) -> Prediction:
    """The predicted standard deviations of ``plan`` with marker noise ``sigma`` (m per coordinate)."""
    labels, links, local = plan.labelled(geo)
    infos = [sweep_information(geo, j, plan.ends[j], links, local, readings, plan.start(geo, j)) if plan.frames[j]
             else 0.0 for j in range(geo.n)]
    extra = pose_information(geo, np.array(plan.poses, dtype=float), links, local) if plan.poses else None
    return combine(geo, infos, plan.frames, labels, sigma, tool_weight(geo, working), extra)


def farther_ends(geo: Geometry, max_sweep: float) -> np.ndarray:
    """Each joint's farther cell limit from home, revolute sweeps capped at ``max_sweep`` (rad)."""
    ends = np.empty(geo.n)
    for j, joint in enumerate(geo.chain.joints):
        lower, upper = geo.limits[j]
        target = upper if upper - geo.home[j] >= geo.home[j] - lower else lower
        if joint.kind == REVOLUTE:
            target = geo.home[j] + float(np.clip(target - geo.home[j], -max_sweep, max_sweep))
        ends[j] = target
    return ends


def whole_ranges(geo: Geometry, max_sweep: float) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends): each joint's sweep over as much of its cell range as ``max_sweep`` (rad, a revolute sweep's
    span) allows, ending at the farther limit from home and starting on the other side of home."""
    ends = farther_ends(geo, max_sweep)
    starts = np.empty(geo.n)
    for j, joint in enumerate(geo.chain.joints):
        lower, upper = geo.limits[j]
        sense = 1.0 if ends[j] >= geo.home[j] else -1.0
        near = lower if sense > 0 else upper
        span = max_sweep - abs(ends[j] - geo.home[j]) if joint.kind == REVOLUTE else abs(near - geo.home[j])
        starts[j] = geo.home[j] - sense * min(max(span, 0.0), abs(near - geo.home[j]))
    return starts, ends
