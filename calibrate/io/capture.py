"""Motion-capture recordings: the :class:`Capture` value, whatever file it came from.

Conventions, stated once for the whole project: time is the first axis, positions are in
metres in the capture (laboratory) frame, and a missing sample is NaN in all three
coordinates. ``positions`` has shape ``(n_frames, n_markers, 3)``. The readers (:mod:`.c3d`)
turn what real files write into this one convention and record what they had to interpret in
``Capture.warnings``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: metres per length unit, as files spell them
UNIT_SCALE = {"mm": 1e-3, "millimeter": 1e-3, "millimetre": 1e-3, "millimeters": 1e-3,
               "cm": 1e-2, "centimeter": 1e-2, "centimetre": 1e-2,
               "m": 1.0, "meter": 1.0, "metre": 1.0, "meters": 1.0, "metres": 1.0,
               "in": 0.0254, "inch": 0.0254, "inches": 0.0254}


@dataclass(frozen=True, eq=False)
class AnalogChannel:
    """One analog channel, already scaled to its unit.

    Attributes
    ----------
    name : str
        Unique, usable channel name (``label`` keeps the file's text).
    unit : str
        ANALOG:UNITS entry of the channel, as written in the file ('' when absent).
    rate : float
        Sampling rate in Hz.
    samples : ndarray, shape (n_samples,)
        Values in ``unit``; sample k is at time ``first_time + k / rate``.
    label : str
        The label exactly as written in the file.
    """

    name: str
    unit: str
    rate: float
    samples: np.ndarray
    label: str = ""


@dataclass(frozen=True)
class Event:
    """A labelled instant of the recording (C3D EVENT group)."""

    label: str
    time: float  #: seconds from the start of the recording (frame 1)
    context: str = ""


@dataclass(frozen=True, eq=False)
class Capture:
    """A motion-capture recording in SI units.

    Attributes
    ----------
    labels : tuple of str
        Unique, usable marker labels, one per marker.
    positions : ndarray, shape (n_frames, n_markers, 3)
        Marker positions in metres in the capture frame; NaN where a sample is missing.
    rate : float
        Frame rate in Hz.
    first_frame : int
        Number of the first frame in the recording, 1-based as in the C3D header.
    analogs : tuple of AnalogChannel
    events : tuple of Event
    source : str or None
        File the capture was read from.
    warnings : tuple of str
        What had to be interpreted or guessed while reading.
    original_labels : tuple of str
        Marker labels exactly as written in the file (same order as ``labels``).
    units_read : str
        POINT:UNITS as found in the file (entries joined by ',' when per point).
    stops : bool
        Frames are stops of a stepwise sweep or static poses (the robot still at each), not a
        time series; ``rate`` is then nominal.
    spread : ndarray, shape (n_frames, n_markers, 3), or None
        Stops reduced from a time series (a ROS bag's still windows): the robust standard deviation
        per coordinate of the samples each stop's median was taken over, m (NaN where unseen).
    """

    labels: tuple[str, ...]
    positions: np.ndarray
    rate: float
    first_frame: int = 1
    analogs: tuple[AnalogChannel, ...] = ()
    events: tuple[Event, ...] = ()
    source: str | None = None
    warnings: tuple[str, ...] = ()
    original_labels: tuple[str, ...] = field(default=())
    units_read: str = "m"
    stops: bool = False
    spread: np.ndarray | None = None

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions, dtype=float)
        if positions.ndim != 3 or positions.shape[2] != 3:
            raise ValueError(f"positions must have shape (n_frames, n_markers, 3), got {positions.shape}")
        if positions.shape[1] != len(self.labels):
            raise ValueError(f"{len(self.labels)} labels for {positions.shape[1]} markers")
        if len(set(self.labels)) != len(self.labels):
            raise ValueError("marker labels must be unique")
        if not (self.rate > 0 and math.isfinite(self.rate)):
            raise ValueError(f"frame rate must be positive, got {self.rate}")
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "labels", tuple(self.labels))
        if not self.original_labels:
            object.__setattr__(self, "original_labels", tuple(self.labels))

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def n_markers(self) -> int:
        return self.positions.shape[1]

    @property
    def first_time(self) -> float:
        """Time of the first frame in seconds from the start of the recording."""
        return (self.first_frame - 1) / self.rate

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds, shape (n_frames,)."""
        return self.first_time + np.arange(self.n_frames) / self.rate

    @property
    def name(self) -> str:
        return Path(self.source).name if self.source else "<capture>"

    def index(self, label: str) -> int:
        """Index of a marker by its usable label or by its label as written in the file."""
        if label in self.labels:
            return self.labels.index(label)
        if label in self.original_labels:
            return self.original_labels.index(label)
        raise KeyError(f"{self.name}: no marker '{label}' (markers: {', '.join(self.labels) or 'none'})")

    def marker(self, label: str) -> np.ndarray:
        """Path of one marker, shape (n_frames, 3), metres, NaN where missing."""
        return self.positions[:, self.index(label), :]

    def analog(self, name: str) -> AnalogChannel:
        for channel in self.analogs:
            if name in (channel.name, channel.label):
                return channel
        raise KeyError(f"{self.name}: no analog channel '{name}'")

    def analog_at_frames(self, name: str) -> np.ndarray:
        """An analog channel sampled at the frame times (linear interpolation), shape (n_frames,)."""
        channel = self.analog(name)
        t = self.first_time + np.arange(channel.samples.size) / channel.rate
        return np.interp(self.times, t, channel.samples)

    def missing_share(self) -> np.ndarray:
        """Share of missing samples per marker, shape (n_markers,)."""
        if self.n_frames == 0:
            return np.zeros(self.n_markers)
        return np.isnan(self.positions).any(axis=2).mean(axis=0)


def usable_labels(original: list[str], count: int, stem: str) -> tuple[list[str], list[str]]:
    """Unique, usable labels from a file's labels.

    Whitespace is stripped; a subject prefix (``Matt:C7``) is dropped when the labels stay
    unique without it; a label seen before gets a ``_2``, ``_3`` ... suffix; an empty or
    missing label becomes ``<stem><index>`` (1-based), never taking a name the file uses.

    Returns
    -------
    labels, original : list of str
        The usable labels and the file's text, both of length ``count``.
    """
    original = (list(original) + [""] * count)[:count]
    stripped = [text.strip() for text in original]
    unprefixed = [text.split(":", 1)[1].strip() if ":" in text else text for text in stripped]
    non_empty = [text for text in unprefixed if text]
    base = unprefixed if len(set(non_empty)) == len(non_empty) else stripped
    labels: list[str] = [""] * count
    seen: set[str] = set()
    for i in sorted(range(count), key=lambda k: not base[k]):  # named labels first
        text = base[i] or f"{stem}{i + 1}"
        candidate, k = text, 2
        while candidate in seen:
            candidate, k = f"{text}_{k}", k + 1
        seen.add(candidate)
        labels[i] = candidate
    return labels, original


# ---------------------------------------------------------------------------------------------
# summary

def describe(capture: Capture) -> dict:
    """A plain summary of a capture for people and scripts (what ``calibrate inspect`` shows).

    Durations are in seconds, shares in [0, 1]; units are given as read and as converted.
    """
    missing = capture.missing_share()
    return {
        "file": capture.source,
        "markers": capture.n_markers,
        "frames": capture.n_frames,
        "rate_hz": capture.rate,
        "first_frame": capture.first_frame,
        "duration_s": capture.n_frames / capture.rate,
        "units_read": capture.units_read,
        "units_converted": "m",
        "missing_share": float(np.isnan(capture.positions).any(axis=2).mean()) if capture.positions.size else 0.0,
        "marker_missing": [{"label": label, "original": original, "missing_share": float(share)}
                           for label, original, share in zip(capture.labels, capture.original_labels, missing)],
        "analogs": [{"name": c.name, "unit": c.unit, "rate_hz": c.rate, "samples": int(c.samples.size)}
                    for c in capture.analogs],
        "events": [{"label": e.label, "context": e.context, "time_s": e.time} for e in capture.events],
        "warnings": list(capture.warnings),
    }
