"""Glove-calibration sessions written independently of ``calibrate.simulate`` (issue 28).

Its own forward kinematics (no import of ``calibrate.hand``), its own hand (sizes unlike the seed's
tables), its own motion patterns and its own glove characteristic, so that a bias the project's
simulator happens not to excite shows here. The finger is the seed's (Table 3.1): abduction, then
three flexion joints; frame 0 at the first flexion joint, frame i at joint i + 1, x along the
phalanx; m1 and m2 at mid-phalanx of phalanges 1 and 2, ``offset`` off the bone line on the back of
the finger, m3 at the fingertip. Only ``Capture``/``HandSession`` (the readers' contract) are used.

Motion patterns:

- ``together``: all three flexion joints of every finger at once, each at its own rate
  (0.35, 0.38, 0.41 Hz), full ranges 70/95/65 deg (the issue's session);
- ``partial``: the same joints, each cycle a random share (0.3-1) of the range, rates 0.27/0.33/0.45 Hz;
- ``wrist``: a slower, sequential-lagged flexion with a large, slow wrist rotation (25 deg) and
  translation (60 mm).

Every pattern starts with the fingers extended (theta = 0), as a session must.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calibrate.io.capture import AnalogChannel, Capture
from calibrate.io.hand_session import FingerSpec, HandSession

PATTERNS = ("together", "partial", "wrist")
RATE = 60.0
GLOVE_FACTOR = 4                               #: glove samples per capture frame
GLOVE_NOISE = (5.9e-3, 6.9e-3, 4.8e-3)          #: V, joints 2-4 (the seed's eq. 3.48 variances)
RANGES = np.radians([70.0, 95.0, 65.0])

#: name -> (a2, a3, a4 mm, base position in w mm, base rotation z-y-x deg, marker offset mm)
HAND = {
    "thumb": ((44.0, 34.5, 27.0), (-14.0, 18.0, 28.0), (160.0, -45.0, 40.0), 7.2),
    "index": ((48.5, 28.0, 22.5), (-4.0, -34.0, 22.0), (-70.0, 0.0, 8.0), 7.5),
    "medium": ((53.0, 32.5, 21.0), (17.0, -31.0, 23.0), (-75.0, 0.0, 6.0), 7.8),
    "ring": ((50.5, 25.0, 23.5), (37.0, -22.0, 27.0), (-80.0, 0.0, 9.0), 7.4),
    "little": ((38.0, 21.5, 19.0), (55.0, -12.0, 31.0), (-84.0, 0.0, 10.0), 7.0),
}
DORSUM = np.array([[0.0, 0.0, 0.0], [64.0, 0.0, 0.0], [30.0, 58.0, 0.0]]) * 1e-3


@dataclass(frozen=True, eq=False)
class GloveSession:
    """A session and its truth: per finger a2-a4 (m), the angles (F, 4) rad and the glove's
    characteristics ((v0, gain, bend) per joint 2-4, see :func:`glove_angle`)."""

    capture: Capture
    session: HandSession
    lengths: dict
    angles: dict
    pattern: str
    noise: float
    characteristics: dict


def _rz(angle):
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


def _ry(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rx(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = np.asarray(angle, float)[..., None, None]
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def finger_markers(lengths, rotation, position, offset, angles):
    """m1, m2, m3 (F, 3, 3) in w: the phalanges walked joint by joint in the finger's plane.

    Frame 0 (``rotation``, ``position`` in w) turns by theta1 about its z (abduction); the
    flexion axis is then its rotated y... written out as the seed's alpha1 = 90 deg: the finger
    plane is the x-y plane of frame 1, whose z is the flexion axis."""
    a2, a3, a4 = lengths
    theta1 = angles[:, 0]
    frame1 = rotation @ _rz(theta1) @ _rx(math.pi / 2)                      # (F, 3, 3)
    x, y = frame1[..., 0], frame1[..., 1]                                   # the finger plane
    phi = np.cumsum(angles[:, 1:], axis=1)                                  # absolute flexion of each phalanx
    along = [np.cos(phi[:, k])[:, None] * x + np.sin(phi[:, k])[:, None] * y for k in range(3)]
    normal = [-np.sin(phi[:, k])[:, None] * x + np.cos(phi[:, k])[:, None] * y for k in range(3)]
    joint2 = np.asarray(position, float)[None]
    joint3 = joint2 + a2 * along[0]
    joint4 = joint3 + a3 * along[1]
    tip = joint4 + a4 * along[2]
    m1 = joint2 + 0.5 * a2 * along[0] - offset * normal[0]                  # the back of the finger: -normal
    m2 = joint3 + 0.5 * a3 * along[1] - offset * normal[1]
    return np.stack([m1, m2, tip], axis=1)


def _flexion(t, pattern, rng):
    if pattern == "together":
        rates = (0.35, 0.38, 0.41)
        return np.column_stack([r * 0.5 * (1 - np.cos(2 * np.pi * f * t)) for r, f in zip(RANGES, rates)])
    if pattern == "partial":
        out = []
        for r, f in zip(RANGES, (0.27, 0.33, 0.45)):
            cycle = np.floor(f * t).astype(int)
            share = rng.uniform(0.3, 1.0, cycle.max() + 1)
            share[0] = max(share[0], 0.6)
            out.append(r * share[cycle] * 0.5 * (1 - np.cos(2 * np.pi * f * t)))
        return np.column_stack(out)
    if pattern == "wrist":
        out = []
        for k, (r, f) in enumerate(zip(RANGES, (0.2, 0.23, 0.26))):
            local = np.clip(t - 0.4 * k, 0.0, None)
            out.append(r * 0.5 * (1 - np.cos(2 * np.pi * f * local)))
        return np.column_stack(out)
    raise ValueError(f"unknown pattern '{pattern}' (expected one of {', '.join(PATTERNS)})")


def _wrist(t, pattern, rng):
    big = pattern == "wrist"
    rest = _axis_angle([1.0, 0.0, 0.0], math.pi) @ _axis_angle([0, 0, 1], rng.uniform(-math.pi, math.pi))
    axis = rng.normal(size=3)
    angle = math.radians(25.0 if big else 8.0) * np.sin(2 * np.pi * 0.04 * t + rng.uniform(0, 2 * np.pi))
    rotation = _axis_angle(axis, angle) @ rest
    shift = (0.06 if big else 0.02) * np.sin(2 * np.pi * np.outer(t, [0.031, 0.043, 0.057]) + rng.uniform(0, 6.3, 3))
    return rotation, np.array([0.3, -0.2, 0.9]) + shift


def _voltage(angle, v0, gain, bend):
    """A smooth, monotonic, non-polynomial characteristic: v = v0 + gain * asinh(angle / bend)."""
    return v0 + gain * np.arcsinh(angle / bend)


def glove_angle(voltage, v0, gain, bend):
    """The true angle (rad) at ``voltage`` (V): the characteristic's inverse."""
    return bend * np.sinh((np.asarray(voltage, float) - v0) / gain)


