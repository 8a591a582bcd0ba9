"""A ``calibrate track`` folder read back as an :class:`~calibrate.observe.correct.ObservedHand` (SI units).

Its ``track.json`` holds everything the correction needs: the frame times, the hand pose
(``hand_position`` mm, ``hand_orientation`` RPY deg) and every finger's angles with their
standard deviations, and the calibration's finger bases and phalanx lengths. Where the track
gives no standard deviation, the seed's sensors' figures stand in (:data:`FALLBACK_STD`).

Its ``angles.csv`` is read too (the correction copies its rows): every column ``calibrate track``
writes, one row per frame of ``track.json``, every cell a finite number or empty, and each agreeing
with ``track.json`` (:func:`read_tracked_angles`); a refusal names the file, the line and the column.
Values no track writes are refused at the key: angles beyond 360 deg, a hand 100 m out, a phalanx
outside (0, 300] mm (hand.json's range).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SessionError
from ..io.numbers import number_from_text
from ..kinematics.geometry import matrix_from_xyz
from ..paths import read_text
from .correct import ObservedHand
from .track_outputs import read_track_document

#: the seed's sensors (chapter 4): the wrist tracker after calibration 1.17 mm and 0.51 deg RMSE, the glove's
#: repeatability 3 deg: (position m, rotation rad, joint rad)
FALLBACK_STD = (1.17e-3, math.radians(0.51), math.radians(3.0))
#: the largest magnitude a track writes, per key (its units): a joint angle or its std 360 deg, a hand position
#: 100 m (no capture volume is larger, and 1e308 would overflow the solver), a finger base's entries 1 m
BOUNDS = {"angles": 360.0, "hand_position": 1e5, "hand_orientation": 360.0, "base": 1e3}
#: angles.csv's cells and track.json's values agree to this (deg, s): both are written to 6 decimals
AGREE = 1e-3


@dataclass(frozen=True, eq=False)
class TrackInput:
    """What ``calibrate correct`` reads of TRACK_OUT."""

    hand: ObservedHand
    path: Path                  #: its track.json
    document: dict
    trial_sha256: str
    angles_lines: tuple = ()    #: its angles.csv's lines (the header first), checked against track.json


def _array(document, path, key, shape, bound: float | None = None) -> np.ndarray:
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
    if bound is not None and (np.abs(array[np.isfinite(array)]) > bound).any():
        worst = float(np.nanmax(np.abs(array)))
        raise SessionError(f"{path}: '{key}': expected values of magnitude at most {bound:g} (no track writes "
                           f"more), found {worst:.6g}")
    return array


def _header_columns(names) -> list[str]:
    return ["time"] + [f"{f}_theta{j}{s}" for f in names for j in range(1, 5) for s in ("", "_std")]


def _cell(source, number: int, column: str, text: str):
    text = text.strip()
    if not text:
        return None
    try:
        value = number_from_text(text)
    except ValueError:
        value = None
    if value is None or not math.isfinite(value):
        shown = text if len(text) <= 20 else text[:17] + "..."
        raise SessionError(f"{source}: line {number}, column '{column}': expected a finite number or an empty cell "
                           f"(no value), found {shown!r}")
    return value


def read_tracked_angles(source: Path, document: dict, names, times: np.ndarray) -> tuple:
    """The lines of TRACK_OUT's ``angles.csv``, refused unless it is the table ``calibrate track`` wrote with
    ``track.json``: its columns, a row per frame, every cell a finite number or empty and equal to track.json's
    value (within :data:`AGREE`; empty where it holds null). The correction copies these rows unchanged."""
    text = read_text(source, error=SessionError, what="the angles.csv written by calibrate track", limit=500_000_000)
    lines = text.splitlines()
    header = next(csv.reader([lines[0]])) if lines else []
    wanted = _header_columns(names)
    missing = [c for c in wanted if c not in header]
    if missing:
        raise SessionError(f"{source}: line 1 (the header): no column {missing[0]!r}"
                           f"{f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''}; expected the columns "
                           f"calibrate track writes for track.json's fingers (time, <finger>_theta1, "
                           f"<finger>_theta1_std, ... <finger>_theta4_std)")
    if len(lines) - 1 != len(times):
        raise SessionError(f"{source}: expected a header and {len(times)} rows (track.json's frames), found "
                           f"{len(lines) - 1} rows (a truncated or another track's file?)")
    index = {c: header.index(c) for c in wanted}
    expected = {"time": [float(t) for t in times]}
    for f in names:
        for kind, suffix in (("values", ""), ("std", "_std")):
            rows = document[f]["angles"].get(kind) or [[None] * 4] * len(times)
            for j in range(4):
                expected[f"{f}_theta{j + 1}{suffix}"] = [row[j] for row in rows]
    for k, cells in enumerate(csv.reader(lines[1:])):
        if len(cells) != len(header):
            raise SessionError(f"{source}: line {k + 2}: {len(cells)} cells; the header has {len(header)}")
        for column, c in index.items():
            value, want = _cell(source, k + 2, column, cells[c]), expected[column][k]
            if (value is None) != (want is None) or (value is not None and abs(value - want) > AGREE):
                raise SessionError(f"{source}: line {k + 2}, column '{column}': {cells[c][:20]!r} where track.json "
                                   f"holds {'no value' if want is None else format(want, '.6f')}; expected TRACK_OUT's "
                                   f"two files to agree within {AGREE:g} (one was edited, or they come from two runs)")
    return tuple(lines)


def read_track_input(track_out) -> TrackInput:
    """Read TRACK_OUT (a folder of ``calibrate track`` or its ``track.json``)."""
    path, document = read_track_document(track_out, error=SessionError)
    times = _array(document, path, "time.values", (len(document.get("time", {}).get("values") or []),))
    n = len(times)
    if n == 0 or not np.isfinite(times).all():
        raise SessionError(f"{path}: 'time.values' must hold every frame's time")
    if n > 1 and not (np.diff(times) > 0).all():
        k = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise SessionError(f"{path}: 'time.values': expected increasing times, found {times[k]:g} s at frame {k} after "
                           f"{times[k - 1]:g} s")
    names = document.get("fingers")
    if not isinstance(names, list) or not names or not all(
            isinstance(f, str) and "." not in f and isinstance(document.get(f), dict) for f in names) \
            or len(set(names)) != len(names):
        raise SessionError(f"{path}: 'fingers' must list the tracked fingers, each once, each with its own entry")
    position = _array(document, path, "hand_position.values", (n, 3), BOUNDS["hand_position"]) * 1e-3
    rpy = np.radians(_array(document, path, "hand_orientation.values", (n, 3), BOUNDS["hand_orientation"]))
    poses = np.full((n, 4, 4), np.nan)
    for k in np.flatnonzero(np.isfinite(position).all(axis=1) & np.isfinite(rpy).all(axis=1)):
        poses[k] = np.eye(4)
        poses[k, :3, :3] = matrix_from_xyz(rpy[k])
        poses[k, :3, 3] = position[k]
    pose_std = np.full((n, 6), np.nan)
    if document["hand_position"].get("std") is not None:
        pose_std[:, 3:] = _array(document, path, "hand_position.std", (n, 3), BOUNDS["hand_position"]) * 1e-3
    if document["hand_orientation"].get("std") is not None:
        pose_std[:, :3] = np.radians(_array(document, path, "hand_orientation.std", (n, 3), BOUNDS["hand_orientation"]))
    pose_std[:, 3:] = np.where(np.isfinite(pose_std[:, 3:]), pose_std[:, 3:], FALLBACK_STD[0])
    pose_std[:, :3] = np.where(np.isfinite(pose_std[:, :3]), pose_std[:, :3], FALLBACK_STD[1])
    angles, angle_std, bases, lengths = [], [], [], []
    for name in names:
        angles.append(np.radians(_array(document, path, f"{name}.angles.values", (n, 4), BOUNDS["angles"])))
        entry = document[name]["angles"]
        std = np.radians(_array(document, path, f"{name}.angles.std", (n, 4), BOUNDS["angles"])) \
            if entry.get("std") is not None \
            else np.full((n, 4), np.nan)
        angle_std.append(np.where(np.isfinite(std), std, FALLBACK_STD[2]))
        base = _array(document, path, f"{name}.base.values", (4, 4), BOUNDS["base"])
        base[:3, 3] *= 1e-3
        bases.append(base)
        length = _array(document, path, f"{name}.dh.values", (3,))
        if not (np.isfinite(length).all() and (length > 0).all() and (length <= 300).all()):
            raise SessionError(f"{path}: '{name}.dh.values': expected 3 phalanx lengths in (0, 300] mm (the "
                               f"calibration's), found {length.tolist()}")
        lengths.append(length * 1e-3)
    if not np.isfinite(bases).all():
        raise SessionError(f"{path}: the fingers' 'base' values must be finite (the calibration's)")
    angles_lines = read_tracked_angles(path.parent / "angles.csv", document, names, times)
    hand = ObservedHand(names=tuple(names), times=times, poses=poses, pose_std=pose_std,
                        angles=np.stack(angles, axis=1), angle_std=np.stack(angle_std, axis=1), bases=np.stack(bases),
                        lengths=np.stack(lengths))
    trial = document.get("trial") if isinstance(document.get("trial"), dict) else {}
    return TrackInput(hand=hand, path=path, document=document, trial_sha256=str(trial.get("sha256") or ""),
                      angles_lines=angles_lines)
