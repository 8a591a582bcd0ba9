"""Synthetic calibration sessions with known truth.

From a nominal chain, :func:`simulate_arm` makes a "true" robot by perturbing every parameter of
the nominal DH/Hayati table that a calibration identifies (:func:`true_rows`: the true table is
known by construction, in the nominal's gauge, so a calibration can be compared with it row by
row without the code under test), places its base in the capture frame, attaches markers to the
links, sweeps one joint at a time from a common home configuration with a smooth velocity
profile (optionally resting at both ends of each sweep: ``dwell``), and records the markers as a
motion-capture system would: Gaussian noise, dropouts, occlusion bursts, optionally a constant offset
of the capture frame. It also makes the faults of
real cells on request: spikes, label swaps, a joint sitting off home during another joint's
sweep, a marker knocked between sweeps. Everything is drawn from the ``numpy.random.Generator``
passed in, so a seed remakes a session exactly.

The result stays in memory (exact float64 positions, for noise-free tests to 1e-9);
:func:`write_arm_session` writes it as a session directory plus ``truth.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..io.c3d import write_c3d
from ..io.capture import AnalogChannel, Capture
from ..io.files import atomic_directory
from ..io.session import session_toml_text
from ..kinematics.chain import REVOLUTE, DHRow, Joint, SerialChain, chain_from_dh
from ..kinematics.dh import ParallelThresholds, dh_chain_rows, parameter_status
from ..kinematics.geometry import orthonormal_basis, rotation_about, transform
from ..kinematics.truth import ARM_TRUTH_SCHEMA as TRUTH_SCHEMA  # the "schema" of truth.json, which load_truth reads

TRUTH_FORMAT = 1
#: a simulated compliance deflecting a joint beyond this is refused (a unit mistake, not a joint's give), rad
MAX_DEFLECTION = math.radians(5.0)


class OptionError(ValueError):
    """An option the simulator cannot simulate (a count that is not the robot's joints, a robot without masses,
    dwells that leave no motion); ``option`` names it: ``"compliance"``, ``"backlash"`` or ``"dwell"``."""

    def __init__(self, option: str, message: str):
        super().__init__(message)
        self.option = option


#: the capture of a simulated session's static poses
POSES_FILE = "poses.c3d"


@dataclass(frozen=True)
class ArmSimulationOptions:
    """What :func:`simulate_arm` varies. Lengths in m, angles in rad, rates in Hz."""

    frames: int = 500                  #: frames per sweep
    rate: float = 100.0
    #: seconds the arm rests at home before each sweep and at its end after it, within ``frames`` (an operator's
    #: pause at both ends; 0: the cosine profile starts and ends on a single frame)
    dwell: float = 0.0
    markers_per_link: int = 2
    last_link_markers: int | None = None  #: markers on the last link besides TCP (default markers_per_link)
    tcp_marker: bool = True            #: a marker named TCP at the tool point
    noise: float = 0.5e-3              #: marker noise, standard deviation per coordinate
    noise_correlation: float = 0.0     #: AR(1) coefficient of the noise from frame to frame (0: white)
    placement_translation: float = 2e-3  #: standard deviation of each placement translation error
    placement_rotation: float = math.radians(0.5)  #: standard deviation of each placement rotation error
    max_sweep: float = math.radians(170.0)  #: largest revolute sweep from home
    dropout: float = 0.0               #: probability that a sample is missing
    occlusion_bursts: int = 0          #: occlusion bursts per marker per sweep
    occlusion_length: int = 20         #: mean burst length in frames
    frame_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: constant offset of the capture frame
    validation_poses: int = 0
    readings: bool = False             #: carry per-frame readings as analog channels q1..qn
    marker_radius: tuple[float, float] = (0.04, 0.15)  #: distance of link markers from their joint axis
    spikes: float = 0.0                #: share of samples replaced by a spike (a reflection taken for the marker)
    spike_size: tuple[float, float] = (0.02, 0.08)  #: spike distance from the true position, m
    swaps: int = 0                     #: label swaps per sweep: a moving marker and another one exchange labels
    swap_length: int = 60              #: frames a label swap lasts
    off_home: tuple = ()               #: (sweep joint, joint, offset): joint sits off home during that sweep (0-based, SI)
    knocks: tuple = ()                 #: (label, first sweep, displacement (3,)): marker moved on its link from that sweep on
    #: per joint compliance c_j, rad/(N m) (or m/N): every joint deflects by c_j times its gravity torque, the torques
    #: from the nominal model's masses (:func:`calibrate.kinematics.gravity.chain_masses`); () for a rigid arm
    compliance: tuple = ()
    #: (kg, (x, y, z) m in the tool frame): a payload the arm carries, adding to the gravity torques; written
    #: to session.toml as [payload] (needs compliance to matter)
    payload: tuple = ()
    #: per joint backlash b_j, rad: the joint sits b_j / 2 to the side its gravity torque pushes (needs masses;
    #: negative: to the other side, a step against the load)
    backlash: tuple = ()
    #: (label, link, (x, y, z) m in the link's DH frame): markers placed as given instead of at random (a plan's)
    markers: tuple = ()
    #: frames of each joint's sweep, one per joint, instead of ``frames`` for all (a plan's)
    sweep_frames: tuple = ()
    #: the reading each joint's sweep starts from, one per joint, SI, instead of home's (a plan's; the other joints
    #: stay at home)
    sweep_starts: tuple = ()


@dataclass(frozen=True, eq=False)
class SimulatedArm:
    """A simulated session held in memory, with its truth."""

    robot: str
    nominal: SerialChain
    true_chain: SerialChain
    base: np.ndarray                   #: (4, 4) chain root frame in the capture frame
    home: np.ndarray                   #: (n,) readings, SI
    sweep_ends: np.ndarray             #: (n,) readings at the last frame of each sweep, SI
    marker_links: dict[str, int]       #: label -> link index (1..n)
    marker_points: dict[str, np.ndarray]  #: label -> position in its link frame, m
    captures: dict[str, Capture]       #: file name -> capture
    validation_poses: np.ndarray | None
    options: ArmSimulationOptions
    seed: int | None = None
    faults: tuple = ()                 #: what went wrong on purpose: dicts with kind, sweep (1-based), markers, frames
    masses: object = None              #: the nominal's LinkMasses the compliance acts through (None: rigid)
    #: readings (P, n) SI of the static poses captured in :data:`POSES_FILE` (a plan's ``[[poses]]``; None: none)
    static_poses: np.ndarray | None = None

    def deflected(self, q) -> np.ndarray:
        """The joint values the arm really takes at readings ``q`` (m, n): q plus each joint's gravity deflection."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.masses is None:
            return q
        from ..kinematics.gravity import gravity_torques, load_side

        torques = gravity_torques(self.nominal, self.masses, q)
        n = q.shape[1]
        c = np.asarray(self.options.compliance or (0.0,) * n, dtype=float)
        b = np.asarray(self.options.backlash or (0.0,) * n, dtype=float)
        return q + c * torques + b * load_side(torques) / 2.0

    def sweep_file(self, joint: int) -> str:
        return f"joint{joint + 1}.c3d"

    def sweep_readings(self, joint: int) -> np.ndarray:
        """The readings (frames, n), SI, of the sweep of ``joint`` (0-based) as the simulator moved the arm: every
        joint at home but ``joint``, which follows :func:`sweep_profile` from home to its sweep end (an off-home
        fault of the options is not applied here)."""
        options = self.options
        if options.sweep_frames:
            options = replace(options, frames=int(options.sweep_frames[joint]))
        profile = sweep_profile(options)
        q = np.tile(self.home, (profile.size, 1))
        start = float(options.sweep_starts[joint]) if options.sweep_starts else self.home[joint]
        q[:, joint] = start + (self.sweep_ends[joint] - start) * profile
        return q

    def true_marker_positions(self, q, points: dict | None = None) -> dict[str, np.ndarray]:
        """Noise-free marker positions in the capture frame for readings ``q`` (m, n): label -> (m, 3).

        ``points`` replaces the markers' positions on their links (label -> (3,)) where given."""
        poses = self.base @ self.true_chain.link_poses(self.deflected(q))
        points = {**self.marker_points, **(points or {})}
        return {label: poses[:, link, :3, :3] @ points[label] + poses[:, link, :3, 3]
                for label, link in self.marker_links.items()}


