"""A sweep's predictions and share of the normal equations from the basis of its frames' angles.

In a sweep one joint moves and every other reading stays: the links before the joint stand
still and the ones beyond it move rigidly with it. Every Jacobian column of a marker sample is
then a fixed function of the frame's angle theta that is affine in the basis

    u(theta) = (cos theta, sin theta, 1)  (revolute)      u(theta) = (theta, 1)  (prismatic)

(a point or a direction beyond the joint is the joint's motion applied to a constant one; a
column of a parameter before it is a fixed screw applied to such a point). So marker m's column
k at frame f is ``Q[m, :, k] @ u(theta_f)``, and the coefficients ``Q`` come from the model's
own columns (:meth:`~calibrate.arm.model.SessionModel.columns`) at as many sample angles as the
basis has: no new derivative is written here, and the recovery is exact up to rounding.

Every sum the normal equations and the assumption tests need over the frames of a sweep is then
a bilinear form in each marker's moments ``sum_f w u u^T`` and ``sum_f w e u^T`` (w: the
sample's mask, e: its residual), and each frame's coupling to its own angle a linear map of
``w u u^T``. Where every sample of a piece is there, the elimination of the frames' angles is a
form in ``u u^T`` too (:meth:`MomentBlock.eliminated`): the work per frame is then of order the
basis' nb^2 products, not of the parameters G; a piece with missing samples keeps frame-by-frame
coupling rows (order frames x markers x nb^2 x G to build, frames x G^2 to eliminate), still no
dense column. A marker's columns are, in this order: the dense ones (base, free rows, extras: K),
its own three (its link's rotation), the frame's angle, and, for the assumption tests, every
joint's reading.

A marker's predicted position is such a function too (:func:`predictions`), so a sweep's
residuals cost one small product per block instead of a chain per frame. Sweeps shorter than
:data:`MIN_RUN_FRAMES` and every other frame (static poses, a sweep during which another joint
moved) keep the dense columns and the chain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..kinematics.chain import PRISMATIC, REVOLUTE
from .model import FrameSet, Parameters, SessionModel

#: a sweep of fewer frames is assembled from its dense columns (the moments' set-up costs about as
#: much as this many frames of dense columns)
MIN_RUN_FRAMES = 64


def sweep_runs(frames: FrameSet, min_frames: int = MIN_RUN_FRAMES) -> list[tuple[int, int]]:
    """(first, last + 1) of every run of frames the moments can assemble.

    A run is a stretch of consecutive frames of one group whose moving joint is a joint (not a
    static pose) and whose every other reading is the same in each of its frames (none following its
    angle through a coupling), with at least ``min_frames`` frames.
    """
    groups = frames.groups
    edges = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1], True])
    out = []
    for first, last in zip(edges[:-1].tolist(), edges[1:].tolist()):
        joint = int(frames.moving[first])
        if last - first < min_frames or joint < 0 or np.any(frames.moving[first:last] != joint):
            continue
        others = np.delete(frames.configurations[first:last], joint, axis=1)
        followed = frames.follow is not None and np.any(np.delete(frames.follow[first:last], joint, axis=1) != 0.0)
        if np.all(others == others[0]) and not followed:     # a coupled reading moves two joints: no basis
            out.append((first, last))
    return out


def basis(kind: str, theta: np.ndarray) -> np.ndarray:
    """u(theta) of every angle (B,), shape (B, 3) (revolute) or (B, 2) (prismatic)."""
    theta = np.asarray(theta, dtype=float)
    if kind == PRISMATIC:
        return np.stack([theta, np.ones_like(theta)], axis=-1)
    return np.stack([np.cos(theta), np.sin(theta), np.ones_like(theta)], axis=-1)


@dataclass(frozen=True, eq=False)
class Coefficients:
    """A run's columns as affine functions of u(theta): column k of marker m is ``q[m, :, k] @ u(theta)``."""

    q: np.ndarray               #: (M, 3, C, nb): C = K dense, 3 own, the angle, then (with_joints) n joints
    kind: str                   #: the moving joint's kind (the basis)
    group: int
    K: int

    @property
    def angle(self) -> int:
        """Index of the angle's column."""
        return self.K + 3


#: every run is sampled at three angles, well apart (a prismatic joint's basis uses the first two)
_ANGLES = {REVOLUTE: np.array([0.0, 0.5 * math.pi, math.pi]), PRISMATIC: np.array([0.0, 1.0, 0.5])}
_SAMPLES = 3


