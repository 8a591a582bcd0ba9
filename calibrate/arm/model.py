"""The session model: where every marker sample of every frame should be.

A frame f shows the robot at readings ``q_f`` (SI): the frame set's configuration, with the
moving joint's entry replaced by the frame's own angle ``theta_f`` (free, or pinned to a reading)
and, for frames of a group g (a sweep, or a set of static poses), optional per-group offsets of
other joints (a joint that sat off its home reading during another joint's sweep). Marker m sits
at ``local_m`` in its link frame (plus, optionally, a shift from some group on: a marker knocked
between two sweeps, in the order the groups were recorded). Its predicted position is ``base @ link_pose(q_f)[link_m] @ local_m``, with the chain
built from the DH/Hayati rows (:func:`calibrate.kinematics.chain.chain_from_dh`).

:class:`SessionModel` evaluates that prediction and its analytic Jacobian columns for any block
of frames: the base (a small rotation about the capture axes, then a translation), every free DH
parameter (a screw about or along a known line), every marker position (its link's rotation),
every extra (offset or shift) and the frame's own angle. The refinement, the assumption tests and
the Cramér-Rao bound all build on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..kinematics.chain import PRISMATIC, DHRow, chain_from_dh
from ..kinematics.geometry import rotation_about, transform

KEYS = ("a", "alpha", "d", "theta", "beta")
#: at most this many bytes of one point's link poses and predictions are kept (:meth:`SessionModel.keep_predictions`)
KEPT_BYTES = 64 * 2 ** 20


@dataclass(frozen=True, eq=False)
class FrameSet:
    """The frames a session model explains.

    Attributes
    ----------
    observations : ndarray, shape (F, M, 3)
        Marker positions, capture frame, m; NaN where missing.
    configurations : ndarray, shape (F, n)
        Readings of every joint in every frame (rad or m); for a frame with a moving joint its
        entry is the start value of the frame's angle.
    moving : ndarray of int, shape (F,)
        0-based joint whose angle is the frame's own unknown, -1 for none (a static pose).
    pinned : ndarray of bool, shape (F,)
        Frames whose angle is known (a reading) and stays fixed.
    groups : ndarray of int, shape (F,)
        Group (sweep or pose set) of each frame, 0..G-1.
    group_names : tuple of str
        For messages (e.g. "sweep of joint 2 (joint2.c3d)").
    follow : ndarray, shape (F, n), or None
        How much each other joint moves per unit of the frame's free angle (a coupled reading: the
        FANUC J3 physical = J3 + J2 moves joint 3 by 1 per unit of joint 2's angle); its entry at the
        moving joint and every entry of a pinned frame are unused. None: no joint follows.
    """

    observations: np.ndarray
    configurations: np.ndarray
    moving: np.ndarray
    pinned: np.ndarray
    groups: np.ndarray
    group_names: tuple[str, ...]
    follow: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return self.observations.shape[0]

    @property
    def n_groups(self) -> int:
        return len(self.group_names)

    @property
    def start_angles(self) -> np.ndarray:
        """(F,) each frame's start value of its moving joint's angle (0 for a static pose)."""
        return np.where(self.moving >= 0, self.configurations[np.arange(self.n_frames), np.maximum(self.moving, 0)], 0.0)

    def group_moving(self, group: int) -> int:
        """The joint a group sweeps (-1 for static poses)."""
        moving = self.moving[self.groups == group]
        return int(moving[0]) if moving.size else -1


@dataclass(frozen=True)
class Extras:
    """Parameters beyond the shared model: per-group joint offsets and marker shifts."""

    offsets: tuple[tuple[int, int], ...] = ()      #: (group, joint) pairs
    shifts: tuple[tuple[int, int], ...] = ()       #: (marker index, first group) pairs: groups >= first are shifted

    @property
    def size(self) -> int:
        return len(self.offsets) + 3 * len(self.shifts)

    def __add__(self, other: "Extras") -> "Extras":
        return Extras(self.offsets + other.offsets, self.shifts + other.shifts)


def spreads_of(diagonal: np.ndarray, free, extras: Extras, labels, n_rows: int, offset_values, shift_values):
    """The standard deviations a covariance's ``diagonal`` (G,: the base's 6, the ``free`` (joint, key) rows, then
    the ``extras``) gives: per row ``key -> std`` (None where not free or not finite), ``offsets`` as
    ``(group, joint) -> (value, std)`` and ``shifts`` as ``(label, first group) -> (shift (3,), std (3,))``, the
    values taken from ``offset_values`` and ``shift_values`` in the extras' order."""
    k_rows = 6 + len(free)
    std = [{key: None for key in KEYS} for _ in range(n_rows)]
    for (j, key), s in zip(free, np.sqrt(diagonal[6:k_rows])):
        std[j][key] = float(s) if np.isfinite(s) else None
    spread = np.sqrt(diagonal[k_rows:k_rows + extras.size])
    n_offsets = len(extras.offsets)
    offsets = {key: (float(value), float(spread[i])) for i, (key, value) in enumerate(zip(extras.offsets, offset_values))}
    shifts = {(labels[m], first): (np.array(shift_values[i], dtype=float),
                                   spread[n_offsets + 3 * i:n_offsets + 3 * i + 3].copy())
              for i, (m, first) in enumerate(extras.shifts)}
    return std, offsets, shifts


