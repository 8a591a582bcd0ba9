"""Files in and out: captures (C3D through an isolated reader, tables by declaration), session files, atomic
writes and output folders, the checks of documents written and read back, HTML and URDF text.

The only folder that imports ezc3d and parses session files; nothing downstream reads a file.
"""

from .c3d import read_c3d, read_c3ds, write_c3d
from .c3d_layout import c3d_layout
from .capture import AnalogChannel, Capture, Event, describe
from .files import (
    atomic_directory,
    atomic_path,
    check_finite,
    check_output_folder,
    json_text,
    output_lock,
    read_json_document,
    sha256_of,
    write_text_atomic,
)
from .reader import read_capture, read_captures
from .sandbox import run_isolated
from .schemas import SCHEMAS, json_schema
from .session import (
    ArmSession,
    FingerSpec,
    HandSession,
    PoseSet,
    Sweep,
    Validation,
    channel_readings,
    load_arm_session,
    load_hand_session,
)
from .shape import check_shape
from .table import TableLayout, TableSource, read_table
from .table_writer import table_text

__all__ = ["AnalogChannel", "ArmSession", "Capture", "Event", "FingerSpec", "HandSession", "PoseSet", "SCHEMAS", "Sweep",
           "TableLayout", "TableSource", "Validation", "atomic_directory", "atomic_path", "c3d_layout", "channel_readings",
           "check_finite", "check_output_folder", "check_shape", "describe", "json_schema", "json_text", "load_arm_session",
           "load_hand_session", "output_lock", "read_c3d", "read_c3ds", "read_capture", "read_captures", "read_json_document", "read_table",
           "run_isolated", "sha256_of", "table_text", "write_c3d", "write_text_atomic"]

from ..lazy import submodule_getattr  # noqa: E402

__getattr__ = submodule_getattr(__name__)
