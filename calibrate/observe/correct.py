"""Making an observed grasp consistent with the measured contact forces: the seed's Algorithm 1 (section 4.1).

Per frame and finger the measured contact (its force above the threshold, 0.5 N as the seed)
is compared with the modelled one (the pad within ``contact_distance`` of an object, or inside
it: :func:`~calibrate.observe.contact.check_contact`, Algorithm 2). Where they disagree the
finger is inconsistent and gets a goal: a finger that touches but whose model does not goes to
``p = p0 + d n`` (its pad's nearest point onto the object's surface, the seed's goal); a finger
whose model touches but whose force says it does not goes the other way, to ``release_distance``
off the surface (the seed's ``d = 0`` would still be a touch). The first ``orient`` inconsistent
fingers (2, the seed's choice: it found the solver faster and steadier with the orientation asked
for one or two fingers only, the Jacobian staying small) also get their pad normal aligned with
``n``. Fingers already consistent and touching keep their pad point where it is (a goal of their
own: moving the hand would otherwise break their contact; the seed does not say). The hand pose
and every finger joint are solved by the existing CLIK (:func:`calibrate.ik.solve_ik`, Algorithm 3)
from the measured configuration, with the weighted pseudo-inverse of eq. 4.1, ``W = Sigma^-2``
from the tracker's own standard deviations (the least change in the measurement's own metric:
the less reliable a variable, the more it moves, which is what the seed says eq. 4.4 should do;
``W = w Sigma`` as printed would move the reliable variables most), its Newton gain ``1/T`` (inside
Theorem 1's bound ``2/T``, section 4.6) and the joint ranges of ``hand.urdf``: a joint that ends
beyond its range is held at the limit and the rest solved again. The check is repeated on the
corrected hand (a finger the correction made inconsistent joins the next round, at most
:data:`ROUNDS`). Where the aligned normals leave the frame unsolved (no convergence, a
correction beyond ``max_sigma``, a finger still inconsistent), positions alone are asked: the
alignment is a preference. Where that too is refused, the consistent touching pads are held at their
height above the surface only and may slide along it (:func:`attempts`). A consistent frame is returned exactly as measured, and so is a frame
the solver could not make consistent (status ``not solved``, counted).

A frame without an object pose, a hand pose or a force is passed through unchanged and counted.
Units: SI (m, rad, N), time first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..ik.clik import CLIKOptions, LIMIT, solve_ik
from ..ik.task import rotation_vectors
from ..kinematics.geometry import orthonormal_basis
from .collision_free import collisions, free_of_collisions, hand_bodies
from .contact import check_contact, convex_shape, pad_shape
from .grasp_task import GraspTask

#: rounds of Algorithm 1 on one frame (a finger the correction made inconsistent joins the next)
ROUNDS = 3
#: re-solves with the joints found beyond a limit held there
LIMIT_ROUNDS = 3
#: the smallest standard deviation credited (a variable given 0 would be frozen by W = Sigma^-2): m, rad
STD_FLOOR = 1e-6
#: the weight of a joint held at its limit
HELD = 1e30


def attempts(orient: int) -> tuple:
    """The goals tried on an inconsistent frame, in order, as (fingers aligned, consistent fingers sliding): the
    seed's (``orient`` normals aligned, the consistent touching pads held in place), then positions alone (the
    alignment is a preference), then the consistent pads free to slide on the surface they touch (held in place,
    freeing one finger can drag the others beyond ``max_sigma``; sliding, they drift along the surface away from
    the truth, so it is the last resort)."""
    return tuple(dict.fromkeys(((orient, False), (0, False), (0, SLIDE_LAST))))


#: whether the last attempt lets the consistent pads slide (False: positions alone is the last)
SLIDE_LAST = True
STATUSES = ("consistent", "corrected", "not solved", "no object pose", "no hand pose", "no force")


@dataclass(frozen=True, eq=False)
class ObservedHand:
    """A tracked hand (what ``calibrate track`` writes), SI units.

    ``poses`` (F, 4, 4) T^b_w, NaN where unknown; ``pose_std`` (F, 6): rotation (rad) then position (m);
    ``angles``, ``angle_std`` (F, n, 4) rad; ``bases`` (n, 4, 4) and ``lengths`` (n, 3) the calibration's.
    """

    names: tuple
    times: np.ndarray
    poses: np.ndarray
    pose_std: np.ndarray
    angles: np.ndarray
    angle_std: np.ndarray
    bases: np.ndarray
    lengths: np.ndarray


@dataclass(frozen=True, eq=False)
class SceneObject:
    """An object: its mesh's vertices (k, 3) in its own frame (m) and its pose (F, 4, 4) in b, NaN where not given."""

    name: str
    vertices: np.ndarray
    poses: np.ndarray


