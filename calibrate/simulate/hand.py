"""Simulated glove-calibration sessions with known truth (seed section 3.1.2).

A hand (``robots/hand_default.toml``: the seed's Tables 3.2-3.4) flexes every finger
repeatedly, starting from a still, fully extended pose, while the back of the hand drifts slowly
in the capture volume. Markers get Gaussian noise in the capture frame; options add marker slip
over the glove (a marker's place on its phalanx moves with the flexion of its joint), small
abduction during flexion, occlusion bursts, and glove sensors with a nonlinear monotonic
voltage characteristic and the noise variances of the seed's eq. 3.48.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..hand.model import Finger, HandModel, load_hand
from ..hand.verdict import POSSIBLE
from ..io.c3d import write_c3d
from ..io.capture import AnalogChannel, Capture
from ..io.files import atomic_directory
from ..io.session import FingerSpec, HandSession, hand_session_toml_text
from ..kinematics.geometry import rotation_about, transform, xyz_from_matrix

#: eq. 3.48: variances of the glove sensor noise of joints 2, 3, 4, V^2
SENSOR_VARIANCE = (3.5e-5, 4.7e-5, 2.3e-5)
CHARACTERISTICS = ("exponential", "polynomial", "nonmonotonic", "constant")
#: flexion patterns: "cycles" (``cycles`` flexions, amplitudes varying per joint, joint 3 and 4 lagging a
#: little); "together" (after the hold every flexion joint at once, each at its own incommensurate rate,
#: 0.35, 0.38, 0.41 Hz, over its full range); "partial" (the same rates, each cycle a random 30-100 %
#: of the range). The last two expose what one rhythm hides (issue 28: a3 and a4 slide along their ridge)
MOTIONS = ("cycles", "together", "partial")
RATES = (0.35, 0.38, 0.41)
TRUTH_SCHEMA = "urn:calibrate:schema:hand-truth:1"  #: the "schema" of truth.json (calibrate/schemas/)


@dataclass(frozen=True)
class HandSimulationOptions:
    """Options of :func:`simulate_hand` (SI units)."""

    frames: int = 1200
    rate: float = 60.0
    cycles: int = 5
    hold: float = 0.5                   #: s still and extended at the start
    noise: float = 0.3e-3               #: marker noise per coordinate, m
    slip: float = 0.0                   #: largest marker slip along its phalanx, m
    abduction: float = 0.0              #: amplitude of abduction during flexion, rad
    occlusions: int = 0                 #: occlusion bursts per finger marker
    dorsum_gaps: int = 0                #: frames in which dorsum marker u is missing
    wrist_motion: bool = True           #: the back of the hand drifts in the capture volume
    sensors: bool = True
    characteristic: str = "exponential"
    sensor_noise: float = 1.0           #: multiplies the eq. 3.48 standard deviations
    still_fingers: tuple[str, ...] = ()  #: fingers that never flex
    sensor_overrides: dict = field(default_factory=dict)  #: (finger, joint 2..4) -> characteristic
    hysteresis: float = 0.0             #: glove hysteresis: the sensors read the angle -+ half this flexing / extending, rad
    marker_swaps: tuple = ()            #: (finger, marker a 0..2, marker b 0..2, first frame, frames): labels exchanged
    motion: str = "cycles"              #: "cycles", or the joints at once at their own rates: "together", "partial" (see MOTIONS)


@dataclass(frozen=True, eq=False)
class SensorTruth:
    """A simulated glove sensor: ``angle = sum coefficients[i] * v**i`` (polynomial) or the inverse
    of ``v = v0 + span * (1 - exp(-angle / tau)) / (1 - exp(-angle_max / tau))`` (exponential)."""

    channel: str
    kind: str
    v0: float
    span: float
    angle_max: float
    coefficients: tuple = ()

    def voltage(self, angle) -> np.ndarray:
        angle = np.asarray(angle, dtype=float)
        if self.kind == "constant":
            return np.full_like(angle, self.v0)
        if self.kind == "exponential":
            tau = 0.6 * self.angle_max
            return self.v0 + self.span * (1 - np.exp(-angle / tau)) / (1 - math.exp(-self.angle_max / tau))
        if self.kind == "nonmonotonic":  # rises, then falls back over the last third of the range
            x = angle / self.angle_max
            return self.v0 + self.span * (x - 1.5 * np.maximum(x - 0.6, 0.0) ** 2 / 0.4)
        # polynomial angle(v): invert by Newton's method (monotonic on the range by construction)
        c = np.asarray(self.coefficients)
        x = np.full_like(angle, self.v0 + 0.5 * self.span)
        dc = np.polynomial.polynomial.polyder(c)
        for _ in range(60):
            x = x - (np.polynomial.polynomial.polyval(x, c) - angle) / np.polynomial.polynomial.polyval(x, dc)
        return x

    def angle(self, voltage) -> np.ndarray:
        """The true curve voltage -> angle (polynomial kind only; the others through a table)."""
        if self.kind == "polynomial":
            return np.polynomial.polynomial.polyval(np.asarray(voltage, dtype=float), np.asarray(self.coefficients))
        grid = np.linspace(-0.1 * self.angle_max, 1.1 * self.angle_max, 20001)
        return np.interp(voltage, self.voltage(grid), grid)


def _sensor(channel: str, kind: str, angle_max: float, rng: np.random.Generator) -> SensorTruth:
    v0 = float(rng.uniform(0.8, 1.4))
    span = float(rng.uniform(1.2, 1.8))
    coefficients = ()
    if kind == "polynomial":
        # angle(v) = angle_max * (x + 0.3 x^2 - 0.2 x^3) / 1.1, x = (v - v0) / span: increasing on [0, 1]
        p = np.polynomial.Polynomial([0.0, 1.0, 0.3, -0.2]) * (angle_max / 1.1)
        x_of_v = np.polynomial.Polynomial([-v0 / span, 1.0 / span])
        coefficients = tuple(float(c) for c in p(x_of_v).coef)
    return SensorTruth(channel=channel, kind=kind, v0=v0, span=span, angle_max=float(angle_max), coefficients=coefficients)


@dataclass(frozen=True, eq=False)
class SimulatedHand:
    """A simulated session and its truth."""

    hand: HandModel
    capture: Capture
    angles: dict                  #: finger -> (F, 4) true angles, rad
    dorsum_poses: np.ndarray      #: (F, 4, 4) T^b_w, the dorsum frame in the capture frame
    dorsum_labels: tuple
    marker_labels: dict           #: finger -> (m1, m2, m3) labels
    sensors: dict                 #: finger -> tuple of 3 SensorTruth or None
    options: HandSimulationOptions
    seed: int | None = None


def _profile(t: np.ndarray, options: HandSimulationOptions, rng: np.random.Generator, flexion: np.ndarray) -> np.ndarray:
    """Flexion angles (F, 3) of joints 2-4: still, then the motion of ``options.motion``."""
    if options.motion not in MOTIONS:
        raise ValueError(f"unknown motion '{options.motion}'; expected one of {', '.join(MOTIONS)}")
    if options.motion != "cycles":
        local = np.clip(t - options.hold, 0.0, None)
        out = np.zeros((len(t), 3))
        for j, rate in enumerate(RATES):
            cycle = np.floor(rate * local).astype(int)
            share = rng.uniform(0.3, 1.0, int(cycle.max()) + 1) if options.motion == "partial" else np.ones(int(cycle.max()) + 1)
            out[:, j] = flexion[j] * share[cycle] * 0.5 * (1.0 - np.cos(2.0 * np.pi * rate * local))
        return out
    span = t[-1] - options.hold if len(t) > 1 else 1.0
    tau = np.clip((t - options.hold) / max(span, 1e-9), 0.0, 1.0) * options.cycles
    cycle = np.minimum(tau.astype(int), options.cycles - 1)
    phase = tau - cycle
    out = np.zeros((len(t), 3))
    for j in range(3):
        amplitudes = rng.uniform(0.55, 1.0, options.cycles)
        lag = 0.06 * j
        local = np.clip((phase - lag) / (1.0 - lag), 0.0, 1.0)
        out[:, j] = flexion[j] * amplitudes[cycle] * 0.5 * (1.0 - np.cos(2.0 * np.pi * local))
    return out


def _wrist(t: np.ndarray, options: HandSimulationOptions, rng: np.random.Generator) -> np.ndarray:
    """T^b_w per frame: the back of the hand about 1 m above the floor, drifting slowly."""
    rest = transform(rotation_about([1.0, 0.0, 0.0], math.pi) @ rotation_about([0.0, 0.0, 1.0], rng.uniform(-np.pi, np.pi)),
                     [0.4, 0.3, 1.0])
    poses = np.repeat(rest[None], len(t), axis=0)
    if options.wrist_motion:
        axis = rng.normal(size=3)
        angle = math.radians(6.0) * np.sin(2 * np.pi * 0.11 * t + rng.uniform(0, 2 * np.pi))
        rotations = rotation_about(axis, angle)
        shift = 0.015 * np.sin(2 * np.pi * np.outer(t, [0.07, 0.05, 0.09]) + rng.uniform(0, 2 * np.pi, 3))
        poses[:, :3, :3] = rotations @ rest[:3, :3]
        poses[:, :3, 3] = rest[:3, 3] + shift
    return poses


def _letter(name: str, taken: set) -> str:
    for candidate in (name[:1].upper(), name[:2].capitalize(), name.capitalize()):
        if candidate not in taken:
            taken.add(candidate)
            return candidate
    raise ValueError(name)


def load_simulated_hand(name_or_path: str = "hand_default") -> HandModel:
    """A hand to simulate (:func:`~calibrate.hand.model.load_hand`) whose phalanges could be a finger's: every
    length inside the verdict's POSSIBLE range (5-150 mm; a hand file with a_mm written in metres has 0.045 mm
    phalanges, whose session every calibration would fail)."""
    hand = load_hand(name_or_path)
    for finger in hand.fingers:
        outside = [v for v in finger.lengths if not POSSIBLE[0] < v < POSSIBLE[1]]
        if outside:
            raise ModelError(f"{name_or_path}: fingers.{finger.name}.a_mm: expected phalanx lengths in "
                             f"({POSSIBLE[0] * 1e3:g}, {POSSIBLE[1] * 1e3:g}) mm (a finger's; the hand verdict's "
                             f"possible range), found {[round(float(v) * 1e3, 6) for v in finger.lengths]}: lengths in "
                             "metres?")
    return hand


def simulate_hand(hand: HandModel, rng: np.random.Generator, options: HandSimulationOptions = HandSimulationOptions(),
                  *, seed: int | None = None) -> SimulatedHand:
    """Simulate a calibration session of ``hand``."""
    n = options.frames
    t = np.arange(n) / options.rate
    dorsum_poses = _wrist(t, options, rng)
    dorsum_labels = ("L", "R", "U")
    taken = set(dorsum_labels)
    positions, labels, analogs = [], list(dorsum_labels), []
    for k in range(3):
        positions.append(dorsum_poses[:, :3, :3] @ hand.dorsum[k] + dorsum_poses[:, :3, 3])
    angles, marker_labels, sensors = {}, {}, {}
    for finger in hand.fingers:
        letter = _letter(finger.name, taken)
        flexion = hand.flexion[finger.name]
        q = np.zeros((n, 4))
        if finger.name not in options.still_fingers:
            q[:, 1:] = _profile(t, options, rng, flexion)
        if options.abduction:
            q[:, 0] = options.abduction * np.sin(2 * np.pi * 0.23 * t) * np.minimum(t / max(options.hold, 1e-9), 1.0)
        angles[finger.name] = q
        frames = finger.frames(q)
        names = tuple(f"{letter}{i}" for i in (1, 2, 3))
        marker_labels[finger.name] = names
        for m, link in enumerate((2, 3, 4)):
            local = np.repeat(finger.markers[m][None], n, axis=0)
            if options.slip:  # the marker slides along its phalanx as the joint below it flexes
                local[:, 0] += options.slip * q[:, m + 1] / max(flexion[m], 1e-9)
            w = np.einsum("fij,fj->fi", frames[:, link, :3, :3], local) + frames[:, link, :3, 3]
            positions.append(np.einsum("fij,fj->fi", dorsum_poses[:, :3, :3], w) + dorsum_poses[:, :3, 3])
            labels.append(names[m])
        if options.sensors:
            truths = []
            for j in range(3):
                kind = options.sensor_overrides.get((finger.name, j + 2), options.characteristic)
                truth = _sensor(f"V_{letter}{j + 2}", kind, flexion[j], rng)
                sigma = options.sensor_noise * math.sqrt(SENSOR_VARIANCE[j])
                lag = 0.5 * options.hysteresis * np.sign(np.gradient(q[:, j + 1])) if options.hysteresis else 0.0
                volts = truth.voltage(q[:, j + 1] - lag) + rng.normal(0.0, sigma, n) * (sigma > 0)
                analogs.append(AnalogChannel(name=truth.channel, unit="V", rate=options.rate, samples=volts))
                truths.append(truth)
            sensors[finger.name] = tuple(truths)
        else:
            sensors[finger.name] = None
    true_positions = np.stack(positions, axis=1)
    observed = true_positions + rng.normal(0.0, options.noise, true_positions.shape) * (options.noise > 0)
    hold_frames = int(round(options.hold * options.rate))
    for m in range(3, observed.shape[1]):
        for _ in range(options.occlusions):
            length = int(rng.integers(5, 30))
            start = int(rng.integers(hold_frames + 1, max(n - length, hold_frames + 2)))
            observed[start:start + length, m] = np.nan
    if options.dorsum_gaps:
        gap = rng.choice(np.arange(hold_frames + 1, n), size=min(options.dorsum_gaps, n - hold_frames - 1), replace=False)
        observed[gap, 2] = np.nan
    for name, a, b, first, length in options.marker_swaps:
        columns = [labels.index(marker_labels[name][a]), labels.index(marker_labels[name][b])]
        observed[first:first + length, columns] = observed[first:first + length, columns[::-1]]
    capture = Capture(labels=tuple(labels), positions=observed, rate=options.rate, analogs=tuple(analogs))
    return SimulatedHand(hand=hand, capture=capture, angles=angles, dorsum_poses=dorsum_poses, dorsum_labels=dorsum_labels,
                         marker_labels=marker_labels, sensors=sensors, options=options, seed=seed)


def _finger_truth(finger: Finger) -> dict:
    return {"dh": {"values": (finger.lengths * 1e3).tolist(), "meas_unit": "mm"},
            "base": {"values": np.column_stack([finger.base[:, :3], np.r_[finger.base[:3, 3] * 1e3, 1.0]]).tolist(),
                     "tr_meas_unit": "mm", "rpy_deg": np.degrees(xyz_from_matrix(finger.base[:3, :3])).tolist()},
            "markers": {"values": (finger.markers * 1e3).tolist(), "meas_unit": "mm"}}


def truth_dict(sim: SimulatedHand) -> dict:
    """The simulated truth as written to ``truth.json`` (mm, deg, V)."""
    doc = {"format": 1, "schema": TRUTH_SCHEMA, "hand": sim.hand.name, "seed": sim.seed, "dorsum_mm": (sim.hand.dorsum * 1e3).tolist(),
           "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(sim.options).items()
                       if k != "sensor_overrides"},
           "fingers": {}}
    for finger in sim.hand.fingers:
        entry = _finger_truth(finger)
        entry["angles"] = {"values": np.round(np.degrees(sim.angles[finger.name]), 6).tolist(), "meas_unit": "deg"}
        if sim.sensors[finger.name]:
            entry["sensors"] = [{"channel": s.channel, "kind": s.kind, "v0": s.v0, "span_v": s.span,
                                 "angle_max_deg": math.degrees(s.angle_max),
                                 "coefficients_rad": list(s.coefficients)} for s in sim.sensors[finger.name]]
        doc["fingers"][finger.name] = entry
    return doc


def write_hand_session(sim: SimulatedHand, directory, *, comment: str = "") -> Path:
    """Write ``hand.toml``, ``flexion.c3d`` and ``truth.json`` into ``directory`` (atomically)."""
    directory = Path(directory)
    fingers = {f.name: (sim.marker_labels[f.name], tuple(s.channel for s in sim.sensors[f.name]) if sim.sensors[f.name] else None)
               for f in sim.hand.fingers}
    with atomic_directory(directory) as staging:
        write_c3d(sim.capture, staging / "flexion.c3d")
        (staging / "hand.toml").write_text(hand_session_toml_text(capture="flexion.c3d", dorsum=sim.dorsum_labels,
                                                                  fingers=fingers, comment=comment), encoding="utf-8")
        (staging / "truth.json").write_text(json.dumps(truth_dict(sim), indent=1) + "\n", encoding="utf-8")
    return directory / "hand.toml"


def session_of(sim: SimulatedHand, directory=".") -> HandSession:
    """The :class:`HandSession` that :func:`write_hand_session` would write (for in-memory runs)."""
    directory = Path(directory)
    fingers = tuple(FingerSpec(name=f.name, markers=sim.marker_labels[f.name],
                               sensors=tuple(s.channel for s in sim.sensors[f.name]) if sim.sensors[f.name] else (None,) * 3)
                    for f in sim.hand.fingers)
    return HandSession(path=directory / "hand.toml", capture=directory / "flexion.c3d", dorsum=sim.dorsum_labels,
                       fingers=fingers)