def _sampled(model: SessionModel, p: Parameters, firsts):
    """(model, parameters) of frames like the runs' starting at ``firsts`` (each run's group and other
    readings, angle free), three per run at its joint's sample angles, with the chain of ``p``: the
    runs' functions evaluated in one call of the model."""
    fs = model.frames
    firsts = np.asarray(firsts, dtype=int)
    joints = fs.moving[firsts]
    count = _SAMPLES * len(firsts)
    angles = np.concatenate([_ANGLES[model.kinds[joint]] for joint in joints])
    samples = FrameSet(observations=np.zeros((count, model.M, 3)),
                       configurations=np.repeat(fs.configurations[firsts], _SAMPLES, axis=0),
                       moving=np.repeat(joints, _SAMPLES), pinned=np.zeros(count, dtype=bool),
                       groups=np.repeat(fs.groups[firsts], _SAMPLES), group_names=fs.group_names)
    at = replace(p, theta=angles)
    return model.with_frames(samples, chain=(at, model.chain(p))), at


def _solved(kind: str, values: np.ndarray) -> np.ndarray:
    """The basis coefficients (..., nb) of functions given by their ``values`` (3, ...) at the sample angles."""
    nb = 2 if kind == PRISMATIC else 3
    inverse = np.linalg.inv(basis(kind, _ANGLES[kind][:nb]))                    # values[s] = sum_a c[..., a] u_a(s)
    return np.ascontiguousarray(np.moveaxis(np.tensordot(inverse, values[:nb], axes=(1, 0)), 0, -1))


def coefficients(model: SessionModel, p: Parameters, firsts, with_joints: bool) -> list[Coefficients]:
    """The :class:`Coefficients` at ``p`` of the runs starting at the frames ``firsts`` (:func:`sweep_runs`).

    The model's columns are evaluated at sample angles (0, pi/2, pi; 0 and 1 m for a prismatic
    joint) in frames like each run's (same group, same other readings, angle free) and solved for
    the basis coefficients.
    """
    if not len(firsts):
        return []
    sampled, at = _sampled(model, p, firsts)
    c = sampled.columns(at, slice(0, len(at.theta)))
    parts = [c.dense.transpose(2, 1, 3, 0), c.rotations, c.angle[..., None]]          # (s, M, 3, .)
    if with_joints:
        parts.append(sampled.joint_columns(c).transpose(2, 1, 3, 0))
    values = np.concatenate(parts, axis=-1)
    out = []
    for k, first in enumerate(firsts):
        kind = model.kinds[int(model.frames.moving[first])]
        q = _solved(kind, values[_SAMPLES * k:_SAMPLES * (k + 1)])                    # (M, 3, C, nb)
        out.append(Coefficients(q=q, kind=kind, group=int(model.frames.groups[first]), K=model.K))
    return out


def prediction_coefficients(model: SessionModel, p: Parameters, firsts) -> list[tuple[str, np.ndarray]]:
    """[(kind, (M, 3, nb)), ...]: every marker's predicted position in each run starting at ``firsts`` as an
    affine function of u(theta), at ``p`` (:func:`predictions`)."""
    if not len(firsts):
        return []
    sampled, at = _sampled(model, p, firsts)
    values = sampled.predict(at, slice(0, len(at.theta)))
    out = []
    for k, first in enumerate(firsts):
        kind = model.kinds[int(model.frames.moving[first])]
        out.append((kind, _solved(kind, values[_SAMPLES * k:_SAMPLES * (k + 1)])))
    return out


def predictions(p: Parameters, frames: slice, fitted: tuple[str, np.ndarray]) -> np.ndarray:
    """Every marker's predicted position (B, M, 3) in frames of a run, from its :func:`prediction_coefficients`."""
    kind, coefficients_ = fitted
    M, _, nb = coefficients_.shape
    u = basis(kind, p.theta[frames])
    return (u @ coefficients_.reshape(3 * M, nb).T).reshape(len(u), M, 3)


#: frames of a run's piece at most (its arrays are a few per frame and marker; a dense block's are per parameter too)
RUN_PIECE_FRAMES = 8192
#: sweeps of fewer frames in all are assembled and evaluated on the calling thread only: their pieces are
#: a few milliseconds of small numpy calls, which threads only slow (a 6 x 3000-frame session: 10 ms more in
#: a new process, nothing gained after); at 125000 frames two threads take 1.14 s where one takes 1.43 s
THREADED_FRAMES = 32768