@dataclass(frozen=True, eq=False)
class GraspScene:
    """The objects, each finger's force (F, n) in N (NaN where missing), the threshold (N) and each finger's pad."""

    objects: tuple
    forces: np.ndarray
    pads: tuple
    threshold: float = 0.5


@dataclass(frozen=True)
class CorrectOptions:
    """``contact_distance`` (m; None: each pad's thickness): a pad this near an object touches it in the model;
    ``release_distance`` (m; None: twice the pad's thickness): where a pad that must not touch is sent;
    ``orient``: how many inconsistent fingers get their pad normal aligned too (the seed's 2); ``max_sigma``: a
correction farther than this from the measurement, in the measurement's own metric (``sqrt(dq' W dq)``, W = Sigma^-2
over the hand pose and every joint), is not a measurement error: the frame is left as measured (``not solved``).
10: the measurement's own error over the 26 variables is about 5 in this metric (the root of a chi-square of 26
degrees of freedom, whose 1e-9 tail starts at 9.7). ``collision_free``: the palm and the proximal and middle
phalanges are then moved out of the objects in the null space of the fingertips' task (the seed's eq. 4.7,
:mod:`.collision_free`), in every judged frame where one is inside."""

    contact_distance: float | None = None
    release_distance: float | None = None
    orient: int = 2
    max_sigma: float = 10.0
    collision_free: bool = False
    tolerance: float = 1e-6
    max_iterations: int = 60


@dataclass(frozen=True, eq=False)
class Correction:
    """The corrected hand and the evidence, per frame (F) and finger (n).

    ``angles`` (F, n, 4), ``poses`` (F, 4, 4): corrected (equal to the measured where nothing changed);
    ``measured``, ``modelled_before``, ``modelled_after`` (F, n) bool; ``distance_before/after`` (F, n) m
    (NaN where not judged); ``nearest`` (F, n) the object index; ``status`` (F,) one of :data:`STATUSES`;
    ``iterations`` (F,) CLIK iterations; ``pad_shift`` (F, n) m the pad centre's move; ``pose_shift`` (F, 2)
    the hand pose's move (m, rad); ``joint_shift`` (F, n) the largest joint change (rad).
    """

    angles: np.ndarray
    poses: np.ndarray
    measured: np.ndarray
    modelled_before: np.ndarray
    modelled_after: np.ndarray
    distance_before: np.ndarray
    distance_after: np.ndarray
    nearest: np.ndarray
    status: tuple
    iterations: np.ndarray
    sigmas: np.ndarray               #: (F,) the correction's size in the measurement's metric (0: unchanged)
    pad_shift: np.ndarray
    pose_shift: np.ndarray
    joint_shift: np.ndarray
    contact_distance: np.ndarray     #: (n,) m, per finger
    options: CorrectOptions
    collision_before: np.ndarray = None   #: (F,) with collision_free: the deepest palm/phalanx penetration, m (NaN: not checked)
    collision_after: np.ndarray = None    #: (F,) the same after
    colliding: tuple = ()                 #: (F,) the bodies still inside an object, per frame

    @property
    def judged(self) -> np.ndarray:
        return np.array([s in ("consistent", "corrected", "not solved") for s in self.status])

    @property
    def consistent_before(self) -> np.ndarray:
        return self.judged & (self.measured == self.modelled_before).all(axis=1)

    @property
    def consistent_after(self) -> np.ndarray:
        return self.judged & (self.measured == self.modelled_after).all(axis=1)

    def count(self, status: str) -> int:
        return sum(s == status for s in self.status)


def _check_fingers(hand: ObservedHand, pads, objects, shapes, pose: np.ndarray, angles: np.ndarray, frame: int):
    """Algorithm 2 for every finger against the nearest object: (checks, object index) per finger."""
    from ..hand.model import finger_frames

    checks, nearest = [], []
    for f in range(len(hand.names)):
        tip = pose @ finger_frames(hand.bases[f], hand.lengths[f], angles[f][None])[0, 4]
        pad_pose = tip @ pads[f].pose_in_phalanx()
        best = None
        for i, (obj, shape) in enumerate(zip(objects, shapes[1])):
            check = check_contact(shapes[0][f], pad_pose, shape, obj.poses[frame])
            if best is None or check.distance < best[0].distance:
                best = (check, i, tip)
        checks.append(best)
        nearest.append(best[1])
    return checks, nearest