def _perturb(pose: np.ndarray, rng: np.random.Generator, translation: float, rotation: float) -> np.ndarray:
    axis = rng.normal(size=3)
    delta = transform(rotation_about(axis, rng.normal(0.0, rotation)), rng.normal(0.0, translation, size=3))
    return pose @ delta


def perturbed_chain(nominal: SerialChain, rng: np.random.Generator, translation: float, rotation: float) -> SerialChain:
    """The nominal chain with every joint origin and the tool moved by a small random rigid motion."""
    joints = tuple(Joint(name=j.name, kind=j.kind, origin=_perturb(j.origin, rng, translation, rotation),
                         axis=j.axis.copy(), limits=j.limits) for j in nominal.joints)
    tool = _perturb(nominal.tool, rng, translation, rotation)
    return SerialChain(name=f"{nominal.name} (true)", joints=joints, tool=tool, home=nominal.home,
                       source=nominal.source, root_link=nominal.root_link, tip_link=nominal.tip_link)


def true_rows(nominal: SerialChain, home: np.ndarray, rng: np.random.Generator, translation: float,
              rotation: float) -> tuple[tuple[DHRow, ...], np.ndarray]:
    """A true robot as a DH/Hayati table: the nominal's with every identified parameter perturbed.

    The nominal table is the one a calibration uses as its gauge (:func:`dh_chain_rows` at home);
    ``a`` and ``d`` get Gaussian errors of ``translation`` (m), ``alpha``, ``theta`` and ``beta``
    of ``rotation`` (rad), wherever :func:`parameter_status` says the data determine them. Rows
    between parallel nominal axes become Hayati rows (their ``alpha`` and ``beta`` perturbed,
    ``d`` = 0 by the convention). The gauge (frame 0's ``d1`` and ``theta1``, the last row) stays
    the nominal's; the base and the tool point carry that freedom. Returns the rows and the true
    tool point in the last DH frame (the nominal's moved by ``translation`` per coordinate).
    """
    rows, tool_point = dh_chain_rows(nominal, home)
    _, directions = chain_from_dh(rows, tool_point=tool_point).axis_lines(home)
    status = parameter_status(rows, directions, ParallelThresholds())
    out = []
    for j, row in enumerate(rows):
        changes = {}
        for key in ("a", "alpha", "d", "theta", "beta"):
            if status[j][key] == "identified":
                scale = translation if key in ("a", "d") else rotation
                changes[key] = getattr(row, key) + rng.normal(0.0, scale)
        if status[j]["beta"] == "identified":
            changes["convention"] = "Hayati"
        out.append(replace(row, **changes))
    return tuple(out), np.asarray(tool_point, dtype=float) + rng.normal(0.0, translation, size=3)