def threaded(parts) -> bool:
    """Whether the :func:`frame_pieces` ``parts`` are worth threads: a dense block (static poses, short sweeps:
    BLAS products over its columns), or sweeps of :data:`THREADED_FRAMES` frames or more."""
    return any(run is None for _, run in parts) or sum(s.stop - s.start for s, _ in parts) >= THREADED_FRAMES


def frame_pieces(frames: FrameSet, block_frames: int, min_run: int = MIN_RUN_FRAMES):
    """The frames in order, in pieces: ([(slice, run index or None), ...], runs).

    The runs are :func:`sweep_runs`: their pieces (at most :data:`RUN_PIECE_FRAMES`, or
    ``block_frames`` if more) are computed from the runs' coefficients (run index), every other
    frame in pieces of at most ``block_frames`` from the session model itself (None).
    """
    runs = sweep_runs(frames, min_run)

    def cut(first, last, run, size):
        return [(slice(s, min(s + size, last)), run) for s in range(first, last, size)]

    out, at = [], 0
    for index, (first, last) in enumerate(runs):
        out += cut(at, first, None, block_frames) + cut(first, last, index, max(block_frames, RUN_PIECE_FRAMES))
        at = last
    return out + cut(at, frames.n_frames, None, block_frames), runs


@dataclass(frozen=True, eq=False)
class MomentBlock:
    """One piece of a run, as :func:`calibrate.arm.normal.normal_equations`' ``visit`` sees it.

    Sums over its frames per marker (masked), each frame's coupling to its angle, and the sums that
    eliminating the frames' angles takes (:meth:`eliminated`).
    """

    frames: slice
    group: int
    gram: np.ndarray            #: (M, C, C) sums of products of a marker's columns
    grad: np.ndarray            #: (M, C) sums of a marker's columns times its residual
    counts: np.ndarray          #: (M,) samples per marker
    coupling: np.ndarray | None  #: (B, G + n) each frame's coupling row (G), then its joints' columns against its
    #: angle's; None with every sample there (:attr:`forms` then give every sum; :func:`coupling_rows` the rows)
    d: np.ndarray               #: (B,) the frames' curvatures (0 for a pinned frame)
    gt: np.ndarray              #: (B,) their gradients
    scale: np.ndarray           #: (B,) 1 / d for the free frames, 0 for the pinned (d = 0)
    K: int
    forms: np.ndarray | None    #: (nb^2, G + n) with every sample there: ``coupling`` is ``active * z @ forms``
    inner: np.ndarray | None    #: (nb^2, nb^2) then: sum over the free frames of z z^T / d
    inner_gt: np.ndarray | None  #: (nb^2,) and of z gt / d

    @property
    def joints(self) -> slice:
        """Columns of ``gram`` of the joints' readings (empty without them)."""
        return slice(self.K + 4, self.gram.shape[1])

    def eliminated(self, rows, columns) -> np.ndarray:
        """Sum over the free frames of ``coupling[f, rows]^T coupling[f, columns] / d_f`` (slices of ``coupling``)."""
        if self.forms is None:
            return (self.coupling[:, rows] * self.scale[:, None]).T @ self.coupling[:, columns]
        return self.forms[:, rows].T @ self.inner @ self.forms[:, columns]

    def eliminated_gt(self, rows) -> np.ndarray:
        """Sum over the free frames of ``coupling[f, rows] gt_f / d_f``."""
        if self.forms is None:
            return self.coupling[:, rows].T @ (self.gt * self.scale)
        return self.forms[:, rows].T @ self.inner_gt


class _Terms(NamedTuple):
    """A piece's per-frame terms (:func:`_frame_terms`)."""

    u: np.ndarray               #: (B, nb) the angles' basis
    w: np.ndarray               #: (B, M) the samples' mask
    active: np.ndarray          #: (B,) 1 where the frame's angle is free
    z: np.ndarray               #: (B, nb^2) u u^T, flat
    coupling: np.ndarray | None  #: (B, G + n) as :attr:`MomentBlock.coupling`
    d: np.ndarray               #: (B,) the curvatures
    forms: np.ndarray | None    #: (nb^2, G + n) with every sample there: ``coupling`` is ``active * z @ forms``


