"""Simulated grasps of objects with their truth: the scene of ``calibrate correct`` (the seed's chapter 4).

A trial of :func:`~calibrate.simulate.trial.simulate_trial` gains an object (a cup-, plate- or
bottle-like solid of revolution, convex, as the seed's three objects): in every grasp cycle the
object is placed, at the frame where the fingers close most, so that the thumb's and the index's
pads sink ``penetration`` (2 mm) into it (a fingertip's pulp yields; the object is rigid), and it
is held with the hand (rigid in the dorsum frame) while the fingers stay closed; before and after
it rests where it was taken and left. The true contacts follow from the true geometry (coal's
signed distance of each pad and the object), the fingertip forces from the true penetration
(``stiffness`` N/m, plus Gaussian noise, never below 0). The measurements get the errors the seed
names: the hand pose of a wrist tracker (``pose_error``: 1 mm per axis, 0.5 deg; the seed's
Polhemus after calibration: 1.17 mm, 0.51 deg RMSE), the object's pose from vision (constant
through a grasp: 2 mm, 1 deg), the finger angles (2 deg; the seed's glove repeats to 3 deg).

Units: SI (m, rad, N), time first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..hand.model import finger_frames
from ..observe.contact import default_pad
from ..observe.grasp_task import rotations_from_vectors
from .trial import SimulatedTrial

OBJECTS = ("cup", "plate", "bottle")
#: profiles (radius, height) of the solids of revolution, m, bottom to top
PROFILES = {
    "cup": [(0.0, 0.0), (0.032, 0.0), (0.040, 0.095), (0.0, 0.095)],
    "plate": [(0.0, 0.0), (0.090, 0.0), (0.090, 0.016), (0.0, 0.016)],
    "bottle": [(0.0, 0.0), (0.034, 0.0), (0.034, 0.15), (0.013, 0.22), (0.0, 0.22)],
}
#: the fingers whose pads the placement sinks into the object (thumb and index: every grasp of the trial closes
#: them; a plate's rim, of a fixed thickness, is placed on the thumb alone)
HOLDING = {"cup": (0, 1), "bottle": (0, 1), "plate": (0,)}


@dataclass(frozen=True)
class GraspOptions:
    """Options of :func:`simulate_grasp` (SI units)."""

    object: str = "cup"
    penetration: float = 0.002
    stiffness: float = 1000.0                    #: N/m: 1 N per mm of pulp
    force_noise: float = 0.05                    #: N
    pose_error: tuple = (0.001, math.radians(0.5))
    object_error: tuple = (0.0005, math.radians(0.5))
    angle_noise: float = math.radians(2.0)


@dataclass(frozen=True, eq=False)
class SimulatedGrasp:
    """A trial with an object, its truth and its measurements."""

    trial: SimulatedTrial
    options: GraspOptions
    vertices: np.ndarray            #: (k, 3) the mesh in the object frame, m
    faces: np.ndarray               #: (j, 3)
    object_poses: np.ndarray        #: (F, 4, 4) true
    distances: np.ndarray           #: (F, n) true pad-object signed distances, m
    forces: np.ndarray              #: (F, n) N, measured
    measured_object_poses: np.ndarray
    measured_poses: np.ndarray      #: (F, 4, 4) T^b_w with the tracker's error
    measured_angles: np.ndarray     #: (F, n, 4)
    placed: tuple                   #: per grasp cycle, whether the object could be placed

    @property
    def true_angles(self) -> np.ndarray:
        return np.stack([self.trial.angles[f.name] for f in self.trial.truth.hand.fingers], axis=1)


def object_mesh(name: str):
    """The trimesh of a simulated object, centred on its axis (z) at half its height, m."""
    import trimesh

    if name not in PROFILES:
        raise ValueError(f"unknown object '{name}'; expected one of {', '.join(OBJECTS)}")
    profile = np.array(PROFILES[name])
    profile[:, 1] -= profile[:, 1].max() / 2
    return trimesh.creation.revolve(profile, sections=48)


def _pad_poses(trial: SimulatedTrial, poses: np.ndarray, angles: np.ndarray, pad) -> np.ndarray:
    fingers = trial.truth.hand.fingers
    out = np.empty((len(poses), len(fingers), 4, 4))
    for f, finger in enumerate(fingers):
        out[:, f] = poses @ finger_frames(finger.base, finger.lengths, angles[:, f])[:, 4] @ pad.pose_in_phalanx()
    return out


def _distance(pad_shape, pad_pose, shape, pose):
    import coal

    request, result = coal.DistanceRequest(), coal.DistanceResult()
    d = coal.distance(pad_shape, coal.Transform3s(pad_pose[:3, :3].copy(), pad_pose[:3, 3].copy()), shape,
                      coal.Transform3s(pose[:3, :3].copy(), pose[:3, 3].copy()), request, result)
    return float(d), np.array(result.normal, dtype=float)


def _place(pads: np.ndarray, shapes, name: str, depth: float, hand_pose: np.ndarray):
    """The object pose (4, 4) that sinks the holding fingers' pads ``depth`` into it, or None."""
    a, b = pads[0, :3, 3], pads[1, :3, 3]
    line = (b - a) / np.linalg.norm(b - a)
    if name == "plate":
        axis = line
    else:
        axis = hand_pose[:3, 0] - (hand_pose[:3, 0] @ line) * line
        axis /= np.linalg.norm(axis)
    x = np.cross(axis, line) if name != "plate" else hand_pose[:3, 0] - (hand_pose[:3, 0] @ axis) * axis
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(axis, x), axis])
    pose[:3, 3] = (a + b) / 2
    for _ in range(40):
        found = [_distance(shapes[0], pads[f], shapes[1], pose) for f in HOLDING[name]]
        residual = np.array([d for d, _ in found]) + depth
        if np.abs(residual).max() < 1e-6:
            return pose
        jacobian = np.array([n for _, n in found])
        pose[:3, 3] -= np.linalg.pinv(jacobian) @ residual
    return None


