"""Coupled readings (physical = C @ readings + offset) in the arm pipeline.

A coupling maps every reading to physical joint values before any fit (:func:`physical_session`).
A sweep of reading j that also moves later joints k turns only the markers on links j+1..k about
axis j (:func:`coupled_reach`); the axis is fitted from those, or, with none (a tracker's reflectors
on the flange), started from the nominal registered on the other axes (:func:`register_coupled`)
and identified by the session-wide refinement, which takes every stop at its known (physical)
configuration. Ratios declared with ``identify`` are found by their profile
(:func:`identify_coupling`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import FitError, SessionError
from ..estimation.axis import PRISMATIC, AxisFit
from ..io.session import ArmSession
from .sweeps import MOVED_WITH_SWEEP, follow_ratios, frame_configurations, frame_readings, moved_with_sweep, where


def physical_session(session: ArmSession) -> ArmSession:
    """The session with ``home`` and each sweep's ``start``/``end`` as physical joint values.

    Without a coupling the session itself. With one, ``home`` becomes ``C @ home + offset`` and a
    sweep's ``start``/``end`` the moving joint's physical value at its first and last reading (the
    other readings at home); ``coupling`` stays, so :func:`frame_readings` and
    :func:`frame_configurations` turn per-frame readings into physical values too. Everything
    downstream of :func:`calibrate.arm.pipeline.calibrate_arm` sees physical values only.
    """
    coupling = session.coupling
    if coupling is None:
        return session
    sweeps = []
    for sweep in session.sweeps:
        values = []
        for reading in (sweep.start, sweep.end):
            raw = np.array(session.home, dtype=float)
            raw[sweep.joint] = reading
            values.append(float(coupling.physical(raw)[sweep.joint]))
        sweeps.append(replace(sweep, start=values[0], end=values[1]))
    return replace(session, home=coupling.physical(session.home), sweeps=tuple(sweeps))


def register_nominal_axis(nominal, home: np.ndarray, fits: dict[int, AxisFit], joint: int, start: float, end: float,
                          angles: np.ndarray | None) -> AxisFit:
    """A start for the axis of a coupled sweep whose markers trace no circle: the nominal's, registered.

    The nominal chain's axis lines at ``home`` (physical) are brought into the capture frame by the
    rigid motion that best maps the nominal's other axes onto the fitted ones (rotation from the
    directions, translation from the lines' perpendicular offsets). Only a start: the session-wide
    refinement, which uses the stops as poses of known configuration, identifies the axis.
    """
    from ..kinematics.geometry import transform_from_points

    points, directions = nominal.axis_lines(home)
    fitted = sorted(k for k in fits if k != joint)
    source = np.r_[directions[fitted], -directions[fitted]]
    target = np.r_[[fits[k].direction for k in fitted], [-fits[k].direction for k in fitted]]
    rotation = transform_from_points(source, target)[:3, :3]
    rows, rhs = [], []
    for k in fitted:
        d = fits[k].direction
        across = np.eye(3) - np.outer(d, d)
        if fits[k].kind == PRISMATIC:
            continue
        rows.append(across)
        rhs.append(across @ (fits[k].point - rotation @ points[k]))
    translation = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0] if rows else np.zeros(3)
    direction = rotation @ directions[joint]
    point = rotation @ points[joint] + translation
    return AxisFit(joint=joint, kind=nominal.joints[joint].kind, direction=direction, point=point, markers=(),
                   samples=0, arc=abs(end - start), rms=0.0, method="nominal (coupled sweep)",
                   plane=np.eye(3), angles=angles)


#: a coupling ratio is identified when its standard deviation is below this share of max(|declared|, 1)
COUPLING_DETERMINED = 0.01


def identify_coupling(declared, refine, stage, options, warnings: list[str]):
    """The physical session with the ``identify`` entries of its coupling at their maximum-likelihood values.

    Each entry in turn by its profile: the session-wide least squares (no outlier rejection, no
    assumption tests, the readings pinned) evaluated at the declared ratio and one percent either
    side, the parabola through the three costs giving the minimum and, from its curvature, the
    standard deviation (var = 2 sigma^2 / S'', sigma^2 the residual's per coordinate), then once
    more about that minimum. An entry whose standard deviation exceeds ``COUPLING_DETERMINED`` of
    max(|declared|, 1), or whose profile does not curve upwards, is not determined by the data: it
    keeps its declared value, with a warning that says so. ``refine(session, *stage, options)`` runs
    the session-wide refinement (:func:`calibrate.arm.assemble.refine`).
    """
    coupling = declared.coupling
    matrix = coupling.matrix.copy()
    quiet = replace(options, robust=False, assumptions=False)

    def cost(i, j, value):
        trial = matrix.copy()
        trial[i, j] = value
        session = physical_session(replace(declared, coupling=replace(coupling, matrix=trial)))
        refinement = refine(session, *stage, quiet)
        return refinement.rms ** 2 * refinement.samples, refinement.samples

    for i, j in coupling.identify:
        start = matrix[i, j]
        scale = max(abs(start), 1.0)
        centre, step, std = start, 0.01 * scale, None
        for _ in range(2):
            (low, _), (mid, samples), (high, _) = (cost(i, j, centre + k * step) for k in (-1, 0, 1))
            curvature = (low + high - 2 * mid) / step ** 2            # S''
            if not curvature > 0:
                std = None
                break
            sigma2 = mid / max(3 * samples, 1)
            std = math.sqrt(2 * sigma2 / curvature)
            centre = centre - (high - low) / (2 * step) / curvature
            step = max(4 * std, 1e-6 * scale)
        if std is None or std > COUPLING_DETERMINED * scale or not math.isfinite(centre):
            warnings.append(f"coupling: entry ({i + 1}, {j + 1}) is not determined by the data (standard deviation "
                            f"{'unbounded' if std is None else f'{std:.2g}'}); it keeps its declared value {start:g}")
            continue
        matrix[i, j] = centre
        warnings.append(f"coupling: entry ({i + 1}, {j + 1}) identified as {centre:.5f} ± {std:.5f} (declared {start:g})")
    return physical_session(replace(declared, coupling=replace(coupling, matrix=matrix)))


def _cause(session, sweep, others) -> str:
    """What moves the other joints of a sweep: the declared coupling, or the readings themselves."""
    coupling = session.coupling
    if coupling is not None and any(coupling.matrix[k, sweep.joint] != 0.0 for k in others):
        return "the coupling"
    return "the readings"


def coupled_reach(session, options, nominal, captures) -> dict[int, int]:
    """For each sweep that moves other physical joints: the last link whose markers turn about its axis alone.

    A sweep of joint j whose readings, through the coupling or by themselves, also move joints k > j
    (:func:`calibrate.arm.sweeps.moved_with_sweep`) turns the markers on links j+1..k about axis j
    only; markers further out follow a composition of rotations (no circle). A sweep that moves an
    earlier joint would move every marker: refused, as is such a session without the session-wide
    refinement (the only stage that uses those outer markers).
    """
    out = {}
    for sweep in session.sweeps:
        others = moved_with_sweep(session, sweep, captures[sweep.joint])
        if not others:
            continue
        cause = _cause(session, sweep, others)
        listed = ", ".join(str(k + 1) for k in others)
        if min(others) < sweep.joint:
            raise SessionError(f"{session.path}: {where(sweep)}: the earlier joint(s) {listed} move with it (through {cause}) "
                               f"(by more than {math.degrees(MOVED_WITH_SWEEP):.2f} deg or {MOVED_WITH_SWEEP * 1e3:g} mm), "
                               "so the sweep moves every marker about two axes; expected only joint "
                               f"{sweep.joint + 1} and later ones to move (e.g. the FANUC J3 physical = J3 + J2)")
        if not (options.method == "fused" and options.refine):
            raise SessionError(f"{session.path}: {where(sweep)}: joint(s) {listed} move with it (through {cause}); only the "
                               "fused method with its session-wide refinement models a sweep in which several joints move")
        out[sweep.joint] = min(others)
    return out


def register_coupled(session, nominal, fits: dict, registered, captures, reach: dict, warnings: list[str]) -> None:
    """Axis starts for the coupled sweeps in ``registered`` (no marker turns about their axis alone).

    Each needs its readings at every frame or stop (the refinement pins them); its axis is the
    nominal's registered on the other fitted axes (:func:`register_nominal_axis`), with a warning.
    """
    for sweep in registered:
        capture = captures[sweep.joint]
        readings = frame_readings(session, sweep, capture)
        others = moved_with_sweep(session, sweep, capture)
        moved, cause = ", ".join(str(k + 1) for k in others), _cause(session, sweep, others)
        if readings is None:
            raise FitError(f"{where(sweep)}: joint(s) {moved} move with this reading and no marker lies on "
                           f"links {sweep.joint + 1}..{reach[sweep.joint]}; such a sweep needs its readings at every "
                           "frame or stop (a table's reading column or channel q<joint>)")
        fits[sweep.joint] = register_nominal_axis(nominal, session.home, fits, sweep.joint, float(readings[0]),
                                                  float(readings[-1]), readings - readings[0])
        warnings.append(f"{where(sweep)}: joint(s) {moved} move with it (through {cause}), and every marker lies beyond link "
                        f"{reach[sweep.joint]}, so none turns about axis {sweep.joint + 1} alone: the axis starts from the "
                        "nominal registered on the other fitted axes, and the session-wide refinement identifies it "
                        "from the stops as poses of known configuration")


#: a coupled sweep whose outer markers turn relative to the inner ones by more than this share of what the
#: coupling says (or 2 deg) off it contradicts the declared coupling; judged only where it says 5 deg or more
COUPLING_TOLERANCE, COUPLING_FLOOR, COUPLING_JUDGED = 0.2, math.radians(2.0), math.radians(5.0)


def coupled_joints(coupling) -> tuple[int, ...]:
    """The joints (0-based) whose physical value a coupling composes of other readings; () without one."""
    if coupling is None:
        return ()
    off = coupling.matrix - np.diag(np.diag(coupling.matrix))
    return tuple(int(k) for k in np.flatnonzero(np.any(off != 0.0, axis=1)))


def _turned(rotation: np.ndarray) -> float:
    return math.acos(max(-1.0, min(1.0, (float(np.trace(rotation)) - 1.0) / 2.0)))


def coupling_contradictions(session, captures, links, fits, angles, reach) -> list[str]:
    """Declared couplings the markers contradict: a failed reason each (issue 27).

    In a sweep of reading j that the coupling says also turns joint k (one such joint), the markers
    beyond joint k turn, relative to the links between j and k, by ``ratio`` times the sweep's
    angle about axis k: the relative rotation of their rigid body (three markers or more, seen at an
    early and a late frame) against the rotation about the fitted axis j by the angle found between
    those frames. Readings that are already physical (ROS joint states) under the FANUC J3 = J3 + J2
    coupling move the outer markers with joint 2 alone: no relative turn where the coupling says the
    whole sweep's.
    """
    from ..kinematics.geometry import rotation_about, transform_from_points

    coupling = session.coupling
    notes = []
    if coupling is None:
        return notes
    for sweep in sorted(session.sweeps, key=lambda s: s.joint):
        j = sweep.joint
        if j not in reach or j not in fits or fits[j].kind == PRISMATIC:
            continue
        capture = captures[j]
        followers = moved_with_sweep(session, sweep, capture)
        if len(followers) != 1:
            continue
        k = followers[0]
        configurations = frame_configurations(session, sweep, capture)
        if configurations is not None:                                # the readings' physical values, per frame
            motion = configurations[:, j] - configurations[0, j]
            follow = configurations[:, k]
        else:                                                         # the fitted angle, through the coupling
            motion = np.asarray(angles[j], dtype=float)
            follow = follow_ratios(coupling, j)[k] * motion
        outer = [label for label in capture.labels if links.get(label, 0) > k]
        if len(outer) < 3:
            continue
        paths = np.stack([capture.marker(label) for label in outer], axis=1)          # (T, B, 3)
        seen = np.isfinite(paths).all(axis=2) & np.isfinite(motion)[:, None]
        usable = np.flatnonzero(seen.sum(axis=1) >= 3)
        if usable.size < 2:
            continue
        a, b = int(usable[0]), int(usable[-1])
        common = seen[a] & seen[b]
        if common.sum() < 3:
            continue
        body = transform_from_points(paths[a, common], paths[b, common])[:3, :3]
        inner = rotation_about(fits[j].direction, float(motion[b] - motion[a]))
        measured = _turned(inner.T @ body)
        expected = abs(float(follow[b] - follow[a]))
        if expected < COUPLING_JUDGED or abs(measured - expected) <= max(COUPLING_TOLERANCE * expected, COUPLING_FLOOR):
            continue
        notes.append(f"{where(sweep)}: the declared coupling ({coupling.source or 'session.toml'}) says joint {k + 1} "
                     f"turns {math.degrees(expected):.1f} deg with this sweep; the markers beyond it turned "
                     f"{math.degrees(measured):.1f} deg relative to link {j + 1}: the readings do not follow the "
                     "coupling (are they already physical joint values, as ROS joint states are? then declare "
                     "[coupling] with the identity matrix in session.toml)")
    return notes
