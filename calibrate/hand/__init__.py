"""The hand: the model of the seed's Table 3.1, the dorsum frame, finger and whole-hand fits, glove sensors, writers
(tracking a calibrated hand through a trial is the observation stage, :mod:`calibrate.observe`)."""

from __future__ import annotations

from ..lazy import namespace

__getattr__, __dir__, __all__ = namespace(__name__, {
    ".model": ["Finger", "HandModel", "load_hand"],
    ".outputs": ["run_hand", "write_hand_outputs", "write_hand_report"],
    ".pipeline": ["HandCalibration", "HandOptions", "calibrate_hand"],
})