def simulate_grasp(trial: SimulatedTrial, rng: np.random.Generator, options: GraspOptions = GraspOptions()) -> SimulatedGrasp:
    """An object for ``trial``'s grasps, the true contacts and forces, and the measurements with their errors."""
    from ..observe.contact import convex_shape, pad_shape

    mesh = object_mesh(options.object)
    pad = default_pad()
    shapes = (pad_shape(pad), convex_shape(mesh.vertices))
    hand = trial.truth.hand
    angles = np.stack([trial.angles[f.name] for f in hand.fingers], axis=1)
    poses = trial.dorsum_poses
    pads = _pad_poses(trial, poses, angles, pad)
    times = trial.capture.times
    starts = [t for t, _ in trial.grasps] + [np.inf]
    closure = angles[:, :, 1:].sum(axis=(1, 2))
    object_poses = np.full((len(times), 4, 4), np.nan)
    placed = []
    resting = None
    for i in range(len(trial.grasps)):
        window = np.flatnonzero((times >= starts[i]) & (times < starts[i + 1]))
        if window.size < 3:
            placed.append(False)
            continue
        peak = window[np.argmax(closure[window])]
        pose = _place(pads[peak], shapes, options.object, options.penetration, poses[peak])
        placed.append(pose is not None)
        if pose is None:
            object_poses[window] = resting if resting is not None else np.nan
            continue
        held = window[closure[window] >= closure[window].min() + 0.9 * np.ptp(closure[window])]
        in_hand = np.linalg.inv(poses[peak]) @ pose
        object_poses[window] = poses[held[0]] @ in_hand
        object_poses[held] = poses[held] @ in_hand
        after = window[window > held[-1]]
        object_poses[after] = poses[held[-1]] @ in_hand
        resting = object_poses[window[-1]]
    first = next((k for k in range(len(times)) if np.isfinite(object_poses[k]).all()), None)
    if first is None:
        raise ValueError("no grasp of the trial could hold the object")
    object_poses[:first] = object_poses[first]
    missing = ~np.isfinite(object_poses).all(axis=(1, 2))
    for k in np.flatnonzero(missing):                      # a cycle without placement: where it rested
        object_poses[k] = object_poses[k - 1]
    n = len(hand.fingers)
    distances = np.array([[_distance(shapes[0], pads[k, f], shapes[1], object_poses[k])[0] for f in range(n)]
                          for k in range(len(times))])
    forces = options.stiffness * np.maximum(0.0, -distances) + rng.normal(0.0, options.force_noise, distances.shape)
    forces = np.maximum(forces, 0.0)
    position, rotation = options.pose_error
    measured = poses.copy()
    measured[:, :3, :3] = rotations_from_vectors(rng.normal(0.0, rotation, (len(times), 3))) @ poses[:, :3, :3]
    measured[:, :3, 3] += rng.normal(0.0, position, (len(times), 3))
    measured_objects = object_poses.copy()
    bounds = np.searchsorted(times, starts[:-1])
    for a, b in zip(np.r_[0, bounds], np.r_[bounds, len(times)]):
        if b > a:
            error = np.eye(4)
            error[:3, :3] = rotations_from_vectors(rng.normal(0.0, options.object_error[1], (1, 3)))[0]
            error[:3, 3] = rng.normal(0.0, options.object_error[0], 3)
            measured_objects[a:b] = object_poses[a:b] @ error
    measured_angles = angles + rng.normal(0.0, options.angle_noise, angles.shape)
    return SimulatedGrasp(trial=trial, options=options, vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces),
                          object_poses=object_poses, distances=distances, forces=forces,
                          measured_object_poses=measured_objects, measured_poses=measured,
                          measured_angles=measured_angles, placed=tuple(placed))
