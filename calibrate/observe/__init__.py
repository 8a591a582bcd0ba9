"""Observing a calibrated hand at work (the seed's observation stage): tracking its finger angles through a
trial (section 3.2) and, on top of the hand model (:mod:`calibrate.hand`), the inverse kinematics
(:mod:`calibrate.ik`) and the readers (:mod:`calibrate.io`)."""

from __future__ import annotations

from ..lazy import namespace

__getattr__, __dir__, __all__ = namespace(__name__, {
    ".track": ["FingerTrack", "Track", "TrackOptions", "track_hand", "track_trial"],
    ".track_model": ["TrackModel", "read_track_model"],
    ".track_outputs": ["write_track_outputs"],
})
