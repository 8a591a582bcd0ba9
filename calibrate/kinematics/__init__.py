"""Kinematics: rotations and frames, serial chains (DH tables, URDF, example-robot-data, a simulator's truth.json) and
axis lines to DH/Hayati rows.

The only folder that parses URDF (a plain serial one directly, anything else through Pinocchio).
"""

from .chain import (
    PRISMATIC,
    REVOLUTE,
    DHRow,
    Joint,
    SerialChain,
    chain_from_dh,
    load_dh_toml,
    load_model,
    load_truth,
    load_urdf,
)
from .dh import DHResult, ParallelThresholds, dh_chain_rows, dh_from_axes, parameter_status

__all__ = ["DHResult", "DHRow", "Joint", "PRISMATIC", "ParallelThresholds", "REVOLUTE", "SerialChain", "chain_from_dh",
           "dh_chain_rows", "dh_from_axes", "load_dh_toml", "load_model", "load_truth", "load_urdf", "parameter_status"]

from ..lazy import submodule_getattr  # noqa: E402

__getattr__ = submodule_getattr(__name__)
