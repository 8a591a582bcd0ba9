"""calibrate: kinematic calibration of robot arms and human hands from motion-capture recordings.

The documented API. Units are SI inside (metres, radians, seconds; time is the first array
axis, a missing sample is NaN); millimetres and degrees appear only in files, on the command
line and in reports.

- :func:`read_capture` / :func:`read_c3d`: a motion-capture file to a :class:`Capture` (metres).
- :func:`load_arm_session`, :func:`load_hand_session`: a validated session folder.
- :func:`load_model`: a nominal robot (DH table, URDF, example-robot-data name) as a :class:`SerialChain`.
- :func:`calibrate_arm` -> :class:`ArmCalibration` (DH/Hayati rows in m and rad), written by
  :func:`write_arm_outputs` (judged against a tolerance spec from :func:`load_spec`);
  :func:`validate` judges it against a nominal, at held-out poses, or both (SI results).
- :func:`calibrate_hand` -> :class:`HandCalibration`, written by :func:`write_hand_outputs`.
- :mod:`calibrate.ik`: geometric Jacobians, closed-loop inverse kinematics (:func:`solve_ik`) and
  the gain bounds of the seed's Theorems 1-2 (:func:`gain_bounds`); :func:`compensate` turns a
  calibration into joint commands (or targets) for a controller that believes the nominal model.
- :func:`track_hand` (a ``calibrate hand`` folder and a trial C3D) -> :class:`Track`: every finger's
  angles through the trial, written by :func:`write_track_outputs`.
- :mod:`calibrate.simulate`: synthetic sessions with their truth.

The folders are the stages of the data flow (see docs/architecture.md): ``io``
(files in and out), ``kinematics`` (chains, DH), ``estimation`` (fits that know nothing of arms
or hands), ``arm`` and ``hand`` (the pipelines and their writers), ``observe`` (tracking a calibrated
hand through a trial), ``simulate``.
"""

from __future__ import annotations

from .lazy import namespace

__getattr__, __dir__, __all__ = namespace(__name__, {
    ".arm": [
        "ArmCalibration", "ArmOptions", "Compensation", "CompensationError", "ValidationResult", "calibrate_arm",
        "compensate", "load_spec", "validate", "write_arm_outputs",
    ],
    ".errors": ["CalibrationError", "CaptureFormatError", "FitError", "ModelError", "SessionError"],
    ".hand": ["HandCalibration", "HandOptions", "calibrate_hand", "write_hand_outputs"],
    ".ik": ["CLIKOptions", "GainBounds", "IKResult", "Task", "gain_bounds", "geometric_jacobian", "solve_ik"],
    ".io": [
        "ArmSession", "Capture", "HandSession", "load_arm_session", "load_hand_session", "read_c3d", "read_capture",
        "write_c3d",
    ],
    ".kinematics": ["SerialChain", "load_model"],
    ".observe": ["Track", "TrackOptions", "track_hand", "write_track_outputs"],
    ".version": ["__version__"],
}, subpackages=('arm', 'estimation', 'hand', 'ik', 'io', 'kinematics', 'observe', 'simulate'))
