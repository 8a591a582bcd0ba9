"""C3D files: the isolated reader and the writer of :class:`~calibrate.io.capture.Capture` values.

C3D files written by real systems disagree on almost everything (see ``shared/c3d/SOURCES.md``
of the project's test data): missing samples come as NaN with residual -1, NaN with residual 0
or exact (0, 0, 0); POINT:UNITS is ``mm``, ``m``, empty, truncated or one entry per point;
POINT:LABELS is longer than the point count, continues in LABELS2, carries subject prefixes
or empty strings. :func:`read_c3d` turns each of these into the one convention of
:mod:`calibrate.io.capture` (metres, NaN for missing samples) and
records what it had to interpret in ``Capture.warnings``.

This is the only module that imports ezc3d. The file's structure is checked in Python first
(:mod:`.c3d_layout`); ezc3d then runs in a child process under a time and a memory limit sized
from the file (:mod:`.sandbox`), and what it returns is compared with the file's own layout, so
a file it would misread is refused rather than read wrong. ezc3d's ``ignore_bad_formatting``
mode can crash the interpreter on a corrupt file, so it is never used.
"""

from __future__ import annotations

import math
import os
import stat
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CaptureFormatError
from ..parallel import workers
from .c3d_layout import CHUNK_FRAMES, RATE_RANGE, Layout, c3d_layout
from .capture import UNIT_SCALE, AnalogChannel, Capture, Event, usable_labels
from .files import atomic_path
from .sandbox import megabytes, run_isolated, run_isolated_together
from .text import one_line

#: The largest frame count ezc3d writes and reads back faithfully (the header stores it in 16 bits).
MAX_C3D_FRAMES = 65535
#: an exact (0, 0, 0) sample is a dropout when its nearest seen neighbours lie farther from the
#: origin than ORIGIN_STEPS times the marker's median step per frame (and at least ORIGIN_FLOOR m)
ORIGIN_STEPS, ORIGIN_FLOOR = 5.0, 0.005


# ---------------------------------------------------------------------------------------------
# reading

def _param(parameters, group: str, key: str, default=None):
    return parameters.get(group, {}).get(key, default)


def _as_strings(value) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    return [str(v) for v in list(value)]


def _first_number(value, default: float) -> float:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        return default
    return float(arr[0]) if arr.size else default


def _labels_from(parameters, group: str, count: int) -> list[str]:
    """Labels of a group, continued in LABELS2, LABELS3, ... and cut to ``count``."""
    labels = _as_strings(_param(parameters, group, "LABELS"))
    k = 2
    while len(labels) < count and _param(parameters, group, f"LABELS{k}") is not None:
        labels += _as_strings(_param(parameters, group, f"LABELS{k}"))
        k += 1
    return labels[:count]


def _unit_scale(units: list[str], coords: np.ndarray, name: str) -> tuple[np.ndarray, str, list[str]]:
    """Metres per file unit for each point; the units as read; warnings.

    ``coords`` holds the valid coordinates (n_points, n_valid) used to guess a unit from
    magnitudes when the file does not say.
    """
    warnings: list[str] = []
    n_points = coords.shape[0]
    entries = [u.strip().lower() for u in units]
    as_read = ",".join(u.strip() for u in units) if len(set(entries)) > 1 else (units[0].strip() if units else "")
    if len(entries) == n_points and n_points > 1 and len(set(entries)) > 1:
        per_point = entries
    else:
        per_point = [entries[0] if entries else ""] * n_points
    scales = np.empty(n_points)
    for i, unit in enumerate(per_point):
        if unit in UNIT_SCALE:
            scales[i] = UNIT_SCALE[unit]
        elif len(unit) >= 2 and ("meters".startswith(unit) or "metres".startswith(unit)):
            scales[i] = 1.0
            warnings.append(f"{name}: POINT:UNITS '{one_line(unit)}' read as metres (a truncated 'meters')")
        else:
            sample = coords[i] if len(set(per_point)) > 1 else coords
            valid = np.abs(sample[np.isfinite(sample)])
            magnitude = float(np.median(valid)) if valid.size else 0.0
            scales[i] = 1e-3 if magnitude > 10.0 else 1.0
            what = "is empty" if not unit else f"'{one_line(unit)}' is not a length unit"
            warnings.append(f"{name}: POINT:UNITS {what}; guessed '{'mm' if scales[i] == 1e-3 else 'm'}' "
                            f"from the coordinate magnitudes (median |coordinate| {magnitude:.3g})")
    return scales, as_read, list(dict.fromkeys(warnings))


