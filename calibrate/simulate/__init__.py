"""Synthetic arm and hand sessions with their truth (beside the data flow: it makes what the readers consume)."""

from __future__ import annotations

from ..lazy import namespace

__getattr__, __dir__, __all__ = namespace(__name__, {
    ".arm": ["ArmSimulationOptions", "SimulatedArm", "simulate_arm", "write_arm_session"],
    ".bag": ["write_bag_session", "write_body_bags"],
    ".hand": ["HandSimulationOptions", "SimulatedHand", "simulate_hand", "write_hand_session"],
    ".tracker": ["TrackerSession", "write_tracker_session"],
    ".trial": [
        "SimulatedTrial", "TrialOptions", "hand_truth_of", "load_hand_truth", "simulate_trial", "true_track_model",
        "write_trial",
    ],
})
