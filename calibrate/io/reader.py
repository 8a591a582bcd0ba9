"""Reading a capture file of any supported kind into a :class:`~calibrate.io.capture.Capture`."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import CaptureFormatError
from .bag_layout import BAG_SUFFIXES, BagSource
from .c3d import read_c3d, read_c3ds
from .capture import Capture
from .table import TABLE_SUFFIXES, WORKSPACE, TableSource, read_table


def _within_workspace(capture: Capture, path) -> Capture:
    """The capture, refused when a marker sample lies beyond ``WORKSPACE`` of the origin (a corrupt value: no
    capture volume reaches it, and it would overflow the fits' sums)."""
    import numpy as np

    far = np.abs(np.nan_to_num(capture.positions, nan=0.0)) > WORKSPACE
    if far.any():
        frame, marker, axis = (int(i[0]) for i in np.nonzero(far))
        raise CaptureFormatError(f"{path}: frame {frame + 1}, marker '{capture.labels[marker]}': coordinate "
                                 f"{'xyz'[axis]} is {capture.positions[frame, marker, axis]:.3g} m, beyond {WORKSPACE:g} m "
                                 "of the capture origin; expected a position in the capture volume (a corrupt file?)")
    return capture


def read_capture(source: str | os.PathLike | TableSource | BagSource, *, allow_truncated: bool = False) -> Capture:
    """Read a motion-capture recording into a :class:`Capture` (metres, NaN for missing samples).

    Parameters
    ----------
    source : path-like, TableSource or BagSource
        A C3D file (:func:`read_c3d`, isolated reader), the rows of a tabular capture with
        their declaration (:class:`~calibrate.io.table.TableSource`), or a ROS bag with its
        declaration (:class:`~calibrate.io.bag_layout.BagSource`), as a session gives them:
        ``Sweep.source``, ``PoseSet.source``.
    allow_truncated : bool
        C3D only: read the whole frames of a truncated file with a warning instead of refusing it.

    Raises
    ------
    CaptureFormatError
        The file cannot be read as declared; a table given by its path alone (its columns and
        units are declared in ``session.toml``, ``[tables.<name>]``); a bag likewise.
    """
    if isinstance(source, TableSource):
        return read_table(source)
    if isinstance(source, BagSource):
        from .bag import read_bag      # the bag reader imports rosbags when a bag is read, not before

        return _within_workspace(read_bag(source), source.path)
    path = Path(source)
    if path.suffix.lower() in BAG_SUFFIXES:
        raise CaptureFormatError(f"{path}: a ROS bag is read through its declaration ([bags.<name>] in session.toml "
                                 "says its topics); expected a C3D file here, or a session's sweep or poses")
    if path.suffix.lower() in TABLE_SUFFIXES:
        raise CaptureFormatError(f"{path}: a table is read through its declaration ([tables.<name>] in session.toml "
                                 "says its columns and units); expected a C3D file here, or a session's sweep or poses")
    return _within_workspace(read_c3d(path, allow_truncated=allow_truncated), path)


def read_captures(sources, *, allow_truncated: bool = False) -> list[Capture]:
    """:func:`read_capture` for each source, the C3D files in one isolated child (:func:`read_c3ds`).

    Returns the captures in the order of ``sources``; raises as :func:`read_capture` for the first
    source that cannot be read (tables are checked first, then the C3D files).
    """
    sources = list(sources)
    out: list[Capture | None] = [None] * len(sources)
    c3d = []
    for k, source in enumerate(sources):
        if isinstance(source, (TableSource, BagSource)) or Path(source).suffix.lower() in TABLE_SUFFIXES + BAG_SUFFIXES:
            out[k] = read_capture(source, allow_truncated=allow_truncated)
        else:
            c3d.append(k)
    for k, capture in zip(c3d, read_c3ds([sources[k] for k in c3d], allow_truncated=allow_truncated)):
        out[k] = _within_workspace(capture, sources[k])
    return out
