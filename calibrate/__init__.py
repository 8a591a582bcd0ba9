"""calibrate: kinematic calibration of robot arms and human hands from motion-capture recordings.

The public entry points are re-exported here; each lives in the module named after its concept.
"""

from .capture import Capture, read_c3d, write_c3d
from .errors import CalibrationError, CaptureFormatError, FitError, ModelError, SessionError
from .models import SerialChain, load_model
from .session import ArmSession, load_arm_session
from .validate import ValidationResult, validate

__version__ = "0.1.0"

__all__ = ["ArmSession", "CalibrationError", "Capture", "CaptureFormatError", "FitError", "ModelError",
           "SerialChain", "SessionError", "ValidationResult", "load_arm_session", "load_model", "read_c3d", "validate",
           "write_c3d", "__version__"]
