"""The scale of the captures: a known length fixes it, the nominal's lengths measure it (issue 27, item 5).

A capture system off in scale (a wrong wand length, a tracker's wavelength compensation off) scales
every marker path by one factor; a marker-only calibration then fits the robot scaled as a whole, as
well as the true one, and nothing in the residuals shows it (0.5 % is 5 mm at a metre). Two remedies:

- ``[scale_bar]``: two markers a known distance apart (a scale bar, a wand; certified length and its
  standard deviation) seen in the session's captures or a capture of its own. Their distance is
  measured per capture (median-screened, the mean over frames), the captures pooled, and every
  capture is scaled by declared / measured before the calibration: the result is in the bar's
  scale, with the factor and its standard deviation reported. That standard deviation moves every
  length of the result together (the lengths, the base's translation, the markers' and the tool's
  positions, a prismatic joint's offsets; never an angle): :func:`with_scale_covariance` adds it to
  the refinement's covariance, so the parameters' and the tool point's stds include it. Captures
  whose bar lengths disagree with one another beyond their sigmas (and by more than
  ``SCALE_SPREAD`` of the length) cannot share one factor: the calibration fails with the lengths.
- Without a bar, :func:`common_scale` reports the identified lengths' common scale to the nominal's
  with its standard deviation (their scatter about it): an assembled robot's lengths differ from
  the nominal's by millimetres of either sign, a scale by a common share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import SessionError

#: a frame's bar length farther from the capture's median than this many MADs is a glitch, left out
ROBUST_MADS = 5.0
#: captures whose bar lengths differ beyond their sigmas and by more than this share of the length fail
SCALE_SPREAD = 5e-4
#: a capture holding the bar in fewer frames is not used
MIN_FRAMES = 10
#: a bar whose length varies from frame to frame by more than this (std, m) or this share of it is not rigid
RIGID_SPREAD, RIGID_SHARE = 1e-3, 2e-3
#: a scale known to worse than this (relative std) is said: the parameters' stds, which carry it, are dominated by it
LOOSE_FACTOR = 2e-4


@dataclass(frozen=True)
class ScaleReading:
    """What the scale bar said: the factor every capture was scaled by, with its evidence (SI)."""

    markers: tuple[str, str]
    length: float                 #: declared, m
    length_std: float             #: declared, m
    measured: float               #: pooled over the captures, m, before scaling
    measured_std: float
    factor: float                 #: length / measured: what the captures were multiplied by
    factor_std: float
    captures: tuple               #: per capture: (name, measured m, std m, frames)
    consistent: bool              #: the captures agree within their sigmas (or SCALE_SPREAD)
    rigid: bool = True            #: the distance stays within RIGID_SPREAD from frame to frame in every capture
    spread: float = 0.0           #: the largest frame-to-frame spread of the distance, m

    def to_dict(self) -> dict:
        return {"markers": list(self.markers), "length_m": self.length, "length_std_m": self.length_std,
                "measured_m": self.measured, "measured_std_m": self.measured_std, "factor": self.factor,
                "factor_std": self.factor_std, "consistent": self.consistent,
                "captures": [{"capture": name, "measured_m": value, "std_m": std, "frames": frames}
                             for name, value, std, frames in self.captures]}

    def lines(self) -> list[str]:
        """The summary's lines."""
        return [f"scale bar {self.markers[0]}-{self.markers[1]}: {self.length * 1e3:.3f} ± {self.length_std * 1e3:.3f} mm "
                f"declared, {self.measured * 1e3:.3f} ± {self.measured_std * 1e3:.3f} mm measured in "
                f"{len(self.captures)} capture(s): every capture scaled by {self.factor:.6f} ± {self.factor_std:.6f}"]

    def notes(self) -> tuple[list[str], list[str]]:
        """(failed, warnings) of the reading."""
        failed, warnings = [], []
        if not self.rigid:
            failed.append(f"the scale bar {self.markers[0]}-{self.markers[1]}: the markers' distance varies by "
                          f"{self.spread * 1e3:.2f} mm (std) from frame to frame: they are not on one rigid bar (labels "
                          "of markers on two links, or of another marker?)")
        if self.factor_std > LOOSE_FACTOR:
            warnings.append(f"the scale bar fixes the scale only to ±{self.factor_std:.1e} (±{self.factor_std * 1e3:.2f} mm "
                            "at a metre), more than the residuals allow: it dominates the lengths' and the tool point's "
                            "standard deviations (a longer or better-known bar, or more frames of it)")
        if not self.consistent:
            shown = ", ".join(f"{name} {value * 1e3:.3f} ± {std * 1e3:.3f} mm" for name, value, std, _ in self.captures)
            failed.append(f"the scale bar {self.markers[0]}-{self.markers[1]} measured different lengths in the captures "
                          f"({shown}): the capture system's scale changed between them (recalibrated, or a camera "
                          "moved?) or the bar did; one factor cannot fix them")
        if abs(self.factor - 1.0) > 3.0 * self.factor_std:
            warnings.append(f"the capture system read the scale bar {100 * abs(1 / self.factor - 1):.3f} % "
                            f"{'long' if self.factor < 1 else 'short'}: every capture was scaled by {self.factor:.6f} "
                            "before the calibration; recalibrate the capture system (its wand length)")
        return failed, warnings


