"""The arm pipeline's per-sweep stage: captures cleaned, markers assigned to links, one axis line per sweep.

1. Cleaning (model-free, for both methods): label swaps are exchanged back
   (:mod:`calibrate.estimation.swaps`) and isolated spikes left out
   (:func:`calibrate.estimation.robust.spikes`), each with a note naming the marker, the sweep and
   the frames. Stepwise captures (stops) have no continuity to judge and are left as they are.
2. Markers to links: a marker moved by sweep i but not by sweep i+1 is on link i; the
   ``[markers]`` table overrides, ``tcp_marker`` is on the last link. A marker that does not
   move in an earlier sweep must lie on that joint's axis, else the session contradicts itself.
3. One axis line per sweep (:mod:`calibrate.estimation.axis`), ``thesis`` or ``fused``, checked
   against the readings.
4. Every marker's position at home from every sample of every sweep, turned back to home.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import FitError, SessionError
from ..estimation.axis import PRISMATIC, AxisFit, angles_about_line, fit_axis_fused, fit_axis_thesis
from ..estimation.cleaning import Cleaning, clean
from ..estimation.noise import capture_noise, moving_markers, noise_level, noise_levels, remeasured, robust_spread
from ..estimation.rigid_labels import apply_swaps, rigid_swaps
from ..estimation.robust import runs
from ..io.capture import Capture
from ..io.reader import read_captures
from ..io.session import ArmSession, Sweep
from ..kinematics.chain import REVOLUTE

MIN_ARC = math.radians(3.0)         #: a revolute sweep below this is refused
WEAK_ARC = math.radians(30.0)       #: below this, a warning
MIN_RADIUS = 2e-3                   #: every moving marker closer than this to the axis: refused
WEAK_RADIUS = 0.02                  #: the farthest moving marker closer than this: a warning
MIN_FRAMES = 20                     #: fewer frames showing a moving marker: refused
WEAK_FRAMES = 100
MIN_STOPS = 4                       #: a stepwise sweep (a tracker's stops) needs this many stops at least
#: a marker of a stepwise capture moves when it spreads more than this (stops carry no frame-to-frame noise), m
STOPS_MOTION = 5e-4
#: a marker moves with a sweep only when it spreads at least this share of the sweep's widest mover: a
#: rotation carries a marker a few cm from its axis by a few per cent of the far markers' path, while the
#: links before the joint still move a little, by the deflection of the joints under the changing load
#: (a few mm on a large arm, a few hundred times less than its tool) or by the mount's vibration
MOTION_SHARE = 0.01


def where(sweep: Sweep) -> str:
    return f"sweep of joint {sweep.joint + 1} ({sweep.capture.name})"



def load_captures(session: ArmSession, captures: dict | None) -> dict[int, Capture]:
    out = {}
    given = captures or {}
    unread = [sweep for sweep in session.sweeps if sweep.capture.name not in given]   # C3D files, or declared tables
    read = dict(zip((sweep.joint for sweep in unread), read_captures([sweep.source for sweep in unread])))
    for sweep in session.sweeps:
        out[sweep.joint] = given[sweep.capture.name] if sweep.joint not in read else read[sweep.joint]
        if out[sweep.joint].n_markers == 0:
            raise FitError(f"{where(sweep)}: the capture holds no markers; expected markers on links "
                           f"{sweep.joint + 1}..{session.model.n_joints}")
    return out


def duplicates(session: ArmSession, captures: dict[int, Capture]) -> None:
    """Refuse two sweeps whose captures hold the same marker data (a file copied under two names)."""
    seen: dict[bytes, Sweep] = {}
    for sweep in session.sweeps:
        capture = captures[sweep.joint]
        key = capture.positions.tobytes() + "|".join(capture.labels).encode()
        if key in seen:
            other = seen[key]
            raise FitError(f"{where(sweep)} holds the same marker data as the {where(other)}: every sample is "
                           "identical, so one file was copied under two names; record each joint's sweep on its own")
        seen[key] = sweep


def clean_captures(session: ArmSession, captures: dict[int, Capture]) -> tuple[dict[int, Capture], dict[int, Cleaning]]:
    """Every sweep's capture with label swaps exchanged back and spikes set missing, and what changed.

    A sweep moves one rigid body, so swaps are found by rigidity first
    (:mod:`calibrate.estimation.rigid_labels`, sample by sample: also those that begin or end
    while a marker is occluded, which continuity cannot see), then by continuity with the
    spikes (:func:`calibrate.estimation.cleaning.clean`) in what is left. Continuity alone pairs
    its events in order, and one event missed left the labels exchanged for the rest of the sweep.
    """
    cleaned, notes = {}, {}
    for sweep in session.sweeps:          # one after the other: on threads the cleaning's small numpy calls
        cleaned[sweep.joint], notes[sweep.joint] = _cleaned(captures[sweep.joint])    # contend, it took longer
    return cleaned, notes


def _cleaned(capture: Capture) -> tuple[Capture, Cleaning]:
    """One sweep's capture cleaned (:func:`clean_captures`)."""
    stops = getattr(capture, "stops", False)
    positions, rigid = capture.positions, ()
    levels = None if stops else noise_levels(positions)
    noise = None if stops else capture_noise(positions, levels)
    if noise:
        swaps = rigid_swaps(positions, noise)
        if swaps:
            positions, noise = apply_swaps(positions, swaps), None      # clean() measures the repaired paths
            levels = remeasured(levels, positions, sorted({m for a, b, _ in swaps for m in (a, b)}))  # where changed
            rigid = tuple((capture.labels[a], capture.labels[b], first, last)
                          for a, b, frames in swaps for first, last in runs(frames))
    positions, note = clean(positions, capture.labels, stepwise=stops, noise=noise, levels=levels)
    note = replace(note, swaps=rigid + note.swaps) if rigid else note
    return (replace(capture, positions=positions) if note.changed else capture), note


