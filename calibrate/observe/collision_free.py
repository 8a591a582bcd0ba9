"""The collision-free correction of the seed's section 4.4 (Algorithm 4, eq. 4.7): palm and phalanges out of the objects.

Bodies that must not enter an object: the palm (the convex hull of the long fingers' first flexion
joint centres and of those points :data:`PALM_LENGTH` towards the wrist, :data:`PALM_HALF` to either
side of the finger plane) and every finger's proximal and middle phalanges (capsules of
:data:`PHALANX_RADIUS` between the joint centres); the distal phalanx carries the pad, which
touches by design. Each iteration is eq. 4.7:

    q_{k+1} = q_k + alpha J^+ (x_goal - k(q_k)) + (I - J^+ J) J_c^+ (d_goal - d_k)

with ``J^+`` the weighted pseudo-inverse of the contact task (the fingertips' goals of
:mod:`.correct`, eq. 4.1 with ``W = Sigma^-2``) and ``J_c`` the rows ``-n^T dp/dq`` of every body
inside an object (``p`` its deepest point, ``n`` the normal towards the object, ``d`` its signed
distance, ``d_goal`` 0): the fingertips keep priority, the bodies leave the objects in what freedom
is left. ``J_c^+`` is weighted by ``W`` too. Joints are kept in their ranges by projection. A frame
whose deepest penetration has not shrunk by 1 % in :data:`STALL` iterations is given up (the
seed's drawback: the collision checker runs at every iteration).
Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hand.model import finger_frames
from ..ik.clik import weighted_pseudo_inverse
from .contact import check_contact, convex_shape

#: the palm: from the first flexion joints this far towards the wrist, this far to either side of the fingers' plane
PALM_LENGTH, PALM_HALF = 0.07, 0.01
#: the radius of the proximal and middle phalanges
PHALANX_RADIUS = 0.008
ITERATIONS = 40
#: iterations without a 1 % gain in the deepest penetration after which a frame is given up
STALL = 4
STEP = 1e-6


@dataclass(frozen=True, eq=False)
class Body:
    """A body that must stay out of the objects: the palm (``link`` -1) or a finger's phalanx ``link`` (1, 2)."""

    name: str
    finger: int
    link: int
    shape: object


@dataclass(frozen=True, eq=False)
class Collision:
    body: str
    object: str
    depth: float                #: m, positive inside


def hand_bodies(hand) -> tuple:
    """The palm and the proximal and middle phalanges of every finger of ``hand`` (an ObservedHand)."""
    import coal

    corners = []
    for f, name in enumerate(hand.names):
        if f == 0 and len(hand.names) > 1:      # the thumb's base is not on the palm's edge
            continue
        frames = finger_frames(hand.bases[f], hand.lengths[f], np.zeros((1, 4)))[0]
        centre, back, side = frames[0, :3, 3], -frames[0, :3, 0], frames[2, :3, 1]
        for offset in (0.0, PALM_LENGTH):
            for sign in (-1.0, 1.0):
                corners.append(centre + offset * back + sign * PALM_HALF * side)
    bodies = [Body("palm", -1, -1, convex_shape(np.array(corners)))]
    for f, name in enumerate(hand.names):
        for link, label in ((1, "proximal"), (2, "middle")):
            length = float(hand.lengths[f][link - 1])
            bodies.append(Body(f"{name} {label}", f, link, coal.Capsule(PHALANX_RADIUS, length)))
    return tuple(bodies)