def default_home(chain: SerialChain) -> np.ndarray:
    """The model's home, else the middle of each joint range (clipped to +-90 deg)."""
    if chain.home is not None:
        return chain.home.copy()
    middle = chain.limits.mean(axis=1)
    return np.where([j.kind == REVOLUTE for j in chain.joints], np.clip(middle, -math.pi / 2, math.pi / 2), middle)


def default_sweep_ends(chain: SerialChain, home: np.ndarray, max_sweep: float) -> np.ndarray:
    """Each joint swept towards its farther limit, revolute sweeps capped at ``max_sweep``."""
    ends = np.empty(chain.n_joints)
    for i, joint in enumerate(chain.joints):
        lower, upper = joint.limits
        target = upper if upper - home[i] >= home[i] - lower else lower
        if joint.kind == REVOLUTE:
            target = home[i] + np.clip(target - home[i], -max_sweep, max_sweep)
        ends[i] = target
    return ends


def _place_markers(chain: SerialChain, home: np.ndarray, options: ArmSimulationOptions,
                   rng: np.random.Generator) -> tuple[dict[str, int], dict[str, np.ndarray]]:
    """Markers on every link, away from the link's own axis and from every earlier axis at home."""
    poses = chain.link_poses(home)[0]
    points, directions = chain.axis_lines(home)
    links, local = {}, {}
    if options.markers:
        links = {label: int(link) for label, link, _ in options.markers}
        local = {label: np.asarray(point, dtype=float) for label, _, point in options.markers}
        if options.tcp_marker:
            links["TCP"], local["TCP"] = chain.n_joints, chain.tool[:3, 3].copy()
        return links, local

    def far_from_axes(world: np.ndarray, up_to: int) -> bool:
        for k in range(up_to):
            offset = world - points[k]
            if np.linalg.norm(offset - offset @ directions[k] * directions[k]) < 0.03:
                return False
        return True

    for i, joint in enumerate(chain.joints):
        link = i + 1
        joint_frame = poses[i] @ joint.origin
        u, v = orthonormal_basis(joint.axis)
        count = options.markers_per_link
        if link == chain.n_joints and options.last_link_markers is not None:
            count = options.last_link_markers
        for m in range(count):
            for _ in range(1000):
                radius = rng.uniform(*options.marker_radius)
                azimuth = rng.uniform(0.0, 2 * math.pi)
                height = rng.uniform(-0.03, 0.10)
                in_joint = radius * (math.cos(azimuth) * u + math.sin(azimuth) * v) + height * joint.axis
                if joint.kind != REVOLUTE:
                    in_joint = in_joint + 0.02 * joint.axis
                world = joint_frame[:3, :3] @ in_joint + joint_frame[:3, 3]
                if far_from_axes(world, link):
                    break
            label = f"L{link}_{chr(ord('A') + m)}"
            links[label] = link
            local[label] = np.linalg.solve(poses[link][:3, :3], world - poses[link][:3, 3])
    if options.tcp_marker:
        links["TCP"] = chain.n_joints
        local["TCP"] = chain.tool[:3, 3].copy()
    return links, local