def cleaning_warnings(session: ArmSession, notes: dict[int, Cleaning]) -> list[str]:
    return [line for sweep in session.sweeps for line in notes[sweep.joint].warnings(where(sweep))]


def movement(session: ArmSession, captures: dict[int, Capture], factor: float, levels: dict | None = None):
    """Which sweeps move which marker: label -> set of 0-based joints; and every label seen.

    ``levels``: joint -> the capture's :func:`noise_levels` (in the order of its labels) where the
    caller has them (:attr:`Cleaning.levels`); None entries, and missing joints, are measured here.
    """
    labels = list(dict.fromkeys(label for c in captures.values() for label in c.labels))
    moved = {label: set() for label in labels}
    for sweep in session.sweeps:
        capture = captures[sweep.joint]
        stops = getattr(capture, "stops", False)
        if stops:
            noise = np.zeros(capture.n_markers)
        else:
            own = (levels or {}).get(sweep.joint)
            own = noise_levels(capture.positions) if own is None else own
            noise = np.where(own > 0, own, capture_noise(capture.positions, own))
        seen = np.isfinite(capture.positions).all(axis=2).sum(axis=0) >= 3
        moving = seen & moving_markers(capture.positions, noise, factor=factor, floor=STOPS_MOTION if stops else 1e-6)
        if moving.any():
            spread = np.array([robust_spread(capture.positions[:, m]) if moving[m] else 0.0
                               for m in range(capture.n_markers)])
            moving &= spread >= MOTION_SHARE * spread.max()
        for m in np.flatnonzero(moving):
            moved[capture.labels[m]].add(sweep.joint)
    return labels, moved


def assign_links(session: ArmSession, labels, moved) -> dict[str, int]:
    n = session.model.n_joints
    links = {}
    overridden = {label: link for link, group in session.markers.items() for label in group}
    for label in labels:
        if label in overridden:
            links[label] = overridden[label]
        elif session.tcp_marker and label == session.tcp_marker:
            links[label] = n
        else:
            links[label] = max(moved[label]) + 1 if moved[label] else 0
    for label in overridden:
        if label not in labels:
            raise SessionError(f"{session.path}: markers: '{label}' is in no capture of the session")
    if session.tcp_marker and session.tcp_marker not in labels:
        raise SessionError(f"{session.path}: tcp_marker: '{session.tcp_marker}' is in no capture of the session")
    return links


