"""Simulated manipulation trials of a simulated glove user, with their truth (the seed's section 3.2 cases).

The person is the one of a ``calibrate simulate hand`` session (its ``truth.json``: the hand,
the glove sensors' characteristics; its ``hand.toml``: the marker labels and glove channels),
now reaching for, grasping, holding, adjusting and releasing objects: unlike the calibration's
repeated flexion, the fingers move together towards grasp postures that differ per object (a
power grasp closes every joint, a pinch mostly the thumb and index, a lateral grasp flexes the
proximal joints only), spread (abduction) while the hand opens, make small in-hand adjustments
while holding, and the wrist reaches and turns (pronation/supination up to about 35 deg).
Transitions are minimum-jerk. The seed's three occlusion cases (section 3.2.2, simulation results):

- ``none``: every marker seen;
- ``m1m3``: m1 and m3 of every finger gone for 250 ms in every second;
- ``all``: every finger marker gone for 1.5 s in every 4 s, while the dorsum and the glove stay.

Marker noise is Gaussian in the capture frame; the glove sensors are the session's, with its
hysteresis band and the noise variances of eq. 3.48 (times ``sensor_noise``), sampled at the
frame times.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SessionError
from ..hand.model import Finger, HandModel
from ..observe.track_model import GloveCurve, TrackFinger, TrackModel
from ..io.c3d import write_c3d
from ..io.capture import AnalogChannel, Capture
from ..io.files import atomic_directory
from ..io.session import load_hand_session
from ..kinematics.geometry import rotation_about, transform
from .hand import SENSOR_VARIANCE, SensorTruth

TRUTH_SCHEMA = "urn:calibrate:schema:trial-truth:1"  #: the "schema" of truth.json (calibrate/schemas/)
OCCLUSIONS = ("none", "m1m3", "all")
#: grasp postures: share of each joint's range for (theta2, theta3, theta4), thumb and long fingers
GRASPS = {
    "power": {"thumb": (0.6, 0.7, 0.5), "other": (0.75, 0.85, 0.7)},
    "pinch": {"thumb": (0.7, 0.6, 0.6), "index": (0.6, 0.7, 0.5), "other": (0.25, 0.3, 0.2)},
    "lateral": {"thumb": (0.3, 0.4, 0.3), "other": (0.7, 0.35, 0.2)},
    "cylinder": {"thumb": (0.5, 0.5, 0.4), "other": (0.55, 0.6, 0.45)},
}


@dataclass(frozen=True)
class TrialOptions:
    """Options of :func:`simulate_trial` (SI units)."""

    duration: float = 12.0
    rate: float = 60.0
    occlusion: str = "none"
    noise: float | None = None            #: marker noise per coordinate, m (None: the session's)
    sensor_noise: float = 1.0             #: multiplies the eq. 3.48 standard deviations
    abduction: float = math.radians(10.0)  #: largest spread when the hand opens, rad
    wrist_motion: bool = True


@dataclass(frozen=True, eq=False)
class HandTruth:
    """A simulated glove user: the hand, the labels and channels, the glove's characteristics."""

    hand: HandModel
    dorsum_labels: tuple
    marker_labels: dict        #: finger -> (m1, m2, m3)
    sensors: dict              #: finger -> tuple of 3 SensorTruth or None
    flexion: dict              #: finger -> largest flexion of joints 2-4 in the calibration session, rad
    noise: float               #: the session's marker noise, m
    source: str = ""
    hysteresis: float = 0.0    #: the glove's hysteresis band, rad (the sensors read the angle -+ half of it
    #: flexing / extending, as in :func:`calibrate.simulate.hand.simulate_hand`)


@dataclass(frozen=True, eq=False)
class SimulatedTrial:
    """A simulated trial and its truth."""

    truth: HandTruth
    capture: Capture
    angles: dict               #: finger -> (F, 4) true angles, rad
    dorsum_poses: np.ndarray   #: (F, 4, 4)
    occluded: dict             #: finger -> (F, 3) True where the marker is hidden
    grasps: tuple              #: (start time s, grasp name) per grasp
    options: TrialOptions
    seed: int | None = None


def _minimum_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


def _schedule(duration: float, rng: np.random.Generator) -> list[tuple]:
    """Grasp cycles: (start, close time, hold, open time, rest, grasp) until ``duration``."""
    cycles, t = [], 0.4
    names = list(GRASPS)
    while t < duration:
        close, hold = rng.uniform(0.35, 0.7), rng.uniform(0.4, 1.2)
        release, rest = rng.uniform(0.3, 0.6), rng.uniform(0.2, 0.6)
        cycles.append((t, close, hold, release, rest, names[int(rng.integers(len(names)))]))
        t += close + hold + release + rest
    return cycles