def _observe(true_positions: np.ndarray, options: ArmSimulationOptions, rng: np.random.Generator) -> np.ndarray:
    """Noise, dropouts, occlusion bursts and the capture-frame offset on (n_frames, n_markers, 3)."""
    white = rng.normal(0.0, 1.0, size=true_positions.shape)
    rho = options.noise_correlation
    if rho:  # stationary AR(1) with unit variance: e_t = rho e_{t-1} + sqrt(1 - rho^2) w_t
        for t in range(1, len(white)):
            white[t] = rho * white[t - 1] + math.sqrt(1.0 - rho * rho) * white[t]
    observed = true_positions + white * options.noise
    observed = observed + np.asarray(options.frame_offset)
    n_frames, n_markers, _ = observed.shape
    if options.dropout > 0:
        observed[rng.random((n_frames, n_markers)) < options.dropout] = np.nan
    for m in range(n_markers):
        for _ in range(options.occlusion_bursts):
            length = max(1, int(rng.exponential(options.occlusion_length)))
            start = int(rng.integers(0, max(1, n_frames - length)))
            observed[start:start + length, m] = np.nan
    return observed


def smooth_profile(frames: int) -> np.ndarray:
    """Progress 0..1 over ``frames`` samples with zero velocity at both ends (cosine profile)."""
    t = np.linspace(0.0, 1.0, frames)
    return 0.5 - 0.5 * np.cos(math.pi * t)


#: a sweep keeps at least this many frames of motion between its two dwells
MIN_MOTION_FRAMES = 10


def dwell_frames(options: ArmSimulationOptions) -> int:
    """Frames of each of a sweep's two dwells: ``options.dwell`` seconds at ``options.rate``, rounded.

    Raises ``ValueError`` (naming the option) when dwells leave fewer than ``MIN_MOTION_FRAMES`` of motion (without
    a dwell any count of frames is the cosine profile's)."""
    if not (math.isfinite(options.dwell) and options.dwell >= 0.0):
        raise OptionError("dwell", f"dwell: expected a finite number of seconds >= 0, found {options.dwell!r}")
    count = int(round(options.dwell * options.rate))
    if count and options.frames - 2 * count < MIN_MOTION_FRAMES:
        raise OptionError("dwell", f"dwell: {options.dwell:g} s is {count} frames at {options.rate:g} Hz at each end of a "
                         f"{options.frames}-frame sweep, leaving {options.frames - 2 * count} frames of motion; "
                         f"expected at least {MIN_MOTION_FRAMES} (a shorter dwell or more frames)")
    return count


def sweep_profile(options: ArmSimulationOptions) -> np.ndarray:
    """Progress 0..1 over a sweep's ``options.frames`` samples: at rest for :func:`dwell_frames` frames, the cosine
    profile of :func:`smooth_profile` over the rest, at rest again for as many frames."""
    count = dwell_frames(options)
    moving = smooth_profile(options.frames - 2 * count)
    return np.concatenate([np.zeros(count), moving, np.ones(count)])