def check_arc(sweep: Sweep, fit: AxisFit, warnings: list[str], unresolved: tuple = ()) -> None:
    """Refuse an arc the readings contradict; ``unresolved``: the sweep's unrepaired label exchanges
    ((label a, label b, first frame), :class:`~calibrate.estimation.cleaning.Cleaning`), named as a cause."""
    commanded = abs(sweep.end - sweep.start)
    hint = "check 'end', 'home' and joint_units"
    if unresolved:
        exchanged = ", ".join(f"'{a}' and '{b}' at frame {first + 1}" for a, b, first in unresolved)
        hint = (f"the labels of markers {exchanged} were exchanged and not exchanged back (not repaired), which "
                f"can explain it: check their labels; else {hint}")
    if fit.kind == PRISMATIC:
        if fit.arc < 1e-3:
            raise FitError(f"{where(sweep)}: the markers travelled {fit.arc * 1e3:.2f} mm; a prismatic sweep of "
                           "at least a few mm is needed")
        if abs(fit.arc - commanded) > 0.2 * commanded + 2e-3:
            raise FitError(f"{where(sweep)}: the readings say the joint travelled {commanded * 1e3:.1f} mm but the "
                           f"markers travelled {fit.arc * 1e3:.1f} mm; {hint}")
        return
    if fit.arc < MIN_ARC:
        raise FitError(f"{where(sweep)}: the markers turned {math.degrees(fit.arc):.2f} deg about the axis; at "
                       f"least {math.degrees(MIN_ARC):.0f} deg are needed to locate it")
    # On arcs of 60 deg and more the fitted angle is sharp: 20 % + 2 deg. On shorter, noisy arcs the
    # angle scale trades against the radius, so only a gross mismatch (units, a wrong 'end') is refused.
    long_arc = commanded >= math.radians(60.0)
    mismatch = (abs(fit.arc - commanded) > 0.2 * commanded + math.radians(2.0) if long_arc
                else not 0.5 <= fit.arc / commanded <= 2.0)
    if mismatch:
        raise FitError(f"{where(sweep)}: the readings say the joint turned {math.degrees(commanded):.1f} deg but the "
                       f"markers turned {math.degrees(fit.arc):.1f} deg; {hint}")
    if fit.arc < WEAK_ARC:
        warnings.append(f"joint {sweep.joint + 1} swept only {math.degrees(fit.arc):.0f} deg: the axis is poorly "
                        "located; sweep at least 60 deg where the cell allows")
    radius = max(fit.radii.values()) if fit.radii else 0.0
    if radius < MIN_RADIUS:
        raise FitError(f"{where(sweep)}: every moving marker is within {radius * 1e3:.1f} mm of the axis (marker on "
                       "the axis?); place at least one marker a few cm from it")
    if radius < WEAK_RADIUS:
        warnings.append(f"joint {sweep.joint + 1}: the farthest moving marker is {radius * 1e3:.0f} mm from the axis; "
                        "markers 5-15 cm from the axis locate it better")


_ANGLE_UNITS = {"deg": math.pi / 180.0, "degree": math.pi / 180.0, "degrees": math.pi / 180.0, "rad": 1.0,
                "radian": 1.0, "radians": 1.0}
_LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "in": 0.0254}


def frame_readings(session: ArmSession, sweep: Sweep, capture: Capture) -> np.ndarray | None:
    """The moving joint's physical value per frame (rad or m) from its readings, if any.

    :func:`_raw_frame_readings` mapped by the session's coupling (the other readings at home);
    ``session`` is then the :func:`physical_session`.
    """
    raw = _raw_frame_readings(session, sweep, capture)
    if raw is None or getattr(session, "coupling", None) is None:
        return raw
    return frame_configurations(session, sweep, capture)[:, sweep.joint]


def _raw_frame_readings(session: ArmSession, sweep: Sweep, capture: Capture) -> np.ndarray | None:
    """The moving joint's reading per frame (rad or m) from the analog channel ``q<joint>``, if any."""
    return _channel_readings(session, sweep, capture, sweep.joint)