def _weights(hand: ObservedHand, frame: int) -> np.ndarray:
    rot = float(np.sqrt(np.mean(hand.pose_std[frame, :3] ** 2)))
    pos = float(np.sqrt(np.mean(hand.pose_std[frame, 3:] ** 2)))
    sigma = np.concatenate([[pos] * 3, [rot] * 3, hand.angle_std[frame].reshape(-1)])
    sigma = np.where(np.isfinite(sigma), np.maximum(sigma, STD_FLOOR), 1.0)
    return 1.0 / sigma ** 2


def _task(hand: ObservedHand, pose, checks, targets: dict, orient: int) -> GraspTask:
    """The goal of every finger in ``targets`` (finger -> (goal distance, align?, slide?)): a sliding finger is
    asked its pad point's height along the contact normal only."""
    fingers, points, aligned, goals, across, sliding, normals = [], [], [], [], [], [], []
    for f, (goal_distance, align, slide) in targets.items():
        check, _, tip = checks[f]
        inverse = np.linalg.inv(tip)
        fingers.append(f)
        points.append(inverse[:3, :3] @ check.pad_point + inverse[:3, 3])
        goal = check.pad_point + (check.distance - goal_distance) * check.normal
        goals.append(np.array([goal @ check.normal]) if slide else goal)
        aligned.append(align)
        sliding.append(slide)
        normals.append(check.normal)
        if align:
            across.append(orthonormal_basis(check.normal))
    goal = np.concatenate(goals + [np.zeros(2 * len(across))])
    return GraspTask(bases=hand.bases, lengths=hand.lengths, pose=pose, fingers=tuple(fingers), points=np.array(points),
                     aligned=tuple(aligned), across=np.array(across).reshape(-1, 2, 3), goal=goal,
                     sliding=tuple(sliding), normals=np.array(normals).reshape(-1, 3))


def _solve(task: GraspTask, start: np.ndarray, weights: np.ndarray, options: CorrectOptions):
    """CLIK (weighted pseudo-inverse, Newton gain) with joints beyond a limit held there and re-solved."""
    weights, start = weights.copy(), start.copy()
    limits = task.chain.limits
    iterations = 0
    for _ in range(LIMIT_ROUNDS + 1):
        clik = CLIKOptions(method="weighted", weights=tuple(weights), tolerance=options.tolerance,
                           max_iterations=options.max_iterations)
        result = solve_ik(task, np.eye(4), start, clik)
        iterations += int(result.iterations[0])
        if result.status[0] != LIMIT:
            return result.q[0], iterations, bool(result.converged[0])
        q = result.q[0]
        beyond = (q < limits[:, 0]) | (q > limits[:, 1])
        start = np.where(beyond, np.clip(q, limits[:, 0], limits[:, 1]), start)
        weights = np.where(beyond, HELD, weights)
    return np.clip(result.q[0], limits[:, 0], limits[:, 1]), iterations, False


@dataclass(frozen=True, eq=False)
class _Attempt:
    pose: np.ndarray
    angles: np.ndarray
    checks: list
    nearest: list
    iterations: int
    converged: bool
    sigma: float
    task: object = None
    q: np.ndarray | None = None

    def acceptable(self, max_sigma: float, near: np.ndarray, measured: np.ndarray) -> bool:
        touching = [c[0].distance <= near[f] for f, c in enumerate(self.checks)]
        return self.converged and self.sigma <= max_sigma and np.array_equal(touching, measured)


def _rounds(hand, scene, shapes, k, checks, measured, near, away, weights, orient, slide, options) -> _Attempt:
    """Algorithm 1's rounds on frame ``k`` (aligning the normals of ``orient`` fingers; the consistent touching
    fingers held in place, or at their height only if ``slide``)."""
    n = len(hand.names)
    converged_all, total = True, 0
    pose, angles, current, where = hand.poses[k], hand.angles[k], checks, [c[1] for c in checks]
    inconsistent, task, found = set(), None, None
    for _ in range(ROUNDS):
        distances = np.array([c[0].distance for c in current])
        wrong = [f for f in range(n) if (distances[f] <= near[f]) != measured[f]]
        if not wrong:
            break
        inconsistent.update(wrong)
        targets = {}
        touching = [f for f in sorted(inconsistent) if measured[f]]
        for f in sorted(inconsistent):
            targets[f] = (0.0, touching.index(f) < orient, False) if measured[f] else (away[f], False, False)
        for f in range(n):
            if f not in targets and measured[f]:
                targets[f] = (distances[f], False, slide)   # its pad held where it is (or on the surface it touches)
        task = _task(hand, pose, current, targets, orient)
        found, used, converged = _solve(task, np.concatenate([np.zeros(6), angles.reshape(-1)]), weights, options)
        total += used
        converged_all = converged_all and converged
        pose = task.hand_poses(found[None])[0]
        angles = found[6:].reshape(n, 4)
        current, where = _check_fingers(hand, scene.pads, scene.objects, shapes, pose, angles, k)
    change = np.concatenate([pose[:3, 3] - hand.poses[k][:3, 3],
                             rotation_vectors((pose[:3, :3] @ hand.poses[k][:3, :3].T)[None])[0],
                             (angles - hand.angles[k]).reshape(-1)])
    return _Attempt(pose=pose, angles=angles, checks=current, nearest=where, iterations=total,
                    converged=converged_all, sigma=math.sqrt(float(change @ (weights * change))), task=task, q=found)