@dataclass(frozen=True, eq=False)
class Parameters:
    """A point of the session model's parameter space (SI)."""

    values: np.ndarray          #: (P,) the free DH parameters, in the model's ``free`` order
    base: np.ndarray            #: (4, 4) DH frame 0 in the capture frame
    points: np.ndarray          #: (M, 3) marker positions in their link frames
    theta: np.ndarray           #: (F,) each frame's angle of its moving joint
    offsets: np.ndarray         #: (len(extras.offsets),)
    shifts: np.ndarray          #: (len(extras.shifts), 3)


def free_parameters(rows, fixed) -> list[tuple[int, str]]:
    """The (row, key) pairs a refinement fits: every parameter of rows 1..n-1 not in ``fixed``."""
    return [(j, key) for j in range(len(rows) - 1) for key in KEYS if (j, key) not in fixed]


def rows_with(rows, free, values):
    rows = list(rows)
    for (j, key), value in zip(free, values):
        rows[j] = replace(rows[j], **{key: float(value)})
    return tuple(rows)


def base_from(base0, delta):
    """``base0`` turned by the small rotation vector ``delta[:3]`` (capture axes), moved by ``delta[3:6]``."""
    rotation = rotation_about(delta[:3], np.linalg.norm(delta[:3])) if np.linalg.norm(delta[:3]) > 0 else np.eye(3)
    return transform(rotation @ base0[:3, :3], base0[:3, 3] + delta[3:6])


def screw(frame: np.ndarray, row: DHRow, key: str, points: np.ndarray) -> np.ndarray:
    """d(point)/d(parameter) of one DH row for points beyond it.

    ``frame`` (F, 4, 4) is the world pose of the frame the row starts from (the link frame after
    the joint's motion); the row is ``Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)``, so each
    parameter is a screw about (or along) a known line. ``points`` is (..., F, 3) (frames on the
    second last axis: (M, F, 3) for the markers of a block, marker first).
    """
    rotation, origin = frame[:, :3, :3], frame[:, :3, 3]
    z = rotation[:, :, 2]
    if key == "theta":
        return np.cross(z, points - origin)
    if key == "d":
        return np.broadcast_to(z, points.shape)
    c, s_ = math.cos(row.theta), math.sin(row.theta)
    x = rotation @ np.array([c, s_, 0.0])
    if key == "a":
        return np.broadcast_to(x, points.shape)
    centre = origin + row.d * z + row.a * x
    if key == "alpha":
        return np.cross(x, points - centre)
    y = rotation @ (np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [0.0, math.cos(row.alpha), math.sin(row.alpha)]))
    return np.cross(y, points - centre)


