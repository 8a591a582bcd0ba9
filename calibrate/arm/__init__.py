"""The arm: the calibration pipeline, the session-wide refinement, validation, batches, compensation and the arm's writers."""

from __future__ import annotations

from ..lazy import namespace

__getattr__, __dir__, __all__ = namespace(__name__, {
    ".batch": ["BatchResult", "calibrate_sessions"],
    ".compensate": [
        "Compensation", "CompensationError", "CompensationModel", "compensate", "compensate_program",
        "compensate_targets", "model_from_calibration", "read_compensation_model",
    ],
    ".coupled": ["physical_session"],
    ".exports": ["export_texts", "ur_calibration_yaml"],
    ".origins": ["CalibratedOrigins", "calibrated_origins"],
    ".outputs": ["ArmOutputs", "write_arm_outputs", "write_arm_results", "write_report"],
    ".pipeline": ["ArmCalibration", "ArmOptions", "calibrate_arm"],
    ".posed": ["PoseFit", "PoseResiduals"],
    ".spec": ["Spec", "SpecError", "SpecResult", "judge", "load_spec"],
    ".urdf": ["robot_urdf_text"],
    ".validate": ["ValidationInputError", "ValidationResult", "WrongRobotError", "check_same_robot", "validate"],
})