def _collision_free(hand, scene, shapes, bodies, k, checks, base, measured, near, weights, options):
    """Eq. 4.7 on frame ``k`` from the basic correction ``base`` (None: the measured hand, its touching pads held):
    (the accepted attempt or None, deepest penetration before and after, the bodies still inside)."""
    n = len(hand.names)
    if base is None:
        held = {f: (checks[f][0].distance, False, False) for f in range(n) if measured[f]}
        task = _task(hand, hand.poses[k], checks, held, 0) if held else GraspTask(
            bases=hand.bases, lengths=hand.lengths, pose=hand.poses[k], fingers=(), points=np.zeros((0, 3)),
            aligned=(), across=np.zeros((0, 2, 3)), goal=np.zeros(0))
        q = np.concatenate([np.zeros(6), hand.angles[k].reshape(-1)])
    else:
        task, q = base.task, base.q
    object_shapes = shapes[1]
    inside = collisions(task, q, bodies, scene.objects, object_shapes, k)
    depth = max((-c.distance for _, _, c in inside), default=0.0)
    if not inside:
        return None, 0.0, 0.0, ()
    found, used, left = free_of_collisions(task, q, weights, bodies, scene.objects, k)
    after = max((c.depth for c in left), default=0.0)
    pose, angles = task.hand_poses(found[None])[0], found[6:].reshape(n, 4)
    current, where = _check_fingers(hand, scene.pads, scene.objects, shapes, pose, angles, k)
    change = np.concatenate([pose[:3, 3] - hand.poses[k][:3, 3],
                             rotation_vectors((pose[:3, :3] @ hand.poses[k][:3, :3].T)[None])[0],
                             (angles - hand.angles[k]).reshape(-1)])
    attempt = _Attempt(pose=pose, angles=angles, checks=current, nearest=where, iterations=used, converged=True,
                       sigma=math.sqrt(float(change @ (weights * change))), task=task, q=found)
    if after < depth and attempt.acceptable(options.max_sigma, near, measured):
        return attempt, depth, after, tuple(sorted({c.body for c in left}))
    return None, depth, depth, tuple(sorted({bodies[i].name for i, _, _ in inside}))


def _shapes(scene: GraspScene):
    return [pad_shape(p) for p in scene.pads], [convex_shape(o.vertices) for o in scene.objects]


