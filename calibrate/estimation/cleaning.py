"""Cleaning a capture before any fit, from continuity alone: label swaps exchanged back, spikes left out.

Shared by the arm and the hand pipelines and by every method (the thesis method included):
it only uses that markers move smoothly between frames. Stepwise captures (stops of a tracker)
have no continuity to judge and are not cleaned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .noise import capture_noise, noise_levels, remeasured
from .robust import marker_spikes, runs_text
from .swaps import repair_swaps


@dataclass(frozen=True, eq=False)
class Cleaning:
    """What cleaning changed in one capture.

    Attributes
    ----------
    swaps : tuple of (str, str, int, int)
        Labels exchanged back: (label a, label b, first frame, last frame), 0-based inclusive.
    spikes : dict
        Label -> frame indices (0-based) of the samples left out as spikes.
    noise : float
        The capture's per-coordinate marker noise (median over the markers), m.
    levels : ndarray, shape (n_markers,), or None
        Each marker's :func:`~calibrate.estimation.noise.noise_level` in the cleaned paths, m (0
        where it cannot be told); None when the capture was not cleaned (stepwise, too short, no noise).
    """

    swaps: tuple = ()
    spikes: dict = field(default_factory=dict)
    noise: float = 0.0
    unresolved: tuple = ()   #: (label a, label b, first frame): an exchange with no exchange back seen, not repaired
    levels: np.ndarray | None = None

    @property
    def changed(self) -> bool:
        return bool(self.swaps or self.spikes)   # an unresolved exchange changes nothing

    def unresolved_warnings(self, where: str) -> list[str]:
        """One line per label exchange left unrepaired (a reason for a suspect verdict too)."""
        return [f"{where}: markers '{a}' and '{b}' exchanged their labels once, at frame {first + 1}, and no second "
                "exchange was seen: the labels are wrong either before or after it (from the start of the capture, or "
                "to its end, or until an exchange hidden by an occlusion); not repaired: check their labels"
                for a, b, first in self.unresolved]

    def warnings(self, where: str) -> list[str]:
        """One line per swap and one for the spikes, for a capture described as ``where``."""
        out = [f"{where}: markers '{a}' and '{b}' had their labels exchanged in frames {first + 1}-{last + 1}; "
               "they were swapped back"
               for a, b, first, last in self.swaps]
        out += self.unresolved_warnings(where)
        if self.spikes:
            total = sum(len(frames) for frames in self.spikes.values())
            worst = sorted(self.spikes.items(), key=lambda item: -len(item[1]))
            shown = ", ".join(f"'{label}' {len(frames)} (frames {runs_text(frames, limit=3)})" for label, frames in worst[:3])
            out.append(f"{where}: {total} spike(s) left out, samples far from what their neighbours in time predict: "
                       f"{shown}{', ...' if len(worst) > 3 else ''}")
        return out


def clean(positions: np.ndarray, labels, *, stepwise: bool = False, noise: float | None = None,
          levels: np.ndarray | None = None) -> tuple[np.ndarray, Cleaning]:
    """Positions (n_frames, n_markers, 3) with swaps exchanged back and spikes set missing, and what changed.

    The input is not modified; it is returned as is when nothing changed. ``noise``: the capture's
    :func:`capture_noise` and ``levels`` its markers' :func:`noise_levels`, when the caller has them
    for these very positions (each marker's spikes are judged against its own level; a marker's
    level is measured again only where a swap or its spikes changed its path).
    """
    if noise is None:
        levels = noise_levels(positions) if levels is None else levels
        noise = capture_noise(positions, levels)
    if stepwise or len(positions) < 5 or not noise > 0:
        return positions, Cleaning(noise=noise)
    repaired, swaps = repair_swaps(positions, noise)
    changed = sorted({m for s in swaps if s.closed for m in (s.a, s.b)})     # their paths changed
    levels = remeasured(noise_levels(positions) if levels is None else levels, repaired, changed)
    masks = marker_spikes(repaired, np.where(levels > 0, levels, noise))
    flagged = {}
    spiked = np.flatnonzero(masks.any(axis=0))
    for m in spiked:
        flagged[labels[m]] = np.flatnonzero(masks[:, m])
        repaired[masks[:, m], m] = np.nan
    levels = remeasured(levels, repaired, spiked)
    note = Cleaning(swaps=tuple((labels[s.a], labels[s.b], s.first, s.last) for s in swaps if s.closed),
                    spikes=flagged, noise=noise,
                    unresolved=tuple((labels[s.a], labels[s.b], s.first) for s in swaps if not s.closed),
                    levels=levels)
    return (repaired if note.changed else positions), note