def bar_length(capture, markers) -> tuple[float, float, int, float] | None:
    """The mean distance of the two markers over a capture's frames (glitches screened), its std, the frames used,
    and the distance's spread from frame to frame."""
    if not all(label in capture.labels for label in markers):
        return None
    a, b = (capture.marker(label) for label in markers)
    distance = np.linalg.norm(a - b, axis=1)
    distance = distance[np.isfinite(distance)]
    if distance.size < MIN_FRAMES:
        return None
    median = float(np.median(distance))
    spread = 1.4826 * float(np.median(np.abs(distance - median)))
    kept = distance[np.abs(distance - median) <= ROBUST_MADS * max(spread, 1e-9)]
    std = float(kept.std(ddof=1)) if kept.size > 1 else 0.0
    return float(kept.mean()), std / math.sqrt(kept.size), int(kept.size), std


def measure_scale(bar, named: dict) -> ScaleReading:
    """The :class:`ScaleReading` of ``bar`` (:class:`calibrate.io.session.ScaleBar`) over captures by name."""
    read = [(name, *measured) for name, capture in named.items()
            if (measured := bar_length(capture, bar.markers)) is not None]
    found = [entry[:4] for entry in read]
    rigid = all(spread <= max(RIGID_SPREAD, RIGID_SHARE * bar.length) for *_, spread in read)
    if not found:
        where = f"its capture {bar.capture.name}" if bar.capture is not None else "any capture of the session"
        raise SessionError(f"[scale_bar]: markers '{bar.markers[0]}' and '{bar.markers[1]}' are not both seen in at least "
                           f"{MIN_FRAMES} frames of {where}; expected the two markers of the bar, labelled as declared")
    values = np.array([value for _, value, _, _ in found])
    stds = np.maximum(np.array([std for _, _, std, _ in found]), 1e-9)
    weights = 1.0 / stds ** 2
    pooled = float((weights * values).sum() / weights.sum())
    pooled_std = float(math.sqrt(1.0 / weights.sum()))
    consistent = True
    if len(found) > 1:
        chi2 = float((weights * (values - pooled) ** 2).sum())
        dof = len(found) - 1
        scatter = float(values.std(ddof=1))
        pooled_std = max(pooled_std, scatter / math.sqrt(len(found)))      # the captures' scatter, when larger
        consistent = chi2 <= dof + 3.0 * math.sqrt(2.0 * dof) or float(np.ptp(values)) <= SCALE_SPREAD * bar.length
    factor = bar.length / pooled
    factor_std = factor * math.hypot(bar.std / bar.length, pooled_std / pooled)
    return ScaleReading(markers=bar.markers, length=bar.length, length_std=bar.std, measured=pooled,
                        measured_std=pooled_std, factor=factor, factor_std=factor_std,
                        captures=tuple((name, value, std, frames) for name, value, std, frames in found),
                        consistent=consistent, rigid=rigid,
                        spread=max(spread for *_, spread in read))


def session_captures(session, given: dict | None) -> dict:
    """Every capture the session names (sweeps, poses, validation, the bar's own) by file name, read once."""
    from ..io.reader import read_capture, read_captures

    given = dict(given or {})
    sources = [(sweep.capture.name, sweep.source) for sweep in session.sweeps]
    sources += [(pose_set.capture.name, pose_set.source) for pose_set in session.poses]
    if session.validation is not None:
        sources.append((session.validation.capture.name, session.validation.source))
    unread = [(name, source) for name, source in dict(sources).items() if name not in given]
    given.update(zip((name for name, _ in unread), read_captures([source for _, source in unread])))
    bar = session.scale_bar
    if bar is not None and bar.capture is not None and bar.capture.name not in given:
        given[bar.capture.name] = read_capture(bar.capture)
    return given


def with_scale_bar(session, captures: dict | None) -> tuple[dict | None, ScaleReading | None]:
    """The captures scaled by the session's scale bar, and its reading; (captures, None) without one."""
    bar = session.scale_bar
    if bar is None:
        return captures, None
    named = session_captures(session, captures)
    measured = {bar.capture.name: named[bar.capture.name]} if bar.capture is not None else named
    reading = measure_scale(bar, measured)
    return {name: replace(capture, positions=capture.positions * reading.factor) for name, capture in named.items()}, reading