_GROUPS_READ = ("POINT", "ANALOG", "EVENT")


def _read_with_ezc3d(ezc3d, path: str) -> dict:
    try:
        c3d = ezc3d.c3d(path, extract_forceplat_data=False)
    except MemoryError:
        raise
    except (RuntimeError, OSError, ValueError, IndexError, TypeError) as exc:
        if "bad_alloc" in str(exc) or "length_error" in str(exc):  # C++ out of memory, through SWIG
            return {"error": "memory", "limit": None}
        return {"error": "ezc3d", "message": one_line(str(exc))[:300]}
    parameters = {group: {key: c3d["parameters"][group][key]["value"]
                          for key in c3d["parameters"][group] if key != "__METADATA__"}
                  for group in _GROUPS_READ if group in c3d["parameters"]}
    return {"parameters": parameters,
            "points": np.asarray(c3d["data"]["points"], dtype=float),
            "residuals": np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float),
            "analogs": np.asarray(c3d["data"]["analogs"], dtype=float),
            "first_frame": int(c3d["header"]["points"]["first_frame"]),
            "frame_rate": float(c3d["header"]["points"]["frame_rate"])}


def _extract(path: Path, plan: dict | None = None) -> dict:
    """Run ezc3d on a file and keep only plain data (arrays, lists): what :func:`read_c3d` needs.

    With a ``plan`` (files of more than 65535 frames, or a POINT:FRAMES stored as a float) the
    file is read in pieces: copies of its header and parameter section, each with the frame
    count of one piece written into the 16-bit fields, followed by that piece's frames.
    """
    import ezc3d  # the only place ezc3d is imported for reading

    if plan is None:
        return _read_with_ezc3d(ezc3d, str(path))
    import tempfile

    data = path.read_bytes()
    start, size = plan["data_start"], plan["frame_bytes"]
    head = bytearray(data[:start])
    pieces = []
    with tempfile.TemporaryDirectory(prefix="calibrate-c3d-") as folder:
        piece_path = os.path.join(folder, "piece.c3d")
        for first, count in plan["pieces"]:
            struct.pack_into("<HH", head, 6, 1, count)
            if plan["frames_at"] is not None:
                at, kind = plan["frames_at"]
                if kind == 4:  # a float count: rewritten as two 16-bit words of the same 4 bytes
                    struct.pack_into("<bBBHh", head, at, 2, 1, 2, count, 0)
                else:
                    struct.pack_into("<H", head, at, count)
            body = data[start + first * size:start + (first + count) * size]
            with open(piece_path, "wb") as handle:
                handle.write(bytes(head) + body + b"\0" * (-(len(head) + len(body)) % 512))
            piece = _read_with_ezc3d(ezc3d, piece_path)
            if "error" in piece:
                return piece
            piece["points"], piece["residuals"] = piece["points"][:, :, :count], piece["residuals"][:, :, :count]
            per_frame = piece["analogs"].shape[2] // max(1, piece["points"].shape[2])
            piece["analogs"] = piece["analogs"][:, :, :count * per_frame]
            pieces.append(piece)
    first = pieces[0]
    return {"parameters": first["parameters"], "first_frame": plan["first_frame"] - 1,
            "frame_rate": first["frame_rate"],
            **{key: np.concatenate([p[key] for p in pieces], axis=2) for key in ("points", "residuals", "analogs")}}


def _plan(layout: Layout, header_first: int, frames: int) -> dict | None:
    """How to read ``frames`` frames: None (one plain read) or the pieces of a read in parts."""
    kind = layout.frames_parameter[0] if layout.frames_parameter else None
    if frames <= MAX_C3D_FRAMES - 1 and kind != 4:
        return None
    frames_at = None
    if layout.frames_parameter:
        kind, dims, at = layout.frames_parameter
        if kind == 4 and dims != (1,):
            raise CaptureFormatError(
                f"{layout.name}: POINT:FRAMES is stored as a floating-point number without a dimension; the C3D "
                "library used here (ezc3d) reads only integer frame counts; re-export the file")
        frames_at = (at, 4) if kind == 4 else (at + 2 + len(dims), 2)
    pieces = [(k, min(CHUNK_FRAMES, frames - k)) for k in range(0, frames, CHUNK_FRAMES)]
    return {"data_start": layout.data_start, "frame_bytes": layout.frame_bytes, "pieces": pieces,
            "frames_at": frames_at, "first_frame": max(1, header_first)}


