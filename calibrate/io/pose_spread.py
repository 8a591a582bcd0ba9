"""Whether a pose set's markers move as far as the nominal robot does at its readings (a plausibility check at load).

Static poses compare positions with the nominal model's: a length unit off by a factor (``length_unit = "mm"`` on
positions in metres makes every one 1000 times too small) gave a fit that searched 20 s for a robot 1000 times too
small before it failed. The largest spread of the markers about their centre over the poses is set against the
largest spread of their links' origins in the nominal model at the same readings; a rigid motion keeps distances,
and a marker's offset from its link's origin changes the spread by less than that offset, so the two agree within a
few tens of percent. Unit mistakes are factors of 10 to 1000: a factor beyond :data:`SPREAD_FACTOR` is refused at
once, naming the unit.
"""

from __future__ import annotations

import numpy as np

SPREAD_FACTOR = 5.0   #: measured vs nominal spread, either way, beyond which the units are refused
SMALLEST = 0.1        #: m, the nominal spread below which too small a measured one says nothing (poses close together)
TOOL_REACH = 0.3      #: m, how far a marker may move by a tool offset alone (the larger side's allowance)
FEWEST = 6            #: poses below which a spread says little (a pose calibration needs many more)


def spread(points: np.ndarray) -> float:
    """RMS distance of the finite rows of ``points`` (n, 3) from their mean, m; NaN with fewer than 3."""
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < 3:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def spreads(model, readings: np.ndarray, capture, links: dict[str, int]) -> tuple[float, float, int] | None:
    """(measured, nominal, link): the largest spread of the markers ``links`` puts on links (label -> link index,
    0 the base) over the poses, and the largest of those links' origins in ``model`` at ``readings`` (m, n), SI
    (physical readings); None when no declared marker is in the capture."""
    labels = [label for label in links if label in capture.labels and links[label] > 0]
    if not labels or len(readings) < FEWEST:
        return None
    origins = model.link_poses(readings)[:, :, :3, 3]
    measured = max(spread(capture.marker(label)[:len(readings)]) for label in labels)
    nominal, link = max((spread(origins[:, links[label]]), links[label]) for label in labels)
    return measured, nominal, link


def spread_problem(measured: float, nominal: float) -> str | None:
    """``"small"`` or ``"large"`` when the measured spread is off the nominal by more than :data:`SPREAD_FACTOR`."""
    if not (np.isfinite(measured) and np.isfinite(nominal)):
        return None
    if nominal >= SMALLEST and measured < nominal / SPREAD_FACTOR:
        return "small"
    if measured > SPREAD_FACTOR * nominal + TOOL_REACH:
        return "large"
    return None


def check_pose_spread(path, key: str, pose_set, capture, model, readings: np.ndarray, markers: dict, tcp) -> None:
    """Refuse (naming ``path``, ``key`` and the length unit) a pose set whose markers spread :data:`SPREAD_FACTOR`
    times less or more than the nominal ``model``'s links at ``readings`` (physical, SI). ``markers``: the session's
    link -> labels; ``tcp``: the tool point marker (on the last link) or None."""
    from .declaration import fail

    links = {label: link for source in (markers, pose_set.markers) for link, labels in source.items() for label in labels}
    if pose_set.tcp_marker or tcp:
        links.setdefault(pose_set.tcp_marker or tcp, model.n_joints)
    found = spreads(model, readings, capture, links)
    problem = None if found is None else spread_problem(found[0], found[1])
    if problem is None:
        return
    measured, nominal, link = found
    unit = (f"tables.{pose_set.table.layout.name}: length_unit = \"{pose_set.table.layout.length_unit}\""
            if pose_set.table is not None else f"the capture's positions read in {capture.units_read}")
    raise fail(path, f"{key}: capture", f"the markers of '{pose_set.capture.name}' spread {measured * 1e3:.3g} mm about "
                                        f"their centre over the {len(readings)} poses, where the nominal {model.name} "
                                        f"moves link{link} {nominal * 1e3:.3g} mm at their readings; expected spreads "
                                        f"within a factor of {SPREAD_FACTOR:g} ({problem} by "
                                        f"{max(measured, nominal) / max(min(measured, nominal), 1e-12):.3g} times): is "
                                        f"the length unit right ({unit}), and joint_units?")