def _frame_terms(model: SessionModel, p: Parameters, mask: np.ndarray, frames: slice, co: Coefficients,
                 rows: bool = False) -> _Terms:
    """The :class:`_Terms` of a piece of a run: each frame's columns against its angle's (masked), the dense
    ones summed over its markers, the markers' own by marker, then the joints' summed. With every sample
    there the frames' ``coupling`` is computed only when ``rows`` asks for it (the sums take the forms)."""
    u = basis(co.kind, p.theta[frames])
    w = mask[frames].astype(float)
    active = (~model.frames.pinned[frames]).astype(float)
    size, nb = u.shape
    q, K = co.q, co.K
    M, _, C, _ = q.shape
    # h[m, k, a, c] = sum_i q[m, i, k, a] q[m, i, angle, c]: a column against the angle's, as a form in u u^T
    h = np.matmul(q.transpose(0, 2, 3, 1), q[:, None, :, co.angle, :]).reshape(M, C, nb * nb)
    z = (u[:, :, None] * u[:, None, :]).reshape(size, nb * nb)                       # (B, nb^2)
    summed = np.r_[np.arange(K), np.arange(K + 4, C)]                                # dense, joints (summed)
    if w.all():                     # every sample there: the markers' sums first, then one product
        forms = np.concatenate([h[:, summed[:K]].sum(axis=0).T, h[:, K:K + 3].reshape(3 * M, nb * nb).T,
                                h[:, summed[K:]].sum(axis=0).T], axis=1)
        d_form = h[:, K + 3].sum(axis=0)
        coupling = (z @ forms) * active[:, None] if rows else None
        return _Terms(u, w, active, z, coupling, (z @ d_form) * active, forms)
    weighted = (w * active[:, None])[:, :, None] * z[:, None, :]                     # (B, M, nb^2)
    shared = weighted.reshape(size, M * nb * nb) @ h[:, np.r_[summed, K + 3]].transpose(0, 2, 1).reshape(M * nb * nb, -1)
    own = np.matmul(weighted.transpose(1, 0, 2), h[:, K:K + 3].transpose(0, 2, 1)).transpose(1, 0, 2)   # (B, M, 3)
    coupling = np.concatenate([shared[:, :K], own.reshape(size, 3 * M), shared[:, K:-1]], axis=1)
    return _Terms(u, w, active, z, coupling, shared[:, -1], None)


def moment_block(model: SessionModel, p: Parameters, residual: np.ndarray, mask: np.ndarray, frames: slice,
                 co: Coefficients) -> MomentBlock:
    """The sums of one piece of a run (frames ``frames``, all in the run of ``co``)."""
    u, w, active, z, coupling, d, forms = _frame_terms(model, p, mask, frames, co)
    size, nb = u.shape
    q = co.q
    M, _, C, _ = q.shape
    e = residual[frames] * w[..., None]                                               # (B, M, 3)
    moments = (w.T @ z).reshape(M, 1, nb, nb)                                        # sum_f w u u^T
    with_residual = (e.reshape(size, 3 * M).T @ u).reshape(M, 3 * nb, 1)            # sum_f w e u^T, rows (i, a)
    by_column = q.transpose(0, 2, 1, 3).reshape(M, C, 3 * nb)                       # columns (i, a)
    weighted = np.matmul(q, moments).transpose(0, 2, 1, 3).reshape(M, C, 3 * nb)
    gram = np.matmul(weighted, by_column.transpose(0, 2, 1))                         # (M, C, C)
    grad = np.matmul(by_column, with_residual)[..., 0]                               # (M, C)
    angle = u @ q[:, :, co.angle, :].reshape(3 * M, nb).T                            # (B, 3M) the angle's columns
    gt = (e.reshape(size, 3 * M) * angle).sum(axis=1) * active
    scale = np.where(d > 1e-300, 1.0 / np.where(d > 1e-300, d, 1.0), 0.0)          # 0 for a pinned frame (d = 0)
    inner = inner_gt = None
    if forms is not None:           # the elimination's sums as forms in z: nb^2 columns per frame instead of G
        inner, inner_gt = (z * scale[:, None]).T @ z, z.T @ (scale * gt)
    return MomentBlock(frames=frames, group=co.group, gram=gram, grad=grad, counts=w.sum(axis=0), coupling=coupling,
                       d=d, gt=gt, scale=scale, K=co.K, forms=forms, inner=inner, inner_gt=inner_gt)


def coupling_rows(model: SessionModel, p: Parameters, mask: np.ndarray, frames: slice, co: Coefficients) -> np.ndarray:
    """The coupling rows (B, G) of one piece of a run again (the back-substitution's, without the sums)."""
    return _frame_terms(model, p, mask, frames, co, rows=True).coupling[:, :co.K + 3 * co.q.shape[0]]