def _channel_readings(session: ArmSession, sweep: Sweep, capture: Capture, joint_index: int) -> np.ndarray | None:
    """Joint ``joint_index``'s reading per frame (rad or m) from the analog channel ``q<joint>``, if any.

    The channel's ANALOG:UNITS decides the unit (deg, rad; m, cm, mm, in for prismatic joints); an
    empty unit means the session's ``joint_units`` (revolute) or ``length_unit`` (prismatic). A
    table's channels are already SI (its declaration gave the units).
    """
    name = f"q{joint_index + 1}"
    try:
        channel = capture.analog(name)
    except KeyError:
        return None
    joint = session.model.joints[joint_index]
    unit = channel.unit.strip().lower() or (session.joint_units if joint.kind == REVOLUTE else
                                          getattr(session, "length_unit", "m"))
    table = _ANGLE_UNITS if joint.kind == REVOLUTE else _LENGTH_UNITS
    if unit not in table:
        raise FitError(f"{where(sweep)}: analog channel '{name}' has unit '{channel.unit}'; expected one of "
                       f"{', '.join(table)} for a {joint.kind} joint")
    values = capture.analog_at_frames(name) * table[unit]
    if joint.kind == REVOLUTE and joint_index in getattr(session, "continuous", ()):
        # a continuous joint's controller may wrap its reading (-180..180, -360..360): consecutive
        # frames or stops less than half a turn apart are one motion; whole turns then follow them
        finite = np.isfinite(values)
        values = values.copy()
        values[finite] = np.unwrap(values[finite])
    return values


def reading_yardstick(fit: AxisFit, capture: Capture, readings: np.ndarray) -> tuple[float, float | None]:
    """A prismatic sweep's own fit driven by its readings: (3D RMS, per-coordinate sigma), m.

    Every marker slides along the fitted direction by the readings' travel, each from its own
    offset (x_tm = c_m + r_t v): what one ideal stage explains of the sweep, the verdict's yardstick
    for a model that is driven by the readings too (the free-travel fit would absorb a scale error).
    """
    paths = np.stack([capture.marker(label) for label in fit.markers], axis=1)
    if fit.rejected is not None:
        paths = np.where(fit.rejected[..., None], np.nan, paths)
    moved = paths - (np.asarray(readings, dtype=float) - float(readings[0]))[:, None, None] * fit.direction
    used = np.isfinite(moved).all(axis=2)
    residual = moved - np.nanmean(np.where(used[..., None], moved, np.nan), axis=0)
    squared = (np.where(used[..., None], residual, 0.0) ** 2).sum()
    samples = int(used.sum())
    dof = 3 * samples - 3 * int(used.any(axis=0).sum()) - 2
    return float(np.sqrt(squared / max(samples, 1))), (float(np.sqrt(squared / dof)) if dof > 0 else None)


def sweep_start(session: ArmSession, sweep: Sweep, capture: Capture) -> float:
    """The moving joint's reading at the sweep's first frame: its per-frame readings', else the declared start."""
    readings = frame_readings(session, sweep, capture)
    return float(readings[0]) if readings is not None else float(sweep.start)