def simulate_arm(nominal: SerialChain, rng: np.random.Generator, *, robot: str,
                 options: ArmSimulationOptions = ArmSimulationOptions(), home=None, sweep_ends=None,
                 base: np.ndarray | None = None, seed: int | None = None) -> SimulatedArm:
    """Simulate a one-joint-at-a-time calibration session of a perturbed copy of ``nominal``.

    Parameters
    ----------
    nominal : SerialChain
        The nominal model the session names.
    rng : numpy.random.Generator
        The only source of randomness.
    robot : str
        How ``session.toml`` names the nominal model (robots/ name, example-robot-data name, path).
    home, sweep_ends : array-like, shape (n,), optional
        Readings (SI); default :func:`default_home` and :func:`default_sweep_ends`.
    base : ndarray, shape (4, 4), optional
        Chain root frame in the capture frame; default a random pose about 1 m from the origin.
    """
    dwell_frames(options)           # a dwell that leaves no motion: refused before anything is drawn
    home = default_home(nominal) if home is None else np.asarray(home, dtype=float)
    rows, tool_point = true_rows(nominal, home, rng, options.placement_translation, options.placement_rotation)
    true_chain = chain_from_dh(rows, name=f"{nominal.name} (true)", tool_point=tool_point, home=nominal.home)
    ends = default_sweep_ends(nominal, home, options.max_sweep) if sweep_ends is None else np.asarray(sweep_ends, dtype=float)
    if base is None:
        base = transform(rotation_about([0.1, -0.2, 1.0], rng.uniform(-math.pi, math.pi)),
                         [rng.uniform(0.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(0.0, 0.5)])
    marker_links, marker_points = _place_markers(true_chain, home, options, rng)
    masses = None
    if options.compliance or options.backlash:
        from ..kinematics.gravity import chain_masses

        for what, values, unit in (("compliance", options.compliance, "rad/(N m)"), ("backlash", options.backlash, "rad")):
            if values and len(values) != nominal.n_joints:
                raise OptionError(what, f"{what}: {len(values)} values for {nominal.n_joints} joints")
            # a backlash may be negative: the joint sits against its load (a step TIAGo's wrist shows, see
            # calibrate.arm.compliance); a compliance may not (no joint stiffens against its load)
            if not all(math.isfinite(c) and (c >= 0 or what == "backlash") for c in values):
                expected = "finite values" if what == "backlash" else "finite values >= 0"
                raise OptionError(what, f"{what}: expected {expected} {unit}, found {list(values)}")
        masses = chain_masses(nominal)
        if masses is None:
            what = "compliance" if options.compliance else "backlash"
            raise OptionError(what, f"{what}: {nominal.source or nominal.name} declares no link masses")
        if options.payload:
            from ..kinematics.gravity import flange_payload

            masses = flange_payload(nominal, masses, options.payload[0], options.payload[1])
    sim = SimulatedArm(robot=robot, nominal=nominal, true_chain=true_chain, base=base, home=home, sweep_ends=ends,
                       marker_links=marker_links, marker_points=marker_points, captures={}, validation_poses=None,
                       options=options, seed=seed, masses=masses)
    labels = tuple(marker_links)
    captures: dict[str, Capture] = {}
    faults: list[dict] = []
    for i in range(nominal.n_joints):
        q = sim.sweep_readings(i)
        for sweep, joint, offset in options.off_home:
            if sweep == i:
                q[:, joint] += offset
                faults.append({"kind": "off_home", "sweep": i + 1, "joint": joint + 1, "offset": float(offset)})
        knocked = {label: marker_points[label] + np.asarray(shift, dtype=float)
                   for label, first, shift in options.knocks if i >= first}
        if i == 0:
            faults += [{"kind": "knock", "sweep": first + 1, "markers": [label], "displacement": list(map(float, shift))}
                       for label, first, shift in options.knocks]
        if masses is not None:
            bent = np.abs(sim.deflected(q) - q).max()
            if bent > MAX_DEFLECTION:
                raise OptionError("compliance", f"compliance: joints deflect by up to {math.degrees(bent):.1f} deg in the sweep of "
                                 f"joint {i + 1}, beyond {math.degrees(MAX_DEFLECTION):.0f} deg: no joint's compliance "
                                 "(values are rad/(N m), typically 1e-6 to 1e-4)")
        movers = [m for m, label in enumerate(labels) if marker_links[label] > i]
        captures[sim.sweep_file(i)] = _capture(sim, q, labels, options, rng, points=knocked, movers=movers, sweep=i,
                                               faults=faults)
    validation = None
    if options.validation_poses:
        validation = true_chain.random_configurations(options.validation_poses, rng)
        clean = replace(options, spikes=0.0, swaps=0)
        captures["validation.c3d"] = _capture(sim, validation, labels, clean, rng, readings=False)
    return SimulatedArm(**{**sim.__dict__, "captures": captures, "validation_poses": validation,
                           "faults": tuple(faults)})


def _faults(observed: np.ndarray, labels, options: ArmSimulationOptions, rng, movers, sweep: int, faults: list) -> None:
    """Spikes and label swaps on a capture's samples (in place), recorded in ``faults``."""
    T, M, _ = observed.shape
    if options.spikes > 0:
        hit = (rng.random((T, M)) < options.spikes) & np.isfinite(observed).all(axis=2)
        directions = rng.normal(size=(int(hit.sum()), 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        observed[hit] += directions * rng.uniform(*options.spike_size, size=(len(directions), 1))
        if hit.any():
            faults.append({"kind": "spikes", "sweep": sweep + 1, "count": int(hit.sum())})
    for _ in range(options.swaps if movers else 0):
        a = int(rng.choice(movers))
        b = int(rng.choice([m for m in range(M) if m != a]))
        first = int(rng.integers(0, max(1, T - options.swap_length)))
        frames = slice(first, first + options.swap_length)
        observed[frames, [a, b]] = observed[frames, [b, a]]
        faults.append({"kind": "swap", "sweep": sweep + 1, "markers": [labels[a], labels[b]],
                       "frames": [first, min(first + options.swap_length, T) - 1]})


def with_faults(sim: SimulatedArm, rng: np.random.Generator, *, dropout: float = 0.0, bursts: int = 0,
                burst_length: tuple[int, int] = (20, 60), spikes: float = 0.0, swaps: int = 0,
                swap_length: int = 60) -> SimulatedArm:
    """The same session with faults added to its sweep captures after the fact (the validation capture is kept).

    ``dropout``: share of samples missing at random; ``bursts``: occlusion bursts per marker per
    sweep, each of a length drawn uniformly from ``burst_length`` frames; ``spikes``: share of
    samples replaced by a spike of 20-80 mm; ``swaps``: label swaps per sweep of ``swap_length``
    frames between a moving marker and another. Every other sample is the original's, so the two
    sessions differ only by the faults (what the tests compare).
    """
    options = replace(sim.options, spikes=spikes, swaps=swaps, swap_length=swap_length)
    labels = tuple(sim.marker_links)
    captures, faults = dict(sim.captures), list(sim.faults)
    for i in range(sim.nominal.n_joints):
        name = sim.sweep_file(i)
        observed = captures[name].positions.copy()
        T, M, _ = observed.shape
        if dropout > 0:
            observed[rng.random((T, M)) < dropout] = np.nan
        for m in range(M):
            for _ in range(bursts):
                length = int(rng.integers(burst_length[0], burst_length[1] + 1))
                start = int(rng.integers(0, max(1, T - length)))
                observed[start:start + length, m] = np.nan
        movers = [m for m, label in enumerate(labels) if sim.marker_links[label] > i]
        _faults(observed, labels, options, rng, movers, i, faults)
        captures[name] = replace(captures[name], positions=observed)
    return replace(sim, captures=captures, faults=tuple(faults))


def _capture(sim: SimulatedArm, q: np.ndarray, labels, options: ArmSimulationOptions, rng, readings=None, points=None,
             movers=(), sweep: int = -1, faults: list | None = None) -> Capture:
    true = sim.true_marker_positions(q, points)
    observed = _observe(np.stack([true[label] for label in labels], axis=1), options, rng)
    if faults is not None:
        _faults(observed, labels, options, rng, movers, sweep, faults)
    analogs = ()
    if options.readings if readings is None else readings:
        analogs = tuple(AnalogChannel(name=f"q{k + 1}", unit="deg" if joint.kind == REVOLUTE else "m",
                                      rate=options.rate, label=f"q{k + 1}",
                                      samples=np.degrees(q[:, k]) if joint.kind == REVOLUTE else q[:, k].copy())
                        for k, joint in enumerate(sim.nominal.joints))
    return Capture(labels=labels, positions=observed, rate=options.rate, analogs=analogs)


def _readings_in_units(chain: SerialChain, q) -> list[float]:
    return [round(math.degrees(v), 12) if j.kind == REVOLUTE else float(v) for v, j in zip(q, chain.joints)]


def true_dh_table(sim: SimulatedArm):
    """The true robot's DH/Hayati table, in the nominal's gauge, as the simulator built it.

    Returns a :class:`calibrate.kinematics.dh.DHResult` (rows, base = DH frame 0 in the capture
    frame, frames at home) made from the construction alone, without extracting anything from
    lines, so a calibration of the session can be compared with it row by row. (Chains with a
    prismatic joint: the prismatic axis has no location of its own, so a calibration may place it
    elsewhere with the same motion; compare their forward kinematics instead.)
    """
    from ..kinematics.dh import DHResult, parallelism

    chain = sim.true_chain
    links = sim.base @ chain.link_poses(sim.home)[0]
    frames = np.stack([sim.base] + [links[i + 1] @ row.constant_pose() for i, row in enumerate(chain.dh)])
    _, directions = chain.axis_lines(sim.home)
    par = np.array([parallelism(directions[j], directions[j + 1]) for j in range(len(directions) - 1)])
    kinds = tuple(row.convention for row in chain.dh[:-1]) + ("reference",)
    return DHResult(rows=chain.dh, base=sim.base.copy(), frames=frames, parallelism=par, kinds=kinds)


def truth_dict(sim: SimulatedArm) -> dict:
    """The truth of a simulated session, SI units (what ``truth.json`` holds)."""
    points, directions = sim.true_chain.axis_lines(sim.home)
    rotation, origin = sim.base[:3, :3], sim.base[:3, 3]
    table = true_dh_table(sim)
    tool_point = sim.true_chain.dh_tool
    starts = {"sweep_starts": [float(v) for v in sim.options.sweep_starts]} if sim.options.sweep_starts else {}
    return {
        "format": TRUTH_FORMAT,
        "schema": TRUTH_SCHEMA,
        "robot": sim.robot,
        "seed": sim.seed,
        "units": {"length": "m", "angle": "rad"},
        "base": sim.base.tolist(),
        "tool": sim.true_chain.tool.tolist(),
        "home": sim.home.tolist(),
        "sweep_ends": sim.sweep_ends.tolist(),
        "joints": [{"name": j.name, "type": j.kind, "origin": j.origin.tolist(), "axis": j.axis.tolist(),
                    "limits": list(j.limits)} for j in sim.true_chain.joints],
        "axes_at_home": [{"joint": j.name, "point": (rotation @ p + origin).tolist(), "direction": (rotation @ d).tolist()}
                         for j, p, d in zip(sim.true_chain.joints, points, directions)],
        "markers": {label: {"link": sim.marker_links[label], "position": sim.marker_points[label].tolist()}
                    for label in sim.marker_links},
        "dh": {"base": table.base.tolist(), "tool_point": tool_point.tolist(),
               "gauge": "frame 0 and the last row follow the nominal model, as in calibrate arm",
               "joints": [{"name": r.name, "type": r.kind, "convention": r.convention, "a": r.a, "alpha": r.alpha,
                           "d": r.d, "theta": r.theta, "beta": r.beta} for r in table.rows]},
        "noise": sim.options.noise,
        "frame_offset": list(sim.options.frame_offset),
        "faults": list(sim.faults),
        # joint deflection = c * gravity torque of the nominal's masses at the readings (empty: a rigid arm)
        "compliance_rad_per_Nm": [float(c) for c in sim.options.compliance],
        "backlash_rad": [float(b) for b in sim.options.backlash],
        "payload": None if not sim.options.payload else {"mass_kg": float(sim.options.payload[0]),
                                                         "centre_m": [float(v) for v in sim.options.payload[1]]},
    } | starts


def static_poses_tables(sim: SimulatedArm) -> list[dict]:
    """The ``[[poses]]`` table of ``sim``'s static poses (none without): the capture, the readings in the session's
    units, which link each marker is on."""
    if sim.static_poses is None:
        return []
    by_link: dict[int, list[str]] = {}
    for label, link in sim.marker_links.items():
        by_link.setdefault(link, []).append(label)
    return [{"capture": POSES_FILE, "readings": [_readings_in_units(sim.nominal, q) for q in sim.static_poses],
             "markers": {f"link{k}": sorted(v) for k, v in sorted(by_link.items())}}]


def with_static_poses(sim: SimulatedArm, q: np.ndarray, rng: np.random.Generator) -> SimulatedArm:
    """``sim`` with static poses at readings ``q`` (P, n) SI captured in :data:`POSES_FILE` (every marker, the
    session's noise; :func:`simulate_poses`)."""
    capture, _ = simulate_poses(sim, len(q), rng, configurations=np.asarray(q, dtype=float))
    return replace(sim, captures={**sim.captures, POSES_FILE: capture}, static_poses=np.array(q, dtype=float))


def write_arm_session(sim: SimulatedArm, directory, *, comment: str = "") -> Path:
    """Write ``session.toml``, the C3D files and ``truth.json`` into ``directory`` (atomically)."""
    directory = Path(directory)
    chain = sim.nominal
    sweeps = [(i + 1, sim.sweep_file(i), _readings_in_units(chain, sim.sweep_ends)[i]) for i in range(chain.n_joints)]
    if sim.options.sweep_starts:
        starts = _readings_in_units(chain, sim.options.sweep_starts)
        sweeps = [{"joint": j, "capture": name, "start": start, "end": end} for (j, name, end), start in zip(sweeps, starts)]
    validation = None
    if sim.validation_poses is not None:
        validation = ("validation.c3d", [_readings_in_units(chain, pose) for pose in sim.validation_poses])
    # the simulator sweeps physical joint values one at a time; for a robot whose file declares a
    # coupling (FANUC J2/J3) the session says so with an identity [coupling], which replaces the robot's
    coupling = None
    if chain.coupling is not None:
        coupling = {"matrix": np.eye(chain.n_joints).tolist()}
        comment = (comment + "\n" if comment else "") + ("readings are the simulator's physical joint values: "
                                                          "the identity [coupling] replaces the robot file's")
    text = session_toml_text(robot=sim.robot, home=_readings_in_units(chain, sim.home), sweeps=sweeps,
                             tcp_marker="TCP" if "TCP" in sim.marker_links else None, validation=validation,
                             comment=comment, coupling=coupling, poses=static_poses_tables(sim))
    if sim.options.payload:
        mass, centre = sim.options.payload
        text += f"\n[payload]  # what the arm carried: kg, and its centre in the tool frame, m\nmass = {float(mass)!r}\n" \
                f"centre = {[float(v) for v in centre]!r}\n"
    with atomic_directory(directory) as staging:
        (staging / "session.toml").write_text(text, encoding="utf-8")
        for name, capture in sim.captures.items():
            write_c3d(capture, staging / name)
        (staging / "truth.json").write_text(json.dumps(truth_dict(sim), indent=1) + "\n", encoding="utf-8")
    return directory / "session.toml"


def simulate_poses(sim: SimulatedArm, count: int, rng: np.random.Generator, *, noise: float | None = None,
                   configurations: np.ndarray | None = None) -> tuple[Capture, np.ndarray]:
    """Static poses of the simulated robot (random within the limits unless given), as a motion capture would see them.

    Returns the capture (every marker of the session, Gaussian noise of ``noise`` per coordinate,
    default the session's; readings of every joint as analog channels ``q1..qn``) and the true
    readings (count, n), SI.
    """
    q = sim.true_chain.random_configurations(count, rng) if configurations is None else np.asarray(configurations)
    labels = tuple(sim.marker_links)
    true = sim.true_marker_positions(q)
    sigma = sim.options.noise if noise is None else noise
    observed = np.stack([true[label] for label in labels], axis=1) + rng.normal(0.0, 1.0, (len(q), len(labels), 3)) * sigma
    analogs = tuple(AnalogChannel(name=f"q{k + 1}", unit="deg" if joint.kind == REVOLUTE else "m", rate=sim.options.rate,
                                  label=f"q{k + 1}", samples=np.degrees(q[:, k]) if joint.kind == REVOLUTE else q[:, k].copy())
                    for k, joint in enumerate(sim.nominal.joints))
    return Capture(labels=labels, positions=observed, rate=sim.options.rate, analogs=analogs), q