#: the direction of each finger's spread when the hand opens (abduction sign), others at random
SPREAD = {"thumb": 1.0, "index": 1.0, "medium": 0.2, "ring": -1.0, "little": -1.0}


def _finger_angles(name: str, flexion: np.ndarray, t: np.ndarray, cycles, rng, options: TrialOptions) -> np.ndarray:
    """(F, 4): opening with spread, grasp closure per object, in-hand adjustments while holding."""
    open_posture = 0.03 * flexion                        # a relaxed open hand is slightly flexed
    flex = np.repeat(open_posture[None], len(t), axis=0)
    grasped = np.zeros(len(t))
    spread = options.abduction * rng.uniform(0.5, 1.0) * SPREAD.get(name, float(rng.choice([-1.0, 1.0])))
    for start, close, hold, release, rest, grasp in cycles:
        lag = rng.uniform(0.0, 0.08)
        share = np.array(GRASPS[grasp].get(name, GRASPS[grasp]["other"])) * rng.uniform(0.85, 1.1, 3)
        target = np.clip(share, 0.0, 1.0) * flexion
        level = _minimum_jerk((t - start - lag) / close) - _minimum_jerk((t - start - close - hold - lag) / release)
        holding = (t > start + close + lag) & (t < start + close + hold + lag)
        adjust = np.where(holding, 0.06 * np.sin(2 * np.pi * rng.uniform(1.0, 2.5) * (t - start - close - lag)), 0.0)
        flex += (target - open_posture) * (level * (1 + adjust))[:, None]
        grasped += level
    q = np.zeros((len(t), 4))
    q[:, 1:] = flex
    q[:, 0] = spread * (1 - grasped) * (0.6 + 0.4 * np.cos(np.pi * grasped))   # spread open, together grasping
    return q


def _wrist(t: np.ndarray, cycles, rng: np.random.Generator, moving: bool) -> np.ndarray:
    """T^b_w per frame: reaches towards each object and back, turning the forearm."""
    heading = rotation_about([0.0, 0.0, 1.0], rng.uniform(-np.pi, np.pi))
    rest = transform(rotation_about([1.0, 0.0, 0.0], math.pi) @ heading, [0.4, 0.3, 1.0])
    poses = np.repeat(rest[None], len(t), axis=0)
    if not moving:
        return poses
    shift = np.zeros((len(t), 3))
    turn = np.zeros(len(t))
    for start, close, hold, release, rest_time, _ in cycles:
        reach = rng.normal(0.0, 0.08, 3) * np.array([1.0, 1.0, 0.4])
        roll = rng.uniform(-0.6, 0.6)
        back = _minimum_jerk((t - start - close - hold) / (release + rest_time))
        go = _minimum_jerk((t - start + 0.35) / 0.45) - back
        shift += go[:, None] * reach
        turn += go * roll
    axis = rest[:3, :3] @ np.array([1.0, 0.0, 0.0])     # the forearm's long axis, about x of w
    poses[:, :3, :3] = rotation_about(axis, turn) @ rest[:3, :3]
    poses[:, :3, 3] = rest[:3, 3] + shift
    return poses


def occlusion_mask(t: np.ndarray, case: str) -> np.ndarray:
    """(F, 3): which of m1, m2, m3 (of every finger) the case hides at times ``t`` (s)."""
    if case not in OCCLUSIONS:
        raise ValueError(f"unknown occlusion case '{case}'; expected one of {', '.join(OCCLUSIONS)}")
    hidden = np.zeros((len(t), 3), dtype=bool)
    if case == "m1m3":
        gone = (t % 1.0 >= 0.5) & (t % 1.0 < 0.75)
        hidden[:, 0] = hidden[:, 2] = gone
    elif case == "all":
        hidden[:] = ((t % 4.0 >= 2.0) & (t % 4.0 < 3.5))[:, None]
    return hidden