def _cross_into(out: np.ndarray, axis: np.ndarray, vectors: np.ndarray) -> None:
    """``out[:] = np.cross(axis, vectors)`` (same operations, so the same numbers) without temporaries of
    the full size: ``axis`` (B, 3), ``vectors`` and ``out`` (..., B, 3)."""
    for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(axis[:, j], vectors[..., k], out=out[..., i])
        out[..., i] -= axis[:, k] * vectors[..., j]


def _screw_columns(frame: np.ndarray, row: DHRow, keys, points: np.ndarray, outs) -> None:
    """:func:`screw` of several parameters of one row at once, written into ``outs`` (one (..., B, 3) each)."""
    rotation, origin = frame[:, :3, :3], frame[:, :3, 3]
    z = rotation[:, :, 2]
    c, s_ = math.cos(row.theta), math.sin(row.theta)
    x = rotation @ np.array([c, s_, 0.0])
    from_centre = None
    for key, out in zip(keys, outs):
        if key == "theta":
            _cross_into(out, z, points - origin)
        elif key == "d":
            out[:] = z
        elif key == "a":
            out[:] = x
        else:
            if from_centre is None:
                from_centre = points - (origin + row.d * z + row.a * x)
            if key == "alpha":
                _cross_into(out, x, from_centre)
            else:
                y = rotation @ (np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
                    [0.0, math.cos(row.alpha), math.sin(row.alpha)]))
                _cross_into(out, y, from_centre)


@dataclass(frozen=True, eq=False)
class Columns:
    """The Jacobian of one block of frames (d prediction / d parameter), by kind of column."""

    predicted: np.ndarray       #: (B, M, 3)
    dense: np.ndarray           #: (K, M, B, 3): base (6), free rows, extras; marker before frame, so a marker's
    #: column block (K, B*3) is a matrix without a copy
    rotations: np.ndarray       #: (B, M, 3, 3): each marker's own three columns (its link's rotation)
    angle: np.ndarray           #: (B, M, 3): the frame's own angle (zero where pinned or none)
    poses: np.ndarray | None = None  #: (B, n+1, 4, 4): every link frame in the capture frame
    chain: object = None        #: the chain the poses are of (for :meth:`SessionModel.joint_column`)


