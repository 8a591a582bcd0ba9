"""A ``calibrate track`` folder read back as an :class:`~calibrate.observe.correct.ObservedHand` (SI units).

Its ``track.json`` holds everything the correction needs: the frame times, the hand pose
(``hand_position`` mm, ``hand_orientation`` RPY deg) and every finger's angles with their
standard deviations, and the calibration's finger bases and phalanx lengths. Where the track
gives no standard deviation, the seed's sensors' figures stand in (:data:`FALLBACK_STD`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SessionError
from ..kinematics.geometry import matrix_from_xyz
from .correct import ObservedHand
from .track_outputs import read_track_document

#: the seed's sensors (chapter 4): the wrist tracker after calibration 1.17 mm and 0.51 deg RMSE, the glove's
#: repeatability 3 deg: (position m, rotation rad, joint rad)
FALLBACK_STD = (1.17e-3, math.radians(0.51), math.radians(3.0))


@dataclass(frozen=True, eq=False)
class TrackInput:
    """What ``calibrate correct`` reads of TRACK_OUT."""

    hand: ObservedHand
    path: Path                  #: its track.json
    document: dict
    trial_sha256: str


def _array(document, path, key, shape) -> np.ndarray:
    value = document
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            raise SessionError(f"{path}: no '{key}' (expected in a track.json of calibrate track)")
        value = value[part]
    try:
        array = np.array([[np.nan if v is None else v for v in row] if isinstance(row, list) else
                          (np.nan if row is None else row) for row in value], dtype=float) \
            if isinstance(value, list) else np.array(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != tuple(shape):
        raise SessionError(f"{path}: '{key}' must be {' x '.join(map(str, shape))} numbers")
    return array


def read_track_input(track_out) -> TrackInput:
    """Read TRACK_OUT (a folder of ``calibrate track`` or its ``track.json``)."""
    path, document = read_track_document(track_out, error=SessionError)
    times = _array(document, path, "time.values", (len(document.get("time", {}).get("values") or []),))
    n = len(times)
    if n == 0 or not np.isfinite(times).all():
        raise SessionError(f"{path}: 'time.values' must hold every frame's time")
    names = document.get("fingers")
    if not isinstance(names, list) or not names:
        raise SessionError(f"{path}: 'fingers' must list the tracked fingers")
    position = _array(document, path, "hand_position.values", (n, 3)) * 1e-3
    rpy = np.radians(_array(document, path, "hand_orientation.values", (n, 3)))
    poses = np.full((n, 4, 4), np.nan)
    for k in np.flatnonzero(np.isfinite(position).all(axis=1) & np.isfinite(rpy).all(axis=1)):
        poses[k] = np.eye(4)
        poses[k, :3, :3] = matrix_from_xyz(rpy[k])
        poses[k, :3, 3] = position[k]
    pose_std = np.full((n, 6), np.nan)
    if document["hand_position"].get("std") is not None:
        pose_std[:, 3:] = _array(document, path, "hand_position.std", (n, 3)) * 1e-3
    if document["hand_orientation"].get("std") is not None:
        pose_std[:, :3] = np.radians(_array(document, path, "hand_orientation.std", (n, 3)))
    pose_std[:, 3:] = np.where(np.isfinite(pose_std[:, 3:]), pose_std[:, 3:], FALLBACK_STD[0])
    pose_std[:, :3] = np.where(np.isfinite(pose_std[:, :3]), pose_std[:, :3], FALLBACK_STD[1])
    angles, angle_std, bases, lengths = [], [], [], []
    for name in names:
        angles.append(np.radians(_array(document, path, f"{name}.angles.values", (n, 4))))
        entry = document[name]["angles"]
        std = np.radians(_array(document, path, f"{name}.angles.std", (n, 4))) if entry.get("std") is not None \
            else np.full((n, 4), np.nan)
        angle_std.append(np.where(np.isfinite(std), std, FALLBACK_STD[2]))
        base = _array(document, path, f"{name}.base.values", (4, 4))
        base[:3, 3] *= 1e-3
        bases.append(base)
        lengths.append(_array(document, path, f"{name}.dh.values", (3,)) * 1e-3)
    if not (np.isfinite(bases).all() and np.isfinite(lengths).all()):
        raise SessionError(f"{path}: the fingers' 'base' and 'dh' values must be finite (the calibration's)")
    hand = ObservedHand(names=tuple(names), times=times, poses=poses, pose_std=pose_std,
                        angles=np.stack(angles, axis=1), angle_std=np.stack(angle_std, axis=1), bases=np.stack(bases),
                        lengths=np.stack(lengths))
    trial = document.get("trial") if isinstance(document.get("trial"), dict) else {}
    return TrackInput(hand=hand, path=path, document=document, trial_sha256=str(trial.get("sha256") or ""))