def simulate_trial(truth: HandTruth, rng: np.random.Generator, options: TrialOptions = TrialOptions(), *,
                   seed: int | None = None) -> SimulatedTrial:
    """Simulate one manipulation trial of ``truth``'s person."""
    n = int(round(options.duration * options.rate))
    t = np.arange(n) / options.rate
    cycles = _schedule(options.duration, rng)
    poses = _wrist(t, cycles, rng, options.wrist_motion)
    noise = truth.noise if options.noise is None else options.noise
    labels = list(truth.dorsum_labels)
    positions = [poses[:, :3, :3] @ truth.hand.dorsum[k] + poses[:, :3, 3] for k in range(3)]
    hidden = occlusion_mask(t, options.occlusion)
    angles, analogs, occluded = {}, [], {}
    for finger in truth.hand.fingers:
        q = _finger_angles(finger.name, truth.flexion[finger.name], t, cycles, rng, options)
        angles[finger.name] = q
        for point in finger.marker_positions(q).transpose(1, 0, 2):
            positions.append(np.einsum("fij,fj->fi", poses[:, :3, :3], point) + poses[:, :3, 3])
        labels += list(truth.marker_labels[finger.name])
        occluded[finger.name] = hidden.copy()
        for j, sensor in enumerate(truth.sensors[finger.name] or ()):
            sigma = options.sensor_noise * math.sqrt(SENSOR_VARIANCE[j])
            lag = 0.5 * truth.hysteresis * np.sign(np.gradient(q[:, j + 1])) if truth.hysteresis else 0.0
            volts = sensor.voltage(q[:, j + 1] - lag) + rng.normal(0.0, sigma, n) * (sigma > 0)
            analogs.append(AnalogChannel(name=sensor.channel, unit="V", rate=options.rate, samples=volts))
    observed = np.stack(positions, axis=1)
    observed = observed + rng.normal(0.0, noise, observed.shape) * (noise > 0)
    for f in range(len(truth.hand.fingers)):
        for m in range(3):
            observed[hidden[:, m], 3 + 3 * f + m] = np.nan
    capture = Capture(labels=tuple(labels), positions=observed, rate=options.rate, analogs=tuple(analogs))
    return SimulatedTrial(truth=truth, capture=capture, angles=angles, dorsum_poses=poses, occluded=occluded,
                          grasps=tuple((c[0], c[5]) for c in cycles), options=options, seed=seed)


# ---------------------------------------------------------------------------------------------
# the person: from a simulated session, in memory or on disk


def hand_truth_of(sim) -> HandTruth:
    """The person of a :class:`~calibrate.simulate.hand.SimulatedHand` (in memory)."""
    flexion = {name: np.max(q[:, 1:], axis=0) for name, q in sim.angles.items()}
    return HandTruth(hand=sim.hand, dorsum_labels=tuple(sim.dorsum_labels), marker_labels=dict(sim.marker_labels),
                     sensors=dict(sim.sensors), flexion=flexion, noise=sim.options.noise,
                     hysteresis=float(getattr(sim.options, "hysteresis", 0.0)))


def load_hand_truth(path) -> HandTruth:
    """The person of a ``calibrate simulate hand`` session folder (its ``hand.toml`` and ``truth.json``)."""
    folder = Path(path)
    if folder.is_file():
        folder = folder.parent
    session = load_hand_session(folder)
    truth_path = folder / "truth.json"
    try:
        doc = json.loads(truth_path.read_text(encoding="utf-8"))
        fingers, flexion, sensors = [], {}, {}
        for spec in session.fingers:
            entry = doc["fingers"][spec.name]
            base = np.array(entry["base"]["values"], dtype=float)
            base[:3, 3] *= 1e-3
            fingers.append(Finger(name=spec.name, base=base, lengths=np.array(entry["dh"]["values"]) * 1e-3,
                                  markers=np.array(entry["markers"]["values"]) * 1e-3, labels=spec.markers))
            flexion[spec.name] = np.radians(np.max(np.array(entry["angles"]["values"], dtype=float)[:, 1:], axis=0))
            sensors[spec.name] = tuple(SensorTruth(channel=s["channel"], kind=s["kind"], v0=s["v0"], span=s["span_v"],
                                                   angle_max=math.radians(s["angle_max_deg"]),
                                                   coefficients=tuple(s["coefficients_rad"]))
                                       for s in entry["sensors"]) if entry.get("sensors") else None
        hand = HandModel(name=str(doc.get("hand", "hand")), dorsum=np.array(doc["dorsum_mm"], dtype=float) * 1e-3,
                         fingers=tuple(fingers), flexion=flexion)
        noise = float(doc["options"]["noise"])
        hysteresis = float(doc["options"].get("hysteresis", 0.0))
    except FileNotFoundError:
        raise SessionError(f"{truth_path}: no such file; HAND_TRUTH is the folder of `calibrate simulate hand` "
                           "(hand.toml and truth.json)") from None
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise SessionError(f"{truth_path}: not the truth of a simulated hand session ({exc!r})") from None
    return HandTruth(hand=hand, dorsum_labels=session.dorsum, sensors=sensors, flexion=flexion, noise=noise,
                     marker_labels={s.name: s.markers for s in session.fingers}, source=str(folder),
                     hysteresis=hysteresis)