def _limits(layout: Layout, frames: int, size: int) -> tuple[float, int]:
    """The reader's time limit (s) and memory budget (bytes) for a file: sized from what it holds.

    ezc3d takes about 0.1 s per MB here and keeps about 210 bytes per point and frame and 17 per
    analog sample (measured on 16 and 8 MB files); the limits leave a margin of 20 and 3.
    """
    samples = frames * layout.analog_channels * layout.analog_per_frame
    timeout = 10.0 + 2.0 * size / 1e6
    memory = 256 * 1024 * 1024 + 2 * size + 600 * layout.points * frames + 60 * samples
    return timeout, memory


def _failure(name: str, raw: dict, timeout: float, memory: int) -> str:
    kind = raw["error"]
    if kind == "time":
        return (f"{name}: the C3D library did not finish reading the file within {raw['limit']:g} s (its time limit, "
                "10 s + 2 s per MB of file); the file is damaged")
    if kind == "memory":
        return (f"{name}: the C3D library needed more than its memory limit of {megabytes(memory)} for this file "
                "(256 MB + what its frames need); the file is damaged")
    if kind == "crash":
        how = f"killed by {raw['signal']}" if raw.get("signal") else f"exit status {raw.get('status')}"
        return f"{name}: the C3D library crashed while reading the file ({how}); the file is damaged"
    message = raw.get("message", "")
    if "not standard" in message or "iostream" in message:
        return (f"{name}: the parameter section is corrupt or non-standard; the file cannot be read safely "
                f"(ezc3d: {message})")
    return f"{name}: not a readable C3D file (ezc3d: {message})"


def _check_against_layout(name: str, raw: dict, layout: Layout, frames: int) -> None:
    """Refuse what ezc3d read when it does not match the file's own layout (it misread the frames)."""
    points, analogs = raw["points"], raw["analogs"]
    n_frames = points.shape[2]
    channels = analogs.shape[1] if analogs.ndim == 3 else 0
    per_frame = analogs.shape[2] // n_frames if analogs.ndim == 3 and n_frames else 0
    if n_frames == 0:
        return
    found, expected = [], []
    if points.shape[1] != layout.points:
        found.append(f"{points.shape[1]} points")
        expected.append(f"{layout.points} (POINT:USED)")
    if channels != layout.analog_channels or (channels and per_frame != layout.analog_per_frame):
        found.append(f"{channels} analog channels x {per_frame} samples per frame")
        expected.append(f"{layout.analog_channels} x {layout.analog_per_frame} (ANALOG:USED and the header)")
    if found:
        raise CaptureFormatError(
            f"{name}: the C3D library read {' and '.join(found)} where the file holds {' and '.join(expected)}: "
            "its frames would be misaligned, so the file cannot be read safely; re-export it")