def common_scale(rows, nominal_rows, status, *, shortest: float = 0.05) -> dict | None:
    """The identified lengths' (a and d of at least ``shortest`` nominal) common scale to the nominal's:
    ``s = sum(m n) / sum(n n)`` with its standard deviation from their scatter about ``s n``; None with fewer
    than three such lengths."""
    pairs = [(getattr(row, key), getattr(ref, key)) for j, (row, ref) in enumerate(zip(rows, nominal_rows))
             for key in ("a", "d") if status[j].get(key, "identified") == "identified"
             and abs(getattr(ref, key)) >= shortest]
    if len(pairs) < 3:
        return None
    measured, nominal = np.array(pairs).T
    if not np.isfinite(measured).all():
        return None
    weight = float(nominal @ nominal)
    scale = float(measured @ nominal) / weight
    scatter = float(((measured - scale * nominal) ** 2).sum()) / (len(pairs) - 1)
    std = math.sqrt(scatter / weight)
    if not (math.isfinite(scale) and math.isfinite(std)):
        return None
    return {"to_nominal": scale, "std": std, "lengths": len(pairs), "shortest_m": shortest}


def length_direction(refinement, links: dict | None = None) -> np.ndarray:
    """How the refinement's parameters (the columns of its covariance) move when the capture scale grows by a
    share ``e``: ``e`` times this vector (G,). Lengths scale (the base's translation, the free ``a`` and ``d``,
    a prismatic joint's per-group offsets, the marker shifts and positions, m), angles do not (0).

    A length the gauge holds (``d1``, frame 0's offset along axis 1) cannot scale: the base moves along axis 1
    by ``e d1`` instead, and the markers of link 1 (``links``: label -> link 1..n), which turn about axis 1
    before ``d1``, back by as much. (The last row's lengths, also held, come after every marker's link frame.)"""
    from ..kinematics.chain import PRISMATIC

    base = np.asarray(refinement.base, dtype=float)
    held = 0.0 if (0, "d") in refinement.free else float(refinement.rows[0].d)
    blocks = [np.zeros(3), base[:3, 3] + held * base[:3, 2]]
    blocks.append(np.array([getattr(refinement.rows[j], key) if key in ("a", "d") else 0.0
                            for j, key in refinement.free]))
    blocks.append(np.array([refinement.offsets[key][0] if refinement.rows[key[1]].kind == PRISMATIC else 0.0
                            for key in refinement.extras.offsets]))
    blocks += [np.asarray(refinement.shifts[key][0], dtype=float) for key in _shift_keys(refinement)]
    blocks += [np.asarray(refinement.local[label], dtype=float) - (held * np.array([0.0, 0.0, 1.0])
                                                                   if (links or {}).get(label) == 1 else 0.0)
               for label in refinement.labels]
    return np.concatenate([np.ravel(b) for b in blocks])


def _shift_keys(refinement) -> list:
    """The keys of ``refinement.shifts`` in the order of its covariance's columns ((label, first group) pairs)."""
    return [(refinement.labels[m], first) for m, first in refinement.extras.shifts]


def with_scale_covariance(refinement, reading: "ScaleReading | None", links: dict | None = None):
    """The refinement with the scale bar's standard deviation in its covariance and its stds (unchanged without a
    bar or a covariance).

    The captures were scaled by the bar's factor ``f`` (std ``s_f``): a factor off by ``e f`` scales every length
    of the result by ``1 + e``, all together. So the covariance gains ``(s_f / f)^2 g g^T``, ``g`` the
    parameters' lengths (:func:`length_direction`, ``links`` the markers' links); the rows', offsets' and
    shifts' stds are read again from its diagonal. A 58 mm bar (factor std 3e-4) left a UR5's a2 seven of its
    stated stds off before."""
    if reading is None or refinement is None or refinement.covariance is None:
        return refinement
    share = reading.factor_std / reading.factor
    direction = length_direction(refinement, links)
    if direction.size != refinement.covariance.shape[0]:
        raise ValueError(f"the refinement's covariance has {refinement.covariance.shape[0]} columns, its parameters "
                         f"{direction.size}")
    from .model import spreads_of

    covariance = refinement.covariance + share ** 2 * np.outer(direction, direction)   # NaN (undetermined) stays NaN
    diagonal = np.diag(covariance)
    diagonal = np.where(np.isfinite(diagonal), np.maximum(diagonal, 0.0), np.nan)
    std, offsets, shifts = spreads_of(diagonal, refinement.free, refinement.extras, refinement.labels,
                                      len(refinement.std), [refinement.offsets[key][0] for key in refinement.extras.offsets],
                                      [refinement.shifts[key][0] for key in _shift_keys(refinement)])
    return replace(refinement, covariance=covariance, std=std, offsets=offsets, shifts=shifts)


def with_scale_std(std: list, rows, reading: "ScaleReading | None") -> list:
    """Closed-form standard deviations (per row, key -> std or None) with the bar's share of every ``a`` and ``d``
    (its relative std times the length) in quadrature; unchanged without a bar."""
    if reading is None:
        return std
    share = reading.factor_std / reading.factor
    out = []
    for row, entry in zip(rows, std):
        if entry is None:
            out.append(entry)
            continue
        entry = dict(entry)
        for key in ("a", "d"):
            if entry.get(key) is not None:
                entry[key] = math.hypot(entry[key], share * getattr(row, key))
        out.append(entry)
    return out