def true_track_model(truth: HandTruth, *, degree: int = 9) -> TrackModel:
    """The model a perfect calibration would give: the true hand and, per sensor, its true
    voltage -> angle curve (exact for the polynomial characteristic; otherwise a least-squares
    polynomial of ``degree`` on 400 points of the range, off by micro-radians)."""
    fingers = []
    for finger in truth.hand.fingers:
        curves = []
        for j, sensor in enumerate(truth.sensors[finger.name] or (None, None, None)):
            if sensor is None:
                curves.append(None)
                continue
            lo, hi = sorted(float(v) for v in sensor.voltage(np.array([-0.1, 1.1]) * sensor.angle_max))
            if sensor.kind == "polynomial":
                centre, half, coefficients = 0.0, 1.0, np.array(sensor.coefficients)
            else:
                centre, half = (lo + hi) / 2, (hi - lo) / 2
                v = np.linspace(lo, hi, 400)
                coefficients = np.polynomial.polynomial.polyfit((v - centre) / half, sensor.angle(v), degree)
            curves.append(GloveCurve(channel=sensor.channel, joint=j + 2, centre=centre, half=half,
                                     coefficients=coefficients, voltage_range=(lo, hi),
                                     voltage_noise=math.sqrt(SENSOR_VARIANCE[j]), hysteresis=truth.hysteresis))
        fingers.append(TrackFinger(finger=Finger(name=finger.name, base=finger.base, lengths=finger.lengths,
                                                 markers=finger.markers, labels=truth.marker_labels[finger.name]),
                                   sensors=tuple(curves)))
    return TrackModel(fingers=tuple(fingers), dorsum_labels=truth.dorsum_labels, dorsum_shape=truth.hand.dorsum,
                      marker_noise=truth.noise, source="truth")


# ---------------------------------------------------------------------------------------------
# writing


def truth_angles_csv(sim: SimulatedTrial) -> str:
    """The true angles in the layout of ``angles.csv`` (time in s, angles in deg; no std columns)."""
    names = [f.name for f in sim.truth.hand.fingers]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["time"] + [f"{name}_theta{k}" for name in names for k in range(1, 5)])
    times = sim.capture.times
    columns = np.column_stack([times] + [np.degrees(sim.angles[name]) for name in names])
    for row in columns:
        writer.writerow([f"{row[0]:.6f}"] + [f"{v:.6f}" for v in row[1:]])
    return buffer.getvalue()


def trial_truth_dict(sim: SimulatedTrial) -> dict:
    hidden = occlusion_mask(sim.capture.times, sim.options.occlusion)
    return {"format": 1, "schema": TRUTH_SCHEMA, "person": sim.truth.source, "seed": sim.seed,
            "options": {k: v for k, v in vars(sim.options).items()},
            "time": {"values": np.round(sim.capture.times, 6).tolist(), "meas_unit": "s"},
            "grasps": [{"start_s": round(t, 4), "grasp": g} for t, g in sim.grasps],
            "occluded": {"m1": hidden[:, 0].astype(int).tolist(), "m2": hidden[:, 1].astype(int).tolist(),
                         "m3": hidden[:, 2].astype(int).tolist(),
                         "note": "1 where the marker of every finger is hidden"},
            "dorsum_poses": {"values": np.round(np.concatenate([sim.dorsum_poses[:, :3, :3].reshape(-1, 9),
                                                                sim.dorsum_poses[:, :3, 3] * 1e3], axis=1), 6).tolist(),
                             "note": "per frame R (row-major, 9) then the origin in mm"},
            "fingers": {name: {"angles": {"values": np.round(np.degrees(q), 6).tolist(), "meas_unit": "deg"}}
                        for name, q in sim.angles.items()}}


def write_trial(sim: SimulatedTrial, directory) -> Path:
    """Write ``trial.c3d``, ``truth.json`` and ``truth_angles.csv`` into ``directory`` (atomically)."""
    directory = Path(directory)
    with atomic_directory(directory) as staging:
        write_c3d(sim.capture, staging / "trial.c3d")
        (staging / "truth.json").write_text(json.dumps(trial_truth_dict(sim), indent=1) + "\n", encoding="utf-8")
        (staging / "truth_angles.csv").write_text(truth_angles_csv(sim), encoding="utf-8")
    return directory / "trial.c3d"