def correct_grasp(hand: ObservedHand, scene: GraspScene, options: CorrectOptions = CorrectOptions(), *,
                  progress=None) -> Correction:
    """Algorithm 1 over every frame of ``hand`` against ``scene`` (see the module docstring)."""
    n_frames, n = hand.angles.shape[:2]
    if len(scene.pads) != n or scene.forces.shape != (n_frames, n):
        raise ValueError(f"the scene has {len(scene.pads)} pads and forces {scene.forces.shape} for {n} fingers over "
                         f"{n_frames} frames")
    shapes = _shapes(scene)
    thickness = np.array([p.thickness for p in scene.pads])
    near = thickness if options.contact_distance is None else np.full(n, options.contact_distance)
    away = 2 * thickness if options.release_distance is None else np.full(n, options.release_distance)
    if np.any(away <= near):
        raise ValueError("release_distance must exceed contact_distance")
    angles, poses = hand.angles.copy(), hand.poses.copy()
    shape_fn = (n_frames, n)
    measured = np.zeros(shape_fn, dtype=bool)
    before, after = np.zeros(shape_fn, dtype=bool), np.zeros(shape_fn, dtype=bool)
    d_before, d_after = np.full(shape_fn, np.nan), np.full(shape_fn, np.nan)
    nearest = np.full(shape_fn, -1)
    status, iterations = [], np.zeros(n_frames, dtype=int)
    pad_shift, joint_shift = np.zeros(shape_fn), np.zeros(shape_fn)
    pose_shift = np.zeros((n_frames, 2))
    sigmas = np.zeros(n_frames)
    depth_before, depth_after = np.full(n_frames, np.nan), np.full(n_frames, np.nan)
    left = [()] * n_frames
    bodies = hand_bodies(hand) if options.collision_free else ()
    for k in range(n_frames):
        if progress is not None and k % 200 == 0:
            progress(f"frame {k + 1} of {n_frames}")
        if not (np.isfinite(hand.poses[k]).all() and np.isfinite(hand.angles[k]).all()):
            status.append("no hand pose")
            continue
        if not all(np.isfinite(o.poses[k]).all() for o in scene.objects):
            status.append("no object pose")
            continue
        if not np.isfinite(scene.forces[k]).all():
            status.append("no force")
            continue
        measured[k] = scene.forces[k] > scene.threshold
        checks, where = _check_fingers(hand, scene.pads, scene.objects, shapes, hand.poses[k], hand.angles[k], k)
        nearest[k] = where
        d_before[k] = [c[0].distance for c in checks]
        before[k] = d_before[k] <= near
        weights = _weights(hand, k)
        base = None                                    # consistent: nothing to correct
        if not np.array_equal(before[k], measured[k]):
            for orient, slide in attempts(options.orient):
                base = _rounds(hand, scene, shapes, k, checks, measured[k], near, away, weights, orient, slide, options)
                if base.acceptable(options.max_sigma, near, measured[k]):
                    break
            iterations[k], sigmas[k] = base.iterations, base.sigma
            if not base.acceptable(options.max_sigma, near, measured[k]):
                status.append("not solved")           # passed through as measured: a failed correction is no better
                after[k], d_after[k] = before[k], d_before[k]
                continue
        if options.collision_free:
            freed, depth_before[k], depth_after[k], left[k] = _collision_free(hand, scene, shapes, bodies, k, checks,
                                                                              base, measured[k], near, weights, options)
            if freed is not None:
                base = freed
                iterations[k], sigmas[k] = iterations[k] + freed.iterations, freed.sigma
        if base is None:
            status.append("consistent")
            after[k], d_after[k] = before[k], d_before[k]
            continue
        current_pose, current_angles, current, where = base.pose, base.angles, base.checks, base.nearest
        d_after[k] = [c[0].distance for c in current]
        nearest[k] = where
        after[k] = d_after[k] <= near
        angles[k], poses[k] = current_angles, current_pose
        status.append("corrected")
        pads0 = [checks[f][2] @ scene.pads[f].pose_in_phalanx() for f in range(n)]
        pads1 = [current[f][2] @ scene.pads[f].pose_in_phalanx() for f in range(n)]
        pad_shift[k] = [np.linalg.norm(a[:3, 3] - b[:3, 3]) for a, b in zip(pads0, pads1)]
        joint_shift[k] = np.abs(current_angles - hand.angles[k]).max(axis=1)
        turn = current_pose[:3, :3] @ hand.poses[k][:3, :3].T
        pose_shift[k] = (np.linalg.norm(current_pose[:3, 3] - hand.poses[k][:3, 3]),
                         math.acos(max(-1.0, min(1.0, (np.trace(turn) - 1) / 2))))
    return Correction(angles=angles, poses=poses, measured=measured, modelled_before=before, modelled_after=after,
                      distance_before=d_before, distance_after=d_after, nearest=nearest, status=tuple(status),
                      iterations=iterations, sigmas=sigmas, pad_shift=pad_shift, pose_shift=pose_shift, joint_shift=joint_shift,
                      contact_distance=near, options=options, collision_before=depth_before,
                      collision_after=depth_after, colliding=tuple(left))


def pad_centres(hand_bases, hand_lengths, pads, poses: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Every finger's pad centre in b (F, n, 3) for hand poses (F, 4, 4) and angles (F, n, 4)."""
    from ..hand.model import finger_frames

    out = np.full(angles.shape[:2] + (3,), np.nan)
    for f in range(angles.shape[1]):
        tips = poses @ finger_frames(hand_bases[f], hand_lengths[f], np.nan_to_num(angles[:, f]))[:, 4]
        out[:, f] = tips[:, :3, :3] @ pads[f].centre + tips[:, :3, 3]
    out[~np.isfinite(angles).all(axis=2)] = np.nan
    return out