class SessionModel:
    """Predictions and Jacobian columns of the session model (see the module docstring).

    Parameters
    ----------
    rows : sequence of DHRow
        The table's structure (conventions, kinds, fixed values).
    fixed : set of (int, str)
        Parameters the data cannot determine; with the whole last row they are not fitted.
    frames : FrameSet
    marker_links : sequence of int
        Link (1..n) of each marker.
    extras : Extras
    """

    def __init__(self, rows, fixed, frames: FrameSet, marker_links, extras: Extras = Extras()):
        self.rows = tuple(rows)
        self.kinds = [row.kind for row in self.rows]
        self.free = free_parameters(self.rows, fixed)
        self.frames = frames
        self.links = np.asarray(marker_links, dtype=int)
        self.extras = extras
        self.M = len(self.links)
        self.K = 6 + len(self.free) + extras.size
        self.G = self.K + 3 * self.M

    def with_extras(self, extras: Extras) -> "SessionModel":
        model = SessionModel.__new__(SessionModel)
        model.__dict__.update(self.__dict__)
        model.__dict__.pop("_kept", None)               # predictions of the model without these extras
        model.extras = extras
        model.K = 6 + len(self.free) + extras.size
        model.G = model.K + 3 * self.M
        return model

    def with_frames(self, frames: FrameSet, chain=None) -> "SessionModel":
        """The same model (rows, free parameters, markers' links, extras) explaining other frames.

        ``chain``: (parameters, their chain) to start the chain cache with (:meth:`chain`).
        """
        model = SessionModel.__new__(SessionModel)
        model.__dict__.update(self.__dict__)
        model.__dict__.pop("_kept", None)               # caches of the other frames
        model.__dict__.pop("_chain", None)
        model.frames = frames
        if chain is not None:
            model._chain = chain
        return model

    def configurations(self, p: Parameters, frames) -> np.ndarray:
        """Readings of every joint in the given frames (index array or slice), shape (B, n)."""
        fs = self.frames
        q = np.array(fs.configurations[frames], dtype=float)
        moving = fs.moving[frames]
        has = moving >= 0
        rows = np.flatnonzero(has)
        if fs.follow is not None and rows.size:        # the joints a coupled reading moves, with its angle
            turn = p.theta[frames][has] - q[rows, moving[has]]
            follow = np.array(fs.follow[frames][has], dtype=float)
            follow[np.arange(rows.size), moving[has]] = 0.0
            q[rows] += follow * turn[:, None]
        q[rows, moving[has]] = p.theta[frames][has]
        groups = fs.groups[frames]
        for (group, joint), value in zip(self.extras.offsets, p.offsets):
            q[groups == group, joint] += value
        return q

    def marker_points(self, p: Parameters, frames) -> np.ndarray:
        """Marker positions in their link frames per frame, shape (B, M, 3)."""
        groups = self.frames.groups[frames]
        points = np.broadcast_to(p.points, (len(groups),) + p.points.shape).copy()
        for (m, first), shift in zip(self.extras.shifts, p.shifts):
            points[groups >= first, m] += shift
        return points

    def link_poses(self, chain, q: np.ndarray, frames, base: np.ndarray | None = None) -> np.ndarray:
        """``base @ chain.link_poses(q)`` for the frames of a block, (B, n+1, 4, 4), by the sweeps' structure.

        In a group where one joint moves and every other reading is constant (a sweep), the links
        before the moving joint do not move and the ones after it all turn by the same screw
        motion about its axis: link k (beyond the joint) is ``base @ frame @ motion(q) @
        inv(frame) @ still_k`` with ``frame`` the joint's frame at reading 0 and ``still_k`` the
        link at that reading, so two matrix products (BLAS) per group instead of two per joint and
        frame of the general chain. Other frames (static poses) take the general way.
        ``base`` (4, 4), default the identity.
        """
        moving, groups = self.frames.moving[frames], self.frames.groups[frames]
        base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        out = np.empty((len(q), len(self.rows) + 1, 4, 4))
        edges = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1], True])
        general = []                                        # frames of the general way, all in one call
        for first, last in zip(edges[:-1], edges[1:]):
            run = q[first:last]
            joint = int(moving[first])
            others = np.delete(run, joint, axis=1) if joint >= 0 else run
            if joint < 0 or len(run) < 8 or np.any(others != others[0]):
                general.append(np.arange(first, last))
                continue
            size, beyond = last - first, len(self.rows) - joint
            rest = run[0].copy()
            rest[joint] = 0.0
            still = chain.link_poses(rest)[0]                                   # (n+1, 4, 4)
            frame = still[joint] @ chain.joints[joint].origin                   # the joint's frame at reading 0
            motion = chain.joints[joint].motion(run[:, joint])                  # (b, 4, 4)
            turned = (base @ frame) @ motion.transpose(1, 0, 2).reshape(4, 4 * size)     # (4, b*4): [i, (b, j)]
            turned = turned.reshape(4, size, 4).transpose(1, 0, 2).reshape(4 * size, 4)  # rows (b, i)
            after = (np.linalg.inv(frame) @ still[joint + 1:]).transpose(1, 0, 2).reshape(4, 4 * beyond)
            out[first:last, :joint + 1] = base @ still[:joint + 1]
            out[first:last, joint + 1:] = (turned @ after).reshape(size, 4, beyond, 4).transpose(0, 2, 1, 3)
        if general:
            general = np.concatenate(general)
            out[general] = base @ chain.link_poses(q[general])
        return out

    def chain(self, p: Parameters):
        """The chain of ``p``'s rows; the last one is kept, as every block of a pass asks for the same."""
        last = self.__dict__.get("_chain")
        if last is None or last[0] is not p:
            last = self._chain = (p, chain_from_dh(rows_with(self.rows, self.free, p.values)))
        return last[1]

    def keep_predictions(self, p: Parameters, frames: int | None = None) -> None:
        """Keep the predictions of ``p`` block by block from now on, where they are small.

        The refinement evaluates a point (:func:`calibrate.arm.residual.residual_of`) and then
        linearises there: a block's dense columns reuse the link poses and predictions of the
        evaluation instead of computing them again. Only the last point's are kept, and only when
        they take at most :data:`KEPT_BYTES` for the ``frames`` (default all) whose predictions
        come from the chain (a sweep's come from its coefficients and are not kept).
        """
        F, n = self.frames.n_frames if frames is None else frames, len(self.rows)
        if F * ((n + 1) * 16 + self.M * 3) * 8 <= KEPT_BYTES:
            self._kept = (p, {})

    def predict(self, p: Parameters, frames, *, with_poses: bool = False):
        """Every marker's predicted position in the frames of a block, (B, M, 3), capture frame, m.

        With ``with_poses``: (predicted, each marker's link pose (B, M, 4, 4), every link pose
        (B, n+1, 4, 4), the chain). Without marker shifts the markers of one link are one product
        of its poses (B x 3 rows, homogeneous) with their positions.
        """
        chain = self.chain(p)
        kept = self.__dict__.get("_kept")
        key = (frames.start, frames.stop) if isinstance(frames, slice) else None
        if kept is not None and kept[0] is p and key in kept[1]:
            predicted, poses = kept[1][key]
        else:
            predicted, poses = self._predicted(p, chain, frames)
            if kept is not None and kept[0] is p and key is not None:
                kept[1][key] = (predicted, poses)
        if not with_poses:
            return predicted
        return predicted, poses[:, self.links], poses, chain

    def _predicted(self, p: Parameters, chain, frames):
        poses = self.link_poses(chain, self.configurations(p, frames), frames, base=p.base)   # (B, n+1, 4, 4)
        if self.extras.shifts:
            link_poses = poses[:, self.links]                                     # (B, M, 4, 4)
            points = self.marker_points(p, frames)
            predicted = np.einsum("bmij,bmj->bmi", link_poses[..., :3, :3], points) + link_poses[..., :3, 3]
        else:
            size = len(poses)
            predicted = np.empty((size, self.M, 3))
            homogeneous = np.c_[p.points, np.ones(self.M)]                       # (M, 4)
            for link in sorted(set(self.links.tolist())):     # (np.unique imports numpy.ma on its first call)
                ms = np.flatnonzero(self.links == link)
                rows = np.ascontiguousarray(poses[:, link, :3, :]).reshape(3 * size, 4)
                predicted[:, ms] = (rows @ homogeneous[ms].T).reshape(size, 3, len(ms)).transpose(0, 2, 1)
        return predicted, poses

    def joint_column(self, poses, chain, joint: int, predicted: np.ndarray) -> np.ndarray:
        """d prediction / d reading of ``joint`` for the frames of ``poses`` (B, n+1, 4, 4), shape (B, M, 3)."""
        frame = poses[:, joint] @ chain.joints[joint].origin
        omega, centre = frame[:, :3, 2], frame[:, :3, 3]
        if self.kinds[joint] == PRISMATIC:
            column = np.broadcast_to(omega[:, None, :], predicted.shape).copy()
        else:
            column = np.empty(predicted.shape)
            _cross_into(column.transpose(1, 0, 2), omega, (predicted - centre[:, None, :]).transpose(1, 0, 2))
        column[:, self.links <= joint] = 0.0
        return column

    def joint_columns(self, c: Columns) -> np.ndarray:
        """d prediction / d reading of every joint for the frames of ``c``, marker first: (n, M, B, 3).

        A revolute joint j turns the markers beyond it about the z axis of link frame j + 1, the
        line the theta of row j also turns the markers beyond row j about (links >= j + 2): where
        that theta is free its dense column is the joint's column there, and only the markers of
        link j + 1 are computed. Zero on links <= j. ``c.dense`` as it is (masked or not).
        """
        points = c.predicted.transpose(1, 0, 2)
        return np.stack([self._marker_first(joint, c.dense, c.poses, points, c.chain, c.predicted)
                         for joint in range(len(self.rows))])

    def _marker_first(self, joint: int, dense, poses, points, chain, predicted) -> np.ndarray:
        """:meth:`joint_columns` of one joint, (M, B, 3), from the dense columns (K, M, B, 3) of the same frames."""
        if self.kinds[joint] == PRISMATIC:
            return self.joint_column(poses, chain, joint, predicted).transpose(1, 0, 2)
        out = np.zeros(points.shape)
        theta = (joint, "theta")
        own = self.links == joint + 1 if theta in self.free else self.links > joint
        if theta in self.free:
            beyond = self.links >= joint + 2
            out[beyond] = dense[6 + self.free.index(theta), beyond]
        if own.any():
            frame = poses[:, joint + 1]
            part = np.empty((int(own.sum()),) + points.shape[1:])
            _cross_into(part, frame[:, :3, 2], points[own] - frame[:, None, :3, 3].transpose(1, 0, 2))
            out[own] = part
        return out

    def columns(self, p: Parameters, frames) -> Columns:
        """Every Jacobian column for a block of frames (index array or slice); missing samples not masked."""
        fs = self.frames
        predicted, link_poses, poses, chain = self.predict(p, frames, with_poses=True)
        size = len(predicted)
        points = predicted.transpose(1, 0, 2)             # (M, B, 3), the dense columns' layout
        dense = np.zeros((self.K, self.M, size, 3))      # parameter axis first: every column is contiguous
        lever = points - p.base[:3, 3]                     # base: small rotation about the capture axes, then translation
        for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):  # e_k x lever
            dense[k, ..., i] = -lever[..., j]
            dense[k, ..., j] = lever[..., i]
            dense[3 + k, ..., k] = 1.0
        current = rows_with(self.rows, self.free, p.values)
        for r in sorted({r for r, _ in self.free}):
            columns = [column for column, (row, _) in enumerate(self.free, start=6) if row == r]
            keys = [self.free[column - 6][1] for column in columns]
            affected = np.flatnonzero(self.links >= r + 2)
            if affected.size == 0:
                continue
            if affected[-1] - affected[0] + 1 == affected.size:     # markers in link order: the columns in place
                inside = slice(int(affected[0]), int(affected[-1]) + 1)
                _screw_columns(poses[:, r + 1], current[r], keys, points[inside], [dense[k, inside] for k in columns])
            else:
                parts = [np.empty((affected.size, size, 3)) for _ in columns]
                _screw_columns(poses[:, r + 1], current[r], keys, points[affected], parts)
                for k, part in zip(columns, parts):
                    dense[k, affected] = part
        column = 6 + len(self.free)
        dense[column:self.K] = self.extra_columns(self.extras, frames, poses, chain, predicted, link_poses)
        angle = np.zeros((size, self.M, 3))
        moving = fs.moving[frames]
        active = (moving >= 0) & ~fs.pinned[frames]
        for joint in sorted(set(moving[active].tolist())):
            these = np.flatnonzero(active & (moving == joint))
            if these.size and these[-1] - these[0] + 1 == these.size:    # a run of frames: views
                these = slice(int(these[0]), int(these[-1]) + 1)
            angle[these] = self._marker_first(int(joint), dense[:, :, these], poses[these], points[:, these], chain,
                                              predicted[these]).transpose(1, 0, 2)
            if fs.follow is not None:                  # and the joints that follow it, each by its ratio
                ratios = np.asarray(fs.follow[frames][these], dtype=float)
                for k in np.flatnonzero(np.any(ratios != 0.0, axis=0)):
                    if k == joint:
                        continue
                    column = self._marker_first(int(k), dense[:, :, these], poses[these], points[:, these], chain,
                                                predicted[these]).transpose(1, 0, 2)
                    angle[these] += ratios[:, k, None, None] * column
        return Columns(predicted=predicted, dense=dense, rotations=link_poses[..., :3, :3], angle=angle, poses=poses,
                       chain=chain)

    def extra_columns(self, extras: Extras, frames, poses, chain, predicted, link_poses) -> np.ndarray:
        """Columns of ``extras`` (offsets, then three per shift) for a block of frames, shape (E, M, B, 3)."""
        groups = self.frames.groups[frames]
        out = np.zeros((extras.size, predicted.shape[1], predicted.shape[0], 3))
        joints: dict[int, np.ndarray] = {}
        column = 0
        for group, joint in extras.offsets:
            inside = groups == group
            if inside.any():
                if joint not in joints:
                    joints[joint] = self.joint_column(poses, chain, joint, predicted)
                out[column][:, inside] = joints[joint][inside].transpose(1, 0, 2)
            column += 1
        for m, first in extras.shifts:
            inside = groups >= first
            out[column:column + 3, m, inside, :] = np.moveaxis(link_poses[inside, m, :3, :3], -1, 0)
            column += 3
        return out

    def parameters(self, rows, base, local: np.ndarray, theta: np.ndarray) -> Parameters:
        """Parameters from a table, a base, marker positions (M, 3) and angles (F,), no extras set."""
        values = np.array([getattr(rows[j], key) for j, key in self.free], dtype=float)
        return Parameters(values=values, base=np.asarray(base, dtype=float), points=np.asarray(local, dtype=float),
                          theta=np.asarray(theta, dtype=float), offsets=np.zeros(len(self.extras.offsets)),
                          shifts=np.zeros((len(self.extras.shifts), 3)))

    def step(self, p: Parameters, dg: np.ndarray, dtheta: np.ndarray) -> Parameters:
        """The parameters moved by a solver step (the global vector ``dg``, the angles ``dtheta``)."""
        k_rows = 6 + len(self.free)
        n_offsets = len(self.extras.offsets)
        extras = dg[k_rows:self.K]
        return Parameters(values=p.values + dg[6:k_rows], base=base_from(p.base, dg[:6]),
                          points=p.points + dg[self.K:].reshape(self.M, 3), theta=p.theta + dtheta,
                          offsets=p.offsets + extras[:n_offsets],
                          shifts=p.shifts + extras[n_offsets:].reshape(-1, 3))

    def widen(self, p: Parameters, extras: Extras) -> Parameters:
        """``p`` for the model with ``extras`` (the current ones keep their values, new ones start at 0)."""
        offsets = dict(zip(self.extras.offsets, p.offsets))
        shifts = dict(zip(self.extras.shifts, p.shifts))
        return replace(p, offsets=np.array([offsets.get(key, 0.0) for key in extras.offsets]),
                       shifts=np.array([shifts.get(key, np.zeros(3)) for key in extras.shifts]).reshape(-1, 3))


def tool_jacobian(rows, free, base: np.ndarray, tool_point: np.ndarray, q: np.ndarray) -> np.ndarray:
    """d(tool point in the capture frame) / d(base, free rows, TCP marker position on the last link), (m, 3, 9 + P).

    For readings ``q`` (m, n); the columns follow a refinement's covariance blocks: base (rotation
    about the capture axes 3, translation 3), the ``free`` (row, key) parameters, then the marker
    that gives the tool point (3, in the last link frame).
    """
    chain = chain_from_dh(rows, tool_point=tool_point)
    poses = base @ chain.link_poses(np.atleast_2d(q))                          # (m, n+1, 4, 4)
    tip = (poses[:, -1] @ chain.tool)[:, :3, 3]                                # (m, 3)
    columns = [np.cross(np.eye(3)[k], tip - base[:3, 3]) for k in range(3)]
    columns += [np.broadcast_to(np.eye(3)[k], tip.shape) for k in range(3)]
    for r, key in free:
        columns.append(screw(poses[:, r + 1], rows[r], key, tip))
    jacobian = np.stack(columns, axis=-1)
    return np.concatenate([jacobian, poses[:, len(rows), :3, :3]], axis=-1)