def glove_session(seed: int, *, pattern: str = "together", frames: int = 1800, noise: float = 0.3e-3,
                  occlusions: bool = True, glove: bool = True, glove_noise: float = 1.0) -> GloveSession:
    """One seeded session (the capture in memory, the session's declaration, the truth);
    ``glove_noise`` scales the glove's voltage noise (1: the seed's eq. 3.48)."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / RATE
    fine = np.arange(frames * GLOVE_FACTOR) / (RATE * GLOVE_FACTOR)
    rotation, origin = _wrist(t, pattern, rng)
    labels, paths, analogs, specs, lengths, truth, characteristics = ["L", "R", "U"], [], [], [], {}, {}, {}
    for k in range(3):
        paths.append(np.einsum("fij,j->fi", rotation, DORSUM[k]) + origin)
    for name, (a, position, zyx, offset) in HAND.items():
        a = np.asarray(a) * 1e-3 * rng.uniform(0.97, 1.03)
        base = _axis_angle([0, 0, 1], math.radians(zyx[0])) @ _ry(math.radians(zyx[1])) @ _rx(math.radians(zyx[2]))
        phase = rng.uniform(0.0, 0.4)
        angles = np.zeros((len(fine), 4))
        angles[:, 1:] = _flexion(np.clip(fine - phase, 0.0, None), pattern, rng)
        angles[:, 0] = math.radians(3.0) * np.sin(2 * np.pi * 0.13 * fine) * np.minimum(fine, 1.0)
        at_frames = angles[::GLOVE_FACTOR]
        markers = finger_markers(a, base, np.asarray(position) * 1e-3, offset * 1e-3, at_frames)
        letter = name[:2].capitalize()
        names = tuple(f"{letter}{i}" for i in (1, 2, 3))
        for m in range(3):
            labels.append(names[m])
            paths.append(np.einsum("fij,fj->fi", rotation, markers[:, m]) + origin)
        channels = (None, None, None)
        if glove:
            channels = tuple(f"G_{letter}{j}" for j in (2, 3, 4))
            characteristics[name] = []
            for j in range(3):
                shape = (rng.uniform(0.5, 1.5), rng.uniform(0.8, 1.2), rng.uniform(0.6, 1.2))
                characteristics[name].append(shape)
                v = _voltage(angles[:, j + 1], *shape)
                v = v + rng.normal(0.0, glove_noise * GLOVE_NOISE[j], len(v))
                analogs.append(AnalogChannel(name=channels[j], unit="V", rate=RATE * GLOVE_FACTOR, samples=v))
        specs.append(FingerSpec(name=name, markers=names, sensors=channels))
        lengths[name], truth[name] = a, at_frames
    positions = np.stack(paths, axis=1)
    positions = positions + rng.normal(0.0, noise, positions.shape) * (noise > 0)
    if occlusions:   # bursts of 4-20 frames on every finger marker, after the first second
        for m in range(3, positions.shape[1]):
            for _ in range(4):
                length = int(rng.integers(4, 21))
                start = int(rng.integers(int(RATE), frames - length))
                positions[start:start + length, m] = np.nan
    capture = Capture(labels=tuple(labels), positions=positions, rate=RATE, analogs=tuple(analogs))
    session = HandSession(path=Path("hand.toml"), capture=Path("glove.c3d"), dorsum=("L", "R", "U"), fingers=tuple(specs))
    return GloveSession(capture=capture, session=session, lengths=lengths, angles=truth, pattern=pattern, noise=noise,
                        characteristics=characteristics)