def body_poses(hand_poses: np.ndarray, bases, lengths, q: np.ndarray, bodies) -> np.ndarray:
    """Each body's pose in b (B, n_bodies, 4, 4) for hand poses (B, 4, 4) and configurations ``q`` (B, 6 + 4n)."""
    out = np.empty((len(q), len(bodies), 4, 4))
    frames = {}
    for i, body in enumerate(bodies):
        if body.link < 0:
            out[:, i] = hand_poses
            continue
        if body.finger not in frames:
            f = body.finger
            frames[f] = hand_poses[:, None] @ finger_frames(bases[f], lengths[f], q[:, 6 + 4 * f:10 + 4 * f])
        start, end = frames[body.finger][:, body.link], frames[body.finger][:, body.link + 1]
        pose = np.repeat(np.eye(4)[None], len(q), axis=0)
        pose[:, :3, 0], pose[:, :3, 1], pose[:, :3, 2] = end[:, :3, 1], end[:, :3, 2], end[:, :3, 0]  # z along x
        pose[:, :3, 3] = (start[:, :3, 3] + end[:, :3, 3]) / 2
        out[:, i] = pose
    return out


def collisions(task, q: np.ndarray, bodies, objects, shapes, frame: int) -> list:
    """Every body inside an object at ``q`` (n,): (body index, object index, ContactCheck)."""
    poses = body_poses(task.hand_poses(q[None]), task.bases, task.lengths, q[None], bodies)[0]
    found = []
    for i, body in enumerate(bodies):
        for j, (obj, shape) in enumerate(zip(objects, shapes)):
            check = check_contact(body.shape, poses[i], shape, obj.poses[frame])
            if check.distance < 0.0:
                found.append((i, j, check))
    return found


def _point_jacobian(task, q: np.ndarray, bodies, hits) -> np.ndarray:
    """Rows ``-n^T dp/dq`` (m, n) of the deepest points ``p`` (fixed in their bodies) of the colliding bodies."""
    n = len(q)
    here = body_poses(task.hand_poses(q[None]), task.bases, task.lengths, q[None], bodies)[0]
    local = [np.linalg.inv(here[i]) @ np.append(check.pad_point, 1.0) for i, _, check in hits]
    probes = np.concatenate([q + np.eye(n) * STEP, q - np.eye(n) * STEP])
    poses = body_poses(task.hand_poses(probes), task.bases, task.lengths, probes, bodies)
    rows = []
    for (i, _, check), point in zip(hits, local):
        moved = (poses[:, i] @ point)[:, :3]
        rows.append(-check.normal @ ((moved[:n] - moved[n:]) / (2 * STEP)).T)
    return np.array(rows)


def free_of_collisions(task, q: np.ndarray, weights: np.ndarray, bodies, objects, frame: int, *,
                       tolerance: float = 1e-6):
    """Eq. 4.7 from ``q`` (n,): the configuration, the iterations and the collisions left."""
    shapes = [convex_shape(o.vertices) for o in objects]
    limits = task.chain.limits
    q = q.copy()
    rows = task.n_rows
    best, stalled = np.inf, 0
    for iteration in range(ITERATIONS + 1):
        hits = collisions(task, q, bodies, objects, shapes, frame)
        deepest = max((-check.distance for _, _, check in hits), default=0.0)
        stalled = 0 if deepest < 0.99 * best else stalled + 1
        best = min(best, deepest)
        if stalled >= STALL:
            break
        primary = np.zeros(len(q))
        projector = np.eye(len(q))
        if rows:
            jacobian, values = task.jacobian(q[None])
            inverse = weighted_pseudo_inverse(jacobian, weights)[0]
            error = task.error(values, None)[0]
            primary = inverse @ error
            projector = projector - inverse @ jacobian[0]
            settled = np.linalg.norm(error) <= tolerance
        else:
            settled = True
        if (not hits and settled) or iteration == ITERATIONS:
            break
        secondary = np.zeros(len(q))
        if hits:
            depth = np.array([-check.distance for _, _, check in hits])
            rows_c = _point_jacobian(task, q, bodies, hits)
            secondary = weighted_pseudo_inverse(rows_c[None], weights)[0] @ depth
        q = q + primary + projector @ secondary
        q = np.clip(q, limits[:, 0], limits[:, 1])
    left = [Collision(bodies[i].name, objects[j].name, -check.distance) for i, j, check in hits]
    return q, iteration, left