def fit_sweep(session: ArmSession, sweep: Sweep, capture: Capture, movers: list[str], options,
               warnings: list[str], unresolved: tuple = ()) -> AxisFit:
    joint = session.model.joints[sweep.joint]
    if not movers:
        seen = np.isfinite(capture.positions).all(axis=2).any(axis=1) if capture.positions.size else np.zeros(0, bool)
        if int(seen.sum()) < 3:   # nothing to see a motion in: say so, not that the markers stand still
            shown = "none" if not seen.any() else f"only {int(seen.sum())}"
            raise FitError(f"{where(sweep)}: {shown} of its {capture.n_frames} frames show a marker; "
                           f"expected the markers of links {sweep.joint + 1}..{session.model.n_joints} turning about "
                           f"joint {sweep.joint + 1} over at least 3 frames")
        raise FitError(f"{where(sweep)}: no marker moves; expected the markers of links {sweep.joint + 1}.."
                       f"{session.model.n_joints} to turn about joint {sweep.joint + 1} (does the joint move?)")
    paths = np.stack([capture.marker(label) for label in movers], axis=1)
    frames_seen = int(np.isfinite(paths).all(axis=2).any(axis=1).sum())
    if getattr(capture, "stops", False):
        if frames_seen < MIN_STOPS:
            raise FitError(f"{where(sweep)}: only {frames_seen} stops show a moving marker; at least {MIN_STOPS} are "
                           "needed to locate the axis")
    elif frames_seen < MIN_FRAMES:
        raise FitError(f"{where(sweep)}: only {frames_seen} frames show a moving marker; at least {MIN_FRAMES} are needed")
    elif frames_seen < WEAK_FRAMES:
        warnings.append(f"joint {sweep.joint + 1}: only {frames_seen} frames show a moving marker; 1000-3000 are advised")
    readings = frame_readings(session, sweep, capture)
    # with readings, home is where they say (inside the sweep or outside it); without, 'start' and 'end'
    start, end = (sweep.start, sweep.end) if readings is None else (float(readings[0]), float(readings[-1]))
    relative = None if readings is None or joint.kind != REVOLUTE else readings - readings[0]
    try:
        if options.method == "thesis":
            fit = fit_axis_thesis(sweep.joint, joint.kind, paths, movers, start, end,
                                  circle_method=options.circle_fit or "kasa", readings=relative)
        else:
            fit = fit_axis_fused(sweep.joint, joint.kind, paths, movers, start, end, readings=relative)
    except FitError as exc:
        raise FitError(f"{where(sweep)}: {exc}") from exc
    check_arc(replace(sweep, start=start, end=end), fit, warnings, unresolved)
    for label, circle in (fit.circles or {}).items():
        if circle.n_used == 0 and fit.method == "fused":
            warnings.append(f"{where(sweep)}: the fit of the axis left out every sample of marker '{label}' (they "
                            "contradict the other markers' rotation: a label exchange or a loose marker); the "
                            "session-wide refinement judges them again")
    return fit


def _distance_to_line(point, line_point, direction) -> float:
    offset = point - line_point
    return float(np.linalg.norm(offset - (offset @ direction) * direction))


def check_contradictions(session, captures, links, moved, fits) -> None:
    """A marker on link k not moved by sweep j < k must lie on axis j at home."""
    for label, link in links.items():
        for j in range(link):
            if j in moved[label] or j not in captures or label not in captures[j].labels:
                continue
            path = captures[j].marker(label)
            valid = path[np.isfinite(path).all(axis=1)]
            if not len(valid):
                continue
            tolerance = max(3e-3, 20 * noise_level(path))
            distance = _distance_to_line(valid.mean(axis=0), fits[j].point, fits[j].direction)
            if distance > tolerance:
                later = sorted(k + 1 for k in moved[label] if k > j)
                placed = (f"is moved by the sweep of joint {later[0]}" if later else
                          f"is on link {link} (declared{' as the tcp_marker' if label == session.tcp_marker else ''})")
                raise FitError(
                    f"marker '{label}' {placed} but not moved by the sweep of joint {j + 1} ({captures[j].name}), "
                    f"and it is {distance * 1e3:.1f} mm from axis {j + 1}: a marker on a link moves in every sweep "
                    "of the joints before it unless it lies on their axis; check the sweep order, the marker labels, "
                    "the [markers] table or tcp_marker (a short arc can leave a marker near the axis judged still)")


def sweep_angles(fit: AxisFit, capture: Capture, readings: np.ndarray | None = None) -> np.ndarray:
    """Per-frame motion of the sweep since its first frame (rad or m), NaN where unknown.

    With per-frame (per-stop) readings the motion is theirs: the calibrated model is driven by the
    readings, as the robot will be, so a stage whose travel differs from its readings shows in the
    model's residual instead of being absorbed by fitted positions. Without, the fit's angles."""
    if readings is not None:
        return np.asarray(readings, dtype=float) - float(readings[0])
    if fit.angles is not None:
        return fit.angles
    paths = np.stack([capture.marker(label) for label in fit.markers], axis=1)
    return angles_about_line(paths, fit.point, fit.direction)