def _origin_dropouts(xyz: np.ndarray, flagged: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Which exact (0, 0, 0) samples are missing rather than real, in metres.

    Vicon Workstation writes an unused marker as (0, 0, 0) with residual 0 in every frame, and
    some systems write a dropout so; but a real point may sit at the origin (a table whose home
    is the tracker's origin). A marker exactly at the origin in every frame it has is unused;
    otherwise a run of origin samples is a dropout when the marker's nearest seen samples
    before and after it are farther from the origin than :data:`ORIGIN_STEPS` times the
    marker's median step per frame times the frames between (and than :data:`ORIGIN_FLOOR`).

    Returns
    -------
    missing : ndarray of bool, shape (n_frames, n_markers)
    unused, dropouts : int
        Markers read as unused; origin samples read as dropouts in the other markers.
    """
    origin = (xyz == 0.0).all(axis=2) & ~flagged
    missing = np.zeros_like(origin)
    unused = dropouts = 0
    for m in np.flatnonzero(origin.any(axis=0)):
        seen = ~flagged[:, m] & ~origin[:, m]
        if not seen.any():
            missing[:, m] = origin[:, m]
            unused += 1
            continue
        path = xyz[:, m]
        both = seen[1:] & seen[:-1]
        step = float(np.median(np.linalg.norm(np.diff(path, axis=0)[both], axis=1))) if both.any() else 0.0
        seen_index = np.flatnonzero(seen)
        frames = np.flatnonzero(origin[:, m])
        breaks = np.flatnonzero(np.diff(frames) > 1)
        for run in np.split(frames, breaks + 1):
            a, b = run[0], run[-1]
            k = np.searchsorted(seen_index, a)
            neighbours = ([seen_index[k - 1]] if k > 0 else []) + ([seen_index[k]] if k < len(seen_index) else [])
            near = any(np.linalg.norm(path[n]) <= max(ORIGIN_FLOOR, ORIGIN_STEPS * step * (a - n if n < a else n - b))
                       for n in neighbours)
            if not near:
                missing[run, m] = True
                dropouts += len(run)
    return missing, unused, dropouts


def read_c3d(path: str | os.PathLike, *, allow_truncated: bool = False, isolate: bool = True,
             timeout: float | None = None) -> Capture:
    """Read a C3D file into a :class:`Capture` (metres, NaN for missing samples).

    Parameters
    ----------
    path : path-like
        The C3D file.
    allow_truncated : bool
        Read the whole frames of a truncated file (with a warning) instead of refusing it.
        Off by default: a sweep cut short no longer ends at its recorded ``end`` reading.
    isolate : bool
        Run the C3D library in a child process (default) under a time and a memory limit.
        ezc3d loops forever, crashes or allocates without bound on some damaged files;
        isolated, such a file costs a clear error, never the process.
    timeout : float, optional
        Seconds the isolated reader may take (default: 10 s + 2 s per MB of file).

    Returns
    -------
    Capture

    Raises
    ------
    CaptureFormatError
        When the file is missing, not a regular file, empty, not a C3D file, written on an
        SGI/MIPS processor, has a corrupt or non-standard parameter section, promises frames its
        parameter section does not describe, is truncated, has a frame rate or scale that cannot
        be right, would be misread by the C3D library, or makes it crash, hang or exceed its
        memory limit. The message names the file and the reason.
    """
    plan = _prepare(path, timeout)
    raw = run_isolated(_extract, (plan.path, plan.pieces), timeout=plan.timeout, memory=plan.memory) if isolate \
        else _extract(plan.path, plan.pieces)
    return _finish(plan, raw, allow_truncated)


def read_c3ds(paths, *, allow_truncated: bool = False, timeout: float | None = None) -> list[Capture]:
    """Read several C3D files with the isolated reader: :func:`read_c3d` for each.

    One child per core (:func:`calibrate.parallel.workers`) reads its share of the files, the
    children side by side (each one's time limit and memory budget are the sums of its files'), so a
    session of many captures pays for a process start per core instead of one per file. When a
    child fails, each file is read again in a child of its own, so that the error names the file.

    Raises
    ------
    CaptureFormatError
        As :func:`read_c3d`, for the first file in ``paths`` that cannot be read.
    """
    plans = [_prepare(path, timeout) for path in paths]
    if len(plans) <= 1:
        return [read_c3d(path, allow_truncated=allow_truncated, timeout=timeout) for path in paths]
    groups = _groups(plans, min(workers(), len(plans)))
    answers = run_isolated_together([(_extract_all, ([(plans[i].path, plans[i].pieces) for i in group],),
                                      sum(plans[i].timeout for i in group), sum(plans[i].memory for i in group))
                                     for group in groups])
    raws: list = [None] * len(plans)
    for group, answer in zip(groups, answers):
        if isinstance(answer, dict) or any("error" in raw for raw in answer):
            return [read_c3d(path, allow_truncated=allow_truncated, timeout=timeout) for path in paths]
        for i, raw in zip(group, answer):
            raws[i] = raw
    return [_finish(plan, raw, allow_truncated) for plan, raw in zip(plans, raws)]


def _groups(plans, count: int) -> list[list[int]]:
    """The plans' indices in ``count`` groups of about equal bytes to read (one child each, side by side)."""
    groups: list[list[int]] = [[] for _ in range(max(count, 1))]
    loads = [0] * len(groups)
    for i in sorted(range(len(plans)), key=lambda i: -plans[i].memory):
        lightest = loads.index(min(loads))
        groups[lightest].append(i)
        loads[lightest] += plans[i].memory
    return [sorted(group) for group in groups if group]


def _extract_all(jobs) -> list | dict:
    """:func:`_extract` for each (path, plan) pair, in one process; stops at the first error."""
    out = []
    for path, plan in jobs:
        raw = _extract(path, plan)
        out.append(raw)
        if "error" in raw:
            break
    return out


@dataclass(frozen=True, eq=False)
class _Plan:
    """What :func:`read_c3d` knows of a file before the C3D library reads it."""

    path: Path
    data: bytes
    layout: Layout
    warnings: tuple
    frames: int
    pieces: dict | None
    timeout: float
    memory: int


def _prepare(path, timeout: float | None) -> _Plan:
    """The checks of a file before it is read: its kind, its layout, its frame count, the reader's limits."""
    path = Path(path)
    name = path.name
    try:
        info = path.stat()
    except FileNotFoundError as exc:
        raise CaptureFormatError(f"{path}: no such file") from exc
    except OSError as exc:
        raise CaptureFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from exc
    if stat.S_ISDIR(info.st_mode):
        raise CaptureFormatError(f"{path}: is a directory, expected a C3D file")
    if not stat.S_ISREG(info.st_mode):
        raise CaptureFormatError(f"{path}: is not a regular file (a device, pipe or socket); expected a C3D file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CaptureFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from exc
    layout, _ = c3d_layout(name, data)
    warnings: list[str] = list(layout.warnings)
    header_first = struct.unpack_from("<H", data, 6)[0]
    frames = min(layout.promised, layout.frames_in_file)
    by_size = layout.promised == MAX_C3D_FRAMES and layout.frames_in_file > layout.promised
    if by_size or layout.frames_in_file < layout.promised:
        # the 16-bit count is at its ceiling, or the file is cut short: the file's size says how many
        # frames there are; trailing frames of zero bytes are the padding of the last 512-byte block
        frames = layout.frames_in_file
        padding = frames - 511 // max(1, layout.frame_bytes)
        while frames > max(0, padding) and not any(data[layout.data_start + (frames - 1) * layout.frame_bytes:
                                          layout.data_start + frames * layout.frame_bytes]):
            frames -= 1
    if by_size:
        warnings.append(f"{name}: {frames} frames read; the header and POINT:FRAMES can state at most 65535, so the "
                        "count was taken from the size of the data section")
    elif layout.promised > MAX_C3D_FRAMES:
        warnings.append(f"{name}: {frames} frames read; the count comes from {layout.promised_from} (the header's "
                        "16-bit words can state at most 65535)")
    plan = _plan(layout, header_first, frames) if frames else None
    limit, memory = _limits(layout, frames, len(data))
    limit = limit if timeout is None else timeout
    return _Plan(path=path, data=data, layout=layout, warnings=tuple(warnings), frames=frames, pieces=plan,
                 timeout=limit, memory=memory)


def _finish(plan: _Plan, raw: dict, allow_truncated: bool) -> Capture:
    """The capture from what the C3D library read (or the error it met)."""
    path, data, layout, frames = plan.path, plan.data, plan.layout, plan.frames
    name, limit, memory = path.name, plan.timeout, plan.memory
    warnings = list(plan.warnings)
    if "error" in raw:
        raise CaptureFormatError(_failure(name, raw, limit, memory))
    _check_against_layout(name, raw, layout, frames)
    parameters = raw["parameters"]
    points, residual_data, analog_data = raw["points"], raw["residuals"], raw["analogs"]
    n_points = points.shape[1]
    if layout.promised and points.shape[2] > frames and layout.frame_bytes:
        # ezc3d reads one frame too many when POINT:FRAMES is 65535, and padding as frames
        per_frame = analog_data.shape[2] // points.shape[2] if points.shape[2] else 0
        points, residual_data = points[:, :, :frames], residual_data[:, :, :frames]
        analog_data = analog_data[:, :, :frames * per_frame]
    n_frames = points.shape[2]
    if n_points == 0 and n_frames == 0 and layout.points > 0 and layout.promised > 0:
        raise CaptureFormatError(
            f"{name}: the header promises {layout.promised} frames of {layout.points} points but the "
            "parameter section describes none (POINT:USED / POINT:FRAMES missing or 0); the file "
            "is incomplete")
    truncated = n_frames < layout.promised and layout.frame_bytes > 0
    if truncated and (not allow_truncated or n_frames == 0):
        raise CaptureFormatError(
            f"{name}: the file is truncated: {layout.promised_from} promises {layout.promised} frames but "
            f"only {n_frames} are present ({len(data)} bytes)")
    if truncated:
        warnings.append(f"{name}: the file is truncated: {n_frames} of the {layout.promised} promised frames were read")

    rate = _first_number(_param(parameters, "POINT", "RATE"), 0.0) or raw["frame_rate"]
    if not (RATE_RANGE[0] <= rate <= RATE_RANGE[1]):
        if n_frames > 1 or (rate != 0.0):
            raise CaptureFormatError(f"{name}: POINT:RATE is {rate:g} Hz; expected a frame rate between "
                                     f"{RATE_RANGE[0]:g} Hz and {RATE_RANGE[1]:g} Hz")
        rate = 1.0
        warnings.append(f"{name}: no frame rate in the file; 1 Hz assumed for its single frame")

    # missing samples: what the file flags (NaN, a negative residual), and origin samples read as dropouts
    xyz = np.transpose(points[:3], (2, 1, 0))  # (n_frames, n_points, 3)
    residuals = residual_data[0].T if residual_data.size else np.zeros(xyz.shape[:2])
    flagged = ~np.isfinite(xyz).all(axis=2) | (residuals < 0)
    origin = (xyz == 0.0).all(axis=2) & ~flagged
    units = _as_strings(_param(parameters, "POINT", "UNITS"))
    seen = np.where((flagged | origin)[:, :, None], np.nan, xyz)
    scales, units_read, unit_warnings = _unit_scale(units, seen.transpose(1, 0, 2).reshape(n_points, 3 * n_frames), name)
    warnings += unit_warnings
    positions = np.where(flagged[:, :, None], np.nan, xyz) * scales[None, :, None]
    dropped, unused, dropouts = _origin_dropouts(positions, flagged)
    positions[dropped] = np.nan
    if unused:
        warnings.append(f"{name}: {unused} markers are at exactly (0, 0, 0) in every frame (how Vicon writes unused "
                        "markers) and were read as missing")
    if dropouts:
        warnings.append(f"{name}: {dropouts} samples at exactly (0, 0, 0), far from their marker's neighbouring "
                        "samples, were read as dropouts (missing)")

    labels, original = usable_labels(_labels_from(parameters, "POINT", n_points), n_points, "unlabeled_")
    if n_points == 0:
        warnings.append(f"{name}: the file holds no 3D points")

    analogs = _read_analogs(analog_data, n_frames, parameters, rate, name, warnings)
    events = _read_events(parameters, name, warnings)
    first_frame = raw["first_frame"] + 1
    try:
        return Capture(labels=tuple(labels), positions=positions, rate=rate, first_frame=first_frame,
                       analogs=analogs, events=events, source=str(path), warnings=tuple(warnings),
                       original_labels=tuple(original), units_read=units_read)
    except ValueError as exc:  # a net: the checks above should leave nothing Capture refuses
        raise CaptureFormatError(f"{name}: the file's content cannot form a capture ({exc})") from exc


def _read_analogs(analog_data: np.ndarray, n_frames: int, parameters, point_rate: float, name: str,
                  warnings: list[str]) -> tuple[AnalogChannel, ...]:
    if analog_data.ndim != 3 or analog_data.shape[1] == 0:
        return ()
    n_channels = analog_data.shape[1]
    rate = _first_number(_param(parameters, "ANALOG", "RATE"), 0.0)
    if not (RATE_RANGE[0] <= rate <= RATE_RANGE[1] * 1e3):
        given = "missing" if rate == 0.0 else f"{rate:g} Hz, not a usable rate"
        rate = point_rate * max(1, analog_data.shape[2] // max(1, n_frames))
        warnings.append(f"{name}: ANALOG:RATE {given}; {rate:g} Hz assumed from the sample counts")
    labels, original = usable_labels(_labels_from(parameters, "ANALOG", n_channels), n_channels, "analog_")
    units = _as_strings(_param(parameters, "ANALOG", "UNITS"))
    if 0 < len(units) < n_channels:
        warnings.append(f"{name}: ANALOG:UNITS has {len(units)} entries for {n_channels} channels; "
                        "channels without an entry have no unit")
    units = units + [""] * (n_channels - len(units))
    return tuple(AnalogChannel(name=labels[i], unit=units[i].strip(), rate=rate,
                               samples=analog_data[0, i].copy(), label=original[i])
                 for i in range(n_channels))


def _read_events(parameters, name: str, warnings: list[str]) -> tuple[Event, ...]:
    times = _param(parameters, "EVENT", "TIMES")
    if times is None:
        return ()
    try:
        times = np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        return ()
    if times.ndim != 2 or times.shape[0] != 2:
        return ()
    used = _first_number(_param(parameters, "EVENT", "USED"), times.shape[1])
    count = min(int(used), times.shape[1]) if math.isfinite(used) and used >= 0 else times.shape[1]
    labels = _as_strings(_param(parameters, "EVENT", "LABELS")) + [""] * count
    contexts = _as_strings(_param(parameters, "EVENT", "CONTEXTS")) + [""] * count
    events = []
    for i in range(count):
        time = 60.0 * times[0, i] + times[1, i]
        if not math.isfinite(time):
            warnings.append(f"{name}: event {i + 1} ('{one_line(labels[i].strip())}') has no finite time; left out")
            continue
        events.append(Event(label=labels[i].strip(), time=float(time), context=contexts[i].strip()))
    return tuple(events)


# ---------------------------------------------------------------------------------------------
# writing

def write_c3d(capture: Capture, path: str | os.PathLike) -> None:
    """Write a capture as a C3D file (points in mm, residual -1 for missing samples).

    Analog channels are written at their rate, which must be a whole multiple of the frame
    rate with ``n_frames * ratio`` samples; their units go to ANALOG:UNITS and events to the
    EVENT group. C3D stores values as 32-bit floats. The file appears only when complete.

    Raises
    ------
    CaptureFormatError
        When the capture has more than 65535 frames (ezc3d cannot read such files back) or
        analog channels whose rates or lengths do not fit the frames.
    """
    path = Path(path)
    n_frames = capture.n_frames
    if n_frames > MAX_C3D_FRAMES:
        raise CaptureFormatError(
            f"{path.name}: {n_frames} frames cannot be written to one C3D file (at most "
            f"{MAX_C3D_FRAMES} round-trip); split the capture")
    if n_frames == 0:
        raise CaptureFormatError(f"{path.name}: a capture without frames cannot be written")

    import ezc3d

    c3d = ezc3d.c3d()
    point_params = c3d["parameters"]["POINT"]
    point_params["RATE"]["value"] = [float(capture.rate)]
    point_params["LABELS"]["value"] = tuple(capture.labels)
    point_params["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, capture.n_markers, n_frames))
    pts[:3] = np.transpose(capture.positions, (2, 1, 0)) * 1e3
    missing = np.isnan(pts[:3]).any(axis=0)
    pts[:3][:, missing] = np.nan
    residuals = np.where(missing, -1.0, 0.0)[None]
    c3d["data"]["points"] = pts
    c3d["data"]["meta_points"] = {"residuals": residuals,
                                  "camera_masks": np.zeros((7, capture.n_markers, n_frames), dtype=bool)}
    if capture.analogs:
        rates = {channel.rate for channel in capture.analogs}
        if len(rates) != 1:
            raise CaptureFormatError(f"{path.name}: analog channels must share one rate, got {sorted(rates)}")
        analog_rate = rates.pop()
        ratio = analog_rate / capture.rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise CaptureFormatError(
                f"{path.name}: analog rate {analog_rate:g} Hz is not a whole multiple of the frame rate {capture.rate:g} Hz")
        expected = n_frames * int(round(ratio))
        for channel in capture.analogs:
            if channel.samples.shape != (expected,):
                raise CaptureFormatError(
                    f"{path.name}: analog channel '{channel.name}' has {channel.samples.size} samples, "
                    f"expected {expected} ({n_frames} frames x {int(round(ratio))})")
        analog_params = c3d["parameters"]["ANALOG"]
        analog_params["RATE"]["value"] = [float(analog_rate)]
        analog_params["LABELS"]["value"] = tuple(channel.name for channel in capture.analogs)
        analog_params["UNITS"]["value"] = tuple(channel.unit for channel in capture.analogs)
        c3d["data"]["analogs"] = np.stack([channel.samples for channel in capture.analogs])[None].astype(float)
    if capture.events:
        c3d.add_parameter("EVENT", "USED", [len(capture.events)])
        c3d.add_parameter("EVENT", "LABELS", [event.label for event in capture.events])
        c3d.add_parameter("EVENT", "CONTEXTS", [event.context for event in capture.events])
        minutes = [math.floor(event.time / 60.0) for event in capture.events]
        seconds = [event.time - 60.0 * m for event, m in zip(capture.events, minutes)]
        c3d.add_parameter("EVENT", "TIMES", np.array([minutes, seconds], dtype=float))
    with atomic_path(path) as tmp:
        c3d.write(str(tmp))