def _home_sums(capture: Capture, labels: list, on_moving_link: np.ndarray, fit: AxisFit, angles: np.ndarray,
               offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Sums (L, 3) and counts (L,) of the samples of markers ``labels`` of one sweep brought back to the home
    configuration (the sweep's motion undone for those ``on_moving_link`` (L,)).

    ``angles`` is the motion since the first frame, ``offset`` the first frame's reading less the
    home reading. Samples the sweep's fit rejected as outliers are left out. A marker on the
    moving link none of whose samples has an angle keeps its samples as they are."""
    paths = np.stack([capture.marker(label) for label in labels], axis=1)            # (T, L, 3), a copy
    if fit.rejected is not None:
        for k, label in enumerate(labels):
            if label in fit.markers:
                paths[fit.rejected[:, fit.markers.index(label)], k] = np.nan
    finite = np.isfinite(paths).all(axis=2)                                           # (T, L)
    valid = finite & np.isfinite(angles)[:, None]
    turned_back = on_moving_link & valid.any(axis=0)
    used = np.where(turned_back, valid, finite)
    if turned_back.any():
        motion = np.where(np.isfinite(angles), angles, 0.0) + offset
        if fit.kind == PRISMATIC:
            home = paths - motion[:, None, None] * fit.direction
        else:                                                       # turned by -motion about the axis (Rodrigues)
            rel = paths - fit.point
            axis = fit.direction / np.linalg.norm(fit.direction)
            c, s = np.cos(motion)[:, None, None], -np.sin(motion)[:, None, None]
            home = rel * c + np.cross(axis, rel) * s + (rel @ axis)[..., None] * axis * (1.0 - c) + fit.point
        paths = np.where(turned_back[None, :, None], home, paths)
    return np.where(used[..., None], paths, 0.0).sum(axis=0), used.sum(axis=0)


def home_positions(links: dict, captures: dict[int, Capture], fits: dict[int, AxisFit],
                   angles: dict[int, np.ndarray], offsets: dict[int, float] | None = None,
                   reach: dict[int, int] | None = None) -> dict[str, np.ndarray]:
    """Each marker's position at home from every sample of every sweep, each turned back to home.

    A marker on link k moves with sweeps j < k (even when it lies near axis j and was judged
    still): its samples are rotated back by the sweep's measured angle about the fitted axis j,
    so all of them estimate the same point without the bias of averaging a small circle.
    ``reach`` (joint -> last link) leaves out, for a coupled sweep, the markers beyond the next
    joint it moves (they do not turn about its axis alone).
    """
    reach = reach or {}
    sums = {label: np.zeros(3) for label in links}
    counts = dict.fromkeys(links, 0)
    for joint, capture in captures.items():
        labels = [label for label, link in links.items()
                  if label in capture.labels and link <= reach.get(joint, link)]
        if not labels:
            continue
        moving = np.array([links[label] > joint for label in labels])
        total, count = _home_sums(capture, labels, moving, fits[joint], angles[joint], (offsets or {}).get(joint, 0.0))
        for label, t, c in zip(labels, total, count.tolist()):
            sums[label] += t
            counts[label] += c
    return {label: sums[label] / counts[label] for label in links if counts[label]}


def frame_configurations(session: ArmSession, sweep: Sweep, capture: Capture) -> np.ndarray | None:
    """Every physical joint value per frame (T, n) of a sweep with per-frame readings, else None.

    ``session`` is the :func:`physical_session`. The moving joint's readings are the capture's
    ``q<joint>``; every other joint's are its own channel where the capture carries one (a
    controller's log, a tracker table with every reading per stop: what the joint really read,
    also when it is not the declared ``home``, as a FANUC J3 reading that keeps the forearm still
    while J2 turns), else those of home; a missing sample of another joint is home's. The
    coupling maps them to physical values.
    """
    raw_reading = _raw_frame_readings(session, sweep, capture)
    if raw_reading is None:
        return None
    coupling = session.coupling
    home = session.home if coupling is None else coupling.readings(session.home)
    raw = np.tile(home, (capture.n_frames, 1))
    for k in range(len(home)):
        if k == sweep.joint:
            continue
        values = _channel_readings(session, sweep, capture, k)
        if values is not None:
            raw[:, k] = np.where(np.isfinite(values), values, home[k])
    raw[:, sweep.joint] = raw_reading
    return raw if coupling is None else coupling.physical(raw)


#: another joint whose physical value spans more than this during a sweep moved with it (rad, or m for prismatic)
MOVED_WITH_SWEEP = 1e-3


def moved_with_sweep(session: ArmSession, sweep: Sweep, capture: Capture) -> list[int]:
    """The other physical joints (0-based) that move during a sweep (empty: none).

    From the per-frame configurations when the capture carries readings (:func:`frame_configurations`:
    a joint whose physical value spans more than ``MOVED_WITH_SWEEP``), else from the coupling: the
    joints the moving reading enters (the other readings at home).
    """
    configurations = frame_configurations(session, sweep, capture)
    if configurations is not None:
        finite = configurations[np.isfinite(configurations).all(axis=1)]
        if not finite.size:
            return []
        span = finite.max(axis=0) - finite.min(axis=0)
        return [k for k in range(configurations.shape[1]) if k != sweep.joint and span[k] > MOVED_WITH_SWEEP]
    ratios = follow_ratios(session.coupling, sweep.joint)
    return [] if ratios is None else [int(k) for k in np.flatnonzero(ratios)]


def follow_ratios(coupling, joint: int) -> np.ndarray | None:
    """How far each other physical joint moves per unit of ``joint``'s when only its reading moves (the coupling's
    column over its diagonal entry; 0 at ``joint`` itself), or None without a coupling."""
    if coupling is None:
        return None
    ratios = coupling.matrix[:, joint] / coupling.matrix[joint, joint]
    ratios[joint] = 0.0
    return ratios


#: a joint's reading at a sweep's first frame farther than this from its declared home is reported (rad, m)
HOME_DISAGREES_ANGLE, HOME_DISAGREES_TRAVEL = math.radians(0.05), 5e-5


def home_disagreements(session: ArmSession, captures: dict[int, Capture], *, follows: bool = True) -> list[str]:
    """Warnings for declared home readings that the captures' own readings contradict (issue 27).

    Where every capture carries every joint's reading the session-wide refinement follows the readings,
    and a mistyped ``home`` changes nothing, silently; but it would where a capture has none. The
    per-sweep methods (thesis, no refinement: ``follows`` False) build the table on the declared home,
    so there it changes the result. Each other joint's first reading of a sweep (the sweep starts from
    home) is compared with the declared home.
    """
    coupling = session.coupling
    home = np.asarray(session.home if coupling is None else coupling.readings(session.home), dtype=float)
    off: dict[int, list[tuple[int, float]]] = {}
    for sweep in sorted(session.sweeps, key=lambda s: s.joint):
        capture = captures[sweep.joint]
        for k in range(len(home)):
            if k == sweep.joint:
                continue
            values = _channel_readings(session, sweep, capture, k)
            finite = np.flatnonzero(np.isfinite(values)) if values is not None else np.array([], dtype=int)
            if not finite.size:
                continue
            revolute = session.model.joints[k].kind == REVOLUTE
            delta = float(values[finite[0]] - home[k])
            delta = (delta + math.pi) % (2 * math.pi) - math.pi if revolute else delta
            if abs(delta) > (HOME_DISAGREES_ANGLE if revolute else HOME_DISAGREES_TRAVEL):
                off.setdefault(k, []).append((sweep.joint, delta))
    notes = []
    for k, entries in sorted(off.items()):
        revolute = session.model.joints[k].kind == REVOLUTE
        shown = ", ".join(f"{j + 1} ({math.degrees(d):+.3f} deg)" if revolute else f"{j + 1} ({d * 1e3:+.3f} mm)"
                          for j, d in entries)
        notes.append(f"joint {k + 1}: its readings at the start of the sweeps of joint(s) {shown} differ from the "
                     "declared 'home': " + ("the calibration follows the readings; check 'home' (it would matter where "
                                            "a capture carries no readings)" if follows else
                                            "this method builds the table on the declared home, so the result is off "
                                            "by it; correct 'home' (or use the default method, which follows the "
                                            "readings)"))
    return notes
